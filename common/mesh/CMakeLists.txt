# svbrdf_mesh: indexed triangle meshes (validation, normals, components, subdivision, isotropic
# remeshing) and PLY input/output.
svbrdf_library(
  NAME svbrdf_mesh
  SOURCES mesh.cc remesh.cc ply.cc
  DEPS Eigen3::Eigen svbrdf_status)

svbrdf_test(NAME mesh_test SOURCES mesh_test.cc LIBS svbrdf_mesh GTest::gmock)
svbrdf_test(NAME ply_test SOURCES ply_test.cc LIBS svbrdf_mesh GTest::gmock)
