// Fast tests of the SfM driver against a fake `colmap` (a shell script that prints COLMAP's
// progress lines and "builds" the models the test gives it); real COLMAP runs are in
// tests/pipeline (label integration).
#include "worker/sfm/sfm.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

// A model with cameras and the named images (no points).
common::SparseModel ModelOf(const std::vector<std::string>& names) {
  common::SparseModel model;
  common::Camera camera;
  camera.camera_id = 1;
  camera.model = common::CameraModel::kSimpleRadial;
  camera.width = 320;
  camera.height = 240;
  camera.params = {300, 160, 120, 0};
  model.cameras[1] = camera;
  for (size_t i = 0; i < names.size(); ++i) {
    common::Image image;
    image.image_id = static_cast<int>(i) + 1;
    image.camera_id = 1;
    image.name = names[i];
    image.cam_from_world.translation = Eigen::Vector3d(0.1 * i, 0, 1);
    model.images[image.image_id] = image;
  }
  return model;
}

class SfmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("sfm_test_" +
             std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
    fs::create_directories(root_ / "images");
    fs::create_directories(root_ / "models");
    // The fake colmap: prints progress like COLMAP 3.8, copies $FAKE_MODELS/* to the mapper's
    // --output_path, and the refinement's input model to its output unchanged.
    fake_ = (root_ / "colmap").string();
    std::ofstream(fake_) << R"SH(#!/bin/sh
step=$1; shift
out=""
in=""
while [ $# -gt 0 ]; do
  [ "$1" = "--output_path" ] && out=$2
  [ "$1" = "--input_path" ] && in=$2
  shift
done
case $step in
  point_filtering|bundle_adjuster) cp -r "$in"/. "$out"/;;
  feature_extractor) echo "Processed file [1/2]"; [ -n "$FAKE_FOCAL" ] && echo "  Focal Length:    $FAKE_FOCAL"; echo "Processed file [2/2]";;
  exhaustive_matcher|sequential_matcher) echo "Matching block [1/1, 1/1] in 0.1s";;
  mapper) echo "Registering image #3 (3)"; cp -r "$FAKE_MODELS"/. "$out"/ 2>/dev/null;;
esac
[ -n "$FAKE_SLEEP" ] && sleep "$FAKE_SLEEP"
if [ "$step" = bundle_adjuster ] && [ -n "$FAKE_REFINE_FAIL" ]; then
  echo "ERROR: failed to read the reconstruction"; exit 1
fi
if [ "$step" = mapper ] && [ -n "$FAKE_MAPPER_FAIL" ]; then
  echo "WARNING: No images with matches found in the database."; exit 1
fi
exit 0
)SH";
    fs::permissions(fake_, fs::perms::owner_all);
    setenv("FAKE_MODELS", (root_ / "models").c_str(), 1);
    unsetenv("FAKE_SLEEP");
    unsetenv("FAKE_MAPPER_FAIL");
    unsetenv("FAKE_REFINE_FAIL");
    unsetenv("FAKE_FOCAL");
    photos_.images_dir = (root_ / "images").string();
    CameraGroup group;
    group.make = "Make";
    group.model = "Model";
    group.width = 320;
    group.height = 240;
    group.focal_px = 300.0;
    group.focal_source = FocalSource::kExif35mm;
    group.focal_weak = false;
    photos_.groups.push_back(group);
    for (int i = 0; i < 10; ++i) {
      IngestedPhoto photo;
      photo.name = "IMG_" + std::to_string(i) + ".jpg";
      photo.width = 320;
      photo.height = 240;
      photos_.photos.push_back(photo);
      photos_.groups[0].members.push_back(photo.name);
    }
    options_.colmap_binary = fake_;
  }
  void TearDown() override { fs::remove_all(root_); }

  void AddModel(int index, const std::vector<std::string>& names) {
    ASSERT_TRUE(
        common::WriteColmapText((root_ / "models" / std::to_string(index)).string(), ModelOf(names))
            .ok());
  }
  std::vector<std::string> Names(int from, int to) {
    std::vector<std::string> names;
    for (int i = from; i < to; ++i) names.push_back("IMG_" + std::to_string(i) + ".jpg");
    return names;
  }

  fs::path root_;
  std::string fake_;
  IngestResult photos_;
  SfmOptions options_;
};

