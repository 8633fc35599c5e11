#include "worker/export/atlas.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <unordered_map>
#include <utility>

#include "absl/strings/str_cat.h"

namespace svbrdf::worker {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// The six chart axes and, for each, an in-plane basis (e1, e2) with e1 x e2 = axis, so that a
// triangle facing the axis keeps its counter-clockwise winding when projected to (p.e1, p.e2).
struct AxisFrame {
  Vector3d axis, e1, e2;
};
const std::array<AxisFrame, 6>& Axes() {
  static const std::array<AxisFrame, 6> axes = [] {
    std::array<AxisFrame, 6> a;
    const Vector3d x = Vector3d::UnitX(), y = Vector3d::UnitY(), z = Vector3d::UnitZ();
    a[0] = {x, y, z};
    a[1] = {-x, z, y};
    a[2] = {y, z, x};
    a[3] = {-y, x, z};
    a[4] = {z, x, y};
    a[5] = {-z, y, x};
    return a;
  }();
  return axes;
}

double Cross2(const Vector2d& a, const Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Per chart, a uniform grid over its projected triangles for the overlap test.
class ChartGrid {
 public:
  explicit ChartGrid(double cell_m) : inv_cell_(1.0 / cell_m) {}
  // Whether `tri` overlaps any triangle already added; `tris` holds the projected triangles.
  bool Overlaps(const std::array<Vector2d, 3>& tri,
                const std::vector<std::array<Vector2d, 3>>& tris, double eps) const {
    int x0, y0, x1, y1;
    Cells(tri, &x0, &y0, &x1, &y1);
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const auto it = cells_.find(Key(x, y));
        if (it == cells_.end()) continue;
        for (const int other : it->second) {
          if (UvTrianglesOverlap(tri.data(), tris[other].data(), eps)) return true;
        }
      }
    }
    return false;
  }
  void Add(const std::array<Vector2d, 3>& tri, int id) {
    int x0, y0, x1, y1;
    Cells(tri, &x0, &y0, &x1, &y1);
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) cells_[Key(x, y)].push_back(id);
    }
  }

 private:
  static int64_t Key(int x, int y) {
    return (static_cast<int64_t>(x) << 32) ^ static_cast<int64_t>(static_cast<uint32_t>(y));
  }
  void Cells(const std::array<Vector2d, 3>& tri, int* x0, int* y0, int* x1, int* y1) const {
    Vector2d lo = tri[0].cwiseMin(tri[1]).cwiseMin(tri[2]);
    Vector2d hi = tri[0].cwiseMax(tri[1]).cwiseMax(tri[2]);
    // Clamp so that a huge triangle does not walk billions of cells (it then shares the edge
    // cells with everything, which only costs time).
    auto cell = [&](double v) {
      return static_cast<int>(std::clamp(std::floor(v * inv_cell_), -1e9, 1e9));
    };
    *x0 = cell(lo.x());
    *y0 = cell(lo.y());
    *x1 = std::min(cell(hi.x()), *x0 + 256);
    *y1 = std::min(cell(hi.y()), *y0 + 256);
  }
  double inv_cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

struct Chart {
  int axis = 0;  // into Axes(), or -1 for a degenerate triangle's own chart
  std::vector<int> triangles;
  std::vector<std::array<Vector2d, 3>> coords;  // per triangle, chart coordinates (m, y up)
  Vector2d lo, hi;                              // bounding box of coords
};

// Shelf packing of w x h rectangles (texels) into a size x size square. Returns false when they
// do not fit; else writes each rectangle's top-left corner.
bool PackShelves(const std::vector<int>& order, const std::vector<Eigen::Vector2i>& sizes, int size,
                 std::vector<Eigen::Vector2i>* corners) {
  corners->assign(sizes.size(), Eigen::Vector2i::Zero());
  int x = 0, y = 0, shelf_h = 0;
  for (const int c : order) {
    const int w = sizes[c].x(), h = sizes[c].y();
    if (w > size || h > size) return false;
    if (x + w > size) {
      y += shelf_h;
      x = 0;
      shelf_h = 0;
    }
    if (y + h > size) return false;
    (*corners)[c] = Eigen::Vector2i(x, y);
    x += w;
    shelf_h = std::max(shelf_h, h);
  }
  return true;
}

// Per triangle: unit normal, whether it is too small to have one, and the closest chart axis.
struct FaceLabels {
  std::vector<Vector3d> normal;
  std::vector<bool> degenerate;
  std::vector<int> label;  // into Axes()
};

