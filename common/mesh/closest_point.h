// Points on a triangle mesh's surface (SurfaceSample), barycentric interpolation of per-vertex
// attributes at them, and the closest point of a mesh to a query point: exact on one triangle,
// and over a whole mesh through a KD-tree over the triangle centroids with a certificate.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {

// A point on a mesh triangle: p = b0 v0 + b1 v1 + b2 v2 for the triangle's corners.
struct SurfaceSample {
  int triangle = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d(1, 0, 0);
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // world frame, metres
};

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
// many small ones, or for queries far from the surface), and come back with certified = false.
class MeshClosestPoint {
 public:
  struct Result {
    SurfaceSample sample;  // closest point, its triangle and barycentrics
    double distance = 0;   // metres
    bool certified = true;
  };

  // Fails (InvalidArgument) on a mesh without triangles and unless 1 <= candidates <=
  // max_candidates. Keeps its own copy of the mesh's positions and faces.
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
