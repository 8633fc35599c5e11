// Isotropic remeshing after Botsch & Kobbelt, "A Remeshing Approach to Multiresolution Modeling"
// (SGP 2004): split long edges, collapse short ones, flip toward valence 6, relax tangentially and
// project back onto the input surface. Boundary, crease and non-manifold vertices never move.
// The semi-regular path (RemeshOptions::subdivision_levels > 0) remeshes isotropically at a
// coarser edge, splits every triangle 1-to-4 that many times and relaxes the result on the input
// surface, so that nearly every vertex has valence 6.

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <unordered_set>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {
namespace {

using Eigen::Vector3d;

// Above this estimated output size we refuse instead of exhausting memory.
constexpr double kMaxOutputTriangles = 50e6;
// A triangle whose 2*area / (longest edge)^2 is below this is treated as degenerate (a sliver
// with an angle of about 1 degree); collapses, flips and smoothing never create one.
constexpr double kMinTriangleQuality = 0.02;
// Collapses and flips may tilt a face by at most this much (cosine of 60 degrees).
constexpr double kMinNormalCosine = 0.5;
// No edge whose face normals differ by more than 45 degrees (cosine below this) is flipped: the
// flip would cut across a fold of the surface.
constexpr double kFlipCosine = 0.7071;

// Closest point to `p` on triangle (a, b, c), after Ericson, "Real-Time Collision Detection",
// 5.1.5. Writes the barycentric coordinates of the result (weights of a, b, c).
Vector3d ClosestPointOnTriangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                const Vector3d& c, Vector3d* barycentric) {
  const Vector3d ab = b - a;
  const Vector3d ac = c - a;
  const Vector3d ap = p - a;
  const double d1 = ab.dot(ap);
  const double d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) {
    *barycentric = Vector3d(1, 0, 0);
    return a;
  }
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp);
  const double d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) {
    *barycentric = Vector3d(0, 1, 0);
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 && d1 - d3 > 0.0) {
    const double v = d1 / (d1 - d3);
    *barycentric = Vector3d(1 - v, v, 0);
    return a + v * ab;
  }
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp);
  const double d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) {
    *barycentric = Vector3d(0, 0, 1);
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 && d2 - d6 > 0.0) {
    const double w = d2 / (d2 - d6);
    *barycentric = Vector3d(1 - w, 0, w);
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 && (d4 - d3) + (d5 - d6) > 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *barycentric = Vector3d(0, 1 - w, w);
    return b + w * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Degenerate (collinear) triangle: fall back to the nearest corner.
    const double da = (p - a).squaredNorm(), db = (p - b).squaredNorm(), dc = (p - c).squaredNorm();
    if (da <= db && da <= dc) {
      *barycentric = Vector3d(1, 0, 0);
      return a;
    }
    if (db <= dc) {
      *barycentric = Vector3d(0, 1, 0);
      return b;
    }
    *barycentric = Vector3d(0, 0, 1);
    return c;
  }
  const double v = vb / sum;
  const double w = vc / sum;
  *barycentric = Vector3d(1 - v - w, v, w);
  return a + v * ab + w * ac;
}

// Bounding-volume hierarchy over the triangles of a mesh for closest-point queries. Holds a
// reference to `mesh`, which must outlive it.
class TriangleBvh {
 public:
  struct Hit {
    int triangle = -1;
    Vector3d point = Vector3d::Zero();
    Vector3d barycentric = Vector3d::Zero();
  };

  explicit TriangleBvh(const Mesh& mesh) : mesh_(mesh) {
    const int n = static_cast<int>(mesh.NumTriangles());
    order_.resize(n);
    std::iota(order_.begin(), order_.end(), 0);
    centroids_.resize(n);
    for (int t = 0; t < n; ++t) {
      const Eigen::Vector3i& f = mesh.triangles[t];
      centroids_[t] = (mesh.positions[f[0]] + mesh.positions[f[1]] + mesh.positions[f[2]]) / 3.0;
    }
    nodes_.reserve(2 * (n / kLeafSize + 1));
    if (n > 0) Build(0, n);
  }

