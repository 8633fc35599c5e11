#include "common/shapes/shapes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace svbrdf::common {
namespace {

TEST(ShapesTest, IcosphereIsOnTheSphereAndOutward) {
  const Mesh m = MakeIcosphere(0.5, 3);
  ASSERT_TRUE(m.Validate().ok());
  EXPECT_EQ(m.NumTriangles(), 20u * 64u);
  for (const auto& p : m.positions) EXPECT_NEAR(p.norm(), 0.5, 1e-12);
  for (size_t t = 0; t < m.NumTriangles(); ++t) {
    const Eigen::Vector3d c = (m.positions[m.triangles[t][0]] + m.positions[m.triangles[t][1]] +
                               m.positions[m.triangles[t][2]]) /
                              3;
    EXPECT_GT(FaceNormalScaled(m, static_cast<int>(t)).dot(c), 0) << "triangle " << t;
  }
  // Area converges to 4 pi r^2 from below.
  const double area = SurfaceArea(m), sphere = 4 * std::numbers::pi * 0.25;
  EXPECT_LT(area, sphere);
  EXPECT_GT(area, 0.98 * sphere);
}

TEST(ShapesTest, EveryShapeIsClosedAndOneComponent) {
  const std::vector<Mesh> shapes = {
      MakeSuperellipsoid({0.3, 0.2, 0.25}, 0.6, 3),
      MakeBlob(0.25, RandomBumps(4, 3, 6, 0.5, 0.15), 4),
      MakeConcave(0.25, 8, 0.25, 4),
  };
  for (const Mesh& m : shapes) {
    ASSERT_TRUE(m.Validate().ok());
    std::vector<int> labels;
    EXPECT_EQ(ConnectedComponents(m, &labels), 1);
    // Closed: every edge is shared by exactly two triangles (Euler characteristic 2).
    EXPECT_EQ(static_cast<long>(m.NumVertices()) - static_cast<long>(m.NumTriangles()) / 2, 2);
    EXPECT_EQ(m.normals.size(), m.NumVertices());
  }
}

TEST(ShapesTest, ConcaveShapeHasDentsBelowItsHull) {
  const Mesh m = MakeConcave(1.0, 6, 0.3, 4);
  double rmin = 1e9, rmax = 0;
  for (const auto& p : m.positions) {
    rmin = std::min(rmin, p.norm());
    rmax = std::max(rmax, p.norm());
  }
  EXPECT_LT(rmin, 0.8);
  EXPECT_GT(rmax, 0.95);
}

}  // namespace
}  // namespace svbrdf::common
