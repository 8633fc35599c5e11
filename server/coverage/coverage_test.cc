#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <random>
#include <sstream>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/formats/colmap_model.h"
#include "common/stats/stats.h"
#include "server/coverage/coverage_summary.h"

namespace svbrdf::server {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

std::string ShotName(int k) { return absl::StrFormat("IMG_%04d.jpg", k + 1); }

// A walk-around as the simulator makes it: `count` shots on a ring counter-clockwise seen from
// above (+z up), photo k at azimuth 360 k / count, rising and falling between 5 and 40 degrees,
// looking at the origin, where a unit sphere of sparse points sits. Shots in [skip_from,
// skip_to) are left out. Each point is seen by the shots its normal faces (cosine > 0.2).
struct Walk {
  common::SparseModel model;
  std::vector<std::string> names;
  std::vector<double> true_half_angles_deg;  // theta_h of every observation, from true normals
  double true_highlight_fraction = 0;        // points seen within 15 degrees of square
};

Walk WalkAround(int count, int skip_from = 0, int skip_to = 0, double top_deg = 40,
                bool sideways = false) {
  Walk walk;
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss(0, 1);
  for (int k = 0; k < count; ++k) {
    if (k >= skip_from && k < skip_to) continue;
    const double azimuth = 2 * std::numbers::pi * k / count;
    const double elevation = (5 + (top_deg - 5) * (0.5 + 0.5 * std::sin(azimuth))) * kDeg;
    const Eigen::Vector3d eye =
        3.0 * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                              std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    common::Image image;
    image.image_id = k + 1;
    image.camera_id = 1;
    image.name = ShotName(k);
    // Sideways: every other shot a portrait stored as landscape, as rodin-a's are.
    const double portrait = sideways && k % 2 ? std::numbers::pi / 2 : 0;
    image.cam_from_world =
        common::LookAt(eye, Eigen::Vector3d(0.05 * gauss(rng), 0.05 * gauss(rng), 0),
                       Eigen::Vector3d::UnitZ(), 5 * kDeg * gauss(rng) + portrait);
    walk.model.images[image.image_id] = image;
    walk.names.push_back(image.name);
  }
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 3000; ++i) {
    Eigen::Vector3d n(u(rng), u(rng), u(rng));
    if (n.norm() > 1 || n.norm() < 0.1) continue;
    n.normalize();
    common::Point3D point;
    point.point3d_id = i + 1;
    point.xyz = n;
    double least = 180;
    std::vector<double> angles;
    for (const auto& [id, image] : walk.model.images) {
      const Eigen::Vector3d to_camera = (image.CenterInWorld() - point.xyz).normalized();
      if (n.dot(to_camera) < 0.2) continue;
      point.track.push_back({id, 0});
      angles.push_back(std::acos(n.dot(to_camera)) / kDeg);
      least = std::min(least, angles.back());
    }
    if (point.track.size() < 2) continue;
    walk.model.points3d.push_back(point);
    walk.true_half_angles_deg.insert(walk.true_half_angles_deg.end(), angles.begin(), angles.end());
    walk.true_highlight_fraction += least < 15;
  }
  walk.true_highlight_fraction /= walk.model.points3d.size();
  return walk;
}

