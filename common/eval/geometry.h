// Geometry helpers of the evaluator: a similarity transform and its least-squares estimate
// (Umeyama 1991, with scale), area-uniform surface sampling, barycentric interpolation of vertex
// attributes, and a closest-point-on-mesh query.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "common/camera/camera.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {

// x_b = scale * rotation * x_a + translation (b_from_a).
struct Similarity3d {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // proper rotation, det = +1
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  // Maps positions (x -> s R x + t) and normals (n -> R n; a similarity keeps angles, so the
  // rotation alone maps unit normals to unit normals). Properties and faces are unchanged.
  Mesh Apply(const Mesh& mesh) const;
  // The pose of the same physical camera after the world is mapped by *this: the centre moves to
  // (*this) * centre and the axes rotate with R. The camera frame keeps its orientation; its unit
  // of length becomes `scale` of the new world's, which a pinhole projection does not see.
  Rigid3d Apply(const Rigid3d& cam_from_world) const;
};

// Least-squares similarity dst_from_src minimising sum_i |dst_i - (s R src_i + t)|^2 (Umeyama,
// "Least-squares estimation of transformation parameters between two point patterns", PAMI
// 1991). Needs >= 3 point pairs that are not collinear; fails saying so otherwise.
absl::StatusOr<Similarity3d> EstimateSimilarity(const std::vector<Eigen::Vector3d>& src,
                                                const std::vector<Eigen::Vector3d>& dst);

// A point on a mesh triangle: p = b0 v0 + b1 v1 + b2 v2 for the triangle's corners.
struct SurfaceSample {
  int triangle = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d(1, 0, 0);
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // world frame, metres
};

// `count` points drawn uniformly by area (triangle by area, then uniform barycentrics by the
// square-root mapping), from a fixed seed: the same inputs give the same points. Zero-area meshes
// give no samples.
std::vector<SurfaceSample> SampleSurfaceUniform(const Mesh& mesh, int count, uint64_t seed);

// Barycentric interpolation of per-vertex normals (unit result; the face normal if the
// interpolated one vanishes) and of one per-vertex float attribute.
Eigen::Vector3d InterpolateNormal(const Mesh& mesh, const std::vector<Eigen::Vector3d>& normals,
                                  const SurfaceSample& at);
double InterpolateValue(const Mesh& mesh, const std::vector<float>& values,
                        const SurfaceSample& at);

// Closest point to p on triangle (a, b, c), exact (Ericson, "Real-Time Collision Detection",
// 5.1.5); writes the barycentrics of the result.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric);

struct ClosestPointOptions {
  // Triangles examined first: those with the k nearest centroids (nanoflann KD-tree).
  int candidates = 16;
  // Upper bound on k when the first answer cannot be certified (see MeshClosestPoint).
  int max_candidates = 256;
};

// Closest point on a triangle mesh to query points. A KD-tree over triangle centroids gives the
// k nearest centroids; the exact point-triangle distance over those candidates gives the answer.
//
// Approximation and its certificate: every point of a triangle lies within r_max of its centroid,
// where r_max is the largest centroid-to-corner distance over the mesh. If the k-th nearest
// centroid is farther than best + r_max, no unexamined triangle can be closer and the answer is
// exact. Otherwise k doubles (up to max_candidates) and the search repeats; queries that still
// cannot be certified keep the best candidate found, which may be slightly too far (the error is
// bounded by nothing simple; it arises only on meshes with a few very large triangles next to
// many small ones, or for queries far from the surface), and are counted in `uncertified`.
class MeshClosestPoint {
 public:
  struct Result {
    SurfaceSample sample;  // closest point, its triangle and barycentrics
    double distance = 0;   // metres
    bool certified = true;
  };

  // Fails on a mesh without triangles. Keeps its own copy of the mesh's positions and faces.
  static absl::StatusOr<std::unique_ptr<MeshClosestPoint>> Create(
      const Mesh& mesh, const ClosestPointOptions& options = {});
  ~MeshClosestPoint();

  // Thread-safe (the tree is read-only after Create).
  Result Query(const Eigen::Vector3d& point) const;

 private:
  struct Index;
  MeshClosestPoint() = default;
  std::unique_ptr<Index> index_;
  ClosestPointOptions options_;
};

}  // namespace svbrdf::common
