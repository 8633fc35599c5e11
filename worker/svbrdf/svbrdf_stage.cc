#include "worker/svbrdf/svbrdf_stage.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/mesh/closest_point.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

// Splits samples by photo into training and held-out sets, each grouped by vertex.
void SplitObservations(const Observations& all, const std::vector<uint8_t>& is_test,
                       Observations* train, Observations* test) {
  for (const Observation& s : all.samples) (is_test[s.photo] ? test : train)->samples.push_back(s);
  train->Index(all.NumVertices());
  test->Index(all.NumVertices());
}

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

struct FitState {
  common::Materials materials;
  Weights weights;
  std::vector<Eigen::Vector3d> normals;
  int weight_holes = 0, normal_holes = 0;
  std::vector<uint8_t> weight_hole;  // per vertex: too few samples, weights from neighbours
  int iteration = 0;                 // alternations done (0 = the start)
  double test_rmse = 1e300;
};

// One run of the alternation: where it is, the best iteration so far, and its history.
struct FitRun {
  int num_bases = 0;
  FitState current, best;
  std::vector<SvbrdfIteration> history;
  bool rose = false;          // the held-out error rose: the run is over, `best` is the result
  std::vector<uint8_t> core;  // vertices the first bases are fitted on (cold starts only)
};

// A run from the k-means clustering (see InitialClustering).
FitRun ClusteredRun(int num_bases, const Observations& train,
                    const std::vector<Eigen::Vector3d>& geometric,
                    const std::vector<Eigen::Vector3d>& initial_normals,
                    const common::Progress& progress) {
  FitRun run;
  run.num_bases = num_bases;
  run.current.normals = initial_normals;
  std::string description;
  run.current.weights = InitialClustering(train, geometric, num_bases, &run.core, &description);
  progress.Report("svbrdf", 0, absl::StrCat("B=", num_bases, " start: ", description));
  return run;
}

// Alternates bases -> weights -> normals for up to `iterations` more rounds, keeping the round
// with the lowest held-out RMSE; the run ends as soon as that error rises, or, when
// `converged_gain` > 0, when a round lowers it by less than that fraction.
absl::Status Continue(const SvbrdfOptions& options, int iterations, double converged_gain,
                      double footprint_alpha, const common::Mesh& mesh,
                      const std::vector<std::vector<int>>& neighbours, const Observations& train,
                      const Observations& test, const std::vector<Eigen::Vector3d>& geometric,
                      const common::Progress& progress, const common::CancelToken& cancel,
                      FitRun* run) {
  const int num_bases = run->num_bases;
  FitState& state = run->current;
  for (int step = 1; step <= iterations && !run->rose; ++step) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("svbrdf"));
    const int it = state.iteration + 1;
    // The first bases of a cold start come from the clusters' cores only (InitialClustering).
    const Observations* fit_on = &train;
    Observations core_train;
    if (it == 1 && !run->core.empty()) {
      for (const Observation& s : train.samples) {
        if (run->core[s.vertex]) core_train.samples.push_back(s);
      }
      core_train.Index(train.NumVertices());
      if (!core_train.samples.empty()) fit_on = &core_train;
    }
    // The bases are fitted to what the photos saw: the weights deblurred, seen through the
    // photos' footprint (Footprint), the blur the fitted weights carry.
    Weights sharp;
    const Weights* basis_weights = &state.weights;
    Footprint footprint;
    if (options.basis_footprint && footprint_alpha > 0) {
      sharp = state.weights;  // weight_hole is empty before the first weight fit: no holes
      DeblurWeights(neighbours, state.weight_hole, footprint_alpha, &sharp);
      basis_weights = &sharp;
      footprint = {&neighbours, footprint_alpha};
    }
    SVBRDF_ASSIGN_OR_RETURN(state.materials,
                            FitBases(options.basis_fit, options.Lobe(), num_bases, *fit_on,
                                     state.normals, *basis_weights, footprint));
    SVBRDF_ASSIGN_OR_RETURN(WeightFitResult w, FitWeights(options.weight_fit, state.materials,
                                                          train, state.normals, state.weights));
    FillWeightHoles(neighbours, w.hole, &w.weights);
    state.weights = std::move(w.weights);
    state.weight_holes = w.holes;
    state.weight_hole = std::move(w.hole);
    if (options.refine_normals) {
      SVBRDF_ASSIGN_OR_RETURN(
          NormalFitResult n, FitNormals(options.normal_fit, state.materials, train, mesh, geometric,
                                        state.normals, state.weights));
      state.normals = std::move(n.normals);
      state.normal_holes = n.holes;
    }
    state.iteration = it;
    SvbrdfIteration record;
    record.iteration = it;
    record.train_rmse = ModelRmse(state.materials, train, state.normals, state.weights);
    record.test_rmse = ModelRmse(state.materials, test, state.normals, state.weights);
    state.test_rmse = record.test_rmse;
    run->history.push_back(record);
    progress.Report({"svbrdf",
                     static_cast<double>(step) / iterations,
                     absl::StrFormat("B=%d [%d] train RMSE %.5f, test RMSE %.5f", num_bases, it,
                                     record.train_rmse, record.test_rmse),
                     {{"train_rmse", record.train_rmse}, {"test_rmse", record.test_rmse}}});
    const double previous = run->best.test_rmse;
    if (record.test_rmse < previous) {
      run->best = state;
      if (converged_gain > 0 && record.test_rmse > previous * (1 - converged_gain)) break;
    } else {
      run->rose = true;  // held-out error rose: the best iteration is kept
    }
  }
  return absl::OkStatus();
}