TEST(CoverageSummaryTest, AWholeRingHasNoGapAndTheTrueHalfAngles) {
  Walk walk = WalkAround(30);
  const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
  EXPECT_EQ(c.photos, 30);
  EXPECT_EQ(c.registered, 30);
  EXPECT_TRUE(c.unregistered.empty());
  EXPECT_TRUE(c.gaps.empty()) << c.ToJson();
  // The ring's elevations are 5-40 degrees (measured from the centre the cameras look at).
  EXPECT_NEAR(c.elevation_min_deg, 5, 2);
  EXPECT_NEAR(c.elevation_max_deg, 40, 2);
  // Normals from 12 neighbours on a unit sphere of 3000 points are within ~2 degrees.
  std::vector<double>& truth = walk.true_half_angles_deg;
  EXPECT_NEAR(c.theta_h_median_deg, common::Quantile(&truth, 0.5), 3);
  EXPECT_NEAR(c.theta_h_p5_deg, common::Quantile(&truth, 0.05), 3);
  EXPECT_NEAR(c.theta_h_p95_deg, common::Quantile(&truth, 0.95), 3);
  EXPECT_NEAR(c.highlight_fraction, walk.true_highlight_fraction, 0.03);
  EXPECT_GT(c.highlight_fraction, 0.1);
  EXPECT_TRUE(c.advice.empty()) << c.advice.front();
  EXPECT_TRUE(c.note.empty());
}

TEST(CoverageSummaryTest, TheMissingThirdIsNamedWithItsNeighbours) {
  // Shots 11-20 of 30 (azimuths 120-228 degrees) left out: the back of the first shot's view.
  Walk walk = WalkAround(30, 10, 20);
  const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
  ASSERT_EQ(c.gaps.size(), 1u) << c.ToJson();
  const AzimuthGap& gap = c.gaps[0];
  EXPECT_EQ(gap.side, "the back");
  EXPECT_EQ(gap.after, "IMG_0010.jpg");
  EXPECT_EQ(gap.before, "IMG_0021.jpg");
  EXPECT_NEAR(gap.from_deg, 108, 3);  // shot 10 at 9 x 12 degrees
  EXPECT_NEAR(gap.to_deg, 240, 3);
  ASSERT_FALSE(c.advice.empty());
  EXPECT_NE(c.advice[0].find("walk around the back"), std::string::npos) << c.advice[0];

  // To the right of the first shot (photos 2, 3, ... go counter-clockwise seen from above, which
  // is to the photographer's right): shots 5-11 (48-120 degrees) left out.
  walk = WalkAround(30, 4, 11);
  const CaptureCoverage right = SummarizeCoverage(walk.model, walk.names);
  ASSERT_EQ(right.gaps.size(), 1u) << right.ToJson();
  EXPECT_EQ(right.gaps[0].side, "the right side");
  walk = WalkAround(30, 20, 27);
  const CaptureCoverage left = SummarizeCoverage(walk.model, walk.names);
  ASSERT_EQ(left.gaps.size(), 1u) << left.ToJson();
  EXPECT_EQ(left.gaps[0].side, "the left side");
}

TEST(CoverageSummaryTest, PortraitShotsStoredSidewaysChangeNothing) {
  for (const bool all_but_one : {false, true}) {
    Walk walk = WalkAround(30, 10, 20, 40, /*sideways=*/true);
    if (all_but_one) {  // every photo sideways but the first: the sign from the cameras' height
      for (auto& [id, image] : walk.model.images) {
        if (id % 2 && id > 1) continue;
        image.cam_from_world.rotation =
            Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ())) *
            image.cam_from_world.rotation;
      }
    }
    const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
    ASSERT_EQ(c.gaps.size(), 1u) << c.ToJson();
    EXPECT_EQ(c.gaps[0].side, "the back");
    // The shots' roll (5 degrees rms) tilts the axes up is found from: within 5 degrees.
    EXPECT_NEAR(c.gaps[0].from_deg, 108, 5);
    EXPECT_NEAR(c.elevation_max_deg, 40, 5) << c.ToJson();
  }
}

