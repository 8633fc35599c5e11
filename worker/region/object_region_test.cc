#include "worker/region/object_region.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace svbrdf::worker {
namespace {

// A scene in metres: an object (a sphere of radius 0.2 centred at z = 0.2, resting on the floor
// z = 0) photographed by `views` cameras on an arc of `arc_deg` degrees at 1 m distance, 30
// degrees up; optionally a floor of 3 m around it and a wall 3 m away behind the first camera's
// view. Every point is seen by two photos (the framing test does not read tracks' pixels).
struct SceneBuilder {
  int views = 36;
  double arc_deg = 360;
  bool floor = true;
  int floor_points = 3000;  // drawn over the 3 m square (those under the object are dropped)
  double floor_half_size = 1.5;
  bool wall = true;
  bool cube = false;  // the object is a cube of 0.3 m (its four sides and top) instead

  common::SparseModel Build(std::vector<int>* kind) const {
    common::SparseModel model;
    model.cameras[1] = common::Camera::Pinhole(1, 640, 480, 600);
    const Eigen::Vector3d target(0, 0, 0.2);
    for (int i = 0; i < views; ++i) {
      const double a = arc_deg * std::numbers::pi / 180 * i / views;
      const Eigen::Vector3d eye =
          target +
          Eigen::Vector3d(std::cos(a) * std::cos(0.5), std::sin(a) * std::cos(0.5), std::sin(0.5));
      common::Image image;
      image.image_id = i + 1;
      image.camera_id = 1;
      image.name = "IMG_" + std::to_string(i + 1) + ".jpg";
      image.cam_from_world = common::LookAt(eye, target, Eigen::Vector3d::UnitZ());
      model.images[image.image_id] = image;
    }
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    auto add = [&](const Eigen::Vector3d& x, int k) {
      common::Point3D point;
      point.point3d_id = static_cast<int64_t>(model.points3d.size()) + 1;
      point.xyz = x;
      point.track = {{1, 0}, {2, 0}};
      model.points3d.push_back(point);
      kind->push_back(k);
    };
    for (int j = 0; j < 3000; ++j) {
      const Eigen::Vector3d d = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      if (cube) {
        // A point on one face: the largest coordinate pushed out to the face (not the bottom).
        Eigen::Vector3d x = 0.15 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        Eigen::Index axis = 0;
        d.cwiseAbs().maxCoeff(&axis);
        if (axis == 2 && d.z() < 0) continue;
        x(axis) = d(axis) > 0 ? 0.15 : -0.15;
        add(Eigen::Vector3d(0, 0, 0.15) + x, 0);
      } else if (d.z() > -0.9) {
        add(target + 0.2 * d, 0);  // the part touching the floor is hidden
      }
    }
    for (int j = 0; floor && j < floor_points; ++j) {
      const Eigen::Vector3d x(floor_half_size * u(rng), floor_half_size * u(rng), 0.001 * u(rng));
      if (x.head<2>().norm() > 0.2) add(x, 1);
    }
    for (int j = 0; wall && j < 2000; ++j) add(Eigen::Vector3d(-3, 2 * u(rng), 1 + u(rng)), 2);
    return model;
  }
};

// Shares of each kind of point (0 object, 1 floor, 2 wall) that the region contains.
std::array<double, 3> ContainedShares(const ObjectRegion& region, const common::SparseModel& model,
                                      const std::vector<int>& kind) {
  std::array<double, 3> in{}, all{};
  for (size_t j = 0; j < kind.size(); ++j) {
    all[kind[j]] += 1;
    in[kind[j]] += region.Contains(model.points3d[j].xyz);
  }
  for (int k = 0; k < 3; ++k) in[k] = all[k] > 0 ? in[k] / all[k] : 0;
  return in;
}

TEST(ObjectRegionTest, KeepsTheObjectAndCutsTheFloorAndTheWall) {
  for (const double arc : {360.0, 180.0}) {
    SceneBuilder builder;
    builder.arc_deg = arc;
    std::vector<int> kind;
    const common::SparseModel model = builder.Build(&kind);
    std::vector<std::string> warnings;
    absl::StatusOr<std::optional<ObjectRegion>> region =
        FindObjectRegion(model, RegionOptions(), &warnings);
    ASSERT_TRUE(region.ok()) << region.status();
    ASSERT_TRUE(region->has_value()) << arc;
    const std::array<double, 3> share = ContainedShares(**region, model, kind);
    EXPECT_GT(share[0], 0.95) << arc;  // all but the points within the margin of the floor
    EXPECT_EQ(share[1], 0) << arc;
    EXPECT_EQ(share[2], 0) << arc;
    ASSERT_GE((*region)->support.size(), 1u);
    EXPECT_GT((*region)->support[0].normal.z(), 0.99) << "the floor, facing up";
    // The object's box (half size 0.2 m) padded by 10% and 0.2 D = 0.2 m: half size 0.44 m.
    EXPECT_LT((*region)->Radius(), 0.8);
    EXPECT_TRUE(warnings.empty());
  }
}

// A floor with few features (8% of the points, as the `room` preset's 7-10%, most of them
// around the object as the photos frame it): three points drawn from anywhere are all on it once
// in 2000 trials, so RANSAC draws a point and its neighbours.
TEST(ObjectRegionTest, FindsAFloorHoldingFewOfThePoints) {
  SceneBuilder builder;
  builder.wall = false;
  builder.floor_points = 280;
  builder.floor_half_size = 0.7;
  std::vector<int> kind;
  const common::SparseModel model = builder.Build(&kind);
  ASSERT_LT(std::count(kind.begin(), kind.end(), 1), 0.09 * kind.size());
  std::vector<std::string> warnings;
  absl::StatusOr<std::optional<ObjectRegion>> region =
      FindObjectRegion(model, RegionOptions(), &warnings);
  ASSERT_TRUE(region.ok() && region->has_value());
  ASSERT_EQ((*region)->support.size(), 1u);
  EXPECT_GT((*region)->support[0].normal.z(), 0.99);
  const std::array<double, 3> share = ContainedShares(**region, model, kind);
  EXPECT_GT(share[0], 0.95);
  EXPECT_EQ(share[1], 0);
}

TEST(ObjectRegionTest, AnObjectAloneIsNotCut) {
  SceneBuilder builder;
  builder.floor = builder.wall = false;
  std::vector<int> kind;
  const common::SparseModel model = builder.Build(&kind);
  std::vector<std::string> warnings;
  absl::StatusOr<std::optional<ObjectRegion>> region =
      FindObjectRegion(model, RegionOptions(), &warnings);
  ASSERT_TRUE(region.ok() && region->has_value());
  EXPECT_TRUE((*region)->support.empty());
  EXPECT_EQ(ContainedShares(**region, model, kind)[0], 1.0);
  EXPECT_EQ((*region)->source, "sparse points");
}

TEST(ObjectRegionTest, AnObjectsOwnFlatFacesAreNotCut) {
  for (const double arc : {360.0, 180.0}) {
    SceneBuilder builder;
    builder.floor = builder.wall = false;
    builder.cube = true;
    builder.arc_deg = arc;
    std::vector<int> kind;
    const common::SparseModel model = builder.Build(&kind);
    std::vector<std::string> warnings;
    absl::StatusOr<std::optional<ObjectRegion>> region =
        FindObjectRegion(model, RegionOptions(), &warnings);
    ASSERT_TRUE(region.ok() && region->has_value());
    EXPECT_TRUE((*region)->support.empty()) << arc;
    EXPECT_EQ(ContainedShares(**region, model, kind)[0], 1.0) << arc;
  }
}

TEST(ObjectRegionTest, KeepSupportKeepsTheFloorUnderTheObjectOnly) {
  SceneBuilder builder;
  std::vector<int> kind;
  const common::SparseModel model = builder.Build(&kind);
  RegionOptions options;
  options.keep_support = true;
  std::vector<std::string> warnings;
  absl::StatusOr<std::optional<ObjectRegion>> region = FindObjectRegion(model, options, &warnings);
  ASSERT_TRUE(region.ok() && region->has_value());
  EXPECT_TRUE((*region)->support.empty());
  EXPECT_TRUE((*region)->Contains(Eigen::Vector3d(0.1, 0.1, 0.0)));
  EXPECT_FALSE((*region)->Contains(Eigen::Vector3d(1.2, 1.2, 0.0)));
  EXPECT_EQ(ContainedShares(**region, model, kind)[0], 1.0);
}

TEST(ObjectRegionTest, AGivenBoxIsUsedAsItIs) {
  SceneBuilder builder;
  std::vector<int> kind;
  const common::SparseModel model = builder.Build(&kind);
  RegionOptions options;
  options.object_region = "-0.3,-0.3,0.05,0.3,0.3,0.5";
  std::vector<std::string> warnings;
  absl::StatusOr<std::optional<ObjectRegion>> region = FindObjectRegion(model, options, &warnings);
  ASSERT_TRUE(region.ok() && region->has_value());
  EXPECT_EQ((*region)->source, "given box");
  EXPECT_TRUE((*region)->Contains(Eigen::Vector3d(0.29, -0.29, 0.06)));
  EXPECT_FALSE((*region)->Contains(Eigen::Vector3d(0, 0, 0.04)));
  for (const std::string bad : {"1,2,3", "0,0,0,1,1,x", "0,0,0,1,-1,1", "0,0,0,1,1,1,1", ""}) {
    options.object_region = bad;
    absl::StatusOr<std::optional<ObjectRegion>> r = FindObjectRegion(model, options, &warnings);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(r.status().message().find("mvs.object_region"), std::string::npos) << bad;
  }
  options.object_region = "off";
  absl::StatusOr<std::optional<ObjectRegion>> off = FindObjectRegion(model, options, &warnings);
  ASSERT_TRUE(off.ok());
  EXPECT_FALSE(off->has_value());
}

TEST(ObjectRegionTest, TooFewPointsKeepTheWholeSceneWithAWarning) {
  common::SparseModel model;
  model.cameras[1] = common::Camera::Pinhole(1, 640, 480, 600);
  for (int i = 0; i < 4; ++i) {
    common::Image image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "v" + std::to_string(i);
    const double a = i * std::numbers::pi / 2;
    image.cam_from_world = common::LookAt(Eigen::Vector3d(std::cos(a), std::sin(a), 0.3),
                                          Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    model.images[image.image_id] = image;
  }
  std::vector<std::string> warnings;
  absl::StatusOr<std::optional<ObjectRegion>> region =
      FindObjectRegion(model, RegionOptions(), &warnings);
  ASSERT_TRUE(region.ok());
  EXPECT_FALSE(region->has_value());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("whole scene is kept"), std::string::npos);
}

TEST(ObjectRegionTest, RaysThroughTheBox) {
  ObjectRegion region;
  region.half_extent = Eigen::Vector3d(1, 1, 1);
  EXPECT_TRUE(region.RayMayHit(Eigen::Vector3d(-5, 0, 0), Eigen::Vector3d(1, 0, 0)));
  EXPECT_FALSE(region.RayMayHit(Eigen::Vector3d(-5, 0, 0), Eigen::Vector3d(-1, 0, 0)));
  EXPECT_FALSE(region.RayMayHit(Eigen::Vector3d(-5, 2, 0), Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(region.RayMayHit(Eigen::Vector3d(-5, 2.5, 0), Eigen::Vector3d(1, -0.5, 0)));
  EXPECT_TRUE(region.RayMayHit(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 1)));
}

TEST(RegionOptionsTest, BadFieldsAreNamed) {
  RegionOptions options;
  EXPECT_TRUE(options.Check("mvs").ok());
  options.plane_tolerance = 0;
  EXPECT_NE(options.Check("mvs").message().find("mvs.plane_tolerance"), std::string::npos);
}

}  // namespace
}  // namespace svbrdf::worker