// The minimum of the quadratic through f at (0, 0), (+-1, 0), (0, +-1) and (1, 1), at most 2 from
// the origin per axis; where that quadratic is not convex, each axis' parabola on its own.
Eigen::Vector2d QuadraticMinimum(double f00, double fp0, double fm0, double f0p, double f0m,
                                 double fpp) {
  const double bx = 0.5 * (fp0 - fm0), by = 0.5 * (f0p - f0m);
  const double dxx = fp0 + fm0 - 2 * f00, dyy = f0p + f0m - 2 * f00;  // second derivatives
  const double dxy = fpp - f00 - bx - by - 0.5 * dxx - 0.5 * dyy;
  Eigen::Vector2d x;
  if (dxx > 0 && dyy > 0 && dxx * dyy > dxy * dxy) {
    x = Eigen::Matrix2d{{dxx, dxy}, {dxy, dyy}}.inverse() * Eigen::Vector2d(-bx, -by);
  } else {
    // Not convex along an axis: step toward its lower side.
    x.x() = dxx > 0 ? -bx / dxx : (fp0 < fm0 ? 1 : -1);
    x.y() = dyy > 0 ? -by / dyy : (f0p < f0m ? 1 : -1);
  }
  return x.cwiseMax(-2).cwiseMin(2);
}

