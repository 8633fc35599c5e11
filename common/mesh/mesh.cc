#include "common/mesh/mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <utility>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {
namespace {

// Union-find with path halving; used by ConnectedComponents.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int Find(int x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

bool IsFinite(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

const VertexProperty* Mesh::FindProperty(const std::string& name) const {
  for (const VertexProperty& property : vertex_properties) {
    if (property.name == name) return &property;
  }
  return nullptr;
}

VertexProperty* Mesh::FindProperty(const std::string& name) {
  for (VertexProperty& property : vertex_properties) {
    if (property.name == name) return &property;
  }
  return nullptr;
}

absl::Status Mesh::Validate() const {
  const size_t n = positions.size();
  if (n > static_cast<size_t>(INT32_MAX)) {
    return absl::InvalidArgumentError(
        absl::StrCat("mesh has ", n, " vertices; at most 2^31-1 are supported"));
  }
  for (size_t i = 0; i < n; ++i) {
    if (!IsFinite(positions[i])) {
      return absl::InvalidArgumentError(absl::StrCat(
          "vertex ", i, " has a non-finite position; remove or repair it before using the mesh"));
    }
  }
  if (!normals.empty()) {
    if (normals.size() != n) {
      return absl::InvalidArgumentError(
          absl::StrCat("mesh has ", normals.size(), " normals for ", n,
                       " vertices; give one normal per vertex or none"));
    }
    for (size_t i = 0; i < n; ++i) {
      if (!IsFinite(normals[i])) {
        return absl::InvalidArgumentError(
            absl::StrCat("normal of vertex ", i, " is not finite; recompute the normals"));
      }
    }
  }
  for (size_t t = 0; t < triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int index = triangles[t][k];
      if (index < 0 || static_cast<size_t>(index) >= n) {
        return absl::InvalidArgumentError(absl::StrCat("triangle ", t, " refers to vertex ", index,
                                                       " but the mesh has ", n, " vertices"));
      }
    }
  }
  for (size_t p = 0; p < vertex_properties.size(); ++p) {
    const VertexProperty& property = vertex_properties[p];
    if (property.name.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("vertex property #", p, " has an empty name; give it a name"));
    }
    if (property.values.size() != n) {
      return absl::InvalidArgumentError(absl::StrCat("vertex property '", property.name, "' has ",
                                                     property.values.size(), " values for ", n,
                                                     " vertices; give one value per vertex"));
    }
    for (size_t q = 0; q < p; ++q) {
      if (vertex_properties[q].name == property.name) {
        return absl::InvalidArgumentError(absl::StrCat(
            "vertex property '", property.name, "' appears twice; property names must be unique"));
      }
    }
  }
  return absl::OkStatus();
}

Eigen::Vector3d FaceNormalScaled(const Mesh& mesh, int triangle) {
  const Eigen::Vector3i& t = mesh.triangles[triangle];
  const Eigen::Vector3d& a = mesh.positions[t[0]];
  const Eigen::Vector3d& b = mesh.positions[t[1]];
  const Eigen::Vector3d& c = mesh.positions[t[2]];
  return (b - a).cross(c - a);
}

std::vector<Eigen::Vector3d> ComputeVertexNormals(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> normals(mesh.NumVertices(), Eigen::Vector3d::Zero());
  for (size_t t = 0; t < mesh.NumTriangles(); ++t) {
    // The scaled face normal has length 2 * area: summing it weights by area.
    const Eigen::Vector3d n = FaceNormalScaled(mesh, static_cast<int>(t));
    for (int k = 0; k < 3; ++k) normals[mesh.triangles[t][k]] += n;
  }
  for (Eigen::Vector3d& n : normals) {
    const double norm = n.norm();
    if (norm > 0.0 && std::isfinite(norm)) {
      n /= norm;
    } else {
      n = Eigen::Vector3d::UnitZ();
    }
  }
  return normals;
}

double SurfaceArea(const Mesh& mesh) {
  double area = 0.0;
  for (size_t t = 0; t < mesh.NumTriangles(); ++t) {
    area += 0.5 * FaceNormalScaled(mesh, static_cast<int>(t)).norm();
  }
  return area;
}

Aabb BoundingBox(const Mesh& mesh) {
  Aabb box;
  for (const Eigen::Vector3d& p : mesh.positions) {
    box.min = box.min.cwiseMin(p);
    box.max = box.max.cwiseMax(p);
  }
  return box;
}

int ConnectedComponents(const Mesh& mesh, std::vector<int>* vertex_labels) {
  const int n = static_cast<int>(mesh.NumVertices());
  DisjointSets sets(n);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    sets.Union(t[0], t[1]);
    sets.Union(t[0], t[2]);
  }
  // Number the roots in order of first appearance so that labels are 0..count-1.
  std::vector<int> root_label(n, -1);
  int count = 0;
  std::vector<int> labels(n);
  for (int v = 0; v < n; ++v) {
    const int root = sets.Find(v);
    if (root_label[root] < 0) root_label[root] = count++;
    labels[v] = root_label[root];
  }
  if (vertex_labels != nullptr) *vertex_labels = std::move(labels);
  return count;
}

