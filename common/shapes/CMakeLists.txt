svbrdf_library(NAME svbrdf_shapes SOURCES shapes.cc DEPS svbrdf_mesh)
svbrdf_test(NAME shapes_test SOURCES shapes_test.cc LIBS svbrdf_shapes)
