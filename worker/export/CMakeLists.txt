# svbrdf_export: the export stage, a result's viewable files: UV atlas, texture baking, glTF 2.0
# (model.glb) and OBJ writers, relit renders; svbrdf-export runs it on a model directory.
svbrdf_library(NAME svbrdf_export SOURCES atlas.cc bake.cc gltf.cc obj.cc renders.cc export.cc
               DEPS Eigen3::Eigen svbrdf_status svbrdf_brdf svbrdf_mesh svbrdf_image
                    svbrdf_render svbrdf_formats svbrdf_progress
               PRIVATE_DEPS nlohmann_json::nlohmann_json absl::str_format)
add_executable(svbrdf-export export_main.cc)
target_link_libraries(svbrdf-export PRIVATE svbrdf_export svbrdf_logging CLI11::CLI11)
# Atlas, baking, roughness fit, glTF/OBJ writers and renders on the simulator's tiny truth and
# on hand-made meshes: ~3 s.
svbrdf_test(NAME export_test SOURCES export_test.cc LIBS svbrdf_export svbrdf_synth svbrdf_shapes)
# Exports the tiny capture's truth with svbrdf-export and runs the Khronos glTF validator on
# model.glb (npm gltf-validator in tests/export/validator; skipped when node is absent).
add_test(NAME export_gltf_validator
         COMMAND ${PROJECT_SOURCE_DIR}/tests/export/export_validate_test.sh
                 $<TARGET_FILE:svbrdf-export> $<TARGET_FILE:svbrdf-synth>
                 ${CMAKE_BINARY_DIR}/test-work/export_gltf_validator)
set_tests_properties(export_gltf_validator PROPERTIES LABELS "integration" TIMEOUT 300
                     SKIP_RETURN_CODE 77)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