// Face normals and, for each triangle, the axis its normal is closest to.
FaceLabels LabelFaces(const common::Mesh& mesh, double degenerate_area) {
  const int num_tris = static_cast<int>(mesh.NumTriangles());
  const auto& axes = Axes();
  FaceLabels faces;
  faces.normal.resize(num_tris);
  faces.degenerate.resize(num_tris);
  faces.label.assign(num_tris, 0);
  for (int t = 0; t < num_tris; ++t) {
    const Vector3d n2 = common::FaceNormalScaled(mesh, t);
    faces.degenerate[t] = 0.5 * n2.norm() < degenerate_area;
    faces.normal[t] = faces.degenerate[t] ? Vector3d::UnitZ() : n2.normalized();
    double best = -2;
    for (int a = 0; a < 6; ++a) {
      const double d = faces.normal[t].dot(axes[a].axis);
      if (d > best) {
        best = d;
        faces.label[t] = a;
      }
    }
  }
  return faces;
}

// Edge adjacency of the non-degenerate triangles (any number of triangles per edge).
std::vector<std::vector<int>> TriangleNeighbours(const common::Mesh& mesh,
                                                 const std::vector<bool>& degenerate) {
  const int num_tris = static_cast<int>(mesh.NumTriangles());
  std::map<std::pair<int, int>, std::vector<int>> edge_tris;
  for (int t = 0; t < num_tris; ++t) {
    if (degenerate[t]) continue;
    for (int e = 0; e < 3; ++e) {
      int a = mesh.triangles[t][e], b = mesh.triangles[t][(e + 1) % 3];
      if (a > b) std::swap(a, b);
      edge_tris[{a, b}].push_back(t);
    }
  }
  std::vector<std::vector<int>> neighbours(num_tris);
  for (const auto& [edge, tris] : edge_tris) {
    for (const int t : tris) {
      for (const int u : tris) {
        if (u != t) neighbours[t].push_back(u);
      }
    }
  }
  return neighbours;
}

// Label smoothing: follow the majority of the neighbours while the axis stays within 72 deg.
void SmoothLabels(int passes, const std::vector<std::vector<int>>& neighbours, FaceLabels* faces) {
  const auto& axes = Axes();
  const int num_tris = static_cast<int>(faces->label.size());
  std::vector<int>& label = faces->label;
  const double kMinCos = std::cos(72.0 * std::numbers::pi / 180.0);
  for (int pass = 0; pass < passes; ++pass) {
    std::vector<int> next = label;
    bool changed = false;
    for (int t = 0; t < num_tris; ++t) {
      if (faces->degenerate[t]) continue;
      std::array<int, 6> votes{};
      for (const int u : neighbours[t]) ++votes[label[u]];
      const int best =
          static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
      if (best != label[t] && votes[best] >= 2 && votes[best] > votes[label[t]] &&
          faces->normal[t].dot(axes[best].axis) > kMinCos) {
        next[t] = best;
        changed = true;
      }
    }
    label.swap(next);
    if (!changed) break;
  }
}

// Triangle t's corners in the plane of axis `axis` (metres).
std::array<Vector2d, 3> ProjectTriangle(const common::Mesh& mesh, int t, int axis) {
  const auto& axes = Axes();
  std::array<Vector2d, 3> c;
  for (int k = 0; k < 3; ++k) {
    const Vector3d& p = mesh.positions[mesh.triangles[t][k]];
    c[k] = Vector2d(p.dot(axes[axis].e1), p.dot(axes[axis].e2));
  }
  return c;
}

// Grow charts over shared edges within a label, refusing triangles that would overlap.
std::vector<Chart> GrowCharts(const common::Mesh& mesh, const FaceLabels& faces,
                              const std::vector<std::vector<int>>& neighbours, double mean_edge,
                              double overlap_eps) {
  const int num_tris = static_cast<int>(mesh.NumTriangles());
  std::vector<Chart> charts;
  std::vector<int> chart_of(num_tris, -1);
  for (int seed = 0; seed < num_tris; ++seed) {
    if (chart_of[seed] >= 0) continue;
    Chart chart;
    const int id = static_cast<int>(charts.size());
    if (faces.degenerate[seed]) {
      chart.axis = -1;
      chart.triangles = {seed};
      chart.coords = {{Vector2d(0, 0), Vector2d(mean_edge, 0), Vector2d(0, mean_edge)}};
      chart_of[seed] = id;
      charts.push_back(std::move(chart));
      continue;
    }
    chart.axis = faces.label[seed];
    ChartGrid grid(mean_edge * 2);
    std::vector<int> queue = {seed};
    chart_of[seed] = id;
    for (size_t q = 0; q < queue.size(); ++q) {
      const int t = queue[q];
      std::array<Vector2d, 3> c = ProjectTriangle(mesh, t, chart.axis);
      if (q > 0 && grid.Overlaps(c, chart.coords, overlap_eps)) {
        chart_of[t] = -1;  // a later seed
        continue;
      }
      grid.Add(c, static_cast<int>(chart.coords.size()));
      chart.triangles.push_back(t);
      chart.coords.push_back(c);
      for (const int u : neighbours[t]) {
        if (chart_of[u] < 0 && !faces.degenerate[u] && faces.label[u] == chart.axis) {
          chart_of[u] = id;
          queue.push_back(u);
        }
      }
    }
    charts.push_back(std::move(chart));
  }
  return charts;
}

