#include "common/raytrace/raytrace.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "common/raytrace/embree_ray.h"
#include "common/raytrace/testing_meshes.h"

namespace svbrdf::common {
namespace {

using ::testing::HasSubstr;

// Float ray/triangle tests on unit-sized geometry are exact to a few ulps (~1e-7); 1e-6 leaves
// room for the division in t and the barycentrics without hiding a wrong formula.
constexpr float kTol = 1e-6f;

Mesh Triangle(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2) {
  Mesh mesh;
  mesh.positions = {p0, p1, p2};
  mesh.triangles = {Eigen::Vector3i(0, 1, 2)};
  return mesh;
}

// The unit square [0,1]^2 at height z, triangles (0,1,2) and (0,2,3), normal +z.
Mesh UnitSquare(double z) {
  Mesh mesh;
  mesh.positions = {{0, 0, z}, {1, 0, z}, {1, 1, z}, {0, 1, z}};
  mesh.triangles = {Eigen::Vector3i(0, 1, 2), Eigen::Vector3i(0, 2, 3)};
  return mesh;
}

Ray MakeRay(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
            float t_far = std::numeric_limits<float>::infinity()) {
  Ray ray;
  ray.origin = origin;
  ray.direction = direction;
  ray.t_far = t_far;
  return ray;
}

std::unique_ptr<RayScene> MustCreate(const std::vector<const Mesh*>& meshes,
                                     const SceneOptions& options = {}) {
  absl::StatusOr<std::unique_ptr<RayScene>> scene = RayScene::Create(meshes, options);
  EXPECT_TRUE(scene.ok()) << scene.status();
  return scene.ok() ? std::move(*scene) : nullptr;
}

Eigen::Vector3f Vertex(const Mesh& mesh, int triangle, int corner) {
  return mesh.positions[mesh.triangles[triangle][corner]].cast<float>();
}

// The point given by a hit's barycentrics, with Embree's convention.
Eigen::Vector3f BarycentricPoint(const Mesh& mesh, const Hit& hit) {
  return (1 - hit.u - hit.v) * Vertex(mesh, hit.triangle, 0) +
         hit.u * Vertex(mesh, hit.triangle, 1) + hit.v * Vertex(mesh, hit.triangle, 2);
}

TEST(RaySceneTest, TriangleHitAtKnownDistanceWithBarycentricsAndNormal) {
  const Mesh mesh = Triangle({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
  auto scene = MustCreate({&mesh});
  ASSERT_NE(scene, nullptr);
  // |direction| = 2, the plane is 2 m away: t = 1 in units of |direction|.
  const Hit hit = scene->Intersect(MakeRay({0.25f, 0.5f, 2.f}, {0.f, 0.f, -2.f}));
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.t, 1.f, kTol);
  EXPECT_EQ(hit.mesh_id, 0);
  EXPECT_EQ(hit.triangle, 0);
  // point = (1-u-v) p0 + u p1 + v p2 = (u, v, 0).
  EXPECT_NEAR(hit.u, 0.25f, kTol);
  EXPECT_NEAR(hit.v, 0.5f, kTol);
  EXPECT_TRUE(hit.geometric_normal.isApprox(Eigen::Vector3f::UnitZ(), kTol))
      << hit.geometric_normal.transpose();
  EXPECT_TRUE(scene->Occluded(MakeRay({0.25f, 0.5f, 2.f}, {0.f, 0.f, -2.f})));
}

TEST(RaySceneTest, SquareReportsTriangleAndBarycentricsThatReconstructThePoint) {
  const Mesh mesh = UnitSquare(0.5);
  auto scene = MustCreate({&mesh});
  ASSERT_NE(scene, nullptr);
  // (0.2, 0.7) lies in triangle 1 = (p0, p2, p3): point = u p2 + v p3 = (u, u + v).
  const Hit hit = scene->Intersect(MakeRay({0.2f, 0.7f, 3.f}, {0.f, 0.f, -1.f}));
  ASSERT_TRUE(hit.hit);
  EXPECT_EQ(hit.triangle, 1);
  EXPECT_NEAR(hit.t, 2.5f, kTol);
  EXPECT_NEAR(hit.u, 0.2f, kTol);
  EXPECT_NEAR(hit.v, 0.5f, kTol);
  EXPECT_TRUE(BarycentricPoint(mesh, hit).isApprox(Eigen::Vector3f(0.2f, 0.7f, 0.5f), kTol));
}

TEST(RaySceneTest, BackSideHitKeepsTheWindingNormal) {
  const Mesh mesh = UnitSquare(0.0);
  auto scene = MustCreate({&mesh});
  ASSERT_NE(scene, nullptr);
  const Ray ray = MakeRay({0.5f, 0.25f, -1.f}, {0.f, 0.f, 1.f});
  const Hit hit = scene->Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.t, 1.f, kTol);
  EXPECT_TRUE(hit.geometric_normal.isApprox(Eigen::Vector3f::UnitZ(), kTol));
  EXPECT_GT(hit.geometric_normal.dot(ray.direction), 0.f);
}

TEST(RaySceneTest, Misses) {
  const Mesh mesh = UnitSquare(0.0);
  auto scene = MustCreate({&mesh});
  ASSERT_NE(scene, nullptr);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Ray> misses = {
      MakeRay({0.5f, 0.5f, 1.f}, {0.f, 0.f, 1.f}),         // pointing away
      MakeRay({1.5f, 0.5f, 1.f}, {0.f, 0.f, -1.f}),        // beside the square
      MakeRay({0.5f, 0.5f, 1.f}, {1.f, 0.f, 0.f}),         // parallel to it
      MakeRay({0.5f, 0.5f, 1.f}, {0.f, 0.f, -1.f}, 0.9f),  // t_far stops short
      [] {                                                 // t_near starts past it
        Ray ray = MakeRay({0.5f, 0.5f, 1.f}, {0.f, 0.f, -1.f});
        ray.t_near = 1.1f;
        return ray;
      }(),
      MakeRay({0.5f, 0.5f, 1.f}, {0.f, 0.f, 0.f}),  // invalid: zero direction
      MakeRay({nan, 0.5f, 1.f}, {0.f, 0.f, -1.f}),  // invalid: NaN origin
  };
  for (size_t i = 0; i < misses.size(); ++i) {
    const Hit hit = scene->Intersect(misses[i]);
    EXPECT_FALSE(hit.hit) << "ray " << i << " t=" << hit.t;
    EXPECT_EQ(hit.mesh_id, -1) << "ray " << i;
    EXPECT_EQ(hit.triangle, -1) << "ray " << i;
    EXPECT_FALSE(scene->Occluded(misses[i])) << "ray " << i;
  }
  std::vector<Hit> hits(misses.size());
  std::vector<uint8_t> occluded(misses.size(), 1);
  scene->IntersectBatch(misses, hits);
  scene->OccludedBatch(misses, occluded);
  for (size_t i = 0; i < misses.size(); ++i) {
    EXPECT_FALSE(hits[i].hit) << "ray " << i;
    EXPECT_EQ(occluded[i], 0) << "ray " << i;
  }
}

TEST(RaySceneTest, ClosestOfTwoStackedMeshes) {
  const Mesh lower = UnitSquare(0.0);
  // Upper square at z = 1 wound the other way round: its normal is -z.
  const Mesh upper = Triangle({0, 0, 1}, {0, 1, 1}, {1, 0, 1});
  auto scene = MustCreate({&lower, &upper});
  ASSERT_NE(scene, nullptr);

  const Hit from_above = scene->Intersect(MakeRay({0.2f, 0.2f, 5.f}, {0.f, 0.f, -1.f}));
  ASSERT_TRUE(from_above.hit);
  EXPECT_EQ(from_above.mesh_id, 1);
  EXPECT_EQ(from_above.triangle, 0);
  EXPECT_NEAR(from_above.t, 4.f, kTol);
  EXPECT_TRUE(from_above.geometric_normal.isApprox(-Eigen::Vector3f::UnitZ(), kTol));

  const Hit from_below = scene->Intersect(MakeRay({0.2f, 0.2f, -3.f}, {0.f, 0.f, 1.f}));
  ASSERT_TRUE(from_below.hit);
  EXPECT_EQ(from_below.mesh_id, 0);
  EXPECT_NEAR(from_below.t, 3.f, kTol);

  Ray past_upper = MakeRay({0.2f, 0.2f, 5.f}, {0.f, 0.f, -1.f});
  past_upper.t_near = 4.5f;
  const Hit second = scene->Intersect(past_upper);
  ASSERT_TRUE(second.hit);
  EXPECT_EQ(second.mesh_id, 0);
  EXPECT_NEAR(second.t, 5.f, kTol);
}

TEST(RaySceneTest, ShadowRaysSeeOccluders) {
  const Mesh occluder = UnitSquare(1.0);
  auto scene = MustCreate({&occluder});
  ASSERT_NE(scene, nullptr);
  const Eigen::Vector3f a(0.5f, 0.5f, 0.f), b(0.5f, 0.5f, 2.f);
  const Eigen::Vector3f up = Eigen::Vector3f::UnitZ();
  // The segment a -> b crosses the square at t = 0.5.
  EXPECT_TRUE(scene->Occluded(SegmentRay(a, up, b, scene->OffsetEpsilon())));
  EXPECT_TRUE(scene->Occluded(SegmentRay(b, up, a, scene->OffsetEpsilon())));
  EXPECT_TRUE(scene->Occluded(MakeRay(a, b - a, 0.6f)));
  // t_far stops short of the occluder: nothing in between.
  EXPECT_FALSE(scene->Occluded(MakeRay(a, b - a, 0.4f)));
  // Passing beside the square.
  EXPECT_FALSE(scene->Occluded(
      SegmentRay({1.5f, 0.5f, 0.f}, up, {1.5f, 0.5f, 2.f}, scene->OffsetEpsilon())));
}

TEST(RaySceneTest, OffsetRaysDoNotSelfIntersectOnAConvexMesh) {
  // On a convex polyhedron the chord between two surface points runs inside it, so no segment
  // between surface points is occluded; from an outside point, surface points facing it are
  // visible and points facing away are hidden. Without the offset, the start triangle
  // is hit at t ~ 0 (checked below for the unoffset ray, which must be occluded at least once).
  const Mesh sphere = testing::MakeUvSphere(24, 48, Eigen::Vector3d(0.3, -0.2, 10.0), 1.0);
  auto scene = MustCreate({&sphere});
  ASSERT_NE(scene, nullptr);
  const float eps = scene->OffsetEpsilon();
  EXPECT_GT(eps, 0.f);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(sphere.NumTriangles()) - 1);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  auto random_point = [&](Eigen::Vector3f* normal) {
    const int t = pick(rng);
    float u = unit(rng), v = unit(rng);
    if (u + v > 1.f) u = 1.f - u, v = 1.f - v;
    const Eigen::Vector3f p0 = Vertex(sphere, t, 0), p1 = Vertex(sphere, t, 1),
                          p2 = Vertex(sphere, t, 2);
    *normal = (p1 - p0).cross(p2 - p0).normalized();
    return Eigen::Vector3f((1 - u - v) * p0 + u * p1 + v * p2);
  };
  const Eigen::Vector3f viewer = sphere.positions[0].cast<float>() + Eigen::Vector3f(0, 0, 4);
  int self_hits_without_offset = 0, facing = 0, away = 0;
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3f n_a, n_b;
    const Eigen::Vector3f a = random_point(&n_a), b = random_point(&n_b);
    EXPECT_FALSE(scene->Occluded(SegmentRay(a, n_a, b, n_b, eps)))
        << "pair " << i << " a " << a.transpose() << " n_a " << n_a.transpose() << " b "
        << b.transpose() << " n_b " << n_b.transpose() << " hit "
        << scene->Intersect(SegmentRay(a, n_a, b, n_b, eps)).t << " eps " << eps;
    self_hits_without_offset += scene->Occluded(MakeRay(a, b - a, 1.f)) ? 1 : 0;
    const float cos_to_viewer = n_a.dot((viewer - a).normalized());
    if (cos_to_viewer > 0.05f) {
      ++facing;
      EXPECT_FALSE(scene->Occluded(SegmentRay(a, n_a, viewer, eps))) << "pair " << i;
    } else if (cos_to_viewer < -0.05f) {
      ++away;
      EXPECT_TRUE(scene->Occluded(SegmentRay(a, n_a, viewer, eps))) << "pair " << i;
    }
  }
  EXPECT_GT(self_hits_without_offset, 0) << "the test does not exercise self-intersection";
  EXPECT_GT(facing, 100);
  EXPECT_GT(away, 100);
}

