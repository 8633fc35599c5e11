# svbrdf_eval: compares a result model with ground truth (alignment, geometry, materials,
# relighting PSNRs); svbrdf-eval is its command line (build/bin/svbrdf-eval).
svbrdf_library(
  NAME svbrdf_eval
  SOURCES eval.cc geometry.cc
  DEPS svbrdf_formats svbrdf_render svbrdf_mesh svbrdf_camera
  PRIVATE_DEPS svbrdf_raytrace svbrdf_stats TBB::tbb nlohmann_json::nlohmann_json absl::str_format)

add_executable(svbrdf-eval eval_main.cc)
target_link_libraries(svbrdf-eval PRIVATE svbrdf_eval CLI11::CLI11)

svbrdf_test(NAME eval_test SOURCES eval_test.cc geometry_test.cc LIBS svbrdf_eval svbrdf_shapes
            nlohmann_json::nlohmann_json)
