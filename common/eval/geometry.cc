#include "common/eval/geometry.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>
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

Eigen::Vector3d InterpolateNormal(const Mesh& mesh, const std::vector<Eigen::Vector3d>& normals,
                                  const SurfaceSample& at) {
  const Eigen::Vector3i& t = mesh.triangles[at.triangle];
  const Eigen::Vector3d n = at.barycentric[0] * normals[t[0]] + at.barycentric[1] * normals[t[1]] +
                            at.barycentric[2] * normals[t[2]];
  const double len = n.norm();
  if (len > 1e-12) return n / len;
  const Eigen::Vector3d face = FaceNormalScaled(mesh, at.triangle);
  return face.norm() > 0 ? Eigen::Vector3d(face.normalized()) : Eigen::Vector3d::UnitZ();
}

double InterpolateValue(const Mesh& mesh, const std::vector<float>& values,
                        const SurfaceSample& at) {
  const Eigen::Vector3i& t = mesh.triangles[at.triangle];
  return at.barycentric[0] * values[t[0]] + at.barycentric[1] * values[t[1]] +
         at.barycentric[2] * values[t[2]];
}

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *barycentric = {1, 0, 0};
    return a;
  }
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *barycentric = {0, 1, 0};
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    *barycentric = {1 - v, v, 0};
    return a + v * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *barycentric = {0, 0, 1};
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    *barycentric = {1 - w, 0, w};
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *barycentric = {0, 1 - w, w};
    return b + w * (c - b);
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) {  // degenerate (zero-area) triangle: nearest corner
    const double da = ap.squaredNorm(), db = bp.squaredNorm(), dc = cp.squaredNorm();
    if (da <= db && da <= dc) {
      *barycentric = {1, 0, 0};
      return a;
    }
    if (db <= dc) {
      *barycentric = {0, 1, 0};
      return b;
    }
    *barycentric = {0, 0, 1};
    return c;
  }
  const double v = vb / denom, w = vc / denom;
  *barycentric = {1 - v - w, v, w};
  return a + ab * v + ac * w;
}

// ------------------------------------------------------------------------------------------------
// MeshClosestPoint

namespace {

// nanoflann dataset adaptor over the triangle centroids.
struct CentroidCloud {
  std::vector<Eigen::Vector3d> points;
  size_t kdtree_get_point_count() const { return points.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return points[i][dim]; }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox&) const {
    return false;
  }
};

using CentroidTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CentroidCloud>,
                                        CentroidCloud, 3, uint32_t>;

}  // namespace

struct MeshClosestPoint::Index {
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3i> triangles;
  CentroidCloud cloud;
  double max_radius = 0;  // largest centroid-to-corner distance (metres)
  std::unique_ptr<CentroidTree> tree;
};

MeshClosestPoint::~MeshClosestPoint() = default;

absl::StatusOr<std::unique_ptr<MeshClosestPoint>> MeshClosestPoint::Create(
    const Mesh& mesh, const ClosestPointOptions& options) {
  if (mesh.NumTriangles() == 0) {
    return absl::InvalidArgumentError("closest-point query needs a mesh with triangles, got none");
  }
  if (options.candidates < 1 || options.max_candidates < options.candidates) {
    return absl::InvalidArgumentError(
        absl::StrCat("ClosestPointOptions: need 1 <= candidates <= max_candidates, got ",
                     options.candidates, " and ", options.max_candidates));
  }
  std::unique_ptr<MeshClosestPoint> query(new MeshClosestPoint());
  query->options_ = options;
  auto index = std::make_unique<Index>();
  index->positions = mesh.positions;
  index->triangles = mesh.triangles;
  index->cloud.points.reserve(mesh.NumTriangles());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d c =
        (mesh.positions[t[0]] + mesh.positions[t[1]] + mesh.positions[t[2]]) / 3.0;
    for (int k = 0; k < 3; ++k) {
      index->max_radius = std::max(index->max_radius, (mesh.positions[t[k]] - c).norm());
    }
    index->cloud.points.push_back(c);
  }
  index->tree = std::make_unique<CentroidTree>(3, index->cloud,
                                               nanoflann::KDTreeSingleIndexAdaptorParams(10));
  query->index_ = std::move(index);
  return query;
}

MeshClosestPoint::Result MeshClosestPoint::Query(const Eigen::Vector3d& point) const {
  const Index& ix = *index_;
  const size_t num_triangles = ix.triangles.size();
  Result best;
  best.distance = std::numeric_limits<double>::infinity();
  std::vector<uint32_t> ids;
  std::vector<double> dist_sq;
  size_t k = std::min<size_t>(options_.candidates, num_triangles);
  while (true) {
    ids.resize(k);
    dist_sq.resize(k);
    const size_t found = ix.tree->knnSearch(point.data(), k, ids.data(), dist_sq.data());
    // Re-examines the first neighbours after a doubling: ties in centroid distance may reorder
    // them, and the work at most doubles.
    for (size_t i = 0; i < found; ++i) {
      const Eigen::Vector3i& t = ix.triangles[ids[i]];
      Eigen::Vector3d bary;
      const Eigen::Vector3d q = ClosestPointOnTriangle(
          point, ix.positions[t[0]], ix.positions[t[1]], ix.positions[t[2]], &bary);
      const double d = (q - point).norm();
      if (d < best.distance) {
        best.distance = d;
        best.sample.triangle = static_cast<int>(ids[i]);
        best.sample.barycentric = bary;
        best.sample.point = q;
      }
    }
    // Certified when every triangle was examined or the next centroid is too far to matter.
    if (found >= num_triangles) break;
    const double kth = std::sqrt(dist_sq[found - 1]);
    if (kth - ix.max_radius >= best.distance) break;
    if (k >= static_cast<size_t>(options_.max_candidates)) {
      best.certified = false;
      break;
    }
    k = std::min({2 * k, static_cast<size_t>(options_.max_candidates), num_triangles});
  }
  return best;
}

}  // namespace svbrdf::common
