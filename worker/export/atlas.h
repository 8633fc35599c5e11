// A UV atlas for the export (the textures of a result's model.glb and obj/): the mesh is cut into
// charts, each chart is projected onto a plane and the charts are packed into one square texture
// with gutters.
//
// Charts: every triangle is labelled with the one of the six axis directions (+-x, +-y, +-z)
// closest to its face normal (n . axis >= 1/sqrt(3)), labels are smoothed for a few passes
// (a triangle takes the label most of its edge neighbours have, when its normal is still within
// 72 degrees of that axis), and charts grow over shared edges inside one label. A chart is
// projected orthographically onto the plane of its axis, orientation kept (so every chart's UVs
// wind like the 3D triangles seen from outside). A triangle whose projection would overlap a
// triangle already in its chart (possible on folded surfaces) starts a chart of its own, so no
// two triangles of the atlas overlap in UV. Degenerate triangles (area below 1e-12 of the
// bounding box diagonal squared) get a tiny right triangle of their own.
//
// Packing: chart rectangles (in texels, plus `gutter_px` on every side) go onto shelves, tallest
// first; a bisection on the texels-per-metre scale finds the largest scale that fits the square
// `size_px` atlas. Triangles become charts' vertices: a source vertex appears once per chart it
// belongs to (seams are duplicated), and AtlasMesh::source_vertex maps back.
//
// Conventions: UVs are glTF texture coordinates in [0, 1]^2 with (0, 0) at the top-left corner of
// the image and v growing downward; texel (x, y) covers [x, x+1) x [y, y+1) / size_px.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/mesh/mesh.h"

namespace svbrdf::worker {

struct AtlasOptions {
  // Side of the square atlas, texels; in [16, 16384].
  int size_px = 1024;
  // Empty texels kept around each chart (on every side), so that bilinear filtering and the
  // baking's dilation never mix charts; in [1, 64]. Charts are at least 2 * gutter_px apart.
  int gutter_px = 2;
  // Label-smoothing passes (0 turns smoothing off); in [0, 100].
  int smoothing_passes = 3;

  // OK, or InvalidArgument naming the bad field.
  absl::Status Check() const;
};

struct AtlasMesh {
  // Per atlas vertex: the source vertex it copies and its UV (see the conventions above).
  std::vector<int> source_vertex;
  std::vector<Eigen::Vector2d> uv;
  // Triangles over atlas vertices, in the order (and winding) of the source triangles.
  std::vector<Eigen::Vector3i> triangles;
  // Per triangle, its chart (0 .. num_charts-1).
  std::vector<int> triangle_chart;
  int num_charts = 0;
  int size_px = 0;           // the atlas side, texels
  double texels_per_m = 0;   // the packing scale (same for every chart)
  double used_fraction = 0;  // sum of triangle UV areas / atlas area
};

// Builds the atlas of `mesh` (which must validate and have at least one triangle). Errors:
// InvalidArgument for bad options or an invalid/empty mesh; ResourceExhausted when the charts
// cannot fit even at a scale of one texel per chart (more charts than texels: raise size_px).
absl::StatusOr<AtlasMesh> BuildAtlas(const AtlasOptions& options, const common::Mesh& mesh);

// Signed UV area of atlas triangle `t` (positive for the orientation BuildAtlas produces, in the
// u-right / v-down image frame seen as a y-down plane, i.e. counter-clockwise on screen).
double UvSignedArea(const AtlasMesh& atlas, int t);

// Whether the interiors of two UV triangles overlap by more than `eps` (separating-axis test;
// triangles sharing an edge or a corner do not overlap).
bool UvTrianglesOverlap(const Eigen::Vector2d a[3], const Eigen::Vector2d b[3], double eps);

}  // namespace svbrdf::worker
