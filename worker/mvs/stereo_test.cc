#include "worker/mvs/stereo.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>

namespace svbrdf::worker {
namespace {

// Deterministic value noise: random grey levels on a grid of `cell` metres, bilinearly
// interpolated, so a surface gets texture at about that scale and no repetition.
double ValueNoise(double u, double v, double cell) {
  auto hash = [](int64_t i, int64_t j) {
    uint64_t h = static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull ^
                 static_cast<uint64_t>(j) * 0xC2B2AE3D27D4EB4Full;
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 32;
    return (h & 0xFFFF) / 65535.0;
  };
  const double x = u / cell, y = v / cell;
  const int64_t i = static_cast<int64_t>(std::floor(x)), j = static_cast<int64_t>(std::floor(y));
  const double a = x - i, b = y - j;
  return (1 - b) * ((1 - a) * hash(i, j) + a * hash(i + 1, j)) +
         b * ((1 - a) * hash(i, j + 1) + a * hash(i + 1, j + 1));
}

// Image size and focal length of a test view, in pixels.
struct ViewSize {
  int width;
  int height;
  double focal;
};

// A pinhole view at `center` looking at `target`, its image rendered by `shade`, which gets the
// camera ray (origin, unit direction) in world coordinates and returns (depth along ray, grey);
// depth <= 0 means background.
StereoView MakeView(const std::string& name, const ViewSize& size, const Eigen::Vector3d& center,
                    const Eigen::Vector3d& target,
                    const std::function<std::pair<double, double>(const Eigen::Vector3d&,
                                                                  const Eigen::Vector3d&)>& shade) {
  const int width = size.width, height = size.height;
  const double focal = size.focal;
  StereoView view;
  view.name = name;
  view.width = width;
  view.height = height;
  view.K << focal, 0, width / 2.0, 0, focal, height / 2.0, 0, 0, 1;
  view.K_inv = view.K.inverse();
  const common::Rigid3d pose = common::LookAt(center, target, Eigen::Vector3d(0, -1, 0));
  view.R = pose.rotation.toRotationMatrix();
  view.t = pose.translation;
  view.grey.assign(width * height, 0.0f);
  view.mask.assign(width * height, 0);
  view.rgb.assign(width * height, {0, 0, 0});
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const Eigen::Vector3d ray =
          (view.R.transpose() * (view.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1))).normalized();
      const auto [t, grey] = shade(center, ray);
      if (t <= 0) continue;
      view.grey[y * width + x] = static_cast<float>(grey);
      view.mask[y * width + x] = 1;
    }
  }
  return view;
}

TEST(NccTest, IdenticalAndAffinePatchesCorrelatePerfectly) {
  NccAccumulator same, affine;
  for (int i = 0; i < 49; ++i) {
    const double a = ValueNoise(i * 0.37, i * 0.11, 0.5);
    same.Add(a, a);
    affine.Add(a, 0.3 * a + 0.2);  // NCC ignores gain and offset (exposure differences)
  }
  EXPECT_NEAR(same.Ncc(), 1.0, 1e-9);
  EXPECT_NEAR(affine.Ncc(), 1.0, 1e-9);
}

TEST(NccTest, ShiftedTextureAndFlatPatchesScoreLow) {
  // A 7x7 window of noise with 1-pixel cells against the same noise shifted by 3 cells.
  NccAccumulator shifted, flat;
  for (int y = 0; y < 7; ++y) {
    for (int x = 0; x < 7; ++x) {
      shifted.Add(ValueNoise(x + 0.5, y + 0.5, 1.0), ValueNoise(x + 3.5, y + 0.5, 1.0));
      flat.Add(ValueNoise(x + 0.5, y + 0.5, 1.0), 0.25);
    }
  }
  EXPECT_LT(shifted.Ncc(), 0.5);
  EXPECT_EQ(flat.Ncc(), -1.0);  // no texture: worst score, never a match
}

// A textured plane through (0, 0, 1) with unit normal `normal` (world frame).
struct Plane {
  Eigen::Vector3d point{0, 0, 1};
  Eigen::Vector3d normal;
  std::pair<double, double> operator()(const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& ray) const {
    const double denom = normal.dot(ray);
    if (std::abs(denom) < 1e-9) return {0, 0};
    const double t = normal.dot(point - origin) / denom;
    const Eigen::Vector3d hit = origin + t * ray;
    return {t, 0.2 + 0.6 * ValueNoise(hit.x(), hit.y(), 0.02)};
  }
};

