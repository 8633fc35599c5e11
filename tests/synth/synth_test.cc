#include "tests/synth/synth.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "common/image/image_io.h"
#include "common/mesh/ply.h"
#include "common/render/render.h"
#include "tests/synth/room.h"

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
  // shiny's brass peaks above 100 (a measured metal's), on almost no diffuse.
  const SceneSpec shiny = *PresetScene("shiny");
  EXPECT_GT(shiny.materials.bases[0].table.front().maxCoeff(), 100);
  EXPECT_LT(shiny.materials.bases[0].diffuse.maxCoeff(), 0.05);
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

// format "exr": linear float photos that keep what an 8-bit JPEG clips, with the EXIF the
// pipeline reads, under names the truth's cameras use too.
TEST(SynthTest, ExrPhotosKeepWhatTheJpegClips) {
  SceneSpec scene = *PresetScene("tiny");
  scene.capture.photos = 1;
  scene.capture.target_white = 3;  // most of the object above white
  const std::string jpeg = TempDir("clipped"), exr = TempDir("linear");
  ASSERT_TRUE(Synthesize(scene, jpeg).ok());
  scene.capture.format = "exr";
  ASSERT_TRUE(Synthesize(scene, exr).ok());
  const auto brightest = [](const common::FloatImage& image) {
    float m = 0;
    for (float v : image.pixels) m = std::max(m, v);
    return m;
  };
  auto clipped = common::ReadImage(jpeg + "/photos/IMG_0001.jpg");
  auto linear = common::ReadImage(exr + "/photos/IMG_0001.exr");
  ASSERT_TRUE(clipped.ok() && linear.ok());
  EXPECT_LE(brightest(*clipped), 1.0f);
  EXPECT_GT(brightest(*linear), 2.0f);
  auto exif = common::ReadExif(exr + "/photos/IMG_0001.exr");
  ASSERT_TRUE(exif.ok()) << exif.status();
  ASSERT_TRUE(exif->exposure_time_s && exif->f_number && exif->iso);
  EXPECT_NEAR(*exif->exposure_time_s, 1.0 / 60, 1e-9);
  EXPECT_EQ(*exif->f_number, 2.0);
  EXPECT_EQ(*exif->iso, 100.0);
  EXPECT_EQ(exif->focal_length_35mm.value_or(0), 35.0);
  auto truth = common::ReadNativeModel(exr + "/truth");
  ASSERT_TRUE(truth.ok()) << truth.status();
  EXPECT_EQ(truth->cameras->images.begin()->second.name, "IMG_0001.exr");
  scene.capture.format = "png";
  EXPECT_NE(ValidateScene(scene).message().find("capture.format"), std::string::npos);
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

// The room preset at unit-test size: 3 photos of 160x120, one sample per pixel.
SceneSpec SmallRoomScene() {
  SceneSpec scene = *PresetScene("room");
  scene.shape.subdivisions = 5;
  scene.capture.photos = 3;
  scene.capture.width = 160;
  scene.capture.height = 120;
  scene.capture.supersampling = 1;
  return scene;
}

TEST(RoomSceneTest, ParsesValidatesAndRoundTrips) {
  auto scene = ParseScene(R"({"preset": "tiny", "room": {"enabled": true, "wall_distance": 6,
      "ceiling": false, "ambient": [0.1, 0.2, 0.3], "floor": {"plank_width_m": 0.05},
      "walls": {"paintings": 5}}})",
                          "room.json");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_TRUE(scene->room.enabled);
  EXPECT_EQ(scene->room.wall_distance, 6);
  EXPECT_FALSE(scene->room.ceiling);
  EXPECT_EQ(scene->room.ambient[2], 0.3);
  EXPECT_EQ(scene->room.floor.plank_width_m, 0.05);
  EXPECT_EQ(scene->room.walls.paintings, 5);
  EXPECT_EQ(scene->room.height, RoomSpec().height);  // untouched fields keep their defaults
  auto again = ParseScene(SceneToJson(*scene), "again.json");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(SceneToJson(*again), SceneToJson(*scene));

  // Every preset but "room" has none; "room" adds lens distortion and keeps cameras up.
  for (const std::string& name : PresetNames()) {
    EXPECT_EQ(PresetScene(name)->room.enabled, name == "room") << name;
  }
  EXPECT_EQ(PresetScene("room")->capture.radial_k, -0.1);
}