// The bounding box of a chart's coordinates.
void ChartBounds(const Chart& chart, Vector2d* lo, Vector2d* hi) {
  *lo = Vector2d::Constant(1e300);
  *hi = Vector2d::Constant(-1e300);
  for (const auto& c : chart.coords) {
    for (const Vector2d& p : c) {
      *lo = lo->cwiseMin(p);
      *hi = hi->cwiseMax(p);
    }
  }
}

// Bounding boxes; turn tall charts on their side (a rotation, so the winding is kept).
void BoundAndTurnCharts(std::vector<Chart>* charts) {
  for (Chart& chart : *charts) {
    ChartBounds(chart, &chart.lo, &chart.hi);
    if (chart.hi.y() - chart.lo.y() > chart.hi.x() - chart.lo.x()) {
      for (auto& c : chart.coords) {
        for (Vector2d& p : c) p = Vector2d(-p.y(), p.x());
      }
      ChartBounds(chart, &chart.lo, &chart.hi);
    }
  }
}

// Pack: bisection on texels per metre. Returns the scale and writes each chart's corner (texels).
absl::StatusOr<double> PackCharts(const AtlasOptions& options, const std::vector<Chart>& charts,
                                  std::vector<Eigen::Vector2i>* corners) {
  const int num_charts = static_cast<int>(charts.size());
  const int n = options.size_px, g = options.gutter_px;
  std::vector<int> order(num_charts);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return charts[a].hi.y() - charts[a].lo.y() > charts[b].hi.y() - charts[b].lo.y();
  });
  std::vector<Eigen::Vector2i> sizes(num_charts);
  auto fits = [&](double scale) {
    for (int c = 0; c < num_charts; ++c) {
      const Vector2d ext = (charts[c].hi - charts[c].lo) * scale;
      sizes[c] = Eigen::Vector2i(static_cast<int>(std::ceil(ext.x())) + 1 + 2 * g,
                                 static_cast<int>(std::ceil(ext.y())) + 1 + 2 * g);
    }
    return PackShelves(order, sizes, n, corners);
  };
  if (!fits(0.0)) {
    return absl::ResourceExhaustedError(
        absl::StrCat("atlas: ", num_charts, " charts do not fit a ", n, " px atlas with a ", g,
                     " px gutter; raise size_px or lower gutter_px"));
  }
  double max_extent = 0;
  for (const Chart& c : charts) max_extent = std::max(max_extent, (c.hi - c.lo).maxCoeff());
  double lo_scale = 0, hi_scale = n / std::max(max_extent, 1e-30);
  for (int it = 0; it < 50; ++it) {
    const double mid = 0.5 * (lo_scale + hi_scale);
    (fits(mid) ? lo_scale : hi_scale) = mid;
  }
  fits(lo_scale);
  return lo_scale;
}

// The packed charts as an atlas mesh: vertices shared within a chart, UVs in [0, 1].
AtlasMesh AssembleAtlas(const AtlasOptions& options, const common::Mesh& mesh,
                        const std::vector<Chart>& charts,
                        const std::vector<Eigen::Vector2i>& corners, double lo_scale) {
  const int num_tris = static_cast<int>(mesh.NumTriangles());
  const int num_charts = static_cast<int>(charts.size());
  const int n = options.size_px, g = options.gutter_px;
  AtlasMesh atlas;
  atlas.size_px = n;
  atlas.num_charts = num_charts;
  atlas.texels_per_m = lo_scale;
  atlas.triangles.assign(num_tris, Eigen::Vector3i::Zero());
  atlas.triangle_chart.assign(num_tris, 0);
  for (int c = 0; c < num_charts; ++c) {
    const Chart& chart = charts[c];
    std::unordered_map<int, int> local;  // source vertex -> atlas vertex, within this chart
    for (size_t i = 0; i < chart.triangles.size(); ++i) {
      const int t = chart.triangles[i];
      atlas.triangle_chart[t] = c;
      for (int k = 0; k < 3; ++k) {
        const int src = mesh.triangles[t][k];
        // Degenerate triangles' corners are never shared: their UVs are made up.
        const auto it = chart.axis >= 0 ? local.find(src) : local.end();
        if (it != local.end()) {
          atlas.triangles[t][k] = it->second;
          continue;
        }
        const Vector2d& p = chart.coords[i][k];
        const double x = corners[c].x() + g + 0.5 + (p.x() - chart.lo.x()) * lo_scale;
        const double y = corners[c].y() + g + 0.5 + (chart.hi.y() - p.y()) * lo_scale;
        const int id = static_cast<int>(atlas.uv.size());
        atlas.uv.emplace_back(x / n, y / n);
        atlas.source_vertex.push_back(src);
        atlas.triangles[t][k] = id;
        if (chart.axis >= 0) local.emplace(src, id);
      }
    }
  }
  return atlas;
}

}  // namespace