// SvbrdfOptions::calibrate_flash: the offset across the image plane minimising the training RMSE
// after one alternation from the state `from`, by passes of the six-point quadratic, one per
// step (model units).
absl::StatusOr<common::Flash> CalibrateFlash(
    const SvbrdfOptions& options, const FitState& from, int num_bases, double footprint_alpha,
    const common::Mesh& mesh, const std::vector<std::vector<int>>& neighbours,
    const Observations& train, const std::vector<Eigen::Vector3d>& geometric,
    std::span<const PhotoView> views, const common::Flash& flash, std::span<const double> steps,
    const common::Progress& progress, const common::CancelToken& cancel, double* rmse_before,
    double* rmse_after) {
  Observations none;  // Continue's held-out set: unused here
  none.Index(train.NumVertices());
  int evaluations = 0;
  const int total = 6 * static_cast<int>(steps.size()) + 1;
  const auto flash_at = [&](const Eigen::Vector2d& offset) {
    common::Flash moved = flash;
    moved.position_in_cam.head<2>() += offset;
    return moved;
  };
  const auto rmse_at = [&](const Eigen::Vector2d& offset) -> absl::StatusOr<double> {
    const Observations moved = WithFlash(train, mesh, views, flash, flash_at(offset));
    FitRun trial;
    trial.num_bases = num_bases;
    trial.current = from;
    SVBRDF_RETURN_IF_ERROR(Continue(options, 1, 0, footprint_alpha, mesh, neighbours, moved, none,
                                    geometric, common::Progress(), cancel, &trial));
    const double rmse = trial.history.back().train_rmse;
    ++evaluations;
    progress.Report(
        "svbrdf", static_cast<double>(evaluations) / total,
        absl::StrFormat("flash calibration [%d/%d] offset (%.4g, %.4g): train RMSE %.6f",
                        evaluations, total, offset.x(), offset.y(), rmse));
    return rmse;
  };
  // The best offset evaluated is the answer (the quadratics' minima are evaluated too).
  Eigen::Vector2d best = Eigen::Vector2d::Zero();
  double best_rmse = 1e300;
  const auto evaluate = [&](const Eigen::Vector2d& offset) -> absl::StatusOr<double> {
    SVBRDF_ASSIGN_OR_RETURN(const double rmse, rmse_at(offset));
    if (rmse < best_rmse) {
      best_rmse = rmse;
      best = offset;
    }
    return rmse;
  };
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const double h : steps) {
    SVBRDF_ASSIGN_OR_RETURN(const double f00, evaluate(centre));
    if (evaluations == 1) *rmse_before = f00;
    const Eigen::Vector2d around[5] = {{h, 0}, {-h, 0}, {0, h}, {0, -h}, {h, h}};
    double f[5];
    for (int i = 0; i < 5; ++i) {
      SVBRDF_ASSIGN_OR_RETURN(f[i], evaluate(centre + around[i]));
    }
    centre += h * QuadraticMinimum(f00, f[0], f[1], f[2], f[3], f[4]);
  }
  SVBRDF_RETURN_IF_ERROR(evaluate(centre).status());
  *rmse_after = best_rmse;
  return flash_at(best);
}

// Medians over vertices of the smallest and largest theta_h of their samples, and the fraction
// of vertices that see the highlight's peak (theta_h < 10 degrees).
void SummariseCoverage(const Observations& samples, const std::vector<Eigen::Vector3d>& normals,
                       SvbrdfResult* result) {
  std::vector<double> lowest, highest;
  size_t near_peak = 0;
  for (size_t v = 0; v < samples.NumVertices(); ++v) {
    double lo = 90, hi = 0;
    for (const Observation& s : samples.OfVertex(v)) {
      const Eigen::Vector3d half = (s.to_light + s.to_viewer).cast<double>().normalized();
      const double theta_h =
          std::acos(std::clamp(normals[v].dot(half), -1.0, 1.0)) * 180 / std::numbers::pi;
      lo = std::min(lo, theta_h);
      hi = std::max(hi, theta_h);
    }
    if (samples.OfVertex(v).empty()) continue;
    lowest.push_back(lo);
    highest.push_back(hi);
    near_peak += lo < 10;
  }
  if (lowest.empty()) return;
  result->coverage_min_theta_h_deg = common::Median(lowest);
  result->coverage_max_theta_h_deg = common::Median(highest);
  result->coverage_near_peak_fraction = static_cast<double>(near_peak) / lowest.size();
}

}  // namespace

