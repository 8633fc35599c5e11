#include "worker/svbrdf/alternation.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

// Weights of hole vertices from their neighbours, a few rounds of averaging.
void FillWeightHoles(const std::vector<std::vector<int>>& neighbours, std::vector<uint8_t> hole,
                     Weights* weights) {
  for (int round = 0; round < 50; ++round) {
    bool any = false;
    std::vector<uint8_t> next = hole;
    for (size_t v = 0; v < hole.size(); ++v) {
      if (!hole[v]) continue;
      std::vector<float> sum((*weights)[v].size(), 0.f);
      int count = 0;
      for (int j : neighbours[v]) {
        if (hole[j]) continue;
        for (size_t b = 0; b < sum.size(); ++b) sum[b] += (*weights)[j][b];
        ++count;
      }
      if (count == 0) {
        any = true;
        continue;
      }
      for (size_t b = 0; b < sum.size(); ++b) (*weights)[v][b] = sum[b] / count;
      next[v] = 0;
    }
    hole = std::move(next);
    if (!any) break;
  }
}

int NearestCentre(const std::vector<Eigen::Vector3d>& centres, const Eigen::Vector3d& p) {
  int best = 0;
  for (int k = 1; k < static_cast<int>(centres.size()); ++k) {
    if ((p - centres[k]).squaredNorm() < (p - centres[best]).squaredNorm()) best = k;
  }
  return best;
}

// Lloyd iterations from `centres`; returns the points' summed squared distance to their centres.
double Lloyd(const std::vector<Eigen::Vector3d>& points, int iterations,
             std::vector<Eigen::Vector3d>* centres) {
  const size_t k = centres->size();
  for (int round = 0; round < iterations; ++round) {
    std::vector<Eigen::Vector3d> sum(k, Eigen::Vector3d::Zero());
    std::vector<int> count(k, 0);
    for (const auto& p : points) {
      const int c = NearestCentre(*centres, p);
      sum[c] += p;
      ++count[c];
    }
    for (size_t c = 0; c < k; ++c) {
      if (count[c] > 0) (*centres)[c] = sum[c] / count[c];
    }
  }
  double sse = 0;
  for (const auto& p : points) sse += (p - (*centres)[NearestCentre(*centres, p)]).squaredNorm();
  return sse;
}

// The samples of the clusters' cores (InitialClustering), which a cold start's first bases are
// fitted on; empty when there are none.
Observations CoreSamples(const Observations& train, const std::vector<uint8_t>& core) {
  Observations on_core;
  for (const Observation& s : train.samples) {
    if (core[s.vertex]) on_core.samples.push_back(s);
  }
  on_core.Index(train.NumVertices());
  return on_core;
}

// One alternation: bases (and the room light), weights (holes filled from the neighbours),
// shading normals.
absl::Status Alternate(const FitProblem& problem, const Observations& fit_bases_on, int num_bases,
                       FitState* state) {
  const SvbrdfOptions& options = *problem.options;
  const auto& neighbours = *problem.neighbours;
  // The bases are fitted to what the photos saw: the weights deblurred, seen through the
  // photos' footprint (Footprint), the blur the fitted weights carry.
  Weights sharp;
  const Weights* basis_weights = &state->weights;
  Footprint footprint;
  if (options.basis_footprint && problem.footprint_alpha > 0) {
    sharp = state->weights;  // weight_hole is empty before the first weight fit: no holes
    DeblurWeights(neighbours, state->weight_hole, problem.footprint_alpha, &sharp);
    basis_weights = &sharp;
    footprint = {&neighbours, problem.footprint_alpha};
  }
  SVBRDF_ASSIGN_OR_RETURN(state->materials,
                          FitBases(options.basis_fit, options.Lobe(), num_bases,
                                   {fit_bases_on, state->normals, *basis_weights, state->ambient},
                                   footprint, options.fit_ambient ? &state->ambient : nullptr));
  SVBRDF_ASSIGN_OR_RETURN(
      WeightFitResult w,
      FitWeights(options.weight_fit, state->materials,
                 {*problem.train, state->normals, state->weights, state->ambient}, &neighbours));
  FillWeightHoles(neighbours, w.hole, &w.weights);
  state->weights = std::move(w.weights);
  state->weight_holes = w.holes;
  state->weight_hole = std::move(w.hole);
  if (options.refine_normals) {
    SVBRDF_ASSIGN_OR_RETURN(NormalFitResult n, FitNormals(options.normal_fit, state->materials,
                                                          {*problem.train, state->normals,
                                                           state->weights, state->ambient},
                                                          *problem.mesh, *problem.geometric));
    state->normals = std::move(n.normals);
    state->normal_holes = n.holes;
  }
  return absl::OkStatus();
}

}  // namespace

