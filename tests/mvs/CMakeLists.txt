# The mvs stage on the simulator's small capture with the true cameras: dense mesh within 1% of
# the bounding-box diagonal (svbrdf-eval geo_mean_dist_rel) and better than the sparse baseline.
# Needs colmap and sqlite3 on PATH; about 3-5 minutes on 2 cores.
add_test(NAME mvs_small
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mvs_small.sh $<TARGET_FILE:svbrdf-synth>
                 $<TARGET_FILE:mvs_tool> $<TARGET_FILE:svbrdf-eval>
                 ${CMAKE_BINARY_DIR}/test-work/mvs_small small)
set_tests_properties(mvs_small PROPERTIES LABELS "integration" TIMEOUT 1800)

svbrdf_scale_timeouts()  # x10 under the sanitizers (cmake/svbrdf_helpers.cmake)