absl::Status SvbrdfOptions::Check() const {
  if (num_bases < 0 || num_bases > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("num_bases must be 0 (choose) or 1..8, got ", num_bases));
  }
  if (max_bases < 1 || max_bases > 8) {
    return absl::InvalidArgumentError(absl::StrCat("max_bases must be in 1..8, got ", max_bases));
  }
  if (geometry_rounds < 0 || geometry_rounds > 10) {
    return absl::InvalidArgumentError(
        absl::StrCat("geometry_rounds must be in 0..10, got ", geometry_rounds));
  }
  if (!(refine_point_weight >= 0 && refine_point_weight <= 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("refine_point_weight must be in [0, 1000], got ", refine_point_weight));
  }
  if (!(polish_normal_geometric_weight >= 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "polish_normal_geometric_weight must be >= 0, got ", polish_normal_geometric_weight));
  }
  if (!(photo_blur_px >= 0 && photo_blur_px <= 5)) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo_blur_px must be in [0, 5], got ", photo_blur_px));
  }
  if (!(vertex_footprint_px > 0) || max_vertices < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("vertex_footprint_px must be > 0 and max_vertices >= 0, got ",
                     vertex_footprint_px, " and ", max_vertices));
  }
  // Checked here too, although the remesher checks it: the error comes before any work, and the
  // remesher runs only when max_vertices > 0.
  if (remesh_subdivisions < 0 || remesh_subdivisions > common::kMaxRemeshSubdivisionLevels) {
    return absl::InvalidArgumentError(
        absl::StrCat("remesh_subdivisions must be 0 (isotropic remeshing) to ",
                     common::kMaxRemeshSubdivisionLevels, ", got ", remesh_subdivisions));
  }
  if (!(bases_min_gain >= 0 && bases_min_gain < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("bases_min_gain must be in [0, 1), got ", bases_min_gain));
  }
  if (iterations_per_trial < 1 || max_iterations < 1) {
    return absl::InvalidArgumentError("iterations_per_trial and max_iterations must be >= 1");
  }
  if (!(trial_converged_gain >= 0 && trial_converged_gain < 1 && converged_gain >= 0 &&
        converged_gain < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("trial_converged_gain and converged_gain must be in [0, 1), got ",
                     trial_converged_gain, " and ", converged_gain));
  }
  if (!(test_fraction > 0 && test_fraction < 0.5)) {
    return absl::InvalidArgumentError(
        absl::StrCat("test_fraction must be in (0, 0.5), got ", test_fraction));
  }
  if (!(flash_search_step > 0 && flash_search_step <= 0.2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("flash_search_step must be in (0, 0.2], got ", flash_search_step));
  }
  if (!(lobe_theta_max_deg > 5 && lobe_theta_max_deg <= 90)) {
    return absl::InvalidArgumentError(
        absl::StrCat("lobe_theta_max_deg must be in (5, 90], got ", lobe_theta_max_deg));
  }
  SVBRDF_RETURN_IF_ERROR(common::Annotate(Lobe().Validate(), "lobe_model"));
  SVBRDF_RETURN_IF_ERROR(common::Annotate(observations.Check(), "observations"));
  SVBRDF_RETURN_IF_ERROR(common::Annotate(offsets.Check(), "offsets"));
  SVBRDF_RETURN_IF_ERROR(common::Annotate(basis_fit.Check(), "basis_fit"));
  SVBRDF_RETURN_IF_ERROR(common::Annotate(weight_fit.Check(), "weight_fit"));
  return common::Annotate(normal_fit.Check(), "normal_fit");
}

common::LobeModel SvbrdfOptions::Lobe() const {
  common::LobeModel model = lobe_model;
  model.theta_max_rad = lobe_theta_max_deg * std::numbers::pi / 180.0;
  return model;
}

double RadianceScale(const Observations& observations,
                     const std::vector<Eigen::Vector3d>& normals) {
  std::vector<double> estimate;
  estimate.reserve(observations.samples.size());
  for (const Observation& s : observations.samples) {
    const double cos_i = normals[s.vertex].dot(s.to_light.cast<double>());
    if (cos_i > 0.3) estimate.push_back(s.radiance.maxCoeff() * std::numbers::pi / cos_i);
  }
  if (estimate.empty()) return 1;
  const double median = common::Median(std::move(estimate));
  if (!(median > 0)) return 1;
  return median >= 0.01 && median <= 1 ? 1 : median / 0.4;
}