TEST(PatchMatchTest, RecoversASlantedPlaneSeenFromThreeCameras) {
  // Plane tilted 20 degrees about the y axis, 1 m in front of the reference camera; sources 0.15 m
  // to the side and above (about 8.5 degrees of triangulation angle). 96x72 pixels, f = 80 px.
  Plane plane;
  plane.normal = Eigen::Vector3d(std::sin(0.35), 0, -std::cos(0.35));
  const Eigen::Vector3d target(0, 0, 1);
  const StereoView ref = MakeView("ref", {96, 72, 80}, {0, 0, 0}, target, plane);
  const StereoView right = MakeView("right", {96, 72, 80}, {0.15, 0, 0}, target, plane);
  const StereoView up = MakeView("up", {96, 72, 80}, {0, -0.15, 0}, target, plane);
  PatchMatchParams params;
  params.min_depth = 0.5;
  params.max_depth = 2.0;
  params.num_best = 2;
  params.iterations = 6;
  absl::StatusOr<DepthMap> map = RunPatchMatch(ref, {&right, &up}, params);
  ASSERT_TRUE(map.ok()) << map.status();
  // Tolerance: 1% of depth is ~0.7 px of disparity at this baseline; PatchMatch's continuous
  // planes are far better than that on a plane, so 90% of the interior must meet it.
  int good = 0, total = 0, good_normal = 0;
  const Eigen::Vector3d normal_in_cam = ref.R * plane.normal;
  for (int y = 8; y < 64; ++y) {
    for (int x = 8; x < 88; ++x) {
      const Eigen::Vector3d ray = ref.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1);
      const Eigen::Vector3d point_in_cam = ref.R * plane.point + ref.t;
      const double true_depth = normal_in_cam.dot(point_in_cam) / normal_in_cam.dot(ray);
      const size_t i = map->Index(x, y);
      ++total;
      if (std::abs(map->depth[i] - true_depth) < 0.01 * true_depth) ++good;
      if (map->normal[i].cast<double>().dot(normal_in_cam) >
          std::cos(10 * std::numbers::pi / 180)) {
        ++good_normal;
      }
    }
  }
  EXPECT_GT(good, 0.9 * total) << good << " of " << total << " within 1% of the true depth";
  EXPECT_GT(good_normal, 0.8 * total) << good_normal << " of " << total << " normals within 10 deg";
}

TEST(PatchMatchTest, TrueHypothesisCostsLessThanAWrongOne) {
  Plane plane;
  plane.normal = Eigen::Vector3d(0, 0, -1);
  const Eigen::Vector3d target(0, 0, 1);
  const StereoView ref = MakeView("ref", {64, 48, 60}, {0, 0, 0}, target, plane);
  const StereoView src = MakeView("src", {64, 48, 60}, {0.2, 0, 0}, target, plane);
  PatchMatchParams params;
  params.num_best = 1;
  const Eigen::Vector3d n = ref.R * plane.normal;
  const double right = PlaneCost(ref, {&src}, params, 32, 24, {1.0, n});
  const double wrong = PlaneCost(ref, {&src}, params, 32, 24, {1.1, n});
  EXPECT_LT(right, 0.05);
  EXPECT_GT(wrong, 0.3);
}