TEST_F(SfmTest, NoModelFailsWithThePhotographerMessage) {
  std::vector<common::ProgressEvent> events;
  common::Progress progress([&](const common::ProgressEvent& e) { events.push_back(e); });
  SfmResult partial;
  absl::StatusOr<SfmResult> result =
      RunSfm(options_, photos_, (root_ / "ws").string(), progress, {}, &partial);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("only 0 of 10 photos could be matched"),
            std::string::npos)
      << result.status();
  EXPECT_NE(result.status().message().find("overlap (about 70%)"), std::string::npos);
  // How dense a capture must be, as measured on real photos.
  EXPECT_NE(result.status().message().find("about 5 degrees apart"), std::string::npos);
  EXPECT_EQ(partial.total, 10);
  EXPECT_EQ(partial.unregistered.size(), 10u);
  EXPECT_TRUE(fs::exists(root_ / "ws" / "feature_extractor.log"));
  EXPECT_TRUE(fs::exists(root_ / "ws" / "exhaustive_matcher.log"));
  EXPECT_TRUE(fs::exists(root_ / "ws" / "mapper.log"));
  bool saw_features = false, saw_registering = false;
  for (const auto& e : events) {
    EXPECT_EQ(e.stage, common::Stage::kSfm);
    EXPECT_GE(e.fraction, 0);
    EXPECT_LE(e.fraction, 1);
    if (e.message.find("features") != std::string::npos) saw_features = true;
    if (e.message.find("registering") != std::string::npos) saw_registering = true;
  }
  EXPECT_TRUE(saw_features);
  EXPECT_TRUE(saw_registering);
}

TEST_F(SfmTest, MapperErrorWithoutMatchesIsTheSameMessage) {
  setenv("FAKE_MAPPER_FAIL", "1", 1);
  SfmResult partial;
  absl::StatusOr<SfmResult> result =
      RunSfm(options_, photos_, (root_ / "ws").string(), {}, {}, &partial);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition) << result.status();
  EXPECT_NE(result.status().message().find("only 0 of 10 photos could be matched"),
            std::string::npos);
  EXPECT_EQ(partial.unregistered.size(), 10u);
}

TEST_F(SfmTest, KeepsTheLargestModelAndListsTheRest) {
  AddModel(0, Names(7, 10));
  AddModel(1, Names(0, 7));
  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->registered, 7);
  EXPECT_EQ(result->total, 10);
  EXPECT_EQ(result->num_models, 2);
  EXPECT_EQ(result->unregistered, Names(7, 10));
  EXPECT_TRUE(fs::exists(fs::path(result->model_dir) / "images.txt"));
}

// The whole of a text file (a step's log).
std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A model whose one point is seen by the first three photos with a reprojection error of
// `error` pixels.
common::SparseModel ModelWithAPoint(const std::vector<std::string>& names, double error) {
  common::SparseModel model = ModelOf(names);
  common::Point3D point;
  point.point3d_id = 1;
  point.error = error;
  for (int id = 1; id <= 3; ++id) {
    model.points2d[id] = {Eigen::Vector2d(100, 100)};
    point.track.emplace_back(id, 0);
  }
  model.points3d = {point};
  return model;
}

// Step 4: point_filtering at refine_filter_factor times the mean reprojection error (capped at
// max_reproj_error_px), then bundle_adjuster; the refined model is the result.
TEST_F(SfmTest, RefinesTheModelAtTwiceItsMeanError) {
  ASSERT_TRUE(
      common::WriteColmapText((root_ / "models" / "0").string(), ModelWithAPoint(Names(0, 10), 0.2))
          .ok());
  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->registered, 10);
  EXPECT_TRUE(result->warnings.empty()) << result->warnings[0];
  const std::string text = ReadText(root_ / "ws" / "point_filtering.log");
  EXPECT_NE(text.find("--max_reproj_error 0.4"), std::string::npos) << text;
  EXPECT_TRUE(fs::exists(root_ / "ws" / "bundle_adjuster.log"));

  options_.max_reproj_error_px = 0.3;  // the cap
  ASSERT_TRUE(RunSfm(options_, photos_, (root_ / "ws2").string(), {}, {}).ok());
  const std::string text2 = ReadText(root_ / "ws2" / "point_filtering.log");
  EXPECT_NE(text2.find("--max_reproj_error 0.3"), std::string::npos) << text2;
}

