#include "tests/synth/synth.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/image/image_io.h"
#include "common/mesh/ply.h"
#include "common/render/render.h"

namespace svbrdf::synth {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / ("synth_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string WriteFile(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = (fs::path(dir) / name).string();
  std::ofstream(path) << text;
  return path;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(SceneTest, PresetsAreValidAndSized) {
  for (const std::string& name : PresetNames()) {
    auto scene = PresetScene(name);
    ASSERT_TRUE(scene.ok()) << name;
    EXPECT_TRUE(ValidateScene(*scene).ok()) << name;
  }
  EXPECT_EQ(PresetScene("tiny")->capture.photos, 12);
  EXPECT_EQ(PresetScene("small")->capture.width, 320);
  EXPECT_EQ(PresetScene("demo")->materials.bases.size(), 3u);
  EXPECT_EQ(PresetScene("bench")->capture.height, 768);
  EXPECT_NE(PresetScene("huge").status().message().find("tiny, small, demo, bench"),
            std::string::npos);
}

TEST(SceneTest, SceneJsonRoundTrips) {
  const SceneSpec demo = *PresetScene("demo");
  auto parsed = ParseScene(SceneToJson(demo), "demo.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(SceneToJson(*parsed), SceneToJson(demo));
}

TEST(SceneTest, BadInputNamesTheFileAndField) {
  const std::string dir = TempDir("bad");
  auto malformed =
      ReadSceneFile(WriteFile(dir, "broken.json", "{\"shape\": {\"type\": \"blob\",,}"));
  ASSERT_FALSE(malformed.ok());
  EXPECT_NE(malformed.status().message().find("broken.json"), std::string::npos)
      << malformed.status();

  auto rough = ReadSceneFile(WriteFile(
      dir, "rough.json",
      R"({"preset": "tiny", "materials": {"bases": [{"specular": {"type": "ggx", "roughness": -0.2}}]}})"));
  ASSERT_FALSE(rough.ok());
  EXPECT_NE(rough.status().message().find("rough.json"), std::string::npos);
  EXPECT_NE(rough.status().message().find("materials.bases[0].specular.roughness"),
            std::string::npos)
      << rough.status();

  auto wrong_type = ParseScene(R"({"capture": {"photos": "many"}})", "t.json");
  EXPECT_NE(wrong_type.status().message().find("capture.photos must be an integer"),
            std::string::npos)
      << wrong_type.status();
  auto unknown = ParseScene(R"({"cameras": {}})", "t.json");
  EXPECT_NE(unknown.status().message().find("unknown top-level field \"cameras\""),
            std::string::npos);
}

TEST(SceneTest, MissingOrBrokenMeshNamesTheFile) {
  const std::string dir = TempDir("mesh");
  auto scene = ReadSceneFile(
      WriteFile(dir, "ply.json",
                R"({"preset": "tiny", "shape": {"type": "ply", "ply_path": "nowhere.ply"}})"));
  ASSERT_TRUE(scene.ok()) << scene.status();
  auto missing = BuildTruth(*scene);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("nowhere.ply"), std::string::npos) << missing.status();
  EXPECT_NE(missing.status().message().find("shape.ply_path"), std::string::npos);

  // A PLY whose header promises more vertices than it holds.
  WriteFile(dir, "short.ply",
            "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  auto short_scene = ReadSceneFile(
      WriteFile(dir, "short.json",
                R"({"preset": "tiny", "shape": {"type": "ply", "ply_path": "short.ply"}})"));
  ASSERT_TRUE(short_scene.ok());
  auto short_truth = BuildTruth(*short_scene);
  ASSERT_FALSE(short_truth.ok());
  EXPECT_NE(short_truth.status().message().find("short.ply"), std::string::npos)
      << short_truth.status();
}

TEST(SynthTest, TruthWeightsAreOnTheSimplexAndVary) {
  auto truth = BuildTruth(*PresetScene("tiny"));
  ASSERT_TRUE(truth.ok()) << truth.status();
  const common::Mesh& mesh = *truth->mesh;
  ASSERT_EQ(truth->materials->bases.size(), 2u);
  const auto* w0 = mesh.FindProperty("w0");
  const auto* w1 = mesh.FindProperty("w1");
  ASSERT_TRUE(w0 && w1);
  int mostly0 = 0, mostly1 = 0;
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    ASSERT_GE(w0->values[v], 0.f);
    ASSERT_NEAR(w0->values[v] + w1->values[v], 1.f, 1e-5f);
    mostly0 += w0->values[v] > 0.8f;
    mostly1 += w1->values[v] > 0.8f;
  }
  // Both materials cover a real part of the surface.
  EXPECT_GT(mostly0, static_cast<int>(mesh.NumVertices() / 10));
  EXPECT_GT(mostly1, static_cast<int>(mesh.NumVertices() / 10));
  EXPECT_EQ(truth->cameras->images.size(), 12u);
}

TEST(SynthTest, TinyCaptureWritesPhotosWithExifAndIsDeterministic) {
  SceneSpec scene = *PresetScene("tiny");
  scene.capture.photos = 3;
  const std::string a = TempDir("a"), b = TempDir("b"), c = TempDir("c");
  auto summary = Synthesize(scene, a);
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->photos, 3);
  ASSERT_TRUE(Synthesize(scene, b).ok());
  EXPECT_EQ(ReadBytes(a + "/photos/IMG_0002.jpg"), ReadBytes(b + "/photos/IMG_0002.jpg"));
  scene.seed = 2;
  ASSERT_TRUE(Synthesize(scene, c).ok());
  EXPECT_NE(ReadBytes(a + "/photos/IMG_0002.jpg"), ReadBytes(c + "/photos/IMG_0002.jpg"));