TEST(PatchMatchTest, RejectsAnEmptyDepthRange) {
  StereoView view;
  view.width = view.height = 4;
  view.grey.assign(16, 0.5f);
  view.mask.assign(16, 1);
  PatchMatchParams params;  // min_depth = max_depth = 0
  EXPECT_EQ(RunPatchMatch(view, {&view}, params).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(FusionTest, ConsistentDepthMapsOfASphereGivePointsOnTheSphere) {
  // Exact depth maps of a sphere (radius 0.5 at the origin) from 8 cameras on a ring at 2 m.
  const double radius = 0.5;
  auto sphere = [&](const Eigen::Vector3d& origin, const Eigen::Vector3d& ray) {
    const double b = origin.dot(ray), c = origin.squaredNorm() - radius * radius;
    const double disc = b * b - c;
    if (disc < 0) return std::pair<double, double>{0, 0};
    return std::pair<double, double>{-b - std::sqrt(disc), 0.5};
  };
  std::vector<StereoView> views;
  std::vector<DepthMap> maps;
  for (int k = 0; k < 8; ++k) {
    const double a = k * 2 * std::numbers::pi / 8 * 0.25;  // a 90-degree arc, 12.9 degrees apart
    const Eigen::Vector3d center(2 * std::sin(a), 0.3, -2 * std::cos(a));
    views.push_back(MakeView("v" + std::to_string(k), {80, 60, 70}, center, {0, 0, 0}, sphere));
    const StereoView& view = views.back();
    DepthMap map;
    map.width = view.width;
    map.height = view.height;
    map.depth.assign(view.width * view.height, 0.0f);
    map.normal.assign(view.width * view.height, Eigen::Vector3f::Zero());
    map.cost.assign(view.width * view.height, 2.0f);
    for (int y = 0; y < view.height; ++y) {
      for (int x = 0; x < view.width; ++x) {
        const Eigen::Vector3d ray_cam = view.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1);
        const Eigen::Vector3d ray = (view.R.transpose() * ray_cam).normalized();
        const auto [t, grey] = sphere(center, ray);
        if (t <= 0) continue;
        const Eigen::Vector3d hit = center + t * ray;
        const size_t i = map.Index(x, y);
        map.depth[i] = static_cast<float>((view.R * hit + view.t).z());
        map.normal[i] = (view.R * hit.normalized()).cast<float>();
        map.cost[i] = 0.1f;
      }
    }
    maps.push_back(std::move(map));
  }
  std::vector<std::vector<int>> neighbours(8);
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 8; ++j)
      if (i != j) neighbours[i].push_back(j);
  FusionParams params;
  params.min_consistent_views = 2;
  params.voxel_size = 0.02;
  params.max_relative_depth = 0.02;  // nearest-pixel lookup on a curved surface
  const std::vector<FusedPoint> points = FuseDepthMaps(views, maps, neighbours, params);
  ASSERT_GT(points.size(), 200u);
  // Tolerance: the nearest-pixel lookup moves a point by up to half a pixel footprint (about
  // 1.5 cm / 2 at 2 m with f = 70) along the surface, so it stays within 1% of the radius.
  for (const FusedPoint& p : points) {
    const Eigen::Vector3d x = p.position.cast<double>();
    ASSERT_NEAR(x.norm(), radius, 0.01 * radius);
    ASSERT_GT(p.normal.cast<double>().dot(x.normalized()), 0.95);
  }
  // Each surface voxel appears once: no more points than voxels on the visible half sphere.
  EXPECT_LT(points.size(), 2 * std::numbers::pi * radius * radius / (0.02 * 0.02) * 1.5);
}

TEST(FusionTest, InconsistentDepthMapsGiveNoPoints) {
  auto wall = [](const Eigen::Vector3d& origin, const Eigen::Vector3d& ray) {
    return std::pair<double, double>{(1.0 - origin.z()) / ray.z(), 0.5};
  };
  std::vector<StereoView> views = {MakeView("a", {40, 30, 40}, {0, 0, 0}, {0, 0, 1}, wall),
                                   MakeView("b", {40, 30, 40}, {0.1, 0, 0}, {0.1, 0, 1}, wall),
                                   MakeView("c", {40, 30, 40}, {0, 0.1, 0}, {0, 0.1, 1}, wall)};
  std::vector<DepthMap> maps(3);
  for (int i = 0; i < 3; ++i) {
    maps[i].width = 40;
    maps[i].height = 30;
    maps[i].depth.assign(1200, 1.0f + 0.2f * i);  // three different walls
    maps[i].normal.assign(1200, Eigen::Vector3f(0, 0, -1));
    maps[i].cost.assign(1200, 0.1f);
  }
  FusionParams params;
  params.voxel_size = 0.01;
  EXPECT_TRUE(FuseDepthMaps(views, maps, {{1, 2}, {0, 2}, {0, 1}}, params).empty());
}

TEST(PrepareStereoViewTest, MasksTheDarkBackgroundAndChecksTheSize) {
  common::Camera camera = common::Camera::Pinhole(1, 40, 20, 30);
  common::Image image;
  image.name = "IMG_0001.jpg";
  common::FloatImage photo = common::FloatImage::Filled(40, 20, 3, 0.0005f);
  for (int y = 0; y < 20; ++y)
    for (int x = 20; x < 40; ++x)
      for (int c = 0; c < 3; ++c) photo.at(x, y, c) = 0.3f;
  absl::StatusOr<StereoView> view = PrepareStereoView(camera, image, photo, 20, 0.06f);
  ASSERT_TRUE(view.ok()) << view.status();
  EXPECT_EQ(view->width, 20);
  EXPECT_EQ(view->height, 10);
  EXPECT_NEAR(view->K(0, 0), 15.0, 1e-12);
  EXPECT_FALSE(view->Foreground(2, 5));
  EXPECT_TRUE(view->Foreground(17, 5));
  common::FloatImage wrong = common::FloatImage::Filled(20, 40, 3, 0.3f);
  EXPECT_EQ(PrepareStereoView(camera, image, wrong, 20, 0.06f).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace svbrdf::worker
