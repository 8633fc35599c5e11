# svbrdf_svbrdf: the svbrdf stage. Observations (visibility with Embree, radiometric
# normalisation), the basis, weight and normal fits and their solvers, the alternation, one
# geometry's fit (svbrdf_stage) and the method's outer loop (method).
svbrdf_library(NAME svbrdf_svbrdf
               SOURCES solvers.cc observations.cc fit.cc peaks.cc normals.cc offsets.cc svbrdf_options.cc
                       alternation.cc split.cc flash_calibration.cc svbrdf_stage.cc heldout.cc method.cc
               DEPS Eigen3::Eigen svbrdf_status svbrdf_brdf svbrdf_camera svbrdf_image
                    svbrdf_mesh svbrdf_progress svbrdf_render
               PRIVATE_DEPS svbrdf_raytrace svbrdf_stats TBB::tbb)
svbrdf_test(NAME svbrdf_solvers_test SOURCES solvers_test.cc LIBS svbrdf_svbrdf)
# The outer loop's rules on scripted fits (no photos): milliseconds.
svbrdf_test(NAME svbrdf_method_test SOURCES method_test.cc LIBS svbrdf_svbrdf svbrdf_shapes)
svbrdf_test(NAME svbrdf_fit_test SOURCES fit_test.cc observations_test.cc normals_test.cc
            LIBS svbrdf_svbrdf svbrdf_shapes)
# The stage end to end on the simulator's tiny truth (exact renders, true cameras): ~3 s.
svbrdf_test(NAME svbrdf_stage_test SOURCES svbrdf_stage_test.cc LIBS svbrdf_svbrdf svbrdf_synth svbrdf_shapes svbrdf_stats)
# Noise floor and fits from the true start on a simulator capture (a measurement tool).
add_executable(svbrdf_fit_check fit_check.cc)
target_link_libraries(svbrdf_fit_check PRIVATE svbrdf_svbrdf svbrdf_formats svbrdf_image CLI11::CLI11)