FitRun ClusteredRun(int num_bases, const Observations& train,
                    const std::vector<Eigen::Vector3d>& geometric,
                    const std::vector<Eigen::Vector3d>& initial_normals,
                    const common::Progress& progress) {
  FitRun run;
  run.num_bases = num_bases;
  run.current.normals = initial_normals;
  std::string description;
  run.current.weights = InitialClustering(train, geometric, num_bases, &run.core, &description);
  progress.Report(common::Stage::kSvbrdf, 0,
                  absl::StrCat("B=", num_bases, " start: ", description));
  return run;
}

absl::Status Continue(const FitProblem& problem, const RunLimits& limits,
                      const common::Progress& progress, const common::CancelToken& cancel,
                      FitRun* run) {
  FitState& state = run->current;
  for (int step = 1; step <= limits.iterations && !run->rose; ++step) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("svbrdf"));
    const int it = state.iteration + 1;
    // The first bases of a cold start come from the clusters' cores only (InitialClustering).
    Observations core_train;
    if (it == 1 && !run->core.empty()) core_train = CoreSamples(*problem.train, run->core);
    const Observations& fit_bases_on = core_train.samples.empty() ? *problem.train : core_train;
    SVBRDF_RETURN_IF_ERROR(Alternate(problem, fit_bases_on, run->num_bases, &state));
    state.iteration = it;
    SvbrdfIteration record;
    record.iteration = it;
    record.train_rmse =
        ModelRmse(state.materials, *problem.train, state.normals, state.weights, state.ambient);
    record.test_rmse =
        ModelRmse(state.materials, *problem.test, state.normals, state.weights, state.ambient);
    state.test_rmse = record.test_rmse;
    run->history.push_back(record);
    progress.Report({common::Stage::kSvbrdf,
                     static_cast<double>(step) / limits.iterations,
                     absl::StrFormat("B=%d [%d] train RMSE %.5f, test RMSE %.5f", run->num_bases,
                                     it, record.train_rmse, record.test_rmse),
                     {{"train_rmse", record.train_rmse}, {"test_rmse", record.test_rmse}}});
    const double previous = run->best.test_rmse;
    if (record.test_rmse < previous) {
      run->best = state;
      if (limits.converged_gain > 0 && record.test_rmse > previous * (1 - limits.converged_gain)) {
        break;
      }
    } else {
      run->rose = true;  // held-out error rose: the best iteration is kept
    }
  }
  return absl::OkStatus();
}

std::vector<Eigen::Vector3d> ClusterCentres(const std::vector<Eigen::Vector3d>& points, int k) {
  if (points.empty() || k < 1) return {};
  // The restarts run on an even subsample; the winner is then refined on all the points.
  constexpr size_t kSubsample = 20000;
  constexpr int kRestarts = 8;
  std::vector<Eigen::Vector3d> sample;
  const size_t stride = std::max<size_t>(1, points.size() / kSubsample);
  for (size_t i = 0; i < points.size(); i += stride) sample.push_back(points[i]);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : sample) mean += p;
  mean /= sample.size();
  // Start 0: farthest-point seeding from the mean. Starts 1..kRestarts: k-means++ (seeds drawn
  // with probability proportional to the squared distance), from fixed seeds.
  std::vector<Eigen::Vector3d> best;
  double best_sse = 1e300;
  for (int start = 0; start <= kRestarts; ++start) {
    std::mt19937 rng(start);
    std::vector<Eigen::Vector3d> centres = {
        start == 0 ? mean
                   : sample[std::uniform_int_distribution<size_t>(0, sample.size() - 1)(rng)]};
    std::vector<double> d2(sample.size(), 1e300);  // to the nearest centre so far
    while (static_cast<int>(centres.size()) < k) {
      double total = 0;
      for (size_t i = 0; i < sample.size(); ++i) {
        total += d2[i] = std::min(d2[i], (sample[i] - centres.back()).squaredNorm());
      }
      size_t pick = 0;
      if (start == 0) {
        pick = std::max_element(d2.begin(), d2.end()) - d2.begin();
      } else {
        double u = std::uniform_real_distribution<double>(0, total)(rng);
        while (pick + 1 < sample.size() && u >= d2[pick]) u -= d2[pick++];
      }
      centres.push_back(sample[pick]);
    }
    const double sse = Lloyd(sample, 30, &centres);
    if (sse < best_sse) {
      best_sse = sse;
      best = std::move(centres);
    }
  }
  Lloyd(points, 30, &best);
  return best;
}