  auto exif = common::ReadExif(a + "/photos/IMG_0001.jpg");
  ASSERT_TRUE(exif.ok()) << exif.status();
  ASSERT_TRUE(exif->exposure_time_s && exif->f_number && exif->iso && exif->focal_length_35mm);
  EXPECT_EQ(*exif->make, "SynthCam");
  auto photo = common::ReadImage(a + "/photos/IMG_0001.jpg");
  ASSERT_TRUE(photo.ok());
  EXPECT_EQ(photo->width, 160);
  EXPECT_EQ(photo->height, 120);
  // The object is in view and exposed: a good share of pixels is bright, the corners are dark.
  int bright = 0;
  for (int i = 0; i < photo->width * photo->height; ++i) bright += photo->pixels[i * 3 + 1] > 0.05f;
  EXPECT_GT(bright, photo->width * photo->height / 6);
  EXPECT_LT(photo->at(0, 0, 1), 0.02f);
  EXPECT_TRUE(fs::exists(a + "/truth/mesh.ply"));
  EXPECT_TRUE(fs::exists(a + "/truth/materials.json"));
  EXPECT_TRUE(fs::exists(a + "/truth/sparse/images.txt"));
  EXPECT_TRUE(fs::exists(a + "/truth/flash.json"));
  auto truth = common::ReadNativeModel(a + "/truth");
  ASSERT_TRUE(truth.ok()) << truth.status();
  EXPECT_EQ(truth->cameras->images.size(), 3u);
}

// The share of pixels whose green channel exceeds 0.05 (the lit object on black).
double BrightShare(const common::FloatImage& photo) {
  int bright = 0;
  for (size_t i = 0; i < photo.NumPixels(); ++i) bright += photo.pixels[i * 3 + 1] > 0.05f;
  return static_cast<double>(bright) / photo.NumPixels();
}

// A camera without a 35 mm tag: FocalLength and the focal-plane resolution give the true focal
// length; "none" writes no focal length at all.
TEST(SynthTest, FocalPlaneExifGivesTheTrueFocalLength) {
  SceneSpec scene = *PresetScene("tiny");
  scene.capture.photos = 1;
  scene.capture.exif_focal = "focal_plane";
  scene.capture.focal_mm = 24;
  scene.capture.focal_35mm = 24;  // full frame
  for (int unit : {2, 3, 4}) {
    scene.capture.focal_plane_unit = unit;
    const std::string dir = TempDir("focal_plane");
    ASSERT_TRUE(Synthesize(scene, dir).ok());
    auto exif = common::ReadExif(dir + "/photos/IMG_0001.jpg");
    ASSERT_TRUE(exif.ok()) << exif.status();
    EXPECT_FALSE(exif->focal_length_35mm.has_value());
    ASSERT_TRUE(exif->focal_length_mm && exif->focal_plane_x_resolution);
    EXPECT_EQ(exif->focal_plane_resolution_unit, unit);
    EXPECT_EQ(exif->pixel_x_dimension, scene.capture.width);
    const double mm_per_unit = unit == 2 ? 25.4 : unit == 3 ? 10 : 1;
    const double focal_px = *exif->focal_length_mm * *exif->focal_plane_x_resolution / mm_per_unit;
    auto truth = common::ReadNativeModel(dir + "/truth");
    ASSERT_TRUE(truth.ok()) << truth.status();
    EXPECT_NEAR(focal_px, truth->cameras->cameras.at(1).FocalLength(), 1e-3) << "unit " << unit;
  }
  scene.capture.exif_focal = "none";
  const std::string dir = TempDir("no_focal");
  ASSERT_TRUE(Synthesize(scene, dir).ok());
  auto exif = common::ReadExif(dir + "/photos/IMG_0001.jpg");
  ASSERT_TRUE(exif.ok()) << exif.status();
  EXPECT_FALSE(exif->focal_length_35mm || exif->focal_length_mm || exif->focal_plane_x_resolution);
  scene.capture.exif_focal = "film";
  EXPECT_NE(ValidateScene(scene).message().find("capture.exif_focal"), std::string::npos);
}

