# svbrdf_mesh: indexed triangle meshes (validation, normals, components, subdivision, isotropic
# remeshing), PLY input/output, and interpolation and closest-point queries on a mesh's surface
# (a KD-tree from the header-only nanoflann).
svbrdf_library(
  NAME svbrdf_mesh
  SOURCES mesh.cc remesh.cc ply.cc closest_point.cc
  DEPS Eigen3::Eigen svbrdf_status)

svbrdf_test(NAME mesh_test SOURCES mesh_test.cc LIBS svbrdf_mesh GTest::gmock)
svbrdf_test(NAME ply_test SOURCES ply_test.cc LIBS svbrdf_mesh GTest::gmock)
svbrdf_test(NAME closest_point_test SOURCES closest_point_test.cc LIBS svbrdf_mesh svbrdf_shapes)
