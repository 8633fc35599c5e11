# The svbrdf stage end to end through svbrdf-worker on the simulator's `small` capture, scored by
# svbrdf-eval (issue 4). Thresholds sit below the measured figures (2 cores, quiet machine);
# see svbrdf_small.sh for why small cannot reach the demo targets.
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_BINARY_DIR}/test-work)
set(_tools $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker> $<TARGET_FILE:svbrdf-eval>)

# True cameras, mesh and flash: the material fit alone (~75 s). Measured: B 2 = truth, held-out
# 37.1 dB (35.8 while the geometry rounds were ranked by their samples' RMSE and one Poisson round
# replaced the true mesh; now round 1 renders the held-out photos worse, 0.02331 against 0.02229,
# and is not kept), novel light 35.9 dB, albedo_rmse_scaled 0.031, normals 1.6 deg, lobe_err_rel
# 0.094 (0.20 before the grey lobes and the width-scaled flat top). With the semi-regular vertex
# sampling (svbrdf.remesh_subdivisions 2) the remeshed truth no longer shares the simulator's
# vertex grid, which was worth 1.2 dB here (README): 35.9 dB, rounds 1-2 kept (rendered
# 0.02354, 0.02343, 0.02323), novel 35.1, albedo 0.0299, normals 1.5, lobe 0.080.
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
# At this version (rounds ranked by the rendered held-out photos, per-vertex deblur): 33.47 dB,
# novel 32.94, albedo 0.0338, normals 1.77, lobe 0.116, all 3 rounds kept (rendered 0.02502,
# 0.02421, 0.02404, 0.02396), geo 0.0041 -> 0.0016. Semi-regular vertex sampling: 33.26 dB,
# novel 32.54, albedo 0.0335, normals 1.77, lobe 0.127, rounds 1-2 kept, geo 0.0041 -> 0.0024.
# geo_mean_dist_rel 0.0041-0.0042 (initial MVS mesh) -> 0.0019-0.0021 after 3 geometry rounds
# (required: <= 0.75 x the initial, issue 4's 25%). Figures are lower than `given` because the
# MVS mesh is smoother than the truth and SfM's cameras are off by ~0.002 of the object's size,
# about 0.3 px.
# Run to run spread at this version, 11 runs on this machine plus 3 in CI: held-out 32.5-34.1 dB,
# albedo 0.0325-0.0343, lobe_err_rel 0.102-0.196 (median 0.12). The lobe is the widest: the cream
# glaze's sharp lobe comes out 0.15-0.28 off, wider than the truth by the cameras' and normals'
# errors. COLMAP does not repeat itself: its CPU matcher's kd-trees are randomised (the raw matches
# differ between two runs on the same features even with --random_seed and one thread), and the
# feature extractor numbers the photos in the order its threads finish. So the lobe limit is 0.25,
# the rest sit below the worst run with margin.
add_test(NAME svbrdf_small_full
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_full full 31 30 0.045 3 0.25)
set_tests_properties(svbrdf_small_full PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
