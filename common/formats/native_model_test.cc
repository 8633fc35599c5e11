#include "common/formats/native_model.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/shapes/shapes.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / ("native_model_test_" + name);
  fs::remove_all(dir);
  return dir.string();
}

NativeModel SmallModel() {
  NativeModel m;
  Mesh mesh = MakeIcosphere(0.1, 1);
  VertexProperty w0{"w0", {}}, w1{"w1", {}};
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    w0.values.push_back(v % 2 ? 0.25f : 1.f);
    w1.values.push_back(1.f - w0.values.back());
  }
  mesh.vertex_properties = {w0, w1};
  m.mesh = mesh;
  Materials mat;
  mat.model.num_bins = 16;
  mat.model.f0 = 0.05;
  for (double rho : {0.2, 0.7}) {
    BasisBrdf b;
    b.diffuse = Rgb(rho, rho / 2, 0.1);
    b.specular = TabulateLobe(AnalyticLobe::kGgx, 0.3, Rgb::Constant(0.04), mat.model);
    mat.bases.push_back(b);
  }
  m.materials = mat;
  m.basis_names = {"dark", "light"};
  SparseModel sparse;
  sparse.cameras[1] = Camera::Pinhole(1, 64, 48, 50);
  for (int k = 1; k <= 3; ++k) {
    Image im;
    im.image_id = k;
    im.camera_id = 1;
    im.name = "IMG_000" + std::to_string(k) + ".jpg";
    im.cam_from_world = LookAt({0.5 * k, 0.3, 0.2}, {0, 0, 0}, {0, 0, 1});
    sparse.images[k] = im;
  }
  m.cameras = sparse;
  Flash flash;
  flash.position_in_cam = {0.01, -0.005, 0};
  flash.intensity = Rgb(10, 11, 12);
  flash.falloff_exponent = 2;
  flash.ambient = Rgb(0.1, 0.2, 0.3);
  flash.vignetting = 0.2;
  m.flash = flash;
  return m;
}

TEST(NativeModelTest, RoundTripsEveryPart) {
  const std::string dir = TempDir("round");
  const NativeModel m = SmallModel();
  ASSERT_TRUE(WriteNativeModel(dir, m).ok());
  auto back = ReadNativeModel(dir);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_TRUE(back->mesh && back->materials && back->cameras && back->flash);
  EXPECT_EQ(back->mesh->NumVertices(), m.mesh->NumVertices());
  EXPECT_EQ(back->mesh->triangles, m.mesh->triangles);
  const auto w = MeshWeights(*back->mesh, 2);
  EXPECT_FLOAT_EQ(w[0][1], 0.25f);
  EXPECT_FLOAT_EQ(w[1][1], 0.75f);
  ASSERT_EQ(back->materials->bases.size(), 2u);
  EXPECT_EQ(back->materials->model.num_bins, 16);
  EXPECT_NEAR(back->materials->model.f0, 0.05, 1e-12);
  EXPECT_NEAR(back->materials->model.theta_max_rad, m.materials->model.theta_max_rad, 1e-12);
  for (int k = 0; k < 16; ++k) {
    EXPECT_NEAR(back->materials->bases[1].specular[k][0], m.materials->bases[1].specular[k][0],
                1e-9 * (1 + m.materials->bases[1].specular[k][0]));
  }
  EXPECT_EQ(back->basis_names, m.basis_names);
  EXPECT_EQ(back->cameras->images.size(), 3u);
  EXPECT_NEAR((back->flash->intensity - m.flash->intensity).abs().maxCoeff(), 0, 1e-12);
  EXPECT_DOUBLE_EQ(back->flash->falloff_exponent, 2);
  EXPECT_DOUBLE_EQ(back->flash->vignetting, 0.2);
  EXPECT_NE(
      ParseFlashJson(R"({"vignetting": 1.5})", "f.json").status().message().find("vignetting"),
      std::string::npos);
  EXPECT_NEAR((back->flash->ambient - m.flash->ambient).abs().maxCoeff(), 0, 1e-12);
}

TEST(NativeModelTest, PartialDirectoryAndErrors) {
  NativeModel only_mesh;
  only_mesh.mesh = MakeIcosphere(0.1, 0);
  const std::string dir = TempDir("partial");
  ASSERT_TRUE(WriteNativeModel(dir, only_mesh).ok());
  auto back = ReadNativeModel(dir);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->mesh.has_value());
  EXPECT_FALSE(back->materials.has_value());

  EXPECT_EQ(ReadNativeModel(dir + "/nope").status().code(), absl::StatusCode::kNotFound);

  std::ofstream(dir + "/materials.json")
      << R"({"format": "svbrdf.basis.v1", "model": {"num_bins": 2},
    "bases": [{"diffuse": [0.5, 0.5], "specular": [[0,0,0],[0,0,0]]}]})";
  auto bad = ReadNativeModel(dir);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("materials.json"), std::string::npos) << bad.status();
  EXPECT_NE(bad.status().message().find("bases[0].diffuse"), std::string::npos) << bad.status();

  // Two bases but the mesh has no weights.
  NativeModel mismatch = SmallModel();
  mismatch.mesh->vertex_properties.clear();
  const std::string dir2 = TempDir("mismatch");
  ASSERT_TRUE(WriteNativeModel(dir2, mismatch).ok());
  auto mm = ReadNativeModel(dir2);
  ASSERT_FALSE(mm.ok());
  EXPECT_NE(mm.status().message().find("w0"), std::string::npos) << mm.status();
}

}  // namespace
}  // namespace svbrdf::common