TEST(RoomSceneTest, BadRoomFieldsAreNamed) {
  // Parses {"preset": "tiny", "room": `room`}.
  const auto message = [](const std::string& room) {
    auto scene = ParseScene(R"({"preset": "tiny", "room": )" + room + "}", "r.json");
    return scene.ok() ? std::string("parsed") : std::string(scene.status().message());
  };
  EXPECT_NE(message(R"({"enabled": 1})").find("room.enabled must be true or false"),
            std::string::npos);
  EXPECT_NE(message(R"({"wals": {}})").find("room.wals is not a known field"), std::string::npos);
  EXPECT_NE(message(R"({"floor": {"plank_widht_m": 1}})")
                .find("room.floor.plank_widht_m is not a known field"),
            std::string::npos);
  EXPECT_NE(message(R"({"enabled": true, "floor": {"plank_width_m": -1}})")
                .find("room.floor.plank_width_m must be > 0"),
            std::string::npos);
  EXPECT_NE(message(R"({"enabled": true, "walls": {"albedo": [0.5, 1.5, 0.5]}})")
                .find("room.walls.albedo"),
            std::string::npos);
  // Walls closer than the farthest camera.
  EXPECT_NE(message(R"({"enabled": true, "wall_distance": 3})").find("room.wall_distance"),
            std::string::npos);
  EXPECT_NE(message(R"([])").find("room must be an object"), std::string::npos);
  // A disabled room is not checked: its fields do nothing.
  EXPECT_EQ(message(R"({"enabled": false, "wall_distance": 3})"), "parsed");
}

TEST(RoomSceneTest, CamerasBelowTheFloorAreRefused) {
  SceneSpec scene = SmallRoomScene();
  scene.capture.elevation_min_deg = -30;  // well under the object's lowest point
  auto truth = BuildTruth(scene);
  ASSERT_FALSE(truth.ok());
  EXPECT_NE(truth.status().message().find("the floor"), std::string::npos) << truth.status();
  EXPECT_NE(truth.status().message().find("capture.elevation_min_deg"), std::string::npos);
  scene.capture.elevation_min_deg = 0;
  EXPECT_TRUE(BuildTruth(scene).ok());
}

TEST(RoomTest, FlashFallsOffWithTheSquareOfTheDistance) {
  RoomSpec spec;
  spec.enabled = true;
  spec.floor.specular_scale = 0;  // Lambertian: f = rho / pi
  const Room room(spec, -0.1, 0.1, 1, common::LobeModel());
  const RoomHit hit = room.Intersect(Eigen::Vector3d(0.3, 0.2, 0.0), -Eigen::Vector3d::UnitZ());
  ASSERT_EQ(hit.surface, RoomSurface::kFloor);
  EXPECT_NEAR(hit.position_in_world.z(), -0.1, 1e-12);
  EXPECT_NEAR(hit.t, 0.1, 1e-12);
  const Rgb albedo(0.4, 0.3, 0.2);
  common::PointLight light;
  light.intensity = Rgb::Constant(2.0);
  Rgb radiance[2];
  for (int k = 0; k < 2; ++k) {  // the flash straight above at 0.5 m, then at 1 m
    light.position_in_world = hit.position_in_world + Eigen::Vector3d(0, 0, 0.5 * (k + 1));
    radiance[k] = room.FlashRadiance(hit, albedo, light.position_in_world, light);
  }
  // Straight above: L = rho / pi * I / r^2.
  EXPECT_NEAR(radiance[0][0], 0.4 / std::numbers::pi * 2.0 / 0.25, 1e-12);
  EXPECT_NEAR(radiance[0][1] / radiance[1][1], 4.0, 1e-9);
}

