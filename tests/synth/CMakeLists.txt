# The capture simulator: library (for tests) + svbrdf-synth.
svbrdf_library(NAME svbrdf_synth SOURCES scene.cc synth.cc room.cc
               DEPS svbrdf_formats svbrdf_render svbrdf_status
               PRIVATE_DEPS svbrdf_shapes svbrdf_image svbrdf_mesh svbrdf_logging nlohmann_json::nlohmann_json TBB::tbb)
add_executable(svbrdf-synth synth_main.cc)
target_link_libraries(svbrdf-synth PRIVATE svbrdf_synth svbrdf_logging CLI11::CLI11)
svbrdf_test(NAME synth_test SOURCES synth_test.cc LIBS svbrdf_synth svbrdf_image svbrdf_mesh)
# Bad scene files: non-zero exit and a message naming the file and field.
add_test(NAME synth_cli_errors
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors_test.sh $<TARGET_FILE:svbrdf-synth>
                 ${CMAKE_BINARY_DIR}/test-work/synth_cli_errors)
set_tests_properties(synth_cli_errors PROPERTIES LABELS "unit" TIMEOUT 60)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
