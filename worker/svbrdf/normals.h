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
  // The geometric normal is the Poisson surface of the previous round's shading normals, so a
  // firm pull keeps the two consistent. svbrdf stage on `demo` from one MVS mesh, geometric
  // weight 0.005 / 0.02 / 0.05 / 0.1 / 0.2: held-out 32.70 / 33.10 / 33.38 / 33.47 / 33.43 dB,
  // normal error 2.84 / 2.72 / 2.59 / 2.40 / 2.18 deg. Smoothness 0.005 / 0.05 at 0.1: the same.
  // With the flash calibrated, the stage with its geometry rounds from one MVS mesh, 0.1 / 0.3 /
  // 1.0: 34.54 / 34.60 / 34.46 dB, normal error 0.99 / 0.82 / 0.75 deg; from a second MVS mesh
  // 0.1 / 0.3: 34.66 / 34.64 dB, 1.00 / 0.83 deg (better normals, no PSNR). On the TRUE mesh
  // without rounds 1.0 is far better (36.04 -> 36.40 dB, 0.93 -> 0.37 deg; the true normals give
  // 36.50): the fitted normals carry ~0.9 deg of the weights' errors, but the rounds' Poisson
  // needs them to move an MVS surface. Since the polish (SvbrdfOptions::
  // polish_normal_geometric_weight, 1) firms them for the output, the rounds run looser: svbrdf
  // stage from one MVS mesh, 0.1 / 0.05 / 0.02: 35.01 / 35.00 / 35.11 dB, albedo_rmse_scaled
  // 0.0299 / 0.0295 / 0.0299; with each round judged polished, 0.02: 35.13 dB, 0.0296.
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