absl::Status AtlasOptions::Check() const {
  if (size_px < 16 || size_px > 16384) {
    return absl::InvalidArgumentError(
        absl::StrCat("atlas.size_px must be in [16, 16384], got ", size_px));
  }
  if (gutter_px < 1 || gutter_px > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("atlas.gutter_px must be in [1, 64], got ", gutter_px));
  }
  if (smoothing_passes < 0 || smoothing_passes > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("atlas.smoothing_passes must be in [0, 100], got ", smoothing_passes));
  }
  return absl::OkStatus();
}

bool UvTrianglesOverlap(const Vector2d a[3], const Vector2d b[3], double eps) {
  // Separating axis test over the six edge normals: the interiors overlap iff the projections
  // overlap by more than eps on every axis.
  for (const Vector2d* tri : {a, b}) {
    for (int e = 0; e < 3; ++e) {
      const Vector2d edge = tri[(e + 1) % 3] - tri[e];
      const double len = edge.norm();
      if (len <= 0) continue;
      const Vector2d n(-edge.y() / len, edge.x() / len);
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (int k = 0; k < 3; ++k) {
        const double pa = n.dot(a[k]), pb = n.dot(b[k]);
        amin = std::min(amin, pa);
        amax = std::max(amax, pa);
        bmin = std::min(bmin, pb);
        bmax = std::max(bmax, pb);
      }
      if (std::min(amax, bmax) - std::max(amin, bmin) <= eps) return false;
    }
  }
  return true;
}

double UvSignedArea(const AtlasMesh& atlas, int t) {
  const Eigen::Vector3i& tri = atlas.triangles[t];
  const Vector2d& a = atlas.uv[tri[0]];
  // v grows downward: counter-clockwise on screen is clockwise in the (u, v) algebra.
  return -0.5 * Cross2(atlas.uv[tri[1]] - a, atlas.uv[tri[2]] - a);
}

absl::StatusOr<AtlasMesh> BuildAtlas(const AtlasOptions& options, const common::Mesh& mesh) {
  if (absl::Status s = options.Check(); !s.ok()) return s;
  if (absl::Status s = mesh.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("atlas: invalid mesh: ", s.message()));
  }
  const int num_tris = static_cast<int>(mesh.NumTriangles());
  if (num_tris == 0) return absl::InvalidArgumentError("atlas: the mesh has no triangles");

  const double diag = std::max(common::BoundingBox(mesh).Diagonal().norm(), 1e-30);
  const double mean_edge = std::max(common::MeanEdgeLength(mesh), diag * 1e-6);
  const double degenerate_area = 1e-12 * diag * diag;
  const double overlap_eps = 1e-7 * mean_edge;

  FaceLabels faces = LabelFaces(mesh, degenerate_area);
  const std::vector<std::vector<int>> neighbours = TriangleNeighbours(mesh, faces.degenerate);
  SmoothLabels(options.smoothing_passes, neighbours, &faces);
  std::vector<Chart> charts = GrowCharts(mesh, faces, neighbours, mean_edge, overlap_eps);
  BoundAndTurnCharts(&charts);
  std::vector<Eigen::Vector2i> corners;
  const absl::StatusOr<double> scale = PackCharts(options, charts, &corners);
  if (!scale.ok()) return scale.status();

  AtlasMesh atlas = AssembleAtlas(options, mesh, charts, corners, *scale);
  double area = 0;
  for (int t = 0; t < num_tris; ++t) area += UvSignedArea(atlas, t);
  atlas.used_fraction = area;
  return atlas;
}

}  // namespace svbrdf::worker
