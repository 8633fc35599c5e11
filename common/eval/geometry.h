// Geometry helpers of the evaluator: a similarity transform and its least-squares estimate
// (Umeyama 1991, with scale) and area-uniform surface sampling. Interpolation at surface samples
// and closest-point queries are in common/mesh/closest_point.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "common/camera/camera.h"
#include "common/mesh/closest_point.h"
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

// `count` points drawn uniformly by area (triangle by area, then uniform barycentrics by the
// square-root mapping), from a fixed seed: the same inputs give the same points. Zero-area meshes
// give no samples.
std::vector<SurfaceSample> SampleSurfaceUniform(const Mesh& mesh, int count, uint64_t seed);

}  // namespace svbrdf::common