// radial_k is in the truth and in the photos: barrel distortion (k < 0) pulls the image towards
// its centre, so the object covers fewer pixels than without it (same poses, same noise).
TEST(SynthTest, RadialDistortionIsInTheTruthAndThePhotos) {
  SceneSpec scene = *PresetScene("tiny");
  scene.capture.photos = 2;
  const std::string straight = TempDir("k0"), barrel = TempDir("k1");
  ASSERT_TRUE(Synthesize(scene, straight).ok());
  scene.capture.radial_k = -0.2;
  ASSERT_TRUE(Synthesize(scene, barrel).ok());
  auto truth = common::ReadNativeModel(barrel + "/truth");
  ASSERT_TRUE(truth.ok()) << truth.status();
  const common::Camera& camera = truth->cameras->cameras.at(1);
  ASSERT_EQ(camera.model, common::CameraModel::kSimpleRadial);
  EXPECT_DOUBLE_EQ(camera.params[3], -0.2);
  for (const char* name : {"/photos/IMG_0001.jpg", "/photos/IMG_0002.jpg"}) {
    auto a = common::ReadImage(straight + name);
    auto b = common::ReadImage(barrel + name);
    ASSERT_TRUE(a.ok() && b.ok());
    // k = -0.2 shrinks radii by 1-6% over the object's extent: its area by well over 1%.
    EXPECT_LT(BrightShare(*b), 0.99 * BrightShare(*a)) << name;
  }
}

// Portrait shots stored with Orientation 6: the truth holds the upright camera (height x width)
// and pose, and rendering the truth there gives the photo as ingest turns it upright.
TEST(SynthTest, TaggedPortraitPhotosHaveAnUprightTruth) {
  SceneSpec scene = *PresetScene("tiny");
  scene.capture.photos = 2;
  scene.capture.portrait_fraction = 1;
  const std::string dir = TempDir("portrait");
  ASSERT_TRUE(Synthesize(scene, dir).ok());
  auto truth = common::ReadNativeModel(dir + "/truth");
  ASSERT_TRUE(truth.ok()) << truth.status();
  const common::Camera& upright = truth->cameras->cameras.at(2);
  EXPECT_EQ(upright.width, scene.capture.height);
  EXPECT_EQ(upright.height, scene.capture.width);
  const common::Image& image = truth->cameras->images.at(1);
  ASSERT_EQ(image.camera_id, 2);
  // The world's up (+z) points up the upright image (-y).
  EXPECT_LT((image.cam_from_world.rotation * Eigen::Vector3d::UnitZ()).y(), -0.5);

  const std::string path = dir + "/photos/IMG_0001.jpg";
  auto exif = common::ReadExif(path);
  ASSERT_TRUE(exif.ok());
  EXPECT_EQ(exif->orientation, 6);
  common::ReadImageOptions read;
  read.apply_exif_orientation = true;
  auto photo = common::ReadImage(path, nullptr, read);
  ASSERT_TRUE(photo.ok()) << photo.status();
  ASSERT_EQ(photo->width, upright.width);
  auto renderer = common::Renderer::Create(*truth->mesh, *truth->materials);
  ASSERT_TRUE(renderer.ok());
  common::Flash flash = *truth->flash;  // the flash turns with the camera
  flash.position_in_cam = Eigen::Vector3d(-flash.position_in_cam.y(), flash.position_in_cam.x(),
                                          flash.position_in_cam.z());
  const common::FloatImage render =
      (*renderer)
          ->RenderPointLight(upright, image.cam_from_world,
                             common::FlashLight(flash, image.cam_from_world), {})
          .radiance;
  auto turned = common::ApplyOrientation(render, 3);  // 180 degrees: what a wrong turn gives
  ASSERT_TRUE(turned.ok());
  // Residual after the best exposure scale (the photo is exposed, noisy and 8-bit).
  auto residual = [&](const common::FloatImage& rendered) {
    double pr = 0, rr = 0;
    for (size_t i = 0; i < rendered.pixels.size(); ++i) {
      pr += photo->pixels[i] * rendered.pixels[i];
      rr += rendered.pixels[i] * rendered.pixels[i];
    }
    const double scale = rr > 0 ? pr / rr : 0;
    double sum = 0;
    for (size_t i = 0; i < rendered.pixels.size(); ++i) {
      sum += std::abs(scale * rendered.pixels[i] - photo->pixels[i]);
    }
    return sum;
  };
  const double same = residual(render), wrong = residual(*turned);
  EXPECT_LT(same, 0.5 * wrong) << "same " << same << " wrong " << wrong;
}

}  // namespace
}  // namespace svbrdf::synth
