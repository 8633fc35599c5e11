// The alternation of one geometry's fit (Nam et al. 2018, section 4): basis BRDFs, then blending
// weights, then shading normals, each fitted with the others fixed, and the held-out samples
// judging every round. It starts from a k-means clustering of per-vertex diffuse estimates, or
// from a previous fit (svbrdf_stage.h). Used by RunSvbrdf and the flash calibration.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/brdf/brdf.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/svbrdf_options.h"

namespace svbrdf::worker {

// What one run of alternations works on; all of it outlives the run.
struct FitProblem {
  const SvbrdfOptions* options = nullptr;
  const common::Mesh* mesh = nullptr;
  const std::vector<std::vector<int>>* neighbours = nullptr;  // VertexNeighbours(*mesh)
  const std::vector<Eigen::Vector3d>* geometric = nullptr;    // the mesh's vertex normals
  const Observations* train = nullptr;
  const Observations* test = nullptr;
  double footprint_alpha = 0;  // DeblurWeights' step for SvbrdfOptions::basis_footprint
};

struct FitState {
  common::Materials materials;
  Weights weights;
  std::vector<Eigen::Vector3d> normals;
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();  // room light L_a (observations.h)
  int weight_holes = 0, normal_holes = 0;
  std::vector<uint8_t> weight_hole;  // per vertex: too few samples, weights from neighbours
  int iteration = 0;                 // alternations done (0 = the start)
  double test_rmse = 1e300;
};

struct SvbrdfIteration {
  int iteration = 0;
  double train_rmse = 0;  // over training samples, L' units
  double test_rmse = 0;   // over held-out samples
};

// One run of the alternation: where it is, the best iteration so far, and its history.
struct FitRun {
  int num_bases = 0;
  FitState current, best;
  std::vector<SvbrdfIteration> history;
  bool rose = false;          // the held-out error rose: the run is over, `best` is the result
  std::vector<uint8_t> core;  // vertices the first bases are fitted on (cold starts only)
};

// When a run of alternations stops: after `iterations` more, at the first that raises the
// held-out RMSE, or (converged_gain > 0) at the first that lowers it by less than that fraction.
struct RunLimits {
  int iterations = 0;
  double converged_gain = 0;
};

// A run from the k-means clustering of `train` into `num_bases` (InitialClustering), the shading
// normals starting at `initial_normals`.
FitRun ClusteredRun(int num_bases, const Observations& train,
                    const std::vector<Eigen::Vector3d>& geometric,
                    const std::vector<Eigen::Vector3d>& initial_normals,
                    const common::Progress& progress);

// Alternates bases -> weights -> normals within `limits`, keeping in run->best the iteration
// with the lowest held-out RMSE. Progress goes from 0 to 1 over limits.iterations.
absl::Status Continue(const FitProblem& problem, const RunLimits& limits,
                      const common::Progress& progress, const common::CancelToken& cancel,
                      FitRun* run);

// K-means centres of `points` (k of them, some equal if there are fewer distinct points).
// Deterministic: the lowest within-cluster sum of squares of Lloyd runs from farthest-point
// seeding and from 8 k-means++ seedings with fixed seeds (on a 20000-point subsample), refined on
// all the points. Farthest-point seeding alone puts centres on outliers (a few bright vertices)
// and merges two materials (figures: docs/ACCURACY.md).
std::vector<Eigen::Vector3d> ClusterCentres(const std::vector<Eigen::Vector3d>& points, int k);

// Initial weights: k-means (ClusterCentres) of per-vertex diffuse estimates into B clusters,
// one-hot. Vertices without samples get the most common cluster. If `core` is not null it
// marks, per cluster, the half of its vertices farthest from the other clusters (by the margin
// d(other centre) - d(own centre)): blurred texture makes vertices near material edges
// mixtures, and bases first fitted on them alone converge much more slowly. `description`, if
// not null, receives the centres and their shares of the vertices, for the log.
Weights InitialClustering(const Observations& observations,
                          const std::vector<Eigen::Vector3d>& normals, int num_bases,
                          std::vector<uint8_t>* core = nullptr, std::string* description = nullptr);

}  // namespace svbrdf::worker
