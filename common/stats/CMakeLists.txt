# svbrdf_stats: medians, quantiles and means of plain vectors.
svbrdf_library(NAME svbrdf_stats SOURCES stats.cc)
svbrdf_test(NAME stats_test SOURCES stats_test.cc LIBS svbrdf_stats)
