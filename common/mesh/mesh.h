// Indexed triangle mesh with optional per-vertex shading normals and named per-vertex float
// properties (e.g. the blending weights w0..w{B-1} of the native model, docs/FORMATS.md).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace svbrdf::common {

// A named float attribute with one value per vertex.
struct VertexProperty {
  std::string name;
  std::vector<float> values;  // size == Mesh::positions.size()
};

struct Mesh {
  std::vector<Eigen::Vector3d> positions;  // metres, world frame
  // Per-vertex unit normals; either empty or one per vertex.
  std::vector<Eigen::Vector3d> normals;
  // Counter-clockwise seen from outside (right-hand rule gives the outward normal).
  std::vector<Eigen::Vector3i> triangles;
  // Extra per-vertex properties, written to PLY in this order after x y z [nx ny nz].
  std::vector<VertexProperty> vertex_properties;

  size_t NumVertices() const { return positions.size(); }
  size_t NumTriangles() const { return triangles.size(); }

  // Returns the property called `name`, or nullptr.
  const VertexProperty* FindProperty(const std::string& name) const;
  VertexProperty* FindProperty(const std::string& name);

  // OK when every index is in range, normals and properties have one entry per vertex and no
  // position is NaN/inf. The message names the first violation.
  absl::Status Validate() const;
};

// Unnormalised face normal (length = 2 * area).
Eigen::Vector3d FaceNormalScaled(const Mesh& mesh, int triangle);

// Area-weighted vertex normals from the faces, unit length (zero-area neighbourhoods get +z).
std::vector<Eigen::Vector3d> ComputeVertexNormals(const Mesh& mesh);

// Total surface area in square metres.
double SurfaceArea(const Mesh& mesh);

// Axis-aligned bounding box of the positions.
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-1e300);
  Eigen::Vector3d Diagonal() const { return max - min; }
};
Aabb BoundingBox(const Mesh& mesh);

// Labels vertices by connected component (through shared triangles); returns the number of
// components and writes one label per vertex (isolated vertices are components of their own).
int ConnectedComponents(const Mesh& mesh, std::vector<int>* vertex_labels);

// Keeps only the component with the most triangles (drops unreferenced vertices).
Mesh LargestComponent(const Mesh& mesh);

// Keeps the triangles with keep_triangle[t] (one flag per triangle) and the vertices they use,
// renumbered in order of first use; normals and properties follow their vertices.
Mesh KeepTriangles(const Mesh& mesh, const std::vector<bool>& keep_triangle);

// Drops the vertices whose position (or normal, when there are normals) is not finite, the
// triangles that use them and the vertices left unreferenced; returns how many were non-finite.
// Meant for third-party meshes: colmap's poisson_mesher now and then writes a NaN vertex.
int DropNonFiniteVertices(Mesh* mesh);

// Splits every triangle into four (midpoint subdivision); normals and properties are
// interpolated (normals renormalised).
Mesh SubdivideMidpoint(const Mesh& mesh);

// Remeshes so that edges are about `target_edge_m` long: splits edges longer than 4/3 of it,
// collapses edges shorter than 4/5 of it, flips edges toward valence 6 and smooths tangentially,
// for `iterations` rounds. Properties and normals are carried over by interpolation. Keeps the
// surface within a small fraction of the edge length of the input.
//
// Details (isotropic remeshing after Botsch & Kobbelt 2004; RemeshOptions below has the knobs):
// - Moved vertices are projected onto the closest point of the input surface; their normals and
//   properties are interpolated (barycentrically) from the input triangle they land on, normals
//   renormalised. The output has normals iff the input has them, and the same properties in the
//   same order.
// - Vertices on the boundary, on non-manifold edges or fans, and on creases (input edges whose
//   face normals differ by more than RemeshOptions::crease_angle_deg, where the crease edges form
//   chains that do not dangle) never move and are never removed; boundary and crease edges are
//   only split, so the boundary and the creases are kept exactly.
// - Collapses and flips that would fold, flip or crush (angle below ~1 degree) a triangle or
//   break the manifold are skipped, so a closed manifold input stays closed and manifold.
// - Unreferenced input vertices and triangles that repeat a corner are dropped.
// Errors (InvalidArgument, nothing computed): target_edge_m <= 0 or not finite, iterations < 1,
// an invalid mesh (Validate() fails), a mesh without triangles, or a target so short that the
// result would exceed 50 million triangles. Cost: about 1 s per 100k output triangles (5
// iterations, one core).
absl::StatusOr<Mesh> RemeshToEdgeLength(const Mesh& mesh, double target_edge_m, int iterations = 5);

// The most levels of subdivision RemeshOptions accepts: at 4 the coarse mesh's edges are already
// 16x the target, too coarse to follow most objects' shapes.
inline constexpr int kMaxRemeshSubdivisionLevels = 4;

// Options of the RemeshToEdgeLength overload below.
struct RemeshOptions {
  // Target edge length in metres; must be > 0.
  double target_edge_m = 0.0;
  // Rounds of split / collapse / flip / smooth; must be >= 1. 5 is usually converged.
  int iterations = 5;
  // Input edges whose two face normals differ by more than this many degrees are creases, kept as
  // they are (see above). 180 turns crease detection off; must be > 0.
  double crease_angle_deg = 60.0;
  // 0: isotropic remeshing alone; about 80% of its vertices have valence 6 on a screened Poisson
  // mesh. k in 1..kMaxRemeshSubdivisionLevels: semi-regular instead. The input is remeshed
  // isotropically to 2^k times the target edge, every triangle is split into 4, k times, and the
  // vertices are relaxed tangentially on the input surface (`iterations` rounds). Every vertex
  // but the coarse mesh's then has valence 6 (about 99% at k = 2).
  int subdivision_levels = 0;

  // OK, or InvalidArgument naming the bad field.
  absl::Status Validate() const;
};

// As above, with every option explicit.
absl::StatusOr<Mesh> RemeshToEdgeLength(const Mesh& mesh, const RemeshOptions& options);

// Mean edge length (metres) over all triangle edges.
double MeanEdgeLength(const Mesh& mesh);

}  // namespace svbrdf::common
