// MeshPointCloud with the real `colmap poisson_mesher` (integration: it needs colmap).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "worker/mvs/mvs.h"

namespace svbrdf::worker {
namespace {

// A unit sphere resting on a floor (z = 0), sampled as stereo would see it from above: the floor
// around it out to radius 3 and the sphere down to the contact. Cut to the object's region, the
// mesh is the sphere alone: no floor, and no skirt where Poisson joins the sphere to the floor.
TEST(MeshPointCloudTest, CutsTheSupportOffAtTheRegion) {
  std::vector<FusedPoint> points;
  const auto add = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    FusedPoint point;
    point.position = p.cast<float>();
    point.normal = n.cast<float>();
    points.push_back(point);
  };
  const Eigen::Vector3d centre(0, 0, 1);
  for (int i = 0; i < 6000; ++i) {  // a Fibonacci sphere, without the part touching the floor
    const double z = 1 - 2 * (i + 0.5) / 6000, r = std::sqrt(1 - z * z), phi = 2.39996323 * i;
    const Eigen::Vector3d n(r * std::cos(phi), r * std::sin(phi), z);
    if (centre.z() + n.z() > 0.02) add(centre + n, n);
  }
  const double step = 0.05;
  for (double x = -3; x <= 3; x += step) {
    for (double y = -3; y <= 3; y += step) {
      if (x * x + y * y > 0.15 && x * x + y * y < 9) add({x, y, 0}, Eigen::Vector3d::UnitZ());
    }
  }
  ObjectRegion region;
  region.center = {0, 0, 1};
  region.half_extent = {1.5, 1.5, 1.5};
  region.support.push_back(Plane{Eigen::Vector3d::UnitZ(), 0.0});
  region.plane_margin = 0.02;

  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "poisson_test_cut";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  MvsOptions options;
  options.poisson_depth = 7;
  options.poisson_num_threads = 1;
  options.target_vertices = 0;
  std::vector<std::string> warnings;
  absl::StatusOr<common::Mesh> mesh =
      MeshPointCloud(options, {points, step, (dir / "fused.ply").string(), dir.string(), &region},
                     common::Progress(), nullptr, &warnings);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_GT(mesh->NumTriangles(), 1000);
  double worst = 0;  // the farthest vertex from the sphere
  for (const Eigen::Vector3d& p : mesh->positions) {
    worst = std::max(worst, std::abs((p - centre).norm() - 1));
  }
  // Poisson at depth 7 over the 6-unit floor: voxels of 0.05; within two of them.
  EXPECT_LT(worst, 0.1);
  // Without the region the floor is meshed with the sphere.
  absl::StatusOr<common::Mesh> whole =
      MeshPointCloud(options, {points, step, (dir / "fused.ply").string(), dir.string()},
                     common::Progress(), nullptr, &warnings);
  ASSERT_TRUE(whole.ok()) << whole.status();
  double reach = 0;
  for (const Eigen::Vector3d& p : whole->positions) reach = std::max(reach, p.head<2>().norm());
  EXPECT_GT(reach, 2.5);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace svbrdf::worker
