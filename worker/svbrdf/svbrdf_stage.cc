#include "worker/svbrdf/svbrdf_stage.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/mesh/closest_point.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/flash_calibration.h"
#include "worker/svbrdf/split.h"

namespace svbrdf::worker {
namespace {

// Splits samples by photo into training and held-out sets, each grouped by vertex.
void SplitObservations(const Observations& all, const std::vector<uint8_t>& is_test,
                       Observations* train, Observations* test) {
  for (const Observation& s : all.samples) (is_test[s.photo] ? test : train)->samples.push_back(s);
  train->Index(all.NumVertices());
  test->Index(all.NumVertices());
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

// Shares of RunSvbrdf's progress, in order (forward only, whichever steps run).
constexpr double kSampled = 0.1, kStarted = 0.45, kCalibrated = 0.6, kFitted = 0.95;

// Vertex sampling (SvbrdfOptions::vertex_footprint_px): the mesh remeshed to edges of about that
// many pixels of a typical photo (`metres_per_px`), within the vertex budget. A geometry round's
// mesh (screened Poisson's) is always remeshed: left as it was when its size happened to be
// right, its irregular triangles cost detail (figures: docs/ACCURACY.md); a polish (same_mesh)
// keeps its mesh.
absl::StatusOr<common::Mesh> SampleVertices(const SvbrdfOptions& options, const common::Mesh& mesh,
                                            const SvbrdfStart* start, double metres_per_px,
                                            const common::Progress& progress) {
  if (options.max_vertices <= 0 || (start != nullptr && start->same_mesh)) return mesh;
  double edge = options.vertex_footprint_px * metres_per_px;
  // An equilateral mesh of edge e has 2 / (sqrt(3) e^2) vertices per unit area.
  const double area = common::SurfaceArea(mesh);
  const double budget_edge = std::sqrt(2 * area / (std::sqrt(3.0) * options.max_vertices));
  edge = std::max(edge, budget_edge);
  const double current = common::MeanEdgeLength(mesh);
  // Irregular meshes (screened Poisson's) can have the right mean edge and 1.5x the vertices.
  const double expected = 2 * area / (std::sqrt(3.0) * edge * edge);
  const bool near_already = std::abs(current - edge) <= 0.2 * edge &&
                            std::abs(mesh.NumVertices() - expected) <= 0.2 * expected;
  if (!(edge > 0) || (start == nullptr && near_already)) return mesh;
  progress.Report(common::Stage::kSvbrdf, 0.0,
                  absl::StrFormat("vertex sampling: remeshing %zu vertices to edges of %.3g "
                                  "(was %.3g)",
                                  mesh.NumVertices(), edge, current));
  common::RemeshOptions remesh;
  remesh.target_edge_m = edge;
  remesh.subdivision_levels = options.remesh_subdivisions;
  return common::RemeshToEdgeLength(mesh, remesh);
}

// SvbrdfOptions::min_observed_fraction: the share of vertices with enough training samples.
absl::Status CheckObserved(const SvbrdfOptions& options, const Observations& train,
                           SvbrdfResult* result) {
  const size_t nv = train.NumVertices();
  size_t observed = 0;
  for (size_t v = 0; v < nv; ++v) {
    observed += static_cast<int>(train.OfVertex(v).size()) >= options.weight_fit.min_samples;
  }
  result->observed_vertex_fraction = nv > 0 ? static_cast<double>(observed) / nv : 0;
  if (result->observed_vertex_fraction >= options.min_observed_fraction) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrFormat(
      "only %zu of %zu mesh vertices (%.1f%%) are seen by at least %d training photos "
      "(svbrdf.min_observed_fraction %.2f): the mesh faces away from the cameras, or most of it "
      "lies outside the photos (a room around the object); check init/mesh.ply against the "
      "photos, and that the photos cover the object from all around",
      observed, nv, 100 * result->observed_vertex_fraction, options.weight_fit.min_samples,
      options.min_observed_fraction));
}

// The samples of one mesh under a flash, divided by the radiance scale (set by the first
// collection unless a start gives it) and split into training and held-out sets.
class SampleCollector {
 public:
  SampleCollector(const SvbrdfOptions& options, const common::Mesh& mesh, const FitInputs& inputs,
                  const std::vector<Eigen::Vector3d>& geometric, SvbrdfResult* result)
      : options_(options), mesh_(mesh), inputs_(inputs), geometric_(geometric), result_(result) {
    std::vector<std::string> names;
    for (const PhotoView& v : inputs.views) names.push_back(v.name);
    SplitPhotos(names, options.test_fraction, &result->train, &result->test);
    for (const PhotoView& v : inputs.views) {
      is_test_.push_back(std::find(result->test.begin(), result->test.end(), v.name) !=
                         result->test.end());
    }
    if (inputs.start != nullptr) {
      result->radiance_scale = inputs.start->radiance_scale;
      scale_known_ = true;
    }
  }

