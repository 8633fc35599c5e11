svbrdf_library(NAME svbrdf_logging SOURCES logging.cc DEPS spdlog::spdlog)