TEST(RoomTest, ObjectShadowsTheFloorAndRoomLightIsAmbient) {
  SceneSpec scene = SmallRoomScene();
  scene.materials.bases.resize(1);  // one basis: the object's albedo is that basis' diffuse
  auto truth = BuildTruth(scene);
  ASSERT_TRUE(truth.ok()) << truth.status();
  double min_z = 1e9, radius = 0;
  for (const auto& p : truth->mesh->positions) {
    min_z = std::min(min_z, p.z());
    radius = std::max(radius, p.norm());
  }
  const Room room(scene.room, min_z, radius, scene.seed, scene.materials.model);
  auto renderer = common::Renderer::Create(*truth->mesh, *truth->materials);
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const common::Camera& camera = truth->cameras->cameras.at(1);
  RoomShot shot;
  shot.object = renderer->get();
  shot.room = &room;
  shot.camera = &camera;
  shot.cam_from_world = common::LookAt(Eigen::Vector3d(0.05, 0.02, 0.6), Eigen::Vector3d::Zero(),
                                       Eigen::Vector3d::UnitY(), 0);
  // A lamp low at +x: the object's shadow falls on the floor at -x.
  shot.flash.position_in_world = Eigen::Vector3d(0.5, 0, min_z + 0.15);
  shot.flash.intensity = Rgb::Constant(1.0);
  common::RenderOptions options;
  options.supersampling = 1;
  options.jitter = false;
  const auto pixel_of = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d uv = camera.ImageFromCam(shot.cam_from_world * p);
    return Eigen::Vector2i(static_cast<int>(uv.x()), static_cast<int>(uv.y()));
  };
  const common::RenderOutput lit = RenderWithRoom(shot, options);
  const Eigen::Vector2i shadowed = pixel_of(Eigen::Vector3d(-1.6 * radius, 0, min_z));
  const Eigen::Vector2i open = pixel_of(Eigen::Vector3d(-1.6 * radius, 1.6 * radius, min_z));
  ASSERT_EQ(lit.coverage.at(shadowed.x(), shadowed.y(), 0), 0.f);  // the floor, not the object
  EXPECT_EQ(lit.radiance.at(shadowed.x(), shadowed.y(), 1), 0.f);  // no ambient: black shadow
  EXPECT_GT(lit.radiance.at(open.x(), open.y(), 1), 0.f);

  // Room light alone: the object's pixels are rho_d * L_a, the room's rho(x) * L_a <= L_a.
  shot.flash.intensity = Rgb::Zero();
  shot.ambient_radiance = Rgb::Constant(2.0);
  const common::RenderOutput ambient = RenderWithRoom(shot, options);
  const double rho = scene.materials.bases[0].diffuse[1];
  int object_pixels = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const float g = ambient.radiance.at(x, y, 1);
      if (ambient.coverage.at(x, y, 0) == 1.f) {
        ++object_pixels;
        ASSERT_NEAR(g, 2.0 * rho, 1e-5) << x << "," << y;
      } else if (ambient.coverage.at(x, y, 0) == 0.f) {
        ASSERT_GT(g, 0.f) << x << "," << y;
        ASSERT_LE(g, 2.0f) << x << "," << y;
      }
    }
  }
  EXPECT_GT(object_pixels, camera.width * camera.height / 20);
}

// Mean linear green of photo `k` over the pixels the object does not cover (in a render of
// `truth`'s object alone from that photo's camera).
double BackgroundMean(const std::string& photo_path, const common::NativeModel& truth, int k) {
  auto photo = common::ReadImage(photo_path);
  EXPECT_TRUE(photo.ok()) << photo.status();
  auto renderer = common::Renderer::Create(*truth.mesh, *truth.materials);
  EXPECT_TRUE(renderer.ok());
  const common::Rigid3d& pose = truth.cameras->images.at(k + 1).cam_from_world;
  common::RenderOptions options;
  options.supersampling = 1;
  const common::RenderOutput object = (*renderer)->RenderPointLight(
      truth.cameras->cameras.at(1), pose, common::FlashLight(*truth.flash, pose), options);
  double sum = 0;
  int n = 0;
  for (int y = 0; y < photo->height; ++y) {
    for (int x = 0; x < photo->width; ++x) {
      if (object.coverage.at(x, y, 0) > 0) continue;
      sum += photo->at(x, y, 1);
      ++n;
    }
  }
  EXPECT_GT(n, photo->width * photo->height / 10);
  return n ? sum / n : 0;
}

