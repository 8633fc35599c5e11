svbrdf_library(NAME svbrdf_render SOURCES render.cc sky.cc
               DEPS svbrdf_brdf svbrdf_camera svbrdf_image svbrdf_mesh svbrdf_status
               PRIVATE_DEPS svbrdf_raytrace TBB::tbb)
svbrdf_test(NAME render_test SOURCES render_test.cc LIBS svbrdf_render svbrdf_shapes)