  // Closest point of the surface to `query`; triangle is -1 only for a mesh without triangles.
  Hit Closest(const Vector3d& query) const {
    Hit best;
    if (nodes_.empty()) return best;
    double best_d2 = std::numeric_limits<double>::infinity();
    std::vector<std::pair<double, int>> stack;
    stack.reserve(64);
    stack.emplace_back(BoxDistance2(nodes_[0], query), 0);
    while (!stack.empty()) {
      const auto [d2, index] = stack.back();
      stack.pop_back();
      if (d2 >= best_d2) continue;
      const Node& node = nodes_[index];
      if (node.left < 0) {
        for (int i = node.begin; i < node.end; ++i) {
          const int t = order_[i];
          const Eigen::Vector3i& f = mesh_.triangles[t];
          Vector3d bary;
          const Vector3d p = ClosestPointOnTriangle(
              query, mesh_.positions[f[0]], mesh_.positions[f[1]], mesh_.positions[f[2]], &bary);
          const double dist2 = (p - query).squaredNorm();
          if (dist2 < best_d2) {
            best_d2 = dist2;
            best.triangle = t;
            best.point = p;
            best.barycentric = bary;
          }
        }
        continue;
      }
      const double dl = BoxDistance2(nodes_[node.left], query);
      const double dr = BoxDistance2(nodes_[node.right], query);
      // Push the farther child first so that the nearer one is searched first.
      if (dl < dr) {
        stack.emplace_back(dr, node.right);
        stack.emplace_back(dl, node.left);
      } else {
        stack.emplace_back(dl, node.left);
        stack.emplace_back(dr, node.right);
      }
    }
    return best;
  }

 private:
  static constexpr int kLeafSize = 4;

  struct Node {
    Vector3d lo;
    Vector3d hi;
    int left = -1;  // -1 for a leaf
    int right = -1;
    int begin = 0;  // leaf triangle range in order_
    int end = 0;
  };

  static double BoxDistance2(const Node& node, const Vector3d& p) {
    const Vector3d d = (node.lo - p).cwiseMax(p - node.hi).cwiseMax(0.0);
    return d.squaredNorm();
  }

  int Build(int begin, int end) {
    const int index = static_cast<int>(nodes_.size());
    nodes_.emplace_back();
    Vector3d lo = Vector3d::Constant(std::numeric_limits<double>::infinity());
    Vector3d hi = -lo;
    for (int i = begin; i < end; ++i) {
      const Eigen::Vector3i& f = mesh_.triangles[order_[i]];
      for (int k = 0; k < 3; ++k) {
        lo = lo.cwiseMin(mesh_.positions[f[k]]);
        hi = hi.cwiseMax(mesh_.positions[f[k]]);
      }
    }
    nodes_[index].lo = lo;
    nodes_[index].hi = hi;
    if (end - begin <= kLeafSize) {
      nodes_[index].begin = begin;
      nodes_[index].end = end;
      return index;
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const int mid = (begin + end) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int x, int y) { return centroids_[x][axis] < centroids_[y][axis]; });
    const int left = Build(begin, mid);
    const int right = Build(mid, end);
    nodes_[index].left = left;
    nodes_[index].right = right;
    return index;
  }

  const Mesh& mesh_;
  std::vector<int> order_;
  std::vector<Vector3d> centroids_;
  std::vector<Node> nodes_;
};

// 2 * area / (longest edge)^2: 0 for a sliver, sqrt(3)/2 for an equilateral triangle.
double TriangleQuality(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
  const double longest2 =
      std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  if (!(longest2 > 0.0)) return 0.0;
  return (b - a).cross(c - a).norm() / longest2;
}

