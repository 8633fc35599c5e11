#include "common/mesh/closest_point.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "common/shapes/shapes.h"

namespace svbrdf::common {
namespace {

// One triangle (0,0,0), (1,0,0), (0,1,0) with hand-made per-vertex attributes.
Mesh OneTriangle() {
  Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}};
  return mesh;
}

TEST(InterpolateTest, WeighsTheCornersByTheBarycentrics) {
  const Mesh mesh = OneTriangle();
  SurfaceSample at;
  at.triangle = 0;
  at.barycentric = {0.5, 0.25, 0.25};
  EXPECT_DOUBLE_EQ(InterpolateValue(mesh, {2.0f, 4.0f, 8.0f}, at), 0.5 * 2 + 0.25 * 4 + 0.25 * 8);
  // Normals are renormalised: the mean of +x and +y at equal weights is (1, 1, 0) / sqrt(2).
  const std::vector<Eigen::Vector3d> normals = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  at.barycentric = {0.5, 0.5, 0};
  EXPECT_LT((InterpolateNormal(mesh, normals, at) - Eigen::Vector3d(1, 1, 0).normalized()).norm(),
            1e-15);
  // Opposite normals cancel: the face normal (winding 0 -> 1 -> 2 gives +z) stands in.
  const std::vector<Eigen::Vector3d> opposite = {{1, 0, 0}, {-1, 0, 0}, {0, 0, 1}};
  EXPECT_EQ(InterpolateNormal(mesh, opposite, at), Eigen::Vector3d(0, 0, 1));
}

TEST(MeshClosestPointTest, CreateRejectsAMeshWithoutTrianglesAndBadOptions) {
  EXPECT_FALSE(MeshClosestPoint::Create(Mesh{}).ok());
  EXPECT_FALSE(MeshClosestPoint::Create(OneTriangle(), {.candidates = 0}).ok());
  EXPECT_FALSE(
      MeshClosestPoint::Create(OneTriangle(), {.candidates = 8, .max_candidates = 4}).ok());
  const auto query = MeshClosestPoint::Create(OneTriangle());
  ASSERT_TRUE(query.ok()) << query.status();
  const MeshClosestPoint::Result r = (*query)->Query({0.25, 0.25, -2});
  EXPECT_EQ(r.sample.triangle, 0);
  EXPECT_DOUBLE_EQ(r.distance, 2.0);
  EXPECT_TRUE(r.certified);
}

TEST(ClosestPointOnTriangleTest, RegionsAndBarycentrics) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Eigen::Vector3d bary;
  EXPECT_LT(
      (ClosestPointOnTriangle({0.2, 0.3, 5}, a, b, c, &bary) - Eigen::Vector3d(0.2, 0.3, 0)).norm(),
      1e-15);
  EXPECT_LT((bary - Eigen::Vector3d(0.5, 0.2, 0.3)).norm(), 1e-15);
  EXPECT_LT((ClosestPointOnTriangle({-1, -1, 0}, a, b, c, &bary) - a).norm(), 1e-15);
  EXPECT_LT(
      (ClosestPointOnTriangle({2, 2, 0}, a, b, c, &bary) - Eigen::Vector3d(0.5, 0.5, 0)).norm(),
      1e-15);
  EXPECT_LT((bary - Eigen::Vector3d(0, 0.5, 0.5)).norm(), 1e-15);
}

// The KD-tree query agrees with brute force over every triangle (the certificate makes it exact).
TEST(MeshClosestPointTest, MatchesBruteForce) {
  const Mesh mesh = MakeBlob(1.0, RandomBumps(7, 2, 4, 0.5, 0.2), 3);
  const auto query = MeshClosestPoint::Create(mesh);
  ASSERT_TRUE(query.ok()) << query.status();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3i& t : mesh.triangles) {
      Eigen::Vector3d bary;
      best = std::min(best, (ClosestPointOnTriangle(p, mesh.positions[t[0]], mesh.positions[t[1]],
                                                    mesh.positions[t[2]], &bary) -
                             p)
                                .norm());
    }
    const MeshClosestPoint::Result r = (*query)->Query(p);
    EXPECT_NEAR(r.distance, best, 1e-12) << "query " << p.transpose();
    EXPECT_TRUE(r.certified);
    const Eigen::Vector3i& t = mesh.triangles[r.sample.triangle];
    const Eigen::Vector3d q = r.sample.barycentric[0] * mesh.positions[t[0]] +
                              r.sample.barycentric[1] * mesh.positions[t[1]] +
                              r.sample.barycentric[2] * mesh.positions[t[2]];
    EXPECT_LT((q - r.sample.point).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace svbrdf::common
