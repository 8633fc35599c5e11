svbrdf_library(NAME svbrdf_subprocess SOURCES subprocess.cc DEPS svbrdf_progress svbrdf_status)
svbrdf_test(NAME subprocess_test SOURCES subprocess_test.cc LIBS svbrdf_subprocess)