// The mutable mesh the remesher works on: triangles with alive flags plus, per vertex, the list
// of incident triangles. Removed vertices and triangles are only flagged and dropped at the end.
class Remesher {
 public:
  // Works on a copy of `start`, projecting onto `input` (the surface to follow, whose normals and
  // properties are interpolated); `start` has the same properties as `input`, in the same order.
  Remesher(const Mesh& input, const Mesh& start, const RemeshOptions& options)
      : input_(input),
        bvh_(input),
        has_normals_(!input.normals.empty()),
        stride_((has_normals_ ? 3 : 0) + static_cast<int>(input.vertex_properties.size())),
        high_(4.0 / 3.0 * options.target_edge_m),
        low_(4.0 / 5.0 * options.target_edge_m),
        crease_cosine_(options.crease_angle_deg >= 180.0
                           ? -2.0  // below any cosine: no creases
                           : std::cos(options.crease_angle_deg * std::numbers::pi / 180.0)) {
    const int n = static_cast<int>(start.NumVertices());
    pos_ = start.positions;
    attributes_.resize(static_cast<size_t>(n) * stride_);
    for (int v = 0; v < n; ++v) {
      double* out = Attributes(v);
      if (has_normals_) {
        for (int k = 0; k < 3; ++k) *out++ = start.normals[v][k];
      }
      for (const VertexProperty& property : start.vertex_properties) *out++ = property.values[v];
    }
    vertex_alive_.assign(n, 1);
    dirty_.assign(n, 1);
    faces_.reserve(start.NumTriangles());
    vertex_faces_.resize(n);
    for (const Eigen::Vector3i& t : start.triangles) {
      // Triangles that repeat a corner carry no surface; drop them.
      if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) continue;
      AddFace({t[0], t[1], t[2]});
    }
    ClassifyVertices();
  }

  void Run(int iterations) {
    for (int i = 0; i < iterations; ++i) {
      SplitLongEdges();
      CollapseShortEdges();
      FlipEdges();
      SmoothTangentially();
    }
  }

  // Tangential smoothing and projection only: the connectivity stays as it is.
  void Relax(int iterations) {
    for (int v = 0; v < static_cast<int>(pos_.size()); ++v) {
      if (vertex_alive_[v] && !fixed_[v] && !vertex_faces_[v].empty()) Project(v);
    }
    for (int i = 0; i < iterations; ++i) SmoothTangentially();
  }

  Mesh Result() const {
    Mesh out;
    const int n = static_cast<int>(pos_.size());
    std::vector<int> new_index(n, -1);
    for (int v = 0; v < n; ++v) {
      if (!vertex_alive_[v] || vertex_faces_[v].empty()) continue;
      new_index[v] = static_cast<int>(out.positions.size());
      out.positions.push_back(pos_[v]);
    }
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (!face_alive_[f]) continue;
      const auto& t = faces_[f];
      out.triangles.emplace_back(new_index[t[0]], new_index[t[1]], new_index[t[2]]);
    }
    if (has_normals_) {
      out.normals.reserve(out.positions.size());
      for (int v = 0; v < n; ++v) {
        if (new_index[v] < 0) continue;
        const double* a = Attributes(v);
        Vector3d normal(a[0], a[1], a[2]);
        const double norm = normal.norm();
        out.normals.push_back(norm > 1e-12 ? Vector3d(normal / norm) : Vector3d::UnitZ());
      }
    }
    const int first_property = has_normals_ ? 3 : 0;
    for (size_t p = 0; p < input_.vertex_properties.size(); ++p) {
      VertexProperty property{input_.vertex_properties[p].name, {}};
      property.values.reserve(out.positions.size());
      for (int v = 0; v < n; ++v) {
        if (new_index[v] < 0) continue;
        property.values.push_back(static_cast<float>(Attributes(v)[first_property + p]));
      }
      out.vertex_properties.push_back(std::move(property));
    }
    return out;
  }

 private:
  using Face = std::array<int, 3>;

  double* Attributes(int v) { return attributes_.data() + static_cast<size_t>(v) * stride_; }
  const double* Attributes(int v) const {
    return attributes_.data() + static_cast<size_t>(v) * stride_;
  }

  int AddVertex(const Vector3d& position) {
    const int v = static_cast<int>(pos_.size());
    pos_.push_back(position);
    attributes_.resize(attributes_.size() + stride_, 0.0);
    vertex_alive_.push_back(1);
    fixed_.push_back(0);
    boundary_.push_back(0);
    vertex_faces_.emplace_back();
    dirty_.push_back(1);
    return v;
  }

  int AddFace(const Face& face) {
    const int f = static_cast<int>(faces_.size());
    faces_.push_back(face);
    face_alive_.push_back(1);
    for (int v : face) vertex_faces_[v].push_back(f);
    return f;
  }

  void DetachFace(int v, int f) {
    std::vector<int>& list = vertex_faces_[v];
    auto it = std::find(list.begin(), list.end(), f);
    if (it != list.end()) {
      *it = list.back();
      list.pop_back();
    }
  }

  static bool Contains(const Face& face, int v) {
    return face[0] == v || face[1] == v || face[2] == v;
  }

  // Triangles that contain both a and b.
  void EdgeFaces(int a, int b, std::vector<int>* out) const {
    out->clear();
    for (int f : vertex_faces_[a]) {
      if (Contains(faces_[f], b)) out->push_back(f);
    }
  }

  bool HasEdge(int a, int b) const {
    for (int f : vertex_faces_[a]) {
      if (Contains(faces_[f], b)) return true;
    }
    return false;
  }

  // Distinct vertices sharing a triangle with v.
  void Neighbours(int v, std::vector<int>* out) const {
    out->clear();
    for (int f : vertex_faces_[v]) {
      for (int w : faces_[f]) {
        if (w != v && std::find(out->begin(), out->end(), w) == out->end()) out->push_back(w);
      }
    }
  }

  // Number of distinct neighbours. A free vertex is an interior manifold vertex (its fan is one
  // closed disc), so it has exactly as many neighbours as triangles.
  int Valence(int v) const {
    if (!fixed_[v]) return static_cast<int>(vertex_faces_[v].size());
    Neighbours(v, &scratch_valence_);
    return static_cast<int>(scratch_valence_.size());
  }

  // The corner of `face` that is neither a nor b.
  static int Opposite(const Face& face, int a, int b) {
    for (int v : face) {
      if (v != a && v != b) return v;
    }
    return -1;
  }

  // True when the face walks from a to b (a directly followed by b).
  static bool HasDirectedEdge(const Face& face, int a, int b) {
    for (int k = 0; k < 3; ++k) {
      if (face[k] == a && face[(k + 1) % 3] == b) return true;
    }
    return false;
  }

  Vector3d FaceNormalScaled(const Face& face) const {
    return (pos_[face[1]] - pos_[face[0]]).cross(pos_[face[2]] - pos_[face[0]]);
  }

  static uint64_t EdgeKey(int a, int b) {
    if (a > b) std::swap(a, b);
    return (static_cast<uint64_t>(a) << 32) | static_cast<uint32_t>(b);
  }

  // Marks boundary vertices (on an edge with one triangle) and fixes every vertex that is on the
  // boundary, on a non-manifold edge, on a crease or whose triangle fan is not a single disc.
  void ClassifyVertices() {
    const int n = static_cast<int>(pos_.size());
    fixed_.assign(n, 0);
    boundary_.assign(n, 0);
    std::vector<int> neighbours;
    std::vector<int> edge_faces;
    std::vector<std::pair<int, int>> creases;
    std::vector<int> crease_degree(n, 0);
    for (int v = 0; v < n; ++v) {
      if (vertex_faces_[v].empty()) {
        fixed_[v] = 1;
        continue;
      }
      Neighbours(v, &neighbours);
      for (int w : neighbours) {
        EdgeFaces(v, w, &edge_faces);
        if (edge_faces.size() == 1) boundary_[v] = 1;
        if (edge_faces.size() != 2) fixed_[v] = 1;
        if (edge_faces.size() == 2 && v < w) {
          const Vector3d n1 = FaceNormalScaled(faces_[edge_faces[0]]);
          const Vector3d n2 = FaceNormalScaled(faces_[edge_faces[1]]);
          if (n1.dot(n2) < crease_cosine_ * n1.norm() * n2.norm()) {
            creases.emplace_back(v, w);
            ++crease_degree[v];
            ++crease_degree[w];
          }
        }
      }
      // An interior manifold vertex has as many neighbours as triangles, all in one cycle.
      if (!fixed_[v] && (neighbours.size() != vertex_faces_[v].size() || !SingleFan(v))) {
        fixed_[v] = 1;
      }
    }
    // Noise makes isolated sharp edges and short open chains of them; real creases form loops or
    // networks (a cube's edges, a cylinder's rim). Peel dangling crease edges until none is left.
    std::vector<char> pruned(creases.size(), 0);
    for (bool changed = true; changed;) {
      changed = false;
      for (size_t e = 0; e < creases.size(); ++e) {
        if (pruned[e]) continue;
        const auto [v, w] = creases[e];
        if (crease_degree[v] == 1 || crease_degree[w] == 1) {
          pruned[e] = 1;
          --crease_degree[v];
          --crease_degree[w];
          changed = true;
        }
      }
    }
    for (size_t e = 0; e < creases.size(); ++e) {
      if (pruned[e]) continue;
      const auto [v, w] = creases[e];
      fixed_[v] = fixed_[w] = 1;
      feature_edges_.insert(EdgeKey(v, w));
    }
  }

  // Walks around v across shared edges; true when the walk visits every incident triangle.
  bool SingleFan(int v) const {
    const std::vector<int>& faces = vertex_faces_[v];
    std::vector<char> seen(faces.size(), 0);
    size_t visited = 0;
    int current = 0;
    int came_from_vertex = -1;
    while (current >= 0 && !seen[current]) {
      seen[current] = 1;
      ++visited;
      const Face& face = faces_[faces[current]];
      // The two other corners; step across the edge (v, w) we did not come through.
      int w = -1;
      for (int x : face) {
        if (x != v && x != came_from_vertex) {
          w = x;
          break;
        }
      }
      int next = -1;
      for (size_t i = 0; i < faces.size(); ++i) {
        if (static_cast<int>(i) != current && Contains(faces_[faces[i]], w)) {
          next = static_cast<int>(i);
          break;
        }
      }
      came_from_vertex = w;
      current = next;
    }
    return visited == faces.size();
  }

  // Starts a pass: until the next call, changes mark the vertices they touch.
  void ClearDirty() { dirty_.assign(pos_.size(), 0); }

  // All undirected edges of the live triangles, each once; with `only_dirty`, only the edges of
  // triangles with a vertex touched since the last ClearDirty() (a superset of the edges whose
  // length or valences changed).
  std::vector<std::pair<int, int>> Edges(bool only_dirty) const {
    std::vector<std::pair<int, int>> edges;
    edges.reserve(faces_.size() * 3);
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (!face_alive_[f]) continue;
      if (only_dirty && !dirty_[faces_[f][0]] && !dirty_[faces_[f][1]] && !dirty_[faces_[f][2]]) {
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        const int a = faces_[f][k];
        const int b = faces_[f][(k + 1) % 3];
        // Listed by the lowest-numbered triangle on the edge only (cheaper than sorting).
        bool first = true;
        for (int g : vertex_faces_[a]) {
          if (g < static_cast<int>(f) && Contains(faces_[g], b)) {
            first = false;
            break;
          }
        }
        if (first) edges.emplace_back(std::min(a, b), std::max(a, b));
      }
    }
    return edges;
  }

  double Length(int a, int b) const { return (pos_[a] - pos_[b]).norm(); }

  // Splits edge (a, b) at its midpoint; every triangle on the edge becomes two.
  void Split(int a, int b) {
    EdgeFaces(a, b, &scratch_faces_);
    const std::vector<int> faces = scratch_faces_;
    const int m = AddVertex(0.5 * (pos_[a] + pos_[b]));
    for (int k = 0; k < stride_; ++k) {
      Attributes(m)[k] = 0.5 * (Attributes(a)[k] + Attributes(b)[k]);
    }
    // A midpoint of a boundary or non-manifold edge stays on that edge forever.
    if (faces.size() != 2) {
      fixed_[m] = 1;
      boundary_[m] = faces.size() == 1;
    }
    // Likewise the midpoint of a crease, whose halves remain creases.
    if (feature_edges_.erase(EdgeKey(a, b)) > 0) {
      fixed_[m] = 1;
      feature_edges_.insert(EdgeKey(a, m));
      feature_edges_.insert(EdgeKey(m, b));
    }
    for (int f : faces) {
      Face& face = faces_[f];
      int i = 0;
      while (
          !((face[i] == a || face[i] == b) && (face[(i + 1) % 3] == a || face[(i + 1) % 3] == b)))
        ++i;
      const int x = face[i];
      const int y = face[(i + 1) % 3];
      const int z = face[(i + 2) % 3];
      face = {x, m, z};
      DetachFace(y, f);
      vertex_faces_[m].push_back(f);
      AddFace({m, y, z});
      dirty_[x] = dirty_[y] = dirty_[z] = 1;
    }
  }

  void SplitLongEdges() {
    // Each round roughly halves the longest edge; the cap only guards against NaN geometry.
    for (int round = 0; round < 64; ++round) {
      const std::vector<std::pair<int, int>> edges = Edges(/*only_dirty=*/round > 0);
      ClearDirty();
      std::vector<std::pair<double, std::pair<int, int>>> long_edges;
      for (const auto& e : edges) {
        const double length = Length(e.first, e.second);
        if (length > high_) long_edges.emplace_back(length, e);
      }
      if (long_edges.empty()) return;
      std::sort(long_edges.begin(), long_edges.end(),
                [](const auto& x, const auto& y) { return x.first > y.first; });
      for (const auto& [length, e] : long_edges) Split(e.first, e.second);
    }
  }

  // Collapses a into b, moving b to `target`; returns false (and changes nothing) when that
  // would break the manifold, flip or crush a triangle, or create an edge longer than high_.
  bool TryCollapse(int a, int b, const Vector3d& target) {
    if (fixed_[a]) return false;
    EdgeFaces(a, b, &scratch_faces_);
    if (scratch_faces_.size() != 2) return false;
    const int c = Opposite(faces_[scratch_faces_[0]], a, b);
    const int d = Opposite(faces_[scratch_faces_[1]], a, b);
    if (c == d || c < 0 || d < 0) return false;
    // Link condition: a and b may share no neighbour other than c and d.
    Neighbours(a, &scratch_a_);
    Neighbours(b, &scratch_b_);
    for (int w : scratch_a_) {
      if (w == b || w == c || w == d) continue;
      if (std::find(scratch_b_.begin(), scratch_b_.end(), w) != scratch_b_.end()) return false;
    }
    // c and d each lose a neighbour; with three they would end up in a doubled triangle.
    if (Valence(c) <= 3 || Valence(d) <= 3) return false;
    if (!boundary_[b] && scratch_a_.size() + scratch_b_.size() - 4 < 3) return false;
    // No edge of the result may be long (else split and collapse would oscillate).
    for (int w : scratch_a_) {
      if (w != b && (target - pos_[w]).norm() > high_) return false;
    }
    if ((target - pos_[b]).squaredNorm() > 0.0) {
      for (int w : scratch_b_) {
        if (w != a && (target - pos_[w]).norm() > high_) return false;
      }
    }
    // Every surviving triangle around a or b must keep its orientation and shape.
    for (int v : {a, b}) {
      for (int f : vertex_faces_[v]) {
        const Face& face = faces_[f];
        if (Contains(face, a) && Contains(face, b)) continue;
        std::array<Vector3d, 3> corners;
        for (int k = 0; k < 3; ++k) {
          corners[k] = (face[k] == a || face[k] == b) ? target : pos_[face[k]];
        }
        const Vector3d before = FaceNormalScaled(face);
        const Vector3d after = (corners[1] - corners[0]).cross(corners[2] - corners[0]);
        if (TriangleQuality(corners[0], corners[1], corners[2]) < kMinTriangleQuality) {
          return false;
        }
        const double denominator = before.norm() * after.norm();
        if (!(denominator > 0.0) || before.dot(after) < kMinNormalCosine * denominator) {
          return false;
        }
      }
    }

    for (int f : std::vector<int>(scratch_faces_)) {
      face_alive_[f] = 0;
      for (int v : faces_[f]) DetachFace(v, f);
    }
    for (int f : vertex_faces_[a]) {
      for (int& v : faces_[f]) {
        if (v == a) v = b;
      }
      vertex_faces_[b].push_back(f);
    }
    vertex_faces_[a].clear();
    vertex_alive_[a] = 0;
    dirty_[b] = 1;
    for (int w : scratch_a_) dirty_[w] = 1;
    for (int w : scratch_b_) dirty_[w] = 1;
    if ((target - pos_[b]).squaredNorm() > 0.0) {
      // Midpoint collapse of two free vertices: average their attributes too.
      for (int k = 0; k < stride_; ++k) {
        Attributes(b)[k] = 0.5 * (Attributes(a)[k] + Attributes(b)[k]);
      }
      pos_[b] = target;
    }
    return true;
  }

  void CollapseShortEdges() {
    for (int round = 0; round < 16; ++round) {
      std::vector<std::pair<double, std::pair<int, int>>> short_edges;
      const std::vector<std::pair<int, int>> edges = Edges(/*only_dirty=*/round > 0);
      ClearDirty();
      for (const auto& e : edges) {
        const double length = Length(e.first, e.second);
        if (length < low_) short_edges.emplace_back(length, e);
      }
      std::sort(short_edges.begin(), short_edges.end());
      int collapsed = 0;
      for (const auto& [unused_length, e] : short_edges) {
        const auto [a, b] = e;
        if (!vertex_alive_[a] || !vertex_alive_[b] || !HasEdge(a, b)) continue;
        if (Length(a, b) >= low_) continue;  // an earlier collapse moved an end
        bool done = false;
        if (!fixed_[a] && !fixed_[b]) {
          const Vector3d mid = 0.5 * (pos_[a] + pos_[b]);
          done = TryCollapse(a, b, mid) || TryCollapse(b, a, mid);
        }
        // Fall back to (or, next to a fixed vertex, use only) collapsing onto one end.
        if (!done && !fixed_[a]) done = TryCollapse(a, b, pos_[b]);
        if (!done && !fixed_[b]) done = TryCollapse(b, a, pos_[a]);
        collapsed += done ? 1 : 0;
      }
      if (collapsed == 0) return;
    }
  }

  int TargetValence(int v) const { return boundary_[v] ? 4 : 6; }

  void FlipEdges() {
    for (int round = 0; round < 8; ++round) {
      int flipped = 0;
      const std::vector<std::pair<int, int>> edges = Edges(/*only_dirty=*/round > 0);
      ClearDirty();
      for (const auto& [a, b] : edges) {
        EdgeFaces(a, b, &scratch_faces_);
        if (scratch_faces_.size() != 2) continue;
        int f1 = scratch_faces_[0];
        int f2 = scratch_faces_[1];
        if (!HasDirectedEdge(faces_[f1], a, b)) std::swap(f1, f2);
        // Both faces walking a->b means inconsistent orientation: leave it alone.
        if (!HasDirectedEdge(faces_[f1], a, b) || !HasDirectedEdge(faces_[f2], b, a)) continue;
        const int c = Opposite(faces_[f1], a, b);
        const int d = Opposite(faces_[f2], a, b);
        if (c == d || HasEdge(c, d) || feature_edges_.count(EdgeKey(a, b)) > 0) continue;
        const int va = Valence(a), vb = Valence(b), vc = Valence(c), vd = Valence(d);
        if (va <= (boundary_[a] ? 2 : 3) || vb <= (boundary_[b] ? 2 : 3)) continue;
        const int before = std::abs(va - TargetValence(a)) + std::abs(vb - TargetValence(b)) +
                           std::abs(vc - TargetValence(c)) + std::abs(vd - TargetValence(d));
        const int after = std::abs(va - 1 - TargetValence(a)) +
                          std::abs(vb - 1 - TargetValence(b)) +
                          std::abs(vc + 1 - TargetValence(c)) + std::abs(vd + 1 - TargetValence(d));
        if (after >= before) continue;
        // Geometry: no flip across a crease, and the new triangles must be sound and face the
        // way the old ones did.
        const Vector3d n1 = FaceNormalScaled(faces_[f1]);
        const Vector3d n2 = FaceNormalScaled(faces_[f2]);
        if (n1.dot(n2) < kFlipCosine * n1.norm() * n2.norm()) continue;
        const Face g1 = {a, d, c};
        const Face g2 = {d, b, c};
        const Vector3d average = n1.normalized() + n2.normalized();
        bool ok = true;
        for (const Face& g : {g1, g2}) {
          const Vector3d n = FaceNormalScaled(g);
          if (TriangleQuality(pos_[g[0]], pos_[g[1]], pos_[g[2]]) < kMinTriangleQuality ||
              n.dot(average) < kMinNormalCosine * n.norm() * average.norm()) {
            ok = false;
          }
        }
        if (!ok) continue;
        faces_[f1] = g1;
        DetachFace(b, f1);
        vertex_faces_[d].push_back(f1);
        faces_[f2] = g2;
        DetachFace(a, f2);
        vertex_faces_[c].push_back(f2);
        dirty_[a] = dirty_[b] = dirty_[c] = dirty_[d] = 1;
        ++flipped;
      }
      if (flipped == 0) return;
    }
  }

  // Moves free vertices toward the centroid of their neighbours within the tangent plane, then
  // onto the closest point of the input surface, taking normals and properties from there.
  void SmoothTangentially() {
    const int n = static_cast<int>(pos_.size());
    std::vector<Vector3d> normals(n, Vector3d::Zero());
    for (size_t f = 0; f < faces_.size(); ++f) {
      if (!face_alive_[f]) continue;
      const Vector3d normal = FaceNormalScaled(faces_[f]);
      for (int v : faces_[f]) normals[v] += normal;
    }
    const std::vector<Vector3d> old_positions = pos_;
    const std::vector<double> old_attributes = attributes_;
    std::vector<Vector3d> moved = pos_;
    std::vector<int> neighbours;
    for (int v = 0; v < n; ++v) {
      if (!vertex_alive_[v] || fixed_[v] || vertex_faces_[v].empty()) continue;
      Neighbours(v, &neighbours);
      Vector3d centroid = Vector3d::Zero();
      for (int w : neighbours) centroid += pos_[w];
      centroid /= static_cast<double>(neighbours.size());
      const double norm = normals[v].norm();
      if (!(norm > 0.0)) continue;
      const Vector3d unit = normals[v] / norm;
      Vector3d step = centroid - pos_[v];
      step -= unit.dot(step) * unit;
      moved[v] = pos_[v] + kRelaxation * step;
    }
    std::vector<char> changed(n, 0);
    for (int v = 0; v < n; ++v) {
      if (!vertex_alive_[v] || fixed_[v] || vertex_faces_[v].empty()) continue;
      changed[v] = 1;
      pos_[v] = moved[v];
      Project(v);
    }
    // Undo moves that flipped or crushed a triangle (rare; happens on very uneven meshes).
    for (int round = 0; round < 8; ++round) {
      int reverted = 0;
      for (size_t f = 0; f < faces_.size(); ++f) {
        if (!face_alive_[f]) continue;
        const Face& face = faces_[f];
        if (!changed[face[0]] && !changed[face[1]] && !changed[face[2]]) continue;
        const Vector3d before = (old_positions[face[1]] - old_positions[face[0]])
                                    .cross(old_positions[face[2]] - old_positions[face[0]]);
        const Vector3d after = FaceNormalScaled(face);
        const bool flipped = before.dot(after) <= 0.0;
        const bool crushed =
            TriangleQuality(pos_[face[0]], pos_[face[1]], pos_[face[2]]) < kMinTriangleQuality &&
            TriangleQuality(old_positions[face[0]], old_positions[face[1]],
                            old_positions[face[2]]) >= kMinTriangleQuality;
        if (!flipped && !crushed) continue;
        for (int v : face) {
          if (changed[v]) {
            pos_[v] = old_positions[v];
            std::copy_n(old_attributes.data() + static_cast<size_t>(v) * stride_, stride_,
                        Attributes(v));
            changed[v] = 0;
            ++reverted;
          }
        }
      }
      if (reverted == 0) break;
    }
  }

  // Moves v to the closest point of the input surface and interpolates the input's attributes.
  void Project(int v) {
    const TriangleBvh::Hit hit = bvh_.Closest(pos_[v]);
    if (hit.triangle < 0) return;
    pos_[v] = hit.point;
    const Eigen::Vector3i& t = input_.triangles[hit.triangle];
    double* out = Attributes(v);
    for (int k = 0; k < stride_; ++k) {
      out[k] = hit.barycentric[0] * InputAttribute(t[0], k) +
               hit.barycentric[1] * InputAttribute(t[1], k) +
               hit.barycentric[2] * InputAttribute(t[2], k);
    }
  }

  double InputAttribute(int v, int k) const {
    if (has_normals_) {
      if (k < 3) return input_.normals[v][k];
      k -= 3;
    }
    return input_.vertex_properties[k].values[v];
  }

  // Fraction of the tangential step toward the centroid taken per iteration.
  static constexpr double kRelaxation = 0.5;

  const Mesh& input_;
  const TriangleBvh bvh_;
  const bool has_normals_;
  const int stride_;  // doubles of attributes per vertex: [nx ny nz] then properties
  const double high_;
  const double low_;
  const double crease_cosine_;  // input edges with a smaller normal cosine are creases

  std::vector<Vector3d> pos_;
  std::vector<double> attributes_;
  std::vector<char> vertex_alive_;
  std::vector<char> fixed_;
  std::vector<char> boundary_;
  std::unordered_set<uint64_t> feature_edges_;  // creases of the input, as EdgeKey
  std::vector<std::vector<int>> vertex_faces_;
  std::vector<Face> faces_;
  std::vector<char> face_alive_;
  std::vector<char> dirty_;  // vertices touched since the last ClearDirty()

  // Reused buffers (the remesher is single-threaded).
  mutable std::vector<int> scratch_valence_;
  std::vector<int> scratch_faces_;
  std::vector<int> scratch_a_;
  std::vector<int> scratch_b_;
};

}  // namespace