Weights InitialClustering(const Observations& observations,
                          const std::vector<Eigen::Vector3d>& normals, int num_bases,
                          std::vector<uint8_t>* core, std::string* description) {
  const size_t nv = observations.NumVertices();
  // Per-vertex diffuse estimate: the per-channel median of L' pi / cos_i (robust to highlights).
  std::vector<Eigen::Vector3d> estimate(nv, Eigen::Vector3d::Constant(-1));
  std::vector<double> channel;
  for (size_t v = 0; v < nv; ++v) {
    const auto samples = observations.OfVertex(v);
    if (samples.empty()) continue;
    for (int c = 0; c < 3; ++c) {
      channel.clear();
      for (const Observation& s : samples) {
        const double cos_i = std::max(0.05, normals[v].dot(s.to_light.cast<double>()));
        channel.push_back(s.radiance[c] * std::numbers::pi / cos_i);
      }
      estimate[v][c] = common::Median(channel);
    }
  }
  std::vector<Eigen::Vector3d> points;
  for (const auto& e : estimate) {
    if (e.x() >= 0) points.push_back(e);
  }
  Weights weights(nv, std::vector<float>(num_bases, 0.f));
  if (points.empty()) {
    for (auto& w : weights) w[0] = 1.f;
    return weights;
  }
  const std::vector<Eigen::Vector3d> centres = ClusterCentres(points, num_bases);
  const auto nearest = [&](const Eigen::Vector3d& p) { return NearestCentre(centres, p); };
  std::vector<int> population(num_bases, 0);
  for (const auto& p : points) ++population[nearest(p)];
  const int common_cluster =
      static_cast<int>(std::max_element(population.begin(), population.end()) - population.begin());
  for (size_t v = 0; v < nv; ++v) {
    weights[v][estimate[v].x() >= 0 ? nearest(estimate[v]) : common_cluster] = 1.f;
  }
  if (description != nullptr) {
    *description = absl::StrCat(num_bases, " cluster(s) of diffuse estimates:");
    for (size_t k = 0; k < centres.size(); ++k) {
      absl::StrAppendFormat(description, " (%.3f, %.3f, %.3f) %.1f%%", centres[k].x(),
                            centres[k].y(), centres[k].z(), 100.0 * population[k] / points.size());
    }
  }
  if (core != nullptr) {
    core->assign(nv, 0);
    std::vector<std::vector<std::pair<double, size_t>>> margins(num_bases);
    for (size_t v = 0; v < nv; ++v) {
      if (estimate[v].x() < 0) continue;
      const int own = nearest(estimate[v]);
      double other = 1e300;  // stays so with one cluster: all of it is core
      for (int k = 0; k < num_bases; ++k) {
        if (k != own) other = std::min(other, (estimate[v] - centres[k]).norm());
      }
      margins[own].emplace_back(other - (estimate[v] - centres[own]).norm(), v);
    }
    for (auto& cluster : margins) {
      std::sort(cluster.begin(), cluster.end());
      const size_t first = num_bases == 1 ? 0 : cluster.size() / 2;
      for (size_t i = first; i < cluster.size(); ++i) (*core)[cluster[i].second] = 1;
    }
  }
  return weights;
}

}  // namespace svbrdf::worker
