# Tests of svbrdf-worker that span processes (simulator -> worker with the real COLMAP ->
# evaluator). Each writes under build/test-work/<name>. Seconds are on 2 shared cores.
set(_pipe ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_BINARY_DIR}/test-work)

# All photos registered, camera_center_err_rel <= 0.005 (the cameras' target; figures:
# docs/ACCURACY.md) on small (30 photos, ~70 s) and on demo (40 photos at 640x480, ~4 min idle,
# ~10 min loaded).
set(_max_err_small 0.005)
set(_max_err_demo 0.005)
foreach(_preset small demo)
  add_test(NAME pipeline_sfm_${_preset}
           COMMAND ${_pipe}/sfm_registers_all.sh $<TARGET_FILE:svbrdf-synth>
                   $<TARGET_FILE:svbrdf-worker> $<TARGET_FILE:svbrdf-eval> ${_preset}
                   ${_work}/pipeline_sfm_${_preset} ${_max_err_${_preset}})
endforeach()
set_tests_properties(pipeline_sfm_small PROPERTIES LABELS "integration" TIMEOUT 900)
set_tests_properties(pipeline_sfm_demo PROPERTIES LABELS "integration;slow" TIMEOUT 2400)

# Bad input, one test each (label integration: they run the real COLMAP).
add_test(NAME pipeline_bad_files
         COMMAND ${_pipe}/bad_files.sh $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker>
                 ${_work}/pipeline_bad_files)
set_tests_properties(pipeline_bad_files PROPERTIES LABELS "integration" TIMEOUT 900)
add_test(NAME pipeline_textureless
         COMMAND ${_pipe}/textureless.sh $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker>
                 ${_pipe}/textureless_sphere.json ${_work}/pipeline_textureless)
set_tests_properties(pipeline_textureless PROPERTIES LABELS "integration" TIMEOUT 300)
add_test(NAME pipeline_two_objects
         COMMAND ${_pipe}/two_objects.sh $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker>
                 ${_pipe}/second_object.json ${_work}/pipeline_two_objects)
set_tests_properties(pipeline_two_objects PROPERTIES LABELS "integration" TIMEOUT 900)

# The command line: --help, exit codes, config file vs flags, SIGTERM cancels (stand-in colmap;
# ~10 s).
add_test(NAME pipeline_cli
         COMMAND ${_pipe}/cli.sh $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker>
                 ${_work}/pipeline_cli)
set_tests_properties(pipeline_cli PROPERTIES LABELS "unit" TIMEOUT 120)

# ingest -> sfm -> mvs on `small`, OUT/init scored against the truth (~10 min).
add_test(NAME pipeline_mvs_small
         COMMAND ${_pipe}/mvs_small.sh $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker>
                 $<TARGET_FILE:svbrdf-eval> ${_work}/pipeline_mvs_small)
set_tests_properties(pipeline_mvs_small PROPERTIES LABELS "integration;slow" TIMEOUT 2400)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
