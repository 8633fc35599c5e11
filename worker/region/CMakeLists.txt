# svbrdf_region: where the object is in SfM's frame (a box above the support planes), so that the
# stages keep the object and not the room around it.
svbrdf_library(
  NAME svbrdf_region
  SOURCES object_region.cc
  DEPS svbrdf_formats absl::statusor
  PRIVATE_DEPS svbrdf_stats svbrdf_status nlohmann_json::nlohmann_json absl::strings
               absl::str_format)

svbrdf_test(NAME region_test SOURCES object_region_test.cc LIBS svbrdf_region)