  // Collects under result->flash.
  absl::Status Collect(const common::Progress& progress, const common::CancelToken& cancel) {
    SVBRDF_ASSIGN_OR_RETURN(
        Observations all,
        CollectObservations(options_.observations, mesh_, {inputs_.views, inputs_.load},
                            result_->flash, progress, cancel));
    if (!scale_known_) result_->radiance_scale = RadianceScale(all, geometric_);
    scale_known_ = true;
    result_->occlusion_rays += all.occlusion_rays;
    result_->occlusion_seconds += all.occlusion_seconds;
    result_->sample_counts = all.counts;
    if (result_->radiance_scale != 1) {
      const float inverse = static_cast<float>(1 / result_->radiance_scale);
      for (Observation& s : all.samples) s.radiance *= inverse;
    }
    if (const double level = options_.highlight_level; level > 0) {
      // Residuals relative to the sample's brightness above the level: 1 / (1 + (L' / level)^2).
      for (Observation& s : all.samples) {
        const double x = s.radiance.maxCoeff() / level;
        s.weight = static_cast<float>(1 / (1 + x * x));
      }
    }
    train = {};
    test = {};
    SplitObservations(all, is_test_, &train, &test);
    result_->train_samples = train.samples.size();
    result_->test_samples = test.samples.size();
    SVBRDF_RETURN_IF_ERROR(CheckObserved(options_, train, result_));
    if (train.samples.empty() || test.samples.empty()) {
      return absl::FailedPreconditionError(
          "no usable samples on the mesh: check that the cameras see the mesh and photos are "
          "exposed");
    }
    return absl::OkStatus();
  }

  Observations train, test;