Mesh KeepTriangles(const Mesh& mesh, const std::vector<bool>& keep_triangle) {
  std::vector<int> new_index(mesh.NumVertices(), -1);
  Mesh out;
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (!keep_triangle[t]) continue;
    Eigen::Vector3i mapped;
    for (int k = 0; k < 3; ++k) {
      int& index = new_index[mesh.triangles[t][k]];
      if (index < 0) {
        index = static_cast<int>(out.positions.size());
        out.positions.push_back(mesh.positions[mesh.triangles[t][k]]);
      }
      mapped[k] = index;
    }
    out.triangles.push_back(mapped);
  }
  // Gather per-vertex data in the new order.
  std::vector<int> old_of_new(out.positions.size());
  for (size_t v = 0; v < new_index.size(); ++v) {
    if (new_index[v] >= 0) old_of_new[new_index[v]] = static_cast<int>(v);
  }
  if (mesh.normals.size() == mesh.NumVertices() && !mesh.normals.empty()) {
    out.normals.reserve(old_of_new.size());
    for (int v : old_of_new) out.normals.push_back(mesh.normals[v]);
  }
  for (const VertexProperty& property : mesh.vertex_properties) {
    VertexProperty kept{property.name, {}};
    kept.values.reserve(old_of_new.size());
    for (int v : old_of_new) kept.values.push_back(property.values[v]);
    out.vertex_properties.push_back(std::move(kept));
  }
  return out;
}

Mesh LargestComponent(const Mesh& mesh) {
  std::vector<int> labels;
  const int count = ConnectedComponents(mesh, &labels);
  // One component that every vertex belongs to: nothing to drop.
  if (count <= 1 && !mesh.triangles.empty()) return mesh;
  std::vector<size_t> triangles_per_label(count, 0);
  for (const Eigen::Vector3i& t : mesh.triangles) ++triangles_per_label[labels[t[0]]];
  // Ties go to the lowest label, i.e. the component whose first vertex comes first.
  const int keep =
      static_cast<int>(std::max_element(triangles_per_label.begin(), triangles_per_label.end()) -
                       triangles_per_label.begin());
  std::vector<bool> keep_triangle(mesh.NumTriangles());
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    keep_triangle[t] = labels[mesh.triangles[t][0]] == keep;
  }
  return KeepTriangles(mesh, keep_triangle);
}

int DropNonFiniteVertices(Mesh* mesh) {
  const bool has_normals = mesh->normals.size() == mesh->NumVertices() && !mesh->normals.empty();
  std::vector<bool> bad(mesh->NumVertices(), false);
  int num_bad = 0;
  for (size_t v = 0; v < mesh->NumVertices(); ++v) {
    bad[v] = !IsFinite(mesh->positions[v]) || (has_normals && !IsFinite(mesh->normals[v]));
    num_bad += bad[v];
  }
  if (num_bad == 0) return 0;
  std::vector<bool> keep_triangle(mesh->NumTriangles());
  for (size_t t = 0; t < mesh->triangles.size(); ++t) {
    const Eigen::Vector3i& corners = mesh->triangles[t];
    keep_triangle[t] = !bad[corners[0]] && !bad[corners[1]] && !bad[corners[2]];
  }
  *mesh = KeepTriangles(*mesh, keep_triangle);
  return num_bad;
}

Mesh SubdivideMidpoint(const Mesh& mesh) {
  Mesh out;
  out.positions = mesh.positions;
  const bool has_normals = !mesh.normals.empty();
  if (has_normals) out.normals = mesh.normals;
  out.vertex_properties = mesh.vertex_properties;

  // One midpoint per undirected edge, shared by both triangles.
  std::map<std::pair<int, int>, int> midpoint_of_edge;
  auto midpoint = [&](int a, int b) {
    const std::pair<int, int> key(std::min(a, b), std::max(a, b));
    auto [it, inserted] = midpoint_of_edge.emplace(key, static_cast<int>(out.positions.size()));
    if (!inserted) return it->second;
    out.positions.push_back(0.5 * (mesh.positions[a] + mesh.positions[b]));
    if (has_normals) {
      Eigen::Vector3d n = mesh.normals[a] + mesh.normals[b];
      const double norm = n.norm();
      // Opposite normals average to zero; keep one of them rather than inventing a direction.
      out.normals.push_back(norm > 1e-12 ? Eigen::Vector3d(n / norm) : mesh.normals[a]);
    }
    for (VertexProperty& property : out.vertex_properties) {
      property.values.push_back(0.5f * (property.values[a] + property.values[b]));
    }
    return it->second;
  };

  out.triangles.reserve(4 * mesh.NumTriangles());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const int ab = midpoint(t[0], t[1]);
    const int bc = midpoint(t[1], t[2]);
    const int ca = midpoint(t[2], t[0]);
    out.triangles.emplace_back(t[0], ab, ca);
    out.triangles.emplace_back(ab, t[1], bc);
    out.triangles.emplace_back(ca, bc, t[2]);
    out.triangles.emplace_back(ab, bc, ca);
  }
  return out;
}

double MeanEdgeLength(const Mesh& mesh) {
  // Every triangle edge counts once per triangle (shared edges twice), as the header states.
  double sum = 0.0;
  size_t count = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      sum += (mesh.positions[t[k]] - mesh.positions[t[(k + 1) % 3]]).norm();
      ++count;
    }
  }
  return count == 0 ? 0.0 : sum / static_cast<double>(count);
}

}  // namespace svbrdf::common
