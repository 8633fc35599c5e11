svbrdf_library(NAME svbrdf_logging SOURCES logging.cc DEPS spdlog::spdlog)
svbrdf_test(NAME logging_test SOURCES logging_test.cc LIBS svbrdf_logging)