 private:
  const SvbrdfOptions& options_;
  const common::Mesh& mesh_;
  const FitInputs& inputs_;
  const std::vector<Eigen::Vector3d>& geometric_;
  SvbrdfResult* result_;
  std::vector<uint8_t> is_test_;
  bool scale_known_ = false;
};

// What the room light adds to the model's prediction of the samples, as a share of all of it.
double AmbientShare(const FitState& state, const Observations& samples) {
  if (state.ambient.isZero()) return 0;
  double room = 0, all = 0;
  for (size_t v = 0; v < samples.NumVertices(); ++v) {
    for (const Observation& s : samples.OfVertex(v)) {
      common::Rgb reflected = common::Rgb::Zero();
      for (size_t b = 0; b < state.materials.bases.size(); ++b) {
        reflected += state.weights[v][b] * AmbientTerm(state.materials.bases[b], state.ambient, s);
      }
      room += reflected.sum();
      all += PredictSample(state.materials, state.weights[v], state.normals[v], s, state.ambient)
                 .sum();
    }
  }
  return all > 0 ? room / all : 0;
}

// The split start from `previous` (the B - 1 trial, split.h), run as a trial; it replaces
// `trial` when its held-out RMSE ends lower.
absl::Status TrySplit(const FitProblem& problem, const FitRun& previous,
                      const std::vector<Eigen::Vector3d>& initial_normals,
                      const common::Progress& progress, const common::CancelToken& cancel,
                      FitRun* trial) {
  const SvbrdfOptions& options = *problem.options;
  std::string description;
  std::optional<FitRun> split =
      SplitRun(problem, previous, initial_normals, SplitOptions(), &description);
  progress.Report(common::Stage::kSvbrdf, 1,
                  absl::StrCat("B=", previous.num_bases + 1, " split start: ", description));
  if (!split) return absl::OkStatus();
  SVBRDF_RETURN_IF_ERROR(Continue(problem,
                                  {options.iterations_per_trial, options.trial_converged_gain},
                                  progress, cancel, &*split));
  const bool better = split->best.test_rmse < trial->best.test_rmse;
  progress.Report(common::Stage::kSvbrdf, 1,
                  absl::StrFormat("B=%d: the split start's test RMSE %.5f against k-means' "
                                  "%.5f: %s kept",
                                  split->num_bases, split->best.test_rmse, trial->best.test_rmse,
                                  better ? "the split" : "k-means"));
  if (better) *trial = std::move(*split);
  return absl::OkStatus();
}

// B trials (SvbrdfOptions::num_bases 0), each run until its held-out error stops falling by
// trial_converged_gain, so that B is compared between converged fits and not between fits of
// different speeds; the chosen trial's run goes on as the final fit.
absl::StatusOr<FitRun> ChooseBases(const FitProblem& problem,
                                   const std::vector<Eigen::Vector3d>& initial_normals,
                                   const common::Progress& progress,
                                   const common::CancelToken& cancel,
                                   std::vector<std::pair<int, double>>* bases_trials) {
  const SvbrdfOptions& options = *problem.options;
  std::vector<FitRun> trials;
  size_t chosen = 0;  // the last B that gained bases_min_gain over the one before
  for (int b = 1; b <= options.max_bases; ++b) {
    const common::Progress trial_progress = common::ProgressPart(
        progress, common::Stage::kSvbrdf, static_cast<double>(b - 1) / options.max_bases,
        static_cast<double>(b) / options.max_bases);
    FitRun trial =
        ClusteredRun(b, *problem.train, *problem.geometric, initial_normals, trial_progress);
    SVBRDF_RETURN_IF_ERROR(Continue(problem,
                                    {options.iterations_per_trial, options.trial_converged_gain},
                                    trial_progress, cancel, &trial));
    if (b > 1 && options.split_bases) {
      SVBRDF_RETURN_IF_ERROR(
          TrySplit(problem, trials.back(), initial_normals, trial_progress, cancel, &trial));
    }
    bases_trials->emplace_back(b, trial.best.test_rmse);
    trials.push_back(std::move(trial));
    if (b > 1 && trials[b - 1].best.test_rmse >
                     trials[b - 2].best.test_rmse * (1 - options.bases_min_gain)) {
      break;
    }
    chosen = b - 1;
  }
  return std::move(trials[chosen]);
}

// Where the final fit starts: the given fit carried over to this mesh (B fixed), B trials, or
// the clustering into num_bases.
absl::StatusOr<FitRun> StartingRun(const FitProblem& problem, const SvbrdfStart* start,
                                   const std::vector<Eigen::Vector3d>& initial_normals,
                                   const common::Progress& progress,
                                   const common::CancelToken& cancel,
                                   std::vector<std::pair<int, double>>* bases_trials) {
  if (start != nullptr) {
    FitRun fit;
    fit.num_bases = static_cast<int>(start->materials.bases.size());
    fit.current.materials = start->materials;
    fit.current.ambient = start->ambient;
    if (start->same_mesh) {
      fit.current.weights = start->weights;
      fit.current.normals = start->normals;
    } else {
      SVBRDF_RETURN_IF_ERROR(CarryOver(*start->mesh, start->weights, start->normals, *problem.mesh,
                                       &fit.current.weights, &fit.current.normals));
    }
    return fit;
  }
  const int num_bases = problem.options->num_bases;
  if (num_bases == 0) return ChooseBases(problem, initial_normals, progress, cancel, bases_trials);
  FitRun fit =
      ClusteredRun(num_bases, *problem.train, *problem.geometric, initial_normals, progress);
  if (problem.options->calibrate_flash) {  // converged as a B trial would be, for the search
    const SvbrdfOptions& options = *problem.options;
    SVBRDF_RETURN_IF_ERROR(Continue(problem,
                                    {options.iterations_per_trial, options.trial_converged_gain},
                                    progress, cancel, &fit));
  }
  return fit;
}

// The flash search's steps from the typical camera distance (metres per pixel times the median
// focal length); a geometry round refines the offset it was given with the smaller step only.
std::vector<double> FlashSearchSteps(const SvbrdfOptions& options, std::span<const PhotoView> views,
                                     double metres_per_px, bool refining) {
  std::vector<double> focals;
  for (const PhotoView& v : views) focals.push_back(v.camera.FocalLength());
  const double step = options.flash_search_step * metres_per_px * common::Median(focals);
  if (refining) return {step / 3};
  return {step, step / 3};
}

// The weights were fitted to point lookups of blurred photos: one deconvolution step for that
// blur (DeblurWeights), per vertex or for the mesh. The bases stay those of the blurred fit:
// refitted to the deblurred weights they came out worse (figures: docs/ACCURACY.md).
void Deblur(const SvbrdfOptions& options, const FitProblem& problem,
            std::span<const PhotoView> views, double mesh_alpha, FitState* best,
            SvbrdfResult* result) {
  result->fitted_weights = best->weights;
  if (options.deblur_per_vertex && options.photo_blur_px > 0) {
    const std::vector<double> alphas =
        DeblurStrengths(*problem.train, *problem.mesh, *problem.geometric, views,
                        *problem.neighbours, options.photo_blur_px);
    DeblurWeights(*problem.neighbours, best->weight_hole, alphas, &best->weights);
    result->deblur_alpha = common::Median(alphas);
  } else {
    result->deblur_alpha = mesh_alpha;
    DeblurWeights(*problem.neighbours, best->weight_hole, mesh_alpha, &best->weights);
  }
}

}  // namespace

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
  start.ambient = fit.ambient;
  start.radiance_scale = fit.radiance_scale;
  return start;
}

