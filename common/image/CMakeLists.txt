# svbrdf_image: the FloatImage pixel container (float_image.h, no OpenImageIO in its header) and
# image file I/O with EXIF (image_io.h; the only code that includes OpenImageIO).
svbrdf_library(NAME svbrdf_image SOURCES float_image.cc image_io.cc
               DEPS svbrdf_status Eigen3::Eigen PRIVATE_DEPS OpenImageIO::OpenImageIO)
svbrdf_test(NAME image_test SOURCES image_test.cc LIBS svbrdf_image)