absl::Status RemeshOptions::Validate() const {
  if (!(target_edge_m > 0.0) || !std::isfinite(target_edge_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("RemeshOptions.target_edge_m = ", target_edge_m,
                     " m: the target edge length must be positive and finite"));
  }
  if (iterations < 1) {
    return absl::InvalidArgumentError(absl::StrCat("RemeshOptions.iterations = ", iterations,
                                                   ": pass at least 1 (5 is typical)"));
  }
  if (subdivision_levels < 0 || subdivision_levels > kMaxRemeshSubdivisionLevels) {
    return absl::InvalidArgumentError(
        absl::StrCat("RemeshOptions.subdivision_levels = ", subdivision_levels,
                     ": pass 0 (isotropic remeshing alone) to ", kMaxRemeshSubdivisionLevels,
                     " (semi-regular: the coarse mesh's edges 2^levels x the target)"));
  }
  if (!(crease_angle_deg > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("RemeshOptions.crease_angle_deg = ", crease_angle_deg,
                     ": must be > 0 degrees (180 turns crease detection off)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Mesh> RemeshToEdgeLength(const Mesh& mesh, double target_edge_m, int iterations) {
  RemeshOptions options;
  options.target_edge_m = target_edge_m;
  options.iterations = iterations;
  return RemeshToEdgeLength(mesh, options);
}

absl::StatusOr<Mesh> RemeshToEdgeLength(const Mesh& mesh, const RemeshOptions& options) {
  if (absl::Status status = options.Validate(); !status.ok()) {
    return absl::Status(status.code(), absl::StrCat("RemeshToEdgeLength: ", status.message()));
  }
  const double target_edge_m = options.target_edge_m;
  // common/status/status_macros.h does not compile against Debian's absl (absl::string_view is
  // not std::string_view there), so statuses are prefixed by hand in this module.
  if (absl::Status status = mesh.Validate(); !status.ok()) {
    return absl::Status(status.code(),
                        absl::StrCat("RemeshToEdgeLength: invalid input mesh: ", status.message()));
  }
  if (mesh.triangles.empty()) {
    return absl::InvalidArgumentError(
        "RemeshToEdgeLength: the mesh has no triangles; mesh the points first");
  }
  const double equilateral_area = std::sqrt(3.0) / 4.0 * target_edge_m * target_edge_m;
  const double expected_triangles = SurfaceArea(mesh) / equilateral_area;
  if (expected_triangles > kMaxOutputTriangles) {
    return absl::InvalidArgumentError(
        absl::StrCat("RemeshToEdgeLength: a target edge of ", target_edge_m, " m would give about ",
                     static_cast<int64_t>(expected_triangles), " triangles (limit ",
                     static_cast<int64_t>(kMaxOutputTriangles), "); choose a longer target edge"));
  }
  if (options.subdivision_levels == 0) {
    Remesher remesher(mesh, mesh, options);
    remesher.Run(options.iterations);
    return remesher.Result();
  }
  // Semi-regular: a coarse isotropic mesh, split 1-to-4 `levels` times (every new vertex has
  // valence 6), then relaxed on the input surface.
  RemeshOptions coarse_options = options;
  coarse_options.target_edge_m = std::ldexp(target_edge_m, options.subdivision_levels);
  Remesher coarse(mesh, mesh, coarse_options);
  coarse.Run(options.iterations);
  Mesh fine = coarse.Result();
  for (int level = 0; level < options.subdivision_levels; ++level) fine = SubdivideMidpoint(fine);
  Remesher relaxed(mesh, fine, options);
  relaxed.Relax(options.iterations);
  return relaxed.Result();
}

}  // namespace svbrdf::common
