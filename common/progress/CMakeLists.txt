svbrdf_library(NAME svbrdf_progress SOURCES progress.cc DEPS svbrdf_status)
    svbrdf_test(NAME progress_test SOURCES progress_test.cc LIBS svbrdf_progress)