// A failed refinement keeps the mapper's model, with a warning that says so.
TEST_F(SfmTest, FailedRefinementKeepsTheMappersModel) {
  ASSERT_TRUE(
      common::WriteColmapText((root_ / "models" / "0").string(), ModelWithAPoint(Names(0, 10), 0.2))
          .ok());
  setenv("FAKE_REFINE_FAIL", "1", 1);
  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->registered, 10);
  EXPECT_EQ(result->points, 1);
  ASSERT_EQ(result->warnings.size(), 1u);
  EXPECT_NE(result->warnings[0].find("the mapper's model is kept"), std::string::npos)
      << result->warnings[0];
}

TEST_F(SfmTest, TimeoutAndCancel) {
  setenv("FAKE_SLEEP", "5", 1);
  options_.feature_timeout_s = 0.3;
  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  EXPECT_EQ(result.status().code(), absl::StatusCode::kDeadlineExceeded) << result.status();
  EXPECT_NE(result.status().message().find("sfm.feature_timeout_s"), std::string::npos);
  common::CancelToken cancel;
  cancel.Cancel();
  result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, cancel);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kCancelled) << result.status();
}

TEST_F(SfmTest, MissingColmapIsNotFound) {
  options_.colmap_binary = (root_ / "no-such-colmap").string();
  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  EXPECT_FALSE(result.ok());
}

TEST_F(SfmTest, KnownCamerasAreMatchedByName) {
  const fs::path given = root_ / "given";
  std::vector<std::string> names = Names(0, 8);
  names.push_back("not_a_photo.jpg");
  ASSERT_TRUE(common::WriteColmapText(given.string(), ModelOf(names)).ok());
  absl::StatusOr<SfmResult> result =
      LoadKnownCameras(given.string(), photos_, (root_ / "ws").string());
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->registered, 8);
  EXPECT_EQ(result->unregistered, Names(8, 10));
  EXPECT_EQ(result->warnings.size(), 2u);
  EXPECT_FALSE(LoadKnownCameras((root_ / "none").string(), photos_, (root_ / "ws").string()).ok());
}

