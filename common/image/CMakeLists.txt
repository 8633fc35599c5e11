# svbrdf_image: the FloatImage pixel container (float_image.h, no OpenImageIO in its header) and
# image file I/O with EXIF (image_io.h; the only code that includes OpenImageIO).
svbrdf_library(NAME svbrdf_image SOURCES float_image.cc image_io.cc
               DEPS svbrdf_status Eigen3::Eigen PRIVATE_DEPS OpenImageIO::OpenImageIO)
svbrdf_test(NAME image_test SOURCES image_test.cc LIBS svbrdf_image)
if(SVBRDF_SANITIZE)
  # The suppression of OpenImageIO's PNG leak (tests/sanitizers/lsan.supp) names a frame inside
  # libpng's callback, which only the slow unwinder reaches (Debian's libraries have no frame
  # pointers); the fast one keeps the other tests' allocations cheap.
  set_tests_properties(image_test PROPERTIES ENVIRONMENT
                       "ASAN_OPTIONS=detect_leaks=1:fast_unwind_on_malloc=0")
endif()
