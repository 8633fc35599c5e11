# The svbrdf stage end to end through svbrdf-worker on the simulator's `small` capture, scored by
# svbrdf-eval. Thresholds sit below the measured figures (2 cores, quiet machine); see
# svbrdf_small.sh for why small cannot reach the demo targets (figures: docs/ACCURACY.md, "Why the
# test limits").
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_work ${CMAKE_BINARY_DIR}/test-work)
set(_tools $<TARGET_FILE:svbrdf-synth> $<TARGET_FILE:svbrdf-worker> $<TARGET_FILE:svbrdf-eval>)

# True cameras, mesh and flash: the material fit alone (~75 s). Limits below the measured figures
# of the current method (figures: docs/ACCURACY.md, svbrdf_small_given).
add_test(NAME svbrdf_small_given
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_given given small
                 "r['bases_result'] == r['bases_truth']" "r['heldout_psnr_db'] >= 32"
                 "r['novel_light_psnr_db'] >= 31" "r['albedo_rmse_scaled'] <= 0.045"
                 "r['normal_err_deg_mean'] <= 2.5" "r['lobe_err_rel'] <= 0.15")
set_tests_properties(svbrdf_small_given PROPERTIES LABELS "integration" TIMEOUT 900
                                                   FIXTURES_SETUP svbrdf_small_result)

# The whole pipeline from the photos: SfM (its model refined, sfm.refine_filter_factor), MVS,
# svbrdf (vertex sampling: 29.5k -> ~48k vertices; the flash's offset calibrated; geometry rounds
# while the held-out photos render closer), export (~2.5 min). Lower limits than `given`: the MVS
# mesh is smoother than the truth and SfM's cameras are off by ~0.0015 of the object's size.
# COLMAP does not repeat itself, so the limits sit well below the worst measured run, the lobe's
# at 1.5x it; the refined geometry must be <= 0.75 x the initial's geo_mean_dist_rel (the demo
# target's 25%). Figures: docs/ACCURACY.md, svbrdf_small_full.
add_test(NAME svbrdf_small_full
         COMMAND ${_dir}/svbrdf_small.sh ${_tools} ${_work}/svbrdf_small_full full small
                 "r['bases_result'] == r['bases_truth']" "r['heldout_psnr_db'] >= 33"
                 "r['novel_light_psnr_db'] >= 32" "r['albedo_rmse_scaled'] <= 0.04"
                 "r['normal_err_deg_mean'] <= 3" "r['lobe_err_rel'] <= 0.2"
                 "r['geo_mean_dist_rel'] <= 0.75 * i['geo_mean_dist_rel']")
set_tests_properties(svbrdf_small_full PROPERTIES LABELS "integration;slow" TIMEOUT 1800)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
