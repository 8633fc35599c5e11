# The svbrdf stage end to end through svbrdf-worker on the simulator's `small` capture, scored by
# svbrdf-eval (issue 4). Thresholds sit below the measured figures (2 cores, quiet machine);
# see svbrdf_small.sh for why small cannot reach the demo targets.
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_BINARY_DIR}/test-work)
set(_tools $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker> $<TARGET_FILE:svbrdf-eval>)

# True cameras, mesh and flash: the material fit alone (~60 s). Measured: B 2 = truth, held-out
# 33.5 dB, novel light 32.2 dB, albedo_rmse_scaled 0.042, normals 2.0 deg, lobe_err_rel 0.27.
# Limits:                                                          heldout novel albedo normal lobe
add_test(NAME svbrdf_small_given
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_given given 31 30 0.05 3 0.4)
set_tests_properties(svbrdf_small_given PROPERTIES LABELS "integration" TIMEOUT 900)
