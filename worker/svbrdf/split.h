// A start for B+1 bases from a fit with B: one basis split in two by what its vertices' samples
// say about its lobe. The k-means start clusters diffuse estimates only, so materials of one
// albedo (a black lacquer, a dark metal, a rubber) share one basis and its lobe is their average;
// each of their vertices is explained better by a sharper or a broader (or a brighter or a
// dimmer) version of it, and that choice, pooled over a vertex's neighbourhood and carried to
// the vertices whose samples cannot tell, separates them (Linde-Buzo-Gray's split of a centroid,
// with the lobe as the centroid).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "worker/svbrdf/alternation.h"

namespace svbrdf::worker {

// Thresholds of SplitRun.
struct SplitOptions {
  // The split is made only if the basis' vertices disagree about the versions by at least this
  // (their pooled cost differences, relative to their pooled costs): below it, the run it starts
  // would cost a trial's time for a basis the held-out error will not keep.
  double min_disagreement = 0.01;
  // A vertex takes a version only if its neighbourhood's costs under the two differ by at least
  // this fraction of their sum; the others take their nearest decided vertex's.
  double min_contrast = 0.02;
  // And each version must take at least this share of the basis's vertices.
  double min_share = 0.05;
};

// The split start from `from.best` (B bases): the basis and version pair its vertices disagree
// about most, its vertices assigned to the two versions, the other weights kept, the normals
// reset to `initial_normals`. Nullopt when none reaches SplitOptions::min_disagreement.
// `description` gets what was split and why, for the log.
std::optional<FitRun> SplitRun(const FitProblem& problem, const FitRun& from,
                               const std::vector<Eigen::Vector3d>& initial_normals,
                               const SplitOptions& options, std::string* description);

// The lobe of `basis` made `factor` times narrower (factor > 1) or wider (< 1) in theta_h with its
// energy kept: T'(theta) = factor^2 T(factor theta).
common::BasisBrdf ScaledLobeWidth(const common::BasisBrdf& basis, const common::LobeModel& model,
                                  double factor);

}  // namespace svbrdf::worker
