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
# 0.02354, 0.02343, 0.02323), novel 35.1, albedo 0.0299, normals 1.5, lobe 0.080. With each fit
# judged polished (svbrdf.polish_normal_geometric_weight): 36.4 dB, novel 36.0, albedo 0.0287,
# normals 0.85, lobe 0.073, round 1 kept, both polished.
# Limits:                                                          heldout novel albedo normal lobe
add_test(NAME svbrdf_small_given
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_given given 32 31 0.045 2.5 0.15)
set_tests_properties(svbrdf_small_given PROPERTIES LABELS "integration" TIMEOUT 900)

# The whole pipeline from the photos: SfM (its model refined, sfm.refine_filter_factor), MVS,
# svbrdf (vertex sampling: 29.5k -> ~48k vertices; the flash's offset calibrated; geometry rounds
# while the held-out photos render closer), export (~2.5 min). Measured, 6 runs at this version:
# B 2 = truth, camera_center_err_rel 0.0014-0.0016, held-out 34.5-35.0 dB, novel light 33.6-34.1,
# albedo_rmse_scaled 0.0326-0.0350, normals 1.73-1.83 deg, lobe_err_rel 0.062-0.129, rounds 1-2
# kept, geo_mean_dist_rel 0.0040 -> 0.0020-0.0027 (required: <= 0.75 x the initial, issue 4's
# 25%). Before the SfM refinement (14 runs, 3 of them in CI): camera 0.0019-0.0022, held-out
# 32.5-34.1 dB, albedo 0.0325-0.0343, lobe 0.102-0.196 (the cream glaze's sharp lobe widened by
# the cameras' errors). Figures are lower than `given` because the MVS mesh is smoother than the
# truth and SfM's cameras are off by ~0.0015 of the object's size. COLMAP does not repeat itself
# (its CPU matcher's kd-trees are randomised, and the feature extractor numbers the photos in the
# order its threads finish), so the limits sit well below the worst run, the lobe's at 1.5x it.
# With each fit judged polished and the rounds' shading normals looser (normal_geometric_weight
# 0.02; one run): 34.17 dB, novel 33.10, albedo 0.0341, normals 2.13, lobe 0.078, geo 0.0040 ->
# 0.0022, 2 rounds kept, none polished: at 320x240 the polish never renders the held-out photos
# closer, so the looser normals stay in the output. From that run's init the stage alone at 0.05
# / 0.1 gave 34.50 / 34.73 dB (normals 1.92 / 1.73); `demo` is the other way (README).
add_test(NAME svbrdf_small_full
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_full full 33 32 0.04 3 0.2)
set_tests_properties(svbrdf_small_full PROPERTIES LABELS "integration;slow" TIMEOUT 1800)
