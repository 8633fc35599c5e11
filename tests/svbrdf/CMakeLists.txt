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

# The whole pipeline from the photos: SfM, MVS, svbrdf (vertex sampling: 29.5k -> ~48k
# vertices; one geometry round), export (~3 min). Measured: cameras 0.0019, B 2 = truth,
# held-out 30.6 dB, novel light 29.3 dB, albedo_rmse_scaled 0.046, normals 3.4 deg,
# lobe_err_rel 0.28; geo_mean_dist_rel 0.0041 (initial MVS mesh) -> 0.0029 after the geometry
# round (required: <= 0.85 x the initial). Figures are lower than `given` because the MVS mesh
# is smoother than the truth (normals ~3 deg off before the fit) and SfM's cameras are off by
# ~0.002 of the object's size, about 0.3 px.
add_test(NAME svbrdf_small_full
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_full full 28 27 0.06 4.5 0.4)
set_tests_properties(svbrdf_small_full PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
