# svbrdf_camera: COLMAP camera models (PINHOLE, SIMPLE_RADIAL, OPENCV), rigid poses, LookAt, the
# photos' up direction (up_axis.h).
svbrdf_library(NAME svbrdf_camera SOURCES camera.cc up_axis.cc DEPS Eigen3::Eigen svbrdf_status)
svbrdf_test(NAME camera_test SOURCES camera_test.cc LIBS svbrdf_camera)
