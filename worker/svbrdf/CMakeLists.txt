# svbrdf_svbrdf: the alternating SVBRDF optimisation of issue 4 (solvers first).
svbrdf_library(NAME svbrdf_svbrdf SOURCES solvers.cc DEPS Eigen3::Eigen svbrdf_status)
svbrdf_test(NAME svbrdf_solvers_test SOURCES solvers_test.cc LIBS svbrdf_svbrdf)
