# svbrdf_mvs: stage `mvs` (dense initial geometry on the CPU: PatchMatch stereo, fusion, screened
# Poisson through `colmap poisson_mesher`, cleanup, remeshing). mvs_tool runs it alone.
svbrdf_library(
  NAME svbrdf_mvs
  SOURCES mvs.cc stereo.cc free_space.cc
  DEPS svbrdf_formats svbrdf_mesh svbrdf_camera svbrdf_image svbrdf_progress svbrdf_status
       svbrdf_region
  PRIVATE_DEPS svbrdf_subprocess svbrdf_stats TBB::tbb absl::str_format)

add_executable(mvs_tool mvs_tool.cc)
target_link_libraries(mvs_tool PRIVATE svbrdf_mvs CLI11::CLI11 nlohmann_json::nlohmann_json)

# Fast tests of the numerical core (no image files); the Poisson guard runs no colmap.
svbrdf_test(NAME mvs_test SOURCES stereo_test.cc mvs_test.cc free_space_test.cc LIBS svbrdf_mvs
            svbrdf_shapes)

# MeshPointCloud with the real colmap poisson_mesher (a second or two).
svbrdf_test(NAME poisson_test SOURCES poisson_test.cc LIBS svbrdf_mvs LABELS integration)
