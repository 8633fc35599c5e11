# The svbrdf stage end to end through svbrdf-worker on the simulator's `small` capture, scored by
# svbrdf-eval (issue 4). Thresholds sit below the measured figures (2 cores, quiet machine);
# see svbrdf_small.sh for why small cannot reach the demo targets.
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_BINARY_DIR}/test-work)
set(_tools $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker> $<TARGET_FILE:svbrdf-eval>)

# True cameras, mesh and flash: the material fit alone (~70 s). Measured: B 2 = truth, held-out
# 34.1-34.2 dB, novel light 33.3-33.5 dB, albedo_rmse_scaled 0.034, normals 1.5 deg, lobe_err_rel
# 0.077-0.079 (0.20 before the grey lobes and the width-scaled flat top).
# Limits:                                                          heldout novel albedo normal lobe
add_test(NAME svbrdf_small_given
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_given given 32 31 0.045 2.5 0.15)
set_tests_properties(svbrdf_small_given PROPERTIES LABELS "integration" TIMEOUT 900)

# The whole pipeline from the photos: SfM, MVS, svbrdf (vertex sampling: 29.5k -> ~48k
# vertices; the flash's offset calibrated; geometry rounds while the held-out photos render
# closer), export (~2.5 min). Measured with the flash calibration: B 2 = truth, held-out 31.9-33.1 dB, novel light
# 31.2-32.2 dB, albedo_rmse_scaled 0.034-0.036, normals 1.7-1.8 deg (2.9-3.3 with the flash at
# the lens), lobe_err_rel 0.100-0.125 (0.067-0.076 with the flash at the lens, and CI's runs came
# out up to 0.035 higher than this machine's: SfM differs from run to run);
# geo_mean_dist_rel 0.0041-0.0042 (initial MVS mesh) -> 0.0019-0.0021 after 3 geometry rounds
# (required: <= 0.75 x the initial, issue 4's 25%). Figures are lower than `given` because the
# MVS mesh is smoother than the truth and SfM's cameras are off by ~0.002 of the object's size,
# about 0.3 px.
add_test(NAME svbrdf_small_full
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_full full 31 30 0.045 3 0.18)
set_tests_properties(svbrdf_small_full PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
