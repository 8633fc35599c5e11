svbrdf_library(NAME svbrdf_brdf SOURCES brdf.cc DEPS Eigen3::Eigen svbrdf_status
               PRIVATE_DEPS svbrdf_image)
svbrdf_test(NAME brdf_test SOURCES brdf_test.cc LIBS svbrdf_brdf)
