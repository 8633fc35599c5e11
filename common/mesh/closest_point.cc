#include "common/mesh/closest_point.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {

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