TEST(RaySceneTest, BatchedResultsEqualSingleRayResults) {
  const Mesh sphere = testing::MakeUvSphere(32, 64, Eigen::Vector3d::Zero(), 1.0);
  auto scene = MustCreate({&sphere});
  ASSERT_NE(scene, nullptr);
  EXPECT_EQ(scene->NumTriangles(), static_cast<int64_t>(sphere.NumTriangles()));
  EXPECT_TRUE(scene->bounds().max.isApprox(Eigen::Vector3f::Ones(), 1e-2f));
  EXPECT_TRUE(scene->bounds().min.isApprox(-Eigen::Vector3f::Ones(), 1e-2f));

  // Origins in [-2, 2]^3 (about 1 in 8 inside the sphere), random directions and lengths, and
  // random finite t_far, so that hits, misses and cut-off segments all occur.
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> box(-2.f, 2.f);
  std::normal_distribution<float> gauss;
  std::uniform_real_distribution<float> length(0.5f, 3.f);
  constexpr int kNumRays = 5000;
  std::vector<Ray> rays(kNumRays);
  for (int i = 0; i < kNumRays; ++i) {
    rays[i].origin = Eigen::Vector3f(box(rng), box(rng), box(rng));
    rays[i].direction =
        Eigen::Vector3f(gauss(rng), gauss(rng), gauss(rng)).normalized() * length(rng);
    if (i % 3 == 0) rays[i].t_far = length(rng);
  }

  for (RayCoherence coherence : {RayCoherence::kIncoherent, RayCoherence::kCoherent}) {
    SCOPED_TRACE(coherence == RayCoherence::kCoherent ? "coherent" : "incoherent");
    std::vector<Hit> hits(kNumRays);
    std::vector<uint8_t> occluded(kNumRays, 2);
    scene->IntersectBatch(rays, hits, coherence);
    scene->OccludedBatch(rays, occluded, coherence);
    int num_hits = 0, num_back = 0, num_occluded = 0;
    for (int i = 0; i < kNumRays; ++i) {
      const Ray& ray = rays[i];
      const Hit single = scene->Intersect(ray);
      const Hit& batched = hits[i];
      ASSERT_EQ(batched.hit, single.hit) << "ray " << i;
      ASSERT_EQ(occluded[i], scene->Occluded(ray) ? 1 : 0) << "ray " << i;
      ASSERT_EQ(occluded[i], single.hit ? 1 : 0) << "ray " << i;
      num_occluded += occluded[i];
      if (!single.hit) continue;
      ++num_hits;
      // Same kernels give the same triangle and bit-identical floats.
      EXPECT_EQ(batched.mesh_id, single.mesh_id) << "ray " << i;
      EXPECT_EQ(batched.triangle, single.triangle) << "ray " << i;
      EXPECT_FLOAT_EQ(batched.t, single.t) << "ray " << i;
      EXPECT_FLOAT_EQ(batched.u, single.u) << "ray " << i;
      EXPECT_FLOAT_EQ(batched.v, single.v) << "ray " << i;
      EXPECT_TRUE(batched.geometric_normal.isApprox(single.geometric_normal, kTol)) << "ray " << i;
      // Physics of the hit: within the segment, on the ray, at the barycentric point, on the
      // unit sphere's polyhedron (radius between cos(half a facet) and 1) and with the outward
      // normal facing the ray exactly when the ray starts outside.
      EXPECT_GT(single.t, ray.t_near);
      EXPECT_LE(single.t, ray.t_far);
      const Eigen::Vector3f on_ray = ray.origin + single.t * ray.direction;
      EXPECT_LT((on_ray - BarycentricPoint(sphere, single)).norm(), 1e-5f) << "ray " << i;
      EXPECT_LE(on_ray.norm(), 1.f + 1e-5f);
      EXPECT_GE(on_ray.norm(), std::cos(std::numbers::pi_v<float> / 32) - 1e-5f);
      EXPECT_NEAR(single.geometric_normal.norm(), 1.f, kTol);
      EXPECT_GT(single.geometric_normal.dot(on_ray), 0.9f) << "normal not outward, ray " << i;
      const bool starts_inside = ray.origin.norm() < 0.99f;
      if (ray.origin.norm() < 0.99f || ray.origin.norm() > 1.01f) {
        EXPECT_EQ(single.geometric_normal.dot(ray.direction) > 0.f, starts_inside) << "ray " << i;
      }
      num_back += single.geometric_normal.dot(ray.direction) > 0.f ? 1 : 0;
    }
    // The sample exercises hits, misses and back-side hits.
    EXPECT_GT(num_hits, kNumRays / 10);
    EXPECT_LT(num_hits, kNumRays * 9 / 10);
    EXPECT_GT(num_back, 50);
    EXPECT_EQ(num_occluded, num_hits);
  }
}