// Two lenses: a full-frame group with a focal-plane prior gets RADIAL and its prior as camera
// parameters; a group without a focal length in EXIF gets no parameters, only the typical field
// of view as COLMAP's default, and COLMAP's reader reports a prior from its sensor database.
TEST_F(SfmTest, EachGroupGetsItsModelAndPrior) {
  photos_.groups[0].sensor_width_mm = 36.0;
  photos_.groups[0].focal_source = FocalSource::kFocalPlane;
  CameraGroup weak = photos_.groups[0];
  weak.focal_px = 384.0;  // 1.2 x 320
  weak.focal_source = FocalSource::kTypicalFov;
  weak.focal_weak = true;
  weak.sensor_width_mm.reset();
  weak.focal_length_mm = 4.0;
  weak.members.clear();
  for (int i = 5; i < 10; ++i) {
    photos_.photos[i].group = 1;
    weak.members.push_back(photos_.photos[i].name);
  }
  photos_.groups[0].members.resize(5);
  photos_.groups.push_back(weak);
  // The model: group 0's photos on an OPENCV camera (RADIAL read back) with k1 = -0.1.
  common::SparseModel model = ModelOf(Names(0, 10));
  common::Camera radial = model.cameras[1];
  radial.camera_id = 2;
  radial.model = common::CameraModel::kOpenCV;
  radial.params = {310, 310, 160, 120, -0.1, 0.02, 0, 0};
  model.cameras[2] = radial;
  for (int id = 1; id <= 5; ++id) model.images[id].camera_id = 2;
  ASSERT_TRUE(common::WriteColmapText((root_ / "models" / "0").string(), model).ok());
  setenv("FAKE_FOCAL", "296.00px (Prior)", 1);

  absl::StatusOr<SfmResult> result = RunSfm(options_, photos_, (root_ / "ws").string(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  const std::string log = ReadText(root_ / "ws" / "feature_extractor.log");
  EXPECT_NE(log.find("--ImageReader.camera_model RADIAL"), std::string::npos) << log;
  EXPECT_NE(log.find("--ImageReader.camera_params 300.000000,160.000000,120.000000,0,0"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("--ImageReader.camera_model SIMPLE_PINHOLE"), std::string::npos) << log;
  EXPECT_NE(log.find("--ImageReader.default_focal_length_factor 1.200000"), std::string::npos)
      << log;
  EXPECT_NE(ReadText(root_ / "ws" / "mapper.log").find("--Mapper.ba_refine_extra_params 1"),
            std::string::npos);
  ASSERT_EQ(result->cameras.size(), 2u);
  const SfmCamera& wide = result->cameras[0];
  EXPECT_EQ(wide.model, "RADIAL");
  EXPECT_EQ(wide.prior_source, "focal_plane");
  EXPECT_FALSE(wide.prior_weak);
  EXPECT_EQ(wide.registered, 5);
  EXPECT_DOUBLE_EQ(wide.focal_px, 310);
  EXPECT_DOUBLE_EQ(wide.k1, -0.1);
  EXPECT_DOUBLE_EQ(wide.k2, 0.02);
  const SfmCamera& other = result->cameras[1];
  EXPECT_EQ(other.model, "SIMPLE_PINHOLE");
  EXPECT_EQ(other.prior_source, "colmap_sensor_database");
  EXPECT_FALSE(other.prior_weak);
  EXPECT_DOUBLE_EQ(other.prior_focal_px, 296);
  EXPECT_EQ(other.registered, 5);
  EXPECT_DOUBLE_EQ(other.k1, 0);

  // Without "(Prior)" COLMAP took the typical field of view: the prior stays weak.
  setenv("FAKE_FOCAL", "384.00px", 1);
  result = RunSfm(options_, photos_, (root_ / "ws2").string(), {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->cameras[1].prior_source, "typical_fov");
  EXPECT_TRUE(result->cameras[1].prior_weak);
}

TEST(ChooseCameraModelTest, LargeSensorsGetRadialDistortion) {
  SfmOptions options;
  CameraGroup group;
  group.sensor_width_mm = 36.0;  // full frame
  EXPECT_EQ(ChooseCameraModel(options, group).model, "RADIAL");
  group.sensor_width_mm = 17.3;  // Micro Four Thirds
  EXPECT_EQ(ChooseCameraModel(options, group).model, "RADIAL");
  group.sensor_width_mm = 5.6;  // a phone: corrected in camera
  EXPECT_EQ(ChooseCameraModel(options, group).model, "SIMPLE_PINHOLE");
  group.focal_length_mm = 24;  // the sensor size decides when known
  EXPECT_EQ(ChooseCameraModel(options, group).model, "SIMPLE_PINHOLE");
  group.sensor_width_mm.reset();  // unknown sensor, a 24 mm lens: not a phone
  const CameraModelChoice choice = ChooseCameraModel(options, group);
  EXPECT_EQ(choice.model, "RADIAL");
  EXPECT_NE(choice.reason.find("24 mm lens"), std::string::npos) << choice.reason;
  group.focal_length_mm = 4.2;
  EXPECT_EQ(ChooseCameraModel(options, group).model, "SIMPLE_PINHOLE");
  group.focal_length_mm.reset();
  EXPECT_EQ(ChooseCameraModel(options, group).model, "SIMPLE_PINHOLE");
  options.camera_model = "OPENCV";  // forced for every group
  EXPECT_EQ(ChooseCameraModel(options, group).model, "OPENCV");
}

TEST(SfmOptionsTest, CheckNamesTheField) {
  SfmOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.num_threads = 0;
  EXPECT_NE(options.Check().message().find("sfm.num_threads"), std::string::npos);
  options = SfmOptions{};
  options.min_registered_fraction = 2;
  EXPECT_NE(options.Check().message().find("sfm.min_registered_fraction"), std::string::npos);
  options = SfmOptions{};
  options.refine_filter_factor = 0.5;  // would drop most good observations
  EXPECT_NE(options.Check().message().find("sfm.refine_filter_factor"), std::string::npos);
  options.refine_filter_factor = 0;  // off
  EXPECT_TRUE(options.Check().ok());
  options.camera_model = "FISHEYE";
  EXPECT_NE(options.Check().message().find("sfm.camera_model"), std::string::npos);
  options = SfmOptions{};
  options.distortion_min_sensor_mm = 0;
  EXPECT_NE(options.Check().message().find("sfm.distortion_min_sensor_mm"), std::string::npos);
}

TEST(SfmOptionsTest, MeanReprojectionErrorWeighsByTrackLength) {
  common::SparseModel model;
  common::Point3D a, b;
  a.error = 1.0;
  a.track = {{1, 0}, {2, 0}, {3, 0}};
  b.error = 3.0;
  b.track = {{1, 1}};
  model.points3d = {a, b};
  EXPECT_DOUBLE_EQ(MeanReprojectionError(model), (3 * 1.0 + 3.0) / 4);
  EXPECT_EQ(MeanReprojectionError(common::SparseModel{}), 0.0);
}

}  // namespace
}  // namespace svbrdf::worker
