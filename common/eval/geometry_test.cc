#include "common/eval/geometry.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/shapes/shapes.h"

namespace svbrdf::common {
namespace {

TEST(EstimateSimilarityTest, RecoversKnownTransform) {
  Similarity3d truth;
  truth.scale = 2.5;
  truth.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  truth.translation = Eigen::Vector3d(0.3, -1.2, 4.0);
  std::vector<Eigen::Vector3d> src, dst;
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  for (int i = 0; i < 10; ++i) {
    src.emplace_back(normal(rng), normal(rng), normal(rng));
    dst.push_back(truth * src.back());
  }
  const auto sim = EstimateSimilarity(src, dst);
  ASSERT_TRUE(sim.ok()) << sim.status();
  // Exact data: only round-off remains (1e-12 is ~1e4 ulps at these magnitudes).
  EXPECT_NEAR(sim->scale, 2.5, 1e-12);
  EXPECT_LT((sim->rotation - truth.rotation).norm(), 1e-12);
  EXPECT_LT((sim->translation - truth.translation).norm(), 1e-12);
}

TEST(EstimateSimilarityTest, RejectsTooFewAndCollinearPoints) {
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(EstimateSimilarity(two, two).ok());
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  const auto s = EstimateSimilarity(line, line);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("collinear"), std::string::npos) << s.status();
}

TEST(SimilarityTest, MovesCameraCentreAndKeepsViewDirectionRelation) {
  Similarity3d sim;
  sim.scale = 0.4;
  sim.rotation = Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitY()).toRotationMatrix();
  sim.translation = Eigen::Vector3d(1, 2, 3);
  Image image;
  image.cam_from_world = LookAt({2, 0.5, -1}, {0, 0, 0}, {0, 0, 1});
  Image moved;
  moved.cam_from_world = sim.Apply(image.cam_from_world);
  EXPECT_LT((moved.CenterInWorld() - sim * image.CenterInWorld()).norm(), 1e-12);
  // A world point projects to the same image ray after both are moved.
  const Eigen::Vector3d x(0.2, -0.1, 0.3);
  const Eigen::Vector3d ray = (image.cam_from_world * x).normalized();
  const Eigen::Vector3d moved_ray = (moved.cam_from_world * (sim * x)).normalized();
  EXPECT_LT((ray - moved_ray).norm(), 1e-12);
}

// Area-uniform: on a sphere the fraction of samples with z > 0.5 is the cap's area fraction 1/4
// (Archimedes); 20000 samples give a standard error of 0.003, so 0.015 is 5 sigma.
TEST(SampleSurfaceUniformTest, IsAreaUniformAndOnTheSurface) {
  const Mesh mesh = MakeIcosphere(1.0, 4);
  const auto samples = SampleSurfaceUniform(mesh, 20000, 5);
  ASSERT_EQ(samples.size(), 20000u);
  int cap = 0;
  for (const SurfaceSample& s : samples) {
    cap += s.point.z() > 0.5;
    EXPECT_GE(s.barycentric.minCoeff(), 0.0);
    EXPECT_NEAR(s.barycentric.sum(), 1.0, 1e-12);
    EXPECT_LE(s.point.norm(), 1.0 + 1e-12);
    EXPECT_GT(s.point.norm(), 0.99);  // subdivision 4: faces sit within 0.2% of the sphere
  }
  EXPECT_NEAR(cap / 20000.0, 0.25, 0.015);
  // Same seed, same points.
  EXPECT_EQ(SampleSurfaceUniform(mesh, 10, 5)[3].point, samples[3].point);
}

}  // namespace
}  // namespace svbrdf::common
