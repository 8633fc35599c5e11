# Cross-process tests and the capture simulator.
add_subdirectory(synth)
add_subdirectory(service)  # svbrdf-server + svbrdf CLI on loopback
add_subdirectory(http)  # the HTTP API with tus-js-client under node
add_subdirectory(pipeline)  # svbrdf-worker: simulator -> worker (real COLMAP) -> evaluator

# COLMAP registers every photo of the simulator's small and demo captures.
add_test(NAME colmap_registers_small
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sfm/colmap_registers_all.sh $<TARGET_FILE:svbrdf-synth>
                 small ${CMAKE_BINARY_DIR}/test-work/colmap_small)
set_tests_properties(colmap_registers_small PROPERTIES LABELS "integration" TIMEOUT 900)
add_test(NAME colmap_registers_demo
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sfm/colmap_registers_all.sh $<TARGET_FILE:svbrdf-synth>
                 demo ${CMAKE_BINARY_DIR}/test-work/colmap_demo)
set_tests_properties(colmap_registers_demo PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
add_subdirectory(mvs)  # the mvs stage on small with the true cameras
add_subdirectory(svbrdf)  # the svbrdf stage through svbrdf-worker, scored by svbrdf-eval
add_subdirectory(fuzz)  # libFuzzer targets (fuzz preset) and their ctest runs (label fuzz)
add_subdirectory(real)  # real photographs from ../shared/data (skipped when absent)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