void SplitPhotos(const std::vector<std::string>& names, double test_fraction,
                 std::vector<std::string>* train, std::vector<std::string>* test) {
  std::vector<std::string> sorted = names;
  std::sort(sorted.begin(), sorted.end());
  train->clear();
  test->clear();
  const int period = std::max(2, static_cast<int>(std::lround(1.0 / test_fraction)));
  for (size_t i = 0; i < sorted.size(); ++i) {
    const bool held_out = sorted.size() >= 4 && static_cast<int>(i % period) == period / 2;
    (held_out ? test : train)->push_back(sorted[i]);
  }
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

std::vector<double> DeblurStrengths(const Observations& train, const common::Mesh& mesh,
                                    const std::vector<Eigen::Vector3d>& geometric,
                                    std::span<const PhotoView> views,
                                    const std::vector<std::vector<int>>& neighbours,
                                    double blur_px) {
  std::vector<double> alpha(mesh.NumVertices(), 0.0);
  tbb::parallel_for(size_t{0}, mesh.NumVertices(), [&](size_t v) {
    if (neighbours[v].empty()) return;
    double spacing = 0;
    for (int j : neighbours[v]) spacing += (mesh.positions[j] - mesh.positions[v]).norm();
    spacing /= static_cast<double>(neighbours[v].size());
    double sum = 0, weight = 0;
    for (const Observation& s : train.OfVertex(v)) {
      const PhotoView& view = views[s.photo];
      const double metres_per_px =
          (view.cam_from_world * mesh.positions[v]).z() / view.camera.FocalLength();
      const double c = std::max(0.05, std::abs(geometric[v].dot(s.to_viewer.cast<double>())));
      // The sample's weight c^2 times its blur's stretch (1 + 1/c^2) / 2.
      sum += metres_per_px * metres_per_px * (c * c + 1) / 2;
      weight += c * c;
    }
    if (!(weight > 0) || !(spacing > 0)) return;
    alpha[v] = std::min(1.0, 2 * blur_px * blur_px * sum / weight / (spacing * spacing));
  });
  return alpha;
}

double TypicalEdgeLength(const common::Mesh& mesh, std::span<const PhotoView> views,
                         double footprint_px) {
  std::vector<double> per_view, depths;
  for (const PhotoView& view : views) {
    depths.clear();
    for (const Eigen::Vector3d& p : mesh.positions) {
      const double z = (view.cam_from_world * p).z();
      if (z > 0) depths.push_back(z);
    }
    if (depths.empty() || !(view.camera.FocalLength() > 0)) continue;
    per_view.push_back(common::Median(depths) / view.camera.FocalLength());
  }
  if (per_view.empty()) return 0;
  return footprint_px * common::Median(std::move(per_view));
}

absl::Status CarryOver(const common::Mesh& from, const Weights& weights,
                       const std::vector<Eigen::Vector3d>& normals, const common::Mesh& to,
                       Weights* to_weights, std::vector<Eigen::Vector3d>* to_normals) {
  SVBRDF_ASSIGN_OR_RETURN(auto closest, common::MeshClosestPoint::Create(from));
  const size_t nb = weights.empty() ? 0 : weights[0].size();
  std::vector<std::vector<float>> columns(nb, std::vector<float>(from.NumVertices()));
  for (size_t v = 0; v < from.NumVertices(); ++v) {
    for (size_t b = 0; b < nb; ++b) columns[b][v] = weights[v][b];
  }
  to_weights->assign(to.NumVertices(), std::vector<float>(nb, 0.f));
  to_normals->assign(to.NumVertices(), Eigen::Vector3d::UnitZ());
  tbb::parallel_for(size_t{0}, to.NumVertices(), [&](size_t v) {
    const common::SurfaceSample at = closest->Query(to.positions[v]).sample;
    float sum = 0;
    for (size_t b = 0; b < nb; ++b) {
      (*to_weights)[v][b] =
          static_cast<float>(std::max(0.0, common::InterpolateValue(from, columns[b], at)));
      sum += (*to_weights)[v][b];
    }
    for (size_t b = 0; b < nb; ++b)
      (*to_weights)[v][b] = sum > 0 ? (*to_weights)[v][b] / sum : 1.f / nb;
    (*to_normals)[v] = common::InterpolateNormal(from, normals, at);
  });
  return absl::OkStatus();
}

SvbrdfStart StartFrom(const SvbrdfResult& fit, bool same_mesh) {
  SvbrdfStart start;
  start.mesh = &fit.mesh;
  start.same_mesh = same_mesh;
  start.materials = fit.materials;
  start.weights = fit.fitted_weights;
  start.normals = fit.normals;
  start.radiance_scale = fit.radiance_scale;
  return start;
}

absl::StatusOr<SvbrdfResult> RunSvbrdf(const SvbrdfOptions& options, const common::Mesh& input_mesh,
                                       std::span<const PhotoView> views, const common::Flash& flash,
                                       const PhotoLoader& load, const common::Progress& progress,
                                       const common::CancelToken& cancel,
                                       const SvbrdfStart* start) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (views.size() < 4) {
    return absl::FailedPreconditionError(
        absl::StrCat("the svbrdf stage needs at least 4 registered photos to hold some out, got ",
                     views.size()));
  }
  common::Mesh mesh = input_mesh;
  // Metres per pixel of a typical photo at the object (median depth): sets the vertex spacing
  // and the deblur step.
  const double metres_per_px = TypicalEdgeLength(mesh, views, 1.0);
  if (options.max_vertices > 0 && !(start != nullptr && start->same_mesh)) {
    double edge = options.vertex_footprint_px * metres_per_px;
    // An equilateral mesh of edge e has 2 / (sqrt(3) e^2) vertices per unit area.
    const double area = common::SurfaceArea(mesh);
    const double budget_edge = std::sqrt(2 * area / (std::sqrt(3.0) * options.max_vertices));
    edge = std::max(edge, budget_edge);
    const double current = common::MeanEdgeLength(mesh);
    // Irregular meshes (screened Poisson's) can have the right mean edge and 1.5x the vertices.
    const double expected = 2 * area / (std::sqrt(3.0) * edge * edge);
    // A geometry round's mesh (screened Poisson's) is always remeshed: left as it was when
    // its size happened to be right, its irregular triangles cost `small` 1 dB of held-out PSNR.
    if (edge > 0 && (start != nullptr || std::abs(current - edge) > 0.2 * edge ||
                     std::abs(mesh.NumVertices() - expected) > 0.2 * expected)) {
      progress.Report("svbrdf", 0.0,
                      absl::StrFormat("vertex sampling: remeshing %zu vertices to edges of %.3g "
                                      "(was %.3g)",
                                      mesh.NumVertices(), edge, current));
      common::RemeshOptions remesh;
      remesh.target_edge_m = edge;
      remesh.subdivision_levels = options.remesh_subdivisions;
      SVBRDF_ASSIGN_OR_RETURN(mesh, common::RemeshToEdgeLength(mesh, remesh));
    }
  }
  SvbrdfResult result;
  result.flash = flash;
  const std::vector<Eigen::Vector3d> geometric = common::ComputeVertexNormals(mesh);
  std::vector<std::string> names;
  for (const PhotoView& v : views) names.push_back(v.name);
  SplitPhotos(names, options.test_fraction, &result.train, &result.test);
  std::vector<uint8_t> is_test(views.size(), 0);
  for (size_t k = 0; k < views.size(); ++k) {
    is_test[k] =
        std::find(result.test.begin(), result.test.end(), views[k].name) != result.test.end();
  }
  // The samples under result.flash, divided by the radiance scale (set by the first call), split.
  Observations train, test;
  bool scale_known = start != nullptr;
  if (scale_known) result.radiance_scale = start->radiance_scale;
  const auto collect = [&]() -> absl::Status {
    SVBRDF_ASSIGN_OR_RETURN(
        Observations all, CollectObservations(options.observations, mesh, views, result.flash, load,
                                              progress, cancel));
    if (!scale_known) result.radiance_scale = RadianceScale(all, geometric);
    scale_known = true;
    result.occlusion_rays += all.occlusion_rays;
    result.occlusion_seconds += all.occlusion_seconds;
    if (result.radiance_scale != 1) {
      const float inverse = static_cast<float>(1 / result.radiance_scale);
      for (Observation& s : all.samples) s.radiance *= inverse;
    }
    train = {};
    test = {};
    SplitObservations(all, is_test, &train, &test);
    result.train_samples = train.samples.size();
    result.test_samples = test.samples.size();
    if (train.samples.empty() || test.samples.empty()) {
      return absl::FailedPreconditionError(
          "no usable samples on the mesh: check that the cameras see the mesh and photos are "
          "exposed");
    }
    return absl::OkStatus();
  };
  SVBRDF_RETURN_IF_ERROR(collect());
  const std::vector<Eigen::Vector3d> initial =
      mesh.normals.size() == mesh.NumVertices() ? mesh.normals : geometric;
  const auto neighbours = VertexNeighbours(mesh);
  // The photos' blur on this mesh, alpha from the blur in pixels and the vertex spacing in
  // pixels (DeblurWeights, Footprint).
  const double spacing_px = metres_per_px > 0 ? common::MeanEdgeLength(mesh) / metres_per_px : 0;
  const double deblur_alpha =
      spacing_px > 0 ? std::min(1.0, 2 * std::pow(options.photo_blur_px / spacing_px, 2)) : 0;

  FitRun fit;
  if (start != nullptr) {
    // Geometry round: the previous fit carried over to this mesh, B fixed.
    fit.num_bases = static_cast<int>(start->materials.bases.size());
    fit.current.materials = start->materials;
    if (start->same_mesh) {
      fit.current.weights = start->weights;
      fit.current.normals = start->normals;
    } else {
      SVBRDF_RETURN_IF_ERROR(CarryOver(*start->mesh, start->weights, start->normals, mesh,
                                       &fit.current.weights, &fit.current.normals));
    }
  } else if (options.num_bases > 0) {
    fit = ClusteredRun(options.num_bases, train, geometric, initial, progress);
  } else {
    // B trials, each run until its held-out error stops falling by trial_converged_gain (so that
    // B is compared between converged fits, not between fits of different speeds); the chosen
    // trial's run goes on as the final fit.
    std::vector<FitRun> trials;
    size_t chosen = 0;  // the last B that gained bases_min_gain over the one before
    for (int b = 1; b <= options.max_bases; ++b) {
      FitRun trial = ClusteredRun(b, train, geometric, initial, progress);
      SVBRDF_RETURN_IF_ERROR(Continue(options, options.iterations_per_trial,
                                      options.trial_converged_gain, deblur_alpha, mesh, neighbours,
                                      train, test, geometric, progress, cancel, &trial));
      result.bases_trials.emplace_back(b, trial.best.test_rmse);
      trials.push_back(std::move(trial));
      if (b > 1 && trials[b - 1].best.test_rmse >
                       trials[b - 2].best.test_rmse * (1 - options.bases_min_gain)) {
        break;
      }
      chosen = b - 1;
    }
    fit = std::move(trials[chosen]);
  }
  if (options.calibrate_flash) {
    if (start == nullptr && options.num_bases > 0) {  // converge as a B trial would first
      SVBRDF_RETURN_IF_ERROR(Continue(options, options.iterations_per_trial,
                                      options.trial_converged_gain, deblur_alpha, mesh, neighbours,
                                      train, test, geometric, progress, cancel, &fit));
    }
    // Steps from the typical camera distance (metres per pixel times the median focal length);
    // a geometry round refines the offset it was given with the smaller step only.
    std::vector<double> focals;
    for (const PhotoView& v : views) focals.push_back(v.camera.FocalLength());
    const double step = options.flash_search_step * metres_per_px * common::Median(focals);
    std::vector<double> steps = {step, step / 3};
    if (start != nullptr) steps.erase(steps.begin());
    const FitState& from = start == nullptr ? fit.best : fit.current;
    SVBRDF_ASSIGN_OR_RETURN(
        result.flash, CalibrateFlash(options, from, fit.num_bases, deblur_alpha, mesh, neighbours,
                                     train, geometric, views, result.flash, steps, progress, cancel,
                                     &result.flash_rmse_before, &result.flash_rmse_after));
    result.flash_calibrated = true;
    // The samples again under the calibrated flash (visibility too). A cold start goes on from
    // its best state, judged anew on the new held-out samples.
    SVBRDF_RETURN_IF_ERROR(collect());
    if (start == nullptr) {
      fit.current = fit.best;
      fit.rose = false;
      fit.best.test_rmse = fit.current.test_rmse =
          ModelRmse(fit.best.materials, test, fit.best.normals, fit.best.weights);
    }
  }
  SVBRDF_RETURN_IF_ERROR(Continue(options, options.max_iterations - fit.current.iteration,
                                  options.converged_gain, deblur_alpha, mesh, neighbours, train,
                                  test, geometric, progress, cancel, &fit));
  if (fit.best.iteration == 0) {
    return absl::InternalError("the svbrdf fit ran no iteration (max_iterations too small?)");
  }
  if (options.offsets.range_px > 0) {
    SVBRDF_ASSIGN_OR_RETURN(
        result.offsets,
        PhotometricOffsets(options.offsets, options.observations, mesh, geometric, neighbours,
                           metres_per_px, fit.best.materials, train, fit.best.normals, views,
                           result.flash, result.radiance_scale, load, progress, cancel));
    result.refined_positions = mesh.positions;
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      result.refined_positions[v] += result.offsets.offsets[v] * geometric[v];
    }
  }
  // The weights were fitted to point lookups of blurred photos: one deconvolution step for that
  // blur (DeblurWeights).
  result.fitted_weights = fit.best.weights;
  if (options.deblur_per_vertex && options.photo_blur_px > 0) {
    const std::vector<double> alphas =
        DeblurStrengths(train, mesh, geometric, views, neighbours, options.photo_blur_px);
    DeblurWeights(neighbours, fit.best.weight_hole, alphas, &fit.best.weights);
    result.deblur_alpha = common::Median(alphas);
  } else {
    result.deblur_alpha = deblur_alpha;
    DeblurWeights(neighbours, fit.best.weight_hole, result.deblur_alpha, &fit.best.weights);
  }
  // (Refitting the bases to the deblurred weights was tried: lobe_err_rel 0.218 -> 0.233 and
  // held-out PSNR -0.1 dB on `demo`, so the bases stay those of the blurred fit.)
  result.mesh = std::move(mesh);
  result.mesh.normals = fit.best.normals;
  result.materials = std::move(fit.best.materials);
  result.weights = std::move(fit.best.weights);
  result.normals = std::move(fit.best.normals);
  result.history = std::move(fit.history);
  result.best_iteration = fit.best.iteration;
  result.weight_holes = fit.best.weight_holes;
  result.normal_holes = fit.best.normal_holes;
  SummariseCoverage(train, result.normals, &result);
  return result;
}

}  // namespace svbrdf::worker
