svbrdf_library(NAME svbrdf_names SOURCES names.cc DEPS absl::status PRIVATE_DEPS svbrdf_logging
               absl::strings)
svbrdf_test(NAME names_test SOURCES names_test.cc LIBS svbrdf_names)
