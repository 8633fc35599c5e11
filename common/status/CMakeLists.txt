add_library(svbrdf_status INTERFACE)
target_include_directories(svbrdf_status INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(svbrdf_status INTERFACE absl::status absl::statusor absl::strings)
