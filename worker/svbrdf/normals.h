// Per-vertex shading normals (Nam et al. 2018, section 4.3): with bases and weights fixed, each
// vertex's normal minimises its photometric error plus two regularisers, toward the geometric
// normal and toward its neighbours' current normals. A small Gauss-Newton solve in the tangent
// plane, two unknowns per vertex.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/mesh/mesh.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/observations.h"

namespace svbrdf::worker {

struct NormalFitOptions {
  // Regulariser weights, relative to the vertex's data term (sum of squared samples), per unit
  // squared normal difference: toward the geometric normal, and toward the mean of neighbours.
  // Both >= 0; defaults 0.02. The geometric pull is loose because the geometry rounds' Poisson
  // needs the fitted normals to move an MVS surface; the polish
  // (SvbrdfOptions::polish_normal_geometric_weight) firms them for the output (figures:
  // docs/ACCURACY.md, "Why the svbrdf defaults").
  double geometric_weight = 0.02;
  double smoothness_weight = 0.02;
  int iterations = 8;             // Gauss-Newton steps per vertex
  int min_samples = 3;            // fewer: the normal stays as it was (a coverage hole)
  double max_deviation_deg = 60;  // from the geometric normal; larger fits are rejected
  absl::Status Check() const;     // names the bad field
};

struct NormalFitResult {
  std::vector<Eigen::Vector3d> normals;  // unit, one per vertex
  int holes = 0;                         // vertices left unchanged for lack of samples
  double mean_change_deg = 0;            // mean angle between input and output normals
};

// `samples.normals` are the shading normals to refine (with the weights as they are);
// `geometric` the mesh's face-derived normals.
absl::StatusOr<NormalFitResult> FitNormals(const NormalFitOptions& options,
                                           const common::Materials& materials,
                                           const VertexSamples& samples, const common::Mesh& mesh,
                                           const std::vector<Eigen::Vector3d>& geometric);

// One-ring neighbours of every vertex (through shared triangles), sorted.
std::vector<std::vector<int>> VertexNeighbours(const common::Mesh& mesh);

}  // namespace svbrdf::worker
