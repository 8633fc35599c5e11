#include "common/eval/geometry.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {

Mesh Similarity3d::Apply(const Mesh& mesh) const {
  Mesh out = mesh;
  for (Eigen::Vector3d& p : out.positions) p = (*this) * p;
  for (Eigen::Vector3d& n : out.normals) n = (rotation * n).normalized();
  return out;
}

Rigid3d Similarity3d::Apply(const Rigid3d& cam_from_world) const {
  // world_from_cam: x_world = R_wc x_cam + c. New world: x' = s R x + t, so the new
  // world_from_cam rotation is R R_wc and its centre is s R c + t (camera units scale by s).
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  Rigid3d new_world_from_cam;
  new_world_from_cam.rotation =
      Eigen::Quaterniond(rotation * world_from_cam.rotation.toRotationMatrix()).normalized();
  new_world_from_cam.translation = (*this) * world_from_cam.translation;
  return new_world_from_cam.Inverse();
}

absl::StatusOr<Similarity3d> EstimateSimilarity(const std::vector<Eigen::Vector3d>& src,
                                                const std::vector<Eigen::Vector3d>& dst) {
  if (src.size() != dst.size()) {
    return absl::InvalidArgumentError(absl::StrCat("similarity estimate needs as many source as ",
                                                   "target points, got ", src.size(), " and ",
                                                   dst.size()));
  }
  const int n = static_cast<int>(src.size());
  if (n < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("similarity estimate needs >= 3 point pairs, got ", n));
  }
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (int i = 0; i < n; ++i) {
    a.col(i) = src[i];
    b.col(i) = dst[i];
  }
  // Degeneracy: the source (and target) points must span at least a line with spread; Umeyama's
  // rotation is undetermined about the line for collinear points.
  const Eigen::Vector3d mean_a = a.rowwise().mean();
  const Eigen::Vector3d mean_b = b.rowwise().mean();
  const Eigen::Matrix3Xd ca = a.colwise() - mean_a;
  const Eigen::Matrix3Xd cb = b.colwise() - mean_b;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd_a(ca * ca.transpose());
  Eigen::JacobiSVD<Eigen::Matrix3d> svd_b(cb * cb.transpose());
  const Eigen::Vector3d sa = svd_a.singularValues();
  const Eigen::Vector3d sb = svd_b.singularValues();
  if (!(sa[0] > 0) || !(sb[0] > 0) || sa[1] <= 1e-12 * sa[0] || sb[1] <= 1e-12 * sb[0]) {
    return absl::InvalidArgumentError(
        "camera centres are (nearly) collinear or coincident, so no similarity between the two "
        "reconstructions is determined; use a capture whose photos are not all on one line");
  }
  const Eigen::Matrix4d m = Eigen::umeyama(a, b, /*with_scaling=*/true);
  Similarity3d sim;
  const Eigen::Matrix3d sr = m.topLeftCorner<3, 3>();
  sim.scale = std::cbrt(sr.determinant());
  sim.rotation = sr / sim.scale;
  sim.translation = m.topRightCorner<3, 1>();
  return sim;
}

std::vector<SurfaceSample> SampleSurfaceUniform(const Mesh& mesh, int count, uint64_t seed) {
  std::vector<double> cdf(mesh.NumTriangles() + 1, 0.0);
  for (size_t f = 0; f < mesh.NumTriangles(); ++f) {
    cdf[f + 1] = cdf[f] + 0.5 * FaceNormalScaled(mesh, static_cast<int>(f)).norm();
  }
  std::vector<SurfaceSample> samples;
  if (count <= 0 || mesh.NumTriangles() == 0 || !(cdf.back() > 0)) return samples;
  samples.reserve(count);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int i = 0; i < count; ++i) {
    const double u = uniform(rng) * cdf.back();
    const auto it = std::upper_bound(cdf.begin() + 1, cdf.end(), u);
    const int f =
        static_cast<int>(std::min<ptrdiff_t>(it - cdf.begin() - 1, mesh.NumTriangles() - 1));
    // sqrt mapping (Turk 1990): uniform over the triangle.
    const double r1 = std::sqrt(uniform(rng));
    const double r2 = uniform(rng);
    SurfaceSample s;
    s.triangle = f;
    s.barycentric = Eigen::Vector3d(1 - r1, r1 * (1 - r2), r1 * r2);
    const Eigen::Vector3i& t = mesh.triangles[f];
    s.point = s.barycentric[0] * mesh.positions[t[0]] + s.barycentric[1] * mesh.positions[t[1]] +
              s.barycentric[2] * mesh.positions[t[2]];
    samples.push_back(s);
  }
  return samples;
}

}  // namespace svbrdf::common