absl::StatusOr<SvbrdfResult> RunSvbrdf(const SvbrdfOptions& options, const FitInputs& inputs,
                                       const common::Progress& progress,
                                       const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (inputs.views.size() < 4) {
    return absl::FailedPreconditionError(
        absl::StrCat("the svbrdf stage needs at least 4 registered photos to hold some out, got ",
                     inputs.views.size()));
  }
  const SvbrdfStart* start = inputs.start;
  const auto part = [&](double begin, double end) {
    return common::ProgressPart(progress, common::Stage::kSvbrdf, begin, end);
  };
  // Metres per pixel of a typical photo at the object (median depth): sets the vertex spacing
  // and the deblur step.
  const double metres_per_px = TypicalEdgeLength(inputs.mesh, inputs.views, 1.0);
  SVBRDF_ASSIGN_OR_RETURN(common::Mesh mesh,
                          SampleVertices(options, inputs.mesh, start, metres_per_px, progress));
  SvbrdfResult result;
  result.flash = inputs.flash;
  const std::vector<Eigen::Vector3d> geometric = common::ComputeVertexNormals(mesh);
  SampleCollector samples(options, mesh, inputs, geometric, &result);
  SVBRDF_RETURN_IF_ERROR(samples.Collect(part(0, kSampled), cancel));
  const std::vector<Eigen::Vector3d> initial =
      mesh.normals.size() == mesh.NumVertices() ? mesh.normals : geometric;
  const auto neighbours = VertexNeighbours(mesh);
  // The photos' blur on this mesh, alpha from the blur in pixels and the vertex spacing in
  // pixels (DeblurWeights, Footprint).
  const double spacing_px = metres_per_px > 0 ? common::MeanEdgeLength(mesh) / metres_per_px : 0;
  const double deblur_alpha =
      spacing_px > 0 ? std::min(1.0, 2 * std::pow(options.photo_blur_px / spacing_px, 2)) : 0;
  const FitProblem problem{&options,       &mesh,         &neighbours, &geometric,
                           &samples.train, &samples.test, deblur_alpha};
  SVBRDF_ASSIGN_OR_RETURN(FitRun fit, StartingRun(problem, start, initial, part(kSampled, kStarted),
                                                  cancel, &result.bases_trials));
  if (options.calibrate_flash) {
    const FlashSearch search{
        inputs.views, result.flash,
        FlashSearchSteps(options, inputs.views, metres_per_px, start != nullptr)};
    const FitState& from = start == nullptr ? fit.best : fit.current;
    SVBRDF_ASSIGN_OR_RETURN(
        const FlashCalibration calibrated,
        CalibrateFlash(problem, from, fit.num_bases, search, part(kStarted, kCalibrated), cancel));
    result.flash = calibrated.flash;
    result.flash_calibrated = true;
    result.flash_rmse_before = calibrated.rmse_before;
    result.flash_rmse_after = calibrated.rmse_after;
    // The samples again under the calibrated flash (visibility too). A cold start goes on from
    // its best state, judged anew on the new held-out samples.
    SVBRDF_RETURN_IF_ERROR(samples.Collect(part(kCalibrated, kCalibrated), cancel));
    if (start == nullptr) {
      fit.current = fit.best;
      fit.rose = false;
      fit.best.test_rmse = fit.current.test_rmse = ModelRmse(
          fit.best.materials, samples.test, fit.best.normals, fit.best.weights, fit.best.ambient);
    }
  }
  SVBRDF_RETURN_IF_ERROR(
      Continue(problem, {options.max_iterations - fit.current.iteration, options.converged_gain},
               part(kCalibrated, kFitted), cancel, &fit));
  if (fit.best.iteration == 0) {
    return absl::InternalError("the svbrdf fit ran no iteration (max_iterations too small?)");
  }
  if (options.offsets.range_px > 0) {
    const OffsetInputs offsets{
        mesh,          geometric,        neighbours,   metres_per_px, fit.best.materials,
        samples.train, fit.best.normals, inputs.views, result.flash,  result.radiance_scale,
        inputs.load,   fit.best.ambient};
    SVBRDF_ASSIGN_OR_RETURN(result.offsets,
                            PhotometricOffsets(options.offsets, options.observations, offsets,
                                               part(kFitted, 1), cancel));
    result.refined_positions = mesh.positions;
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      result.refined_positions[v] += result.offsets.offsets[v] * geometric[v];
    }
  }
  Deblur(options, problem, inputs.views, deblur_alpha, &fit.best, &result);
  SummariseCoverage(samples.train, fit.best.normals, &result);
  result.mesh = std::move(mesh);
  result.mesh.normals = fit.best.normals;
  result.ambient = fit.best.ambient;
  result.ambient_share = AmbientShare(fit.best, samples.train);
  result.materials = std::move(fit.best.materials);
  result.weights = std::move(fit.best.weights);
  result.normals = std::move(fit.best.normals);
  result.history = std::move(fit.history);
  result.best_iteration = fit.best.iteration;
  result.weight_holes = fit.best.weight_holes;
  result.normal_holes = fit.best.normal_holes;
  return result;
}

}  // namespace svbrdf::worker