TEST(RoomSynthTest, RoomIsInThePhotosNotInTheTruthMesh) {
  const SceneSpec scene = SmallRoomScene();
  const std::string a = TempDir("room_a"), b = TempDir("room_b"), c = TempDir("room_c");
  SceneSpec no_room = scene;
  no_room.room.enabled = false;
  ASSERT_TRUE(Synthesize(scene, a).ok());
  ASSERT_TRUE(Synthesize(no_room, c).ok());
  auto truth = common::ReadNativeModel(a + "/truth");
  ASSERT_TRUE(truth.ok()) << truth.status();
  // The background (wherever the object is not) shows the floor and walls: far from black.
  // Without the room it holds only read noise (~0.001).
  for (int k = 0; k < 3; ++k) {
    const std::string photo = "/photos/IMG_000" + std::to_string(k + 1) + ".jpg";
    const double with_room = BackgroundMean(a + photo, *truth, k);
    const double without = BackgroundMean(c + photo, *truth, k);
    EXPECT_GT(with_room, 0.01) << k;
    EXPECT_GT(with_room, 10 * without) << k;
  }
  // truth/mesh.ply is the object alone, byte for byte the same as without the room.
  EXPECT_EQ(ReadBytes(a + "/truth/mesh.ply"), ReadBytes(c + "/truth/mesh.ply"));
  EXPECT_FALSE(fs::exists(c + "/truth/room.ply"));
  // The room and its support plane: the object touches the plane from above.
  auto room_mesh = common::ReadPly(a + "/truth/room.ply");
  ASSERT_TRUE(room_mesh.ok()) << room_mesh.status();
  EXPECT_EQ(room_mesh->NumTriangles(), 12u);  // floor, four walls, ceiling
  const nlohmann::json plane =
      nlohmann::json::parse(ReadBytes(a + "/truth/room.json"))["support_plane"];
  const Eigen::Vector3d normal(plane["normal"][0], plane["normal"][1], plane["normal"][2]);
  const double offset = plane["offset"];
  double lowest = 1e9;
  for (const auto& p : truth->mesh->positions) lowest = std::min(lowest, normal.dot(p) + offset);
  EXPECT_NEAR(lowest, 0.0, 1e-6);  // float PLY positions
  // Determinism: same scene and seed, same bytes; another seed, another capture.
  ASSERT_TRUE(Synthesize(scene, b).ok());
  for (const char* file : {"/photos/IMG_0002.jpg", "/truth/room.ply", "/truth/room.json"}) {
    EXPECT_EQ(ReadBytes(a + file), ReadBytes(b + file)) << file;
  }
  SceneSpec other = scene;
  other.seed = 7;
  ASSERT_TRUE(Synthesize(other, b).ok());
  EXPECT_NE(ReadBytes(a + "/photos/IMG_0002.jpg"), ReadBytes(b + "/photos/IMG_0002.jpg"));
}

TEST(RoomSynthTest, DisabledRoomLeavesTheCaptureUnchanged) {
  SceneSpec plain = *PresetScene("tiny");
  plain.capture.photos = 2;
  SceneSpec disabled = plain;
  disabled.room.wall_distance = 5;  // changed fields of a disabled room do nothing
  disabled.room.ambient = Rgb::Constant(0.5);
  disabled.room.floor.plank_width_m = 0.2;
  const std::string a = TempDir("plain"), b = TempDir("disabled");
  ASSERT_TRUE(Synthesize(plain, a).ok());
  ASSERT_TRUE(Synthesize(disabled, b).ok());
  for (const char* file : {"/photos/IMG_0001.jpg", "/photos/IMG_0002.jpg", "/truth/mesh.ply",
                           "/truth/sparse/images.txt", "/truth/flash.json"}) {
    EXPECT_EQ(ReadBytes(a + file), ReadBytes(b + file)) << file;
  }
  EXPECT_FALSE(fs::exists(b + "/truth/room.json"));
}

}  // namespace
}  // namespace svbrdf::synth