// rodin-a's reference cameras (Metashape's alignment, sideways portrait frames): the README says
// the 86 photos span about 180 degrees around the statue, 5 degrees apart.
TEST(CoverageSummaryTest, RealCapture) {
  const char* env = std::getenv("SVBRDF_TEST_DATA");
  const std::string dir =
      std::string(env ? env : SVBRDF_DEFAULT_TEST_DATA) + "/rodin-a/reference-cameras";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << dir << " is absent";
  // Its FULL_OPENCV cameras as OPENCV (the poses are what matters here): k3-k6 dropped.
  const std::filesystem::path copy =
      std::filesystem::temp_directory_path() / ("coverage_test_rodin_" + std::to_string(getpid()));
  std::filesystem::create_directories(copy);
  std::filesystem::copy_file(dir + "/images.txt", copy / "images.txt");
  std::ifstream cameras_in(dir + "/cameras.txt");
  std::ofstream cameras_out(copy / "cameras.txt");
  for (std::string line; std::getline(cameras_in, line);) {
    std::istringstream fields(line);
    std::vector<std::string> f{std::istream_iterator<std::string>(fields), {}};
    if (f.size() == 16 && f[1] == "FULL_OPENCV") {
      f[1] = "OPENCV";
      f.resize(12);
    }
    cameras_out << absl::StrJoin(f, " ") << "\n";
  }
  cameras_out.close();
  absl::StatusOr<common::SparseModel> model = common::ReadColmapModel(copy.string());
  std::filesystem::remove_all(copy);
  ASSERT_TRUE(model.ok()) << model.status();
  std::vector<std::string> names;
  for (const auto& [id, image] : model->images) names.push_back(image.name);
  std::sort(names.begin(), names.end());
  const CaptureCoverage c = SummarizeCoverage(*model, names);
  EXPECT_EQ(c.registered, 85);
  ASSERT_EQ(c.gaps.size(), 1u) << c.ToJson();
  const double covered = 360 - (c.gaps[0].to_deg - c.gaps[0].from_deg);
  EXPECT_GT(covered, 150) << c.ToJson();
  EXPECT_LT(covered, 210) << c.ToJson();
  // The model has no points: no half-angles, and no advice about highlights either.
  EXPECT_EQ(c.advice.size(), 1u) << c.ToJson();
}

TEST(CoverageSummaryTest, NoShotFromAboveAndUnregisteredPhotosAreAdvised) {
  Walk walk = WalkAround(36, 0, 0, 15);
  walk.names.push_back("IMG_0100.jpg");  // uploaded, not in the model
  const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
  EXPECT_EQ(c.photos, 37);
  EXPECT_EQ(c.registered, 36);
  ASSERT_EQ(c.unregistered.size(), 1u);
  ASSERT_EQ(c.advice.size(), 2u) << c.ToJson();
  EXPECT_NE(c.advice[0].find("IMG_0100.jpg"), std::string::npos);
  EXPECT_NE(c.advice[1].find("from above"), std::string::npos) << c.advice[1];
}

TEST(CoverageSummaryTest, TooFewRegisteredGiveANoteNotDirections) {
  Walk walk = WalkAround(30, 2, 30);
  walk.names.push_back("IMG_0099.jpg");
  const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
  EXPECT_EQ(c.registered, 2);
  EXPECT_TRUE(c.gaps.empty());
  EXPECT_NE(c.note.find("2 of 3 photos register"), std::string::npos) << c.note;
  const CaptureCoverage empty = SummarizeCoverage({}, {});
  EXPECT_EQ(empty.registered, 0);
  EXPECT_FALSE(empty.note.empty());
}

TEST(CoverageSummaryTest, JsonRoundTrip) {
  Walk walk = WalkAround(30, 10, 20);
  walk.names.push_back("IMG_0100.jpg");
  const CaptureCoverage c = SummarizeCoverage(walk.model, walk.names);
  const CaptureCoverage back = CaptureCoverage::FromJson(c.ToJson());
  EXPECT_EQ(back.ToJson(), c.ToJson());
  EXPECT_EQ(back.gaps.size(), 1u);
  EXPECT_EQ(CaptureCoverage::FromJson("not json").photos, 0);
  EXPECT_EQ(CaptureCoverage::FromJson(R"({"photos": "many"})").photos, 0);
}

}  // namespace
}  // namespace svbrdf::server
