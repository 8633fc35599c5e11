#include "worker/mvs/free_space.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/camera/camera.h"
#include "common/shapes/shapes.h"

namespace svbrdf::worker {
namespace {

// Depth maps of a floor (z = 0) and a sphere of radius 0.1 resting on it, ray traced in closed
// form from cameras around it 0.5 m away and 20 degrees up.
std::vector<DepthView> FloorAndSphereViews() {
  const Eigen::Vector3d centre(0, 0, 0.1);
  std::vector<DepthView> views;
  for (int k = 0; k < 12; ++k) {
    const double a = 2 * std::numbers::pi * k / 12, up = 20 * std::numbers::pi / 180;
    const Eigen::Vector3d eye =
        centre +
        0.5 * Eigen::Vector3d(std::cos(a) * std::cos(up), std::sin(a) * std::cos(up), std::sin(up));
    const common::Rigid3d pose = common::LookAt(eye, centre, {0, 0, 1});
    DepthView v;
    v.width = 80;
    v.height = 60;
    v.K << 70, 0, 40, 0, 70, 30, 0, 0, 1;
    v.R = pose.rotation.toRotationMatrix();
    v.t = pose.translation;
    v.depth.assign(v.width * v.height, 0.f);
    for (int y = 0; y < v.height; ++y) {
      for (int x = 0; x < v.width; ++x) {
        const Eigen::Vector3d ray_cam = v.K.inverse() * Eigen::Vector3d(x + 0.5, y + 0.5, 1);
        const Eigen::Vector3d d = v.R.transpose() * ray_cam;  // z-depth 1 per unit of t
        double t = 1e30;
        const Eigen::Vector3d oc = eye - centre;
        const double b = oc.dot(d), aa = d.squaredNorm(), c = oc.squaredNorm() - 0.01;
        const double disc = b * b - aa * c;
        if (disc >= 0) t = (-b - std::sqrt(disc)) / aa;
        if (d.z() < 0) t = std::min(t, -eye.z() / d.z());
        if (t < 1e29) v.depth[y * v.width + x] = static_cast<float>(t);
      }
    }
    views.push_back(v);
  }
  return views;
}

// A mesh of the sphere and of a tent: a cylinder of the sphere's radius from its equator down
// to the floor, the membrane Poisson spans over the gap under the bulge. Outward faces.
TEST(FreeSpaceTest, CarvesTheTentUnderABulgeAndKeepsTheObject) {
  const std::vector<DepthView> views = FloorAndSphereViews();
  common::Mesh mesh = common::MakeIcosphere(0.1, 3);
  for (Eigen::Vector3d& p : mesh.positions) p.z() += 0.1;
  const int sphere_faces = static_cast<int>(mesh.triangles.size());
  const int base = static_cast<int>(mesh.positions.size());
  const int n = 48, rings = 6;
  for (int r = 0; r <= rings; ++r) {
    for (int i = 0; i < n; ++i) {
      const double a = 2 * std::numbers::pi * i / n;
      mesh.positions.emplace_back(0.1 * std::cos(a), 0.1 * std::sin(a), 0.1 * (1 - r / 7.0));
    }
  }
  for (int r = 0; r < rings; ++r) {
    for (int i = 0; i < n; ++i) {
      const int a = base + r * n + i, b = base + r * n + (i + 1) % n;
      mesh.triangles.emplace_back(a, a + n, b);
      mesh.triangles.emplace_back(b, a + n, b + n);
    }
  }
  const std::vector<uint8_t> through = FacesSeenThrough(views, {}, mesh);
  // The tent's lower half stands more than 1.5 cm off the sphere's underside (3% of the 0.5 m
  // depth at least): there the cameras see past it to the underside or the floor. Near the
  // equator it is within the margin of the sphere and stays.
  int sphere_carved = 0, tent_carved = 0, low = 0, low_carved = 0;
  for (size_t f = 0; f < through.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const double z =
        (mesh.positions[t[0]].z() + mesh.positions[t[1]].z() + mesh.positions[t[2]].z()) / 3;
    if (static_cast<int>(f) < sphere_faces) {
      sphere_carved += through[f];
    } else {
      tent_carved += through[f];
      low += z < 0.045;
      low_carved += z < 0.045 && through[f];
    }
  }
  const int tent_faces = static_cast<int>(through.size()) - sphere_faces;
  std::printf("sphere faces carved %d of %d; tent faces %d of %d, below 4.5 cm %d of %d\n",
              sphere_carved, sphere_faces, tent_carved, tent_faces, low_carved, low);
  EXPECT_EQ(sphere_carved, 0);
  EXPECT_GT(low, 0);
  EXPECT_GE(low_carved, low * 9 / 10);
  // A surface inside the object (a cylinder of radius 0.05 round its axis, facing out): every
  // view that faces it sees the sphere in front of it, and it goes.
  common::Mesh inner;
  for (int r = 0; r <= 1; ++r) {
    for (int i = 0; i < n; ++i) {
      const double a = 2 * std::numbers::pi * i / n;
      inner.positions.emplace_back(0.05 * std::cos(a), 0.05 * std::sin(a), 0.15 - 0.1 * r);
    }
  }
  for (int i = 0; i < n; ++i) {
    const int a = i, b = (i + 1) % n;
    inner.triangles.emplace_back(a, a + n, b);
    inner.triangles.emplace_back(b, a + n, b + n);
  }
  const std::vector<uint8_t> inside = FacesSeenThrough(views, {}, inner);
  int inside_carved = 0;
  for (uint8_t x : inside) inside_carved += x;
  std::printf("inner cylinder faces ruled out %d of %zu\n", inside_carved, inside.size());
  EXPECT_GE(inside_carved, static_cast<int>(inside.size()) * 9 / 10);

  int removed = 0;
  const common::Mesh carved = RemoveFacesSeenThrough(views, {}, mesh, &removed);
  EXPECT_EQ(removed, tent_carved);
  EXPECT_EQ(static_cast<int>(carved.triangles.size()), sphere_faces + tent_faces - tent_carved);
  // Off: nothing goes.
  FreeSpaceOptions off;
  off.min_views = 0;
  EXPECT_EQ(RemoveFacesSeenThrough(views, off, mesh).triangles.size(), mesh.triangles.size());
}

// Given the support's up, the downward faces no camera turns toward go too: on the sphere (cameras
// 20 degrees up and 0.4 m from its surface, views closer than kMinCos 0.2 to a face's plane do not
// count) those whose normal points more than about 48 degrees below the horizon, its underside on
// the floor; nothing above 37 degrees below.
TEST(FreeSpaceTest, UnfacedRemovesTheUndersideOnly) {
  const std::vector<DepthView> views = FloorAndSphereViews();
  common::Mesh mesh = common::MakeIcosphere(0.1, 3);
  for (Eigen::Vector3d& p : mesh.positions) p.z() += 0.1;
  FreeSpaceOptions options;
  options.support_up = Eigen::Vector3d::UnitZ();
  const std::vector<uint8_t> through = FacesSeenThrough(views, options, mesh);
  int low = 0, low_carved = 0, high_carved = 0, carved = 0;
  for (size_t f = 0; f < through.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Eigen::Vector3d n = (mesh.positions[t[1]] - mesh.positions[t[0]])
                                  .cross(mesh.positions[t[2]] - mesh.positions[t[0]])
                                  .normalized();
    carved += through[f];
    if (n.z() < -0.92) {  // 67 degrees below the horizon or more
      ++low;
      low_carved += through[f];
    }
    if (n.z() > -0.6) high_carved += through[f];  // above 37 degrees below
  }
  std::printf("unfaced: %d of %zu sphere faces carved; %d of %d far underside, %d above\n", carved,
              through.size(), low_carved, low, high_carved);
  EXPECT_GT(low, 0);
  EXPECT_EQ(low_carved, low);
  EXPECT_EQ(high_carved, 0);
  // Upside down (a support above the object), the same unfaced faces point up: none goes.
  options.support_up = -Eigen::Vector3d::UnitZ();
  const std::vector<uint8_t> upside_down = FacesSeenThrough(views, options, mesh);
  EXPECT_EQ(std::count(upside_down.begin(), upside_down.end(), 1), 0);
}

}  // namespace
}  // namespace svbrdf::worker