TEST(RaySceneTest, RobustAndHighQualityBuildsGiveTheSameHits) {
  const Mesh sphere = testing::MakeUvSphere(16, 32, Eigen::Vector3d::Zero(), 1.0);
  auto plain = MustCreate({&sphere});
  auto robust = MustCreate(
      {&sphere}, SceneOptions{.build_quality = SceneOptions::BuildQuality::kHigh, .robust = true});
  ASSERT_NE(plain, nullptr);
  ASSERT_NE(robust, nullptr);
  for (int i = 0; i < 64; ++i) {
    const float angle = 0.1f * i;
    // Heights within (-0.9, 0.9): clear of the poles, where a tangent ray may touch a vertex
    // and only the robust build is required to report it.
    const Ray ray = MakeRay({3.f * std::cos(angle), 3.f * std::sin(angle), 0.028f * i - 0.89f},
                            {-std::cos(angle), -std::sin(angle), 0.f});
    const Hit a = plain->Intersect(ray), b = robust->Intersect(ray);
    ASSERT_EQ(a.hit, b.hit) << "ray " << i;
    EXPECT_NEAR(a.t, b.t, 1e-5f) << "ray " << i;
  }
}

TEST(RaySceneTest, CreateRejectsBadInput) {
  Mesh bad_index = UnitSquare(0.0);
  bad_index.triangles[1] = Eigen::Vector3i(0, 2, 4);
  const Mesh good = UnitSquare(0.0);
  absl::StatusOr<std::unique_ptr<RayScene>> scene = RayScene::Create({&good, &bad_index});
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(scene.status().message(), HasSubstr("mesh 1: triangle 1 has vertex index 4"));

  Mesh negative = UnitSquare(0.0);
  negative.triangles[0][2] = -1;
  EXPECT_EQ(RayScene::Create({&negative}).status().code(), absl::StatusCode::kInvalidArgument);

  Mesh not_finite = UnitSquare(0.0);
  not_finite.positions[2].y() = std::numeric_limits<double>::quiet_NaN();
  scene = RayScene::Create({&not_finite});
  ASSERT_FALSE(scene.ok());
  EXPECT_THAT(scene.status().message(), HasSubstr("vertex 2"));

  Mesh too_big = UnitSquare(0.0);
  too_big.positions[0].x() = 1e300;  // finite in double, not in float
  EXPECT_EQ(RayScene::Create({&too_big}).status().code(), absl::StatusCode::kInvalidArgument);

  EXPECT_EQ(RayScene::Create({}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RayScene::Create({nullptr}).status().code(), absl::StatusCode::kInvalidArgument);
  const Mesh empty;
  EXPECT_EQ(RayScene::Create({&empty}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(RaySceneTest, EmptyMeshKeepsItsIdButIsNeverHit) {
  const Mesh empty;
  const Mesh square = UnitSquare(0.0);
  auto scene = MustCreate({&empty, &square});
  ASSERT_NE(scene, nullptr);
  const Hit hit = scene->Intersect(MakeRay({0.5f, 0.5f, 1.f}, {0.f, 0.f, -1.f}));
  ASSERT_TRUE(hit.hit);
  EXPECT_EQ(hit.mesh_id, 1);
}

TEST(OffsetRayTest, MovesTheOriginToTheSideTheRayLeavesTo) {
  const Eigen::Vector3f p(1.f, 2.f, 3.f), n(0.f, 0.f, 2.f);  // normal need not be unit
  const Ray out = OffsetRay(p, n, {1.f, 0.f, 1.f}, 5.f, 1e-3f);
  EXPECT_TRUE(out.origin.isApprox(Eigen::Vector3f(1.f, 2.f, 3.001f)));
  EXPECT_EQ(out.t_near, 0.f);
  EXPECT_EQ(out.t_far, 5.f);
  const Ray in = OffsetRay(p, n, {1.f, 0.f, -1.f}, 5.f, 1e-3f);
  EXPECT_TRUE(in.origin.isApprox(Eigen::Vector3f(1.f, 2.f, 2.999f)));

  // The segment ray ends epsilon (metres) before its target.
  const Ray segment = SegmentRay(p, n, {1.f, 2.f, 5.f}, 1e-3f);
  const Eigen::Vector3f end = segment.origin + segment.t_far * segment.direction;
  EXPECT_NEAR((Eigen::Vector3f(1.f, 2.f, 5.f) - end).norm(), 1e-3f, 1e-6f);
  EXPECT_GT(segment.t_far, segment.t_near);
}

// Every field Embree reads is written, whatever the struct held before.
TEST(ToEmbreeRayTest, WritesTheRayAndMarksNoHit) {
  const Ray ray{{1.f, -2.f, 3.5f}, {0.f, 0.25f, -4.f}, 0.125f, 7.f};
  RTCRayHit out;
  std::memset(&out, 0xAB, sizeof(out));
  ToEmbreeRayHit(ray, &out);
  EXPECT_EQ(out.ray.org_x, 1.f);
  EXPECT_EQ(out.ray.org_y, -2.f);
  EXPECT_EQ(out.ray.org_z, 3.5f);
  EXPECT_EQ(out.ray.dir_x, 0.f);
  EXPECT_EQ(out.ray.dir_y, 0.25f);
  EXPECT_EQ(out.ray.dir_z, -4.f);
  EXPECT_EQ(out.ray.tnear, 0.125f);
  EXPECT_EQ(out.ray.tfar, 7.f);
  EXPECT_EQ(out.ray.time, 0.f);
  EXPECT_EQ(out.ray.mask, 0xFFFFFFFFu);
  EXPECT_EQ(out.ray.id, 0u);
  EXPECT_EQ(out.ray.flags, 0u);
  EXPECT_EQ(out.hit.geomID, RTC_INVALID_GEOMETRY_ID);
  EXPECT_EQ(out.hit.primID, RTC_INVALID_GEOMETRY_ID);
  EXPECT_EQ(out.hit.instID[0], RTC_INVALID_GEOMETRY_ID);

  RTCRay occlusion;
  std::memset(&occlusion, 0xAB, sizeof(occlusion));
  ToEmbreeRay(Ray{}, &occlusion);
  EXPECT_EQ(occlusion.dir_z, 1.f);
  EXPECT_EQ(occlusion.tnear, 0.f);
  EXPECT_EQ(occlusion.tfar, std::numeric_limits<float>::infinity());
  EXPECT_EQ(occlusion.mask, 0xFFFFFFFFu);
}

}  // namespace
}  // namespace svbrdf::common
