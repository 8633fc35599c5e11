// svbrdf_fit_check: separates what the data allow from what the optimisation finds, on a
// simulator capture (photos + truth). It collects the observations with the TRUE cameras, mesh
// and flash, then prints the RMSE of the true model on them (the noise floor: photo noise and
// 8-bit quantisation), the per-photo radiometry (observed / true radiance), and three fits:
// bases with the true weights and normals (also through the photos' footprint, Footprint in
// fit.h, for alpha 0.25-0.6), weights with the true bases and normals (their error by sample
// count, by the truth's local variation, and against the truth blurred over its neighbours),
// and the whole stage from its own start.
// --ceiling-px P --ceiling-out DIR: the best a per-vertex model can do at the stage's vertex
// sampling of P pixels: the truth mesh remeshed so, with (a) the true weights point-sampled at
// its vertices (DIR/sampled) and (b) weights fitted with the true bases and normals
// (DIR/fitted), and (c) those after DeblurWeights with alpha --deblur-alpha (DIR/deblurred),
// written as native models for svbrdf-eval, and DIR/bases_footprint_A (the footprint-fitted
// bases with the true weights and normals). Figures from it: docs/ACCURACY.md.
//
//   svbrdf_fit_check --truth CAPTURE/truth --photos CAPTURE/photos [--stage]
//                    [--ceiling-px P --ceiling-out DIR [--deblur-alpha A]]
//                    [--lobe-ridge R --lobe-theta-max-deg D]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <numbers>

#include "absl/strings/str_format.h"
#include "common/formats/native_model.h"
#include "common/image/image_io.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/normals.h"
#include "worker/svbrdf/svbrdf_stage.h"

namespace {

namespace fs = std::filesystem;
using namespace svbrdf;

// Albedo and the green lobe at fixed theta_h (the models' bins differ).
void PrintBases(const char* title, const common::Materials& materials) {
  for (size_t b = 0; b < materials.bases.size(); ++b) {
    const auto& basis = materials.bases[b];
    std::printf("  %s basis %zu: albedo %.4f %.4f %.4f, T at 0/0.5/1/2/4/8 deg", title, b,
                basis.diffuse[0], basis.diffuse[1], basis.diffuse[2]);
    for (double deg : {0.0, 0.5, 1.0, 2.0, 4.0, 8.0}) {
      std::printf(" %.3g",
                  common::LookupSpecular(basis, materials.model, deg * std::numbers::pi / 180)[1]);
    }
    std::printf("\n");
  }
}

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "svbrdf_fit_check: %s\n", std::string(status.message()).c_str());
  return 1;
}

struct Args {
  std::string truth_dir, photos_dir;
  bool run_stage = false;
  double ceiling_px = 0;
  std::string ceiling_out;
  double deblur_alpha = 0.5;
  double lobe_ridge = worker::BasisFitOptions().lobe_ridge;
  double lobe_theta_max_deg = worker::SvbrdfOptions().lobe_theta_max_deg;
  bool rgb_specular = false;
  double footprint_sigma_px = worker::ObservationOptions().footprint_sigma_px;
  bool censor = false;
  double lobe_flat_deg = worker::BasisFitOptions().lobe_flat_deg;
  double lobe_flat_fraction = worker::BasisFitOptions().lobe_flat_fraction;
};

// The capture with its truth: the true cameras' views, the true weights and normals, and the
// observations under the true flash.
struct TruthCapture {
  common::NativeModel truth;
  std::vector<worker::PhotoView> views;
  std::vector<std::string> paths;
  worker::PhotoLoader load;
  int num_bases = 0;
  worker::Weights weights;
  std::vector<Eigen::Vector3d> normals;
  worker::Observations obs;
  std::vector<std::vector<int>> neighbours;  // of the truth's mesh
};

absl::StatusOr<TruthCapture> LoadCapture(const Args& args) {
  TruthCapture c;
  SVBRDF_ASSIGN_OR_RETURN(c.truth, common::ReadNativeModel(args.truth_dir));
  if (!c.truth.mesh || !c.truth.materials || !c.truth.cameras || !c.truth.flash) {
    return absl::InvalidArgumentError("the truth needs mesh, materials, sparse and flash");
  }
  for (const auto& [id, image] : c.truth.cameras->images) {
    const std::string path = (fs::path(args.photos_dir) / image.name).string();
    SVBRDF_ASSIGN_OR_RETURN(const common::ExifData exif, common::ReadExif(path));
    worker::PhotoView view;
    view.name = image.name;
    view.camera = c.truth.cameras->cameras.at(image.camera_id);
    view.cam_from_world = image.cam_from_world;
    view.exposure_scale = exif.exposure_time_s.value_or(1.0 / 60) * exif.iso.value_or(100) / 100 /
                          std::pow(exif.f_number.value_or(2.0), 2);
    SVBRDF_ASSIGN_OR_RETURN(const common::ImageHeader header, common::ReadImageHeader(path));
    view.clips = common::ClipsAtWhite(header);
    c.views.push_back(view);
    c.paths.push_back(path);
  }
  c.load = [paths = c.paths](size_t k) { return common::ReadImage(paths[k]); };
  const common::Mesh& mesh = *c.truth.mesh;
  c.num_bases = static_cast<int>(c.truth.materials->bases.size());
  worker::ObservationOptions observing;
  observing.footprint_sigma_px = args.footprint_sigma_px;
  observing.censor_saturated = args.censor;
  SVBRDF_ASSIGN_OR_RETURN(
      c.obs, worker::CollectObservations(observing, mesh, {c.views, c.load}, *c.truth.flash,
                                         common::Progress(), common::CancelToken()));
  const auto columns = common::MeshWeights(mesh, c.num_bases);
  c.weights.assign(mesh.NumVertices(), std::vector<float>(c.num_bases));
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    for (int b = 0; b < c.num_bases; ++b) c.weights[v][b] = columns[b][v];
  }
  c.normals = mesh.normals.empty() ? common::ComputeVertexNormals(mesh) : mesh.normals;
  c.neighbours = worker::VertexNeighbours(mesh);
  return c;
}

// The noise floor and the radiometry per photo: the median ratio of observed to true-model
// radiance (green, where the prediction is not dark). A photo off by a few percent (exposure,
// flash) biases its vertices.
void PrintNoiseFloor(const TruthCapture& c) {
  const common::Materials& materials = *c.truth.materials;
  std::printf("%zu samples on %zu vertices from %zu photos\n", c.obs.samples.size(),
              c.truth.mesh->NumVertices(), c.views.size());
  std::printf("true model RMSE (noise floor): %.5f\n",
              worker::ModelRmse(materials, c.obs, c.normals, c.weights));
  PrintBases("truth", materials);
  std::vector<std::vector<double>> ratios(c.views.size());
  for (const worker::Observation& o : c.obs.samples) {
    const common::Rgb p =
        worker::PredictSample(materials, c.weights[o.vertex], c.normals[o.vertex], o);
    if (p[1] > 0.02) ratios[o.photo].push_back(o.radiance[1] / p[1]);
  }
  std::printf("observed / true radiance, median per photo:");
  for (std::vector<double>& r : ratios) {
    if (r.empty()) continue;
    std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
    std::printf(" %.3f", r[r.size() / 2]);
  }
  std::printf("\n");
}

// Bases fitted with the true weights and normals, plain and through the photos' footprint
// (DIR/bases_footprint_A has those bases with the true weights and normals, for svbrdf-eval's
// lobe_err_rel).
absl::Status FitBasesFromTruth(const Args& args, const worker::SvbrdfOptions& options,
                               const TruthCapture& c) {
  const worker::VertexSamples samples{c.obs, c.normals, c.weights};
  SVBRDF_ASSIGN_OR_RETURN(
      const common::Materials bases,
      worker::FitBases(options.basis_fit, options.Lobe(), c.num_bases, samples));
  std::printf("bases fitted with true weights+normals: RMSE %.5f\n",
              worker::ModelRmse(bases, c.obs, c.normals, c.weights));
  PrintBases("fit", bases);
  for (double alpha : {0.0, 0.25, 0.41, 0.6}) {
    SVBRDF_ASSIGN_OR_RETURN(const common::Materials blurred_fit,
                            worker::FitBases(options.basis_fit, options.Lobe(), c.num_bases,
                                             samples, worker::Footprint{&c.neighbours, alpha}));
    std::printf("bases fitted with true weights+normals, footprint alpha %.2f:\n", alpha);
    PrintBases("fit", blurred_fit);
    if (!args.ceiling_out.empty()) {
      common::NativeModel model = c.truth;
      model.materials = blurred_fit;
      SVBRDF_RETURN_IF_ERROR(common::WriteNativeModel(
          (fs::path(args.ceiling_out) / absl::StrFormat("bases_footprint_%.2f", alpha)).string(),
          model));
    }
  }
  return absl::OkStatus();
}

// Weights fitted with the true bases and normals, and where their error sits: by sample count,
// by how fast the truth varies there, and against the truth blurred as DeblurWeights models it.
absl::Status FitWeightsFromTruth(const worker::SvbrdfOptions& options, const TruthCapture& c) {
  const common::Materials& materials = *c.truth.materials;
  const size_t nv = c.truth.mesh->NumVertices();
  const int nb = c.num_bases;
  const auto& weights = c.weights;
  SVBRDF_ASSIGN_OR_RETURN(
      const worker::WeightFitResult fitted,
      worker::FitWeights(options.weight_fit, materials, {c.obs, c.normals, weights}));
  // Per vertex (holes excluded): the squared weight error and the truth's 1-ring mean.
  std::vector<double> squared_error(nv, 0.0);
  std::vector<std::vector<double>> truth_mean(nv, std::vector<double>(nb, 0.0));
  double weight_err = 0;
  for (size_t v = 0; v < nv; ++v) {
    for (int b = 0; b < nb; ++b) {
      squared_error[v] += std::pow(fitted.weights[v][b] - weights[v][b], 2);
      for (int j : c.neighbours[v]) truth_mean[v][b] += weights[j][b];
      if (!c.neighbours[v].empty()) truth_mean[v][b] /= c.neighbours[v].size();
    }
    weight_err += squared_error[v];
  }
  std::printf(
      "weights fitted with true bases+normals: RMSE %.5f, weight RMS error %.4f, holes %d\n",
      worker::ModelRmse(materials, c.obs, c.normals, fitted.weights),
      std::sqrt(weight_err / (nv * nb)), fitted.holes);
  const auto counted = [&](size_t v) { return !fitted.hole[v] && !c.neighbours[v].empty(); };
  // The weight RMS error over the vertices whose key falls in each [edges[e], edges[e+1]).
  const auto print_by = [&](const char* what, const std::vector<double>& edges, auto key) {
    for (size_t e = 0; e + 1 < edges.size(); ++e) {
      double sum = 0;
      size_t count = 0;
      for (size_t v = 0; v < nv; ++v) {
        const double k = key(v);
        if (!counted(v) || k < edges[e] || k >= edges[e + 1]) continue;
        sum += squared_error[v];
        ++count;
      }
      std::printf("  %s %g..%g: %zu vertices, weight RMS error %.4f\n", what, edges[e],
                  edges[e + 1], count, count ? std::sqrt(sum / (count * nb)) : 0.0);
    }
  };
  print_by("samples", {0, 4, 8, 12, 16, 24, 1e9},
           [&](size_t v) { return static_cast<double>(c.obs.OfVertex(v).size()); });
  // ... and by how fast the truth varies there (RMS of w - mean_neighbours(w)).
  print_by("truth variation", {0, 0.01, 0.03, 0.06, 0.1, 1e9}, [&](size_t v) {
    double variation = 0;
    for (int b = 0; b < nb; ++b) variation += std::pow(weights[v][b] - truth_mean[v][b], 2);
    return std::sqrt(variation / nb);
  });
  // Is the weight error the photos' blur? (1 - a) w + a mean_neighbours(w) against the fit.
  for (double alpha : {0.0, 0.25, 0.5, 1.0}) {
    double sum = 0;
    size_t count = 0;
    for (size_t v = 0; v < nv; ++v) {
      if (!counted(v)) continue;
      for (int b = 0; b < nb; ++b) {
        const double blurred = (1 - alpha) * weights[v][b] + alpha * truth_mean[v][b];
        sum += std::pow(fitted.weights[v][b] - blurred, 2);
      }
      ++count;
    }
    std::printf("  fitted vs truth blurred with alpha %.2f: RMS difference %.4f\n", alpha,
                std::sqrt(sum / (count * nb)));
  }
  return absl::OkStatus();
}

// --ceiling-px: the truth remeshed at the stage's vertex sampling, with the true weights
// point-sampled (DIR/sampled), fitted (DIR/fitted) and deblurred (DIR/deblurred).
absl::Status WriteCeilingModels(const Args& args, const worker::SvbrdfOptions& options,
                                const TruthCapture& c) {
  const common::Materials& materials = *c.truth.materials;
  const common::Mesh& mesh = *c.truth.mesh;
  const int nb = c.num_bases;
  const double edge = worker::TypicalEdgeLength(mesh, c.views, args.ceiling_px);
  SVBRDF_ASSIGN_OR_RETURN(common::Mesh coarse, common::RemeshToEdgeLength(mesh, edge));
  coarse.vertex_properties.clear();
  coarse.normals.clear();
  worker::Weights sampled;
  std::vector<Eigen::Vector3d> coarse_normals;
  SVBRDF_RETURN_IF_ERROR(
      worker::CarryOver(mesh, c.weights, c.normals, coarse, &sampled, &coarse_normals));
  coarse.normals = coarse_normals;
  SVBRDF_ASSIGN_OR_RETURN(const worker::Observations coarse_obs,
                          worker::CollectObservations({}, coarse, {c.views, c.load}, *c.truth.flash,
                                                      common::Progress(), common::CancelToken()));
  SVBRDF_ASSIGN_OR_RETURN(
      const worker::WeightFitResult fitted,
      worker::FitWeights(options.weight_fit, materials, {coarse_obs, coarse_normals, sampled}));
  std::printf("ceiling at %.2f px (edge %.3g m, %zu vertices): RMSE sampled %.5f, fitted %.5f\n",
              args.ceiling_px, edge, coarse.NumVertices(),
              worker::ModelRmse(materials, coarse_obs, coarse_normals, sampled),
              worker::ModelRmse(materials, coarse_obs, coarse_normals, fitted.weights));
  const auto neighbours = worker::VertexNeighbours(coarse);
  const auto weight_error = [&](const worker::Weights& w) {
    double sum = 0;
    for (size_t v = 0; v < w.size(); ++v) {
      if (fitted.hole[v]) continue;
      for (int b = 0; b < nb; ++b) sum += std::pow(w[v][b] - sampled[v][b], 2);
    }
    return std::sqrt(sum / ((w.size() - fitted.holes) * nb));
  };
  std::printf("  fitted weights: RMS error %.4f\n", weight_error(fitted.weights));
  worker::Weights deblurred = fitted.weights;
  for (double alpha : {0.25, 0.41, 0.5, 0.6, 0.75}) {
    worker::Weights w = fitted.weights;
    worker::DeblurWeights(neighbours, fitted.hole, alpha, &w);
    std::printf("  deblurred (alpha %.2f): RMS error %.4f, RMSE %.5f\n", alpha, weight_error(w),
                worker::ModelRmse(materials, coarse_obs, coarse_normals, w));
    if (alpha == args.deblur_alpha) deblurred = w;
  }
  for (const auto& [name, w] : {std::pair<const char*, const worker::Weights*>{"sampled", &sampled},
                                {"fitted", &fitted.weights},
                                {"deblurred", &deblurred}}) {
    common::NativeModel model = c.truth;
    model.mesh = worker::MeshWithWeights(coarse, *w);
    SVBRDF_RETURN_IF_ERROR(
        common::WriteNativeModel((fs::path(args.ceiling_out) / name).string(), model));
  }
  return absl::OkStatus();
}

// --stage: the whole one-geometry fit from its own start on the true mesh.
absl::Status RunStageFromItsStart(const worker::SvbrdfOptions& options, const TruthCapture& c) {
  common::Mesh bare = *c.truth.mesh;
  bare.vertex_properties.clear();
  bare.normals.clear();
  SVBRDF_ASSIGN_OR_RETURN(const worker::SvbrdfResult result,
                          worker::RunSvbrdf(options, {bare, c.views, c.load, *c.truth.flash},
                                            common::Progress(), common::CancelToken()));
  std::printf("stage: B=%zu, best iteration %d, train %.5f test %.5f\n",
              result.materials.bases.size(), result.best_iteration,
              result.history[result.best_iteration - 1].train_rmse,
              result.history[result.best_iteration - 1].test_rmse);
  PrintBases("stage", result.materials);
  return absl::OkStatus();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Noise floor and fits from the true start on a simulator capture."};
  Args args;
  app.add_option("--truth", args.truth_dir, "the capture's truth/ model directory")->required();
  app.add_option("--photos", args.photos_dir, "the capture's photos/")->required();
  app.add_flag("--stage", args.run_stage,
               "also run the whole stage (RunSvbrdf) from its own start");
  app.add_option("--ceiling-px", args.ceiling_px,
                 "vertex sampling (pixels) of the ceiling models; needs --ceiling-out");
  app.add_option("--ceiling-out", args.ceiling_out, "where the ceiling models are written");
  app.add_option("--deblur-alpha", args.deblur_alpha,
                 "alpha of DIR/deblurred: 0.25, 0.41, 0.5, 0.6 or 0.75");
  app.add_option("--lobe-ridge", args.lobe_ridge, "svbrdf.lobe_ridge of the fits");
  app.add_option("--lobe-theta-max-deg", args.lobe_theta_max_deg,
                 "svbrdf.lobe_theta_max_deg of the fits");
  app.add_flag("--rgb-specular", args.rgb_specular,
               "fit a lobe table per channel (grey_specular off)");
  app.add_option("--footprint-sigma-px", args.footprint_sigma_px,
                 "svbrdf.footprint_sigma_px of the observations (0: point samples)");
  app.add_flag("--censor", args.censor,
               "keep clipped samples as censored ones (svbrdf.censor_saturated)");
  app.add_option("--lobe-flat-deg", args.lobe_flat_deg, "svbrdf.lobe_flat_deg of the fits");
  app.add_option("--lobe-flat-fraction", args.lobe_flat_fraction,
                 "svbrdf.lobe_flat_fraction of the fits");
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<TruthCapture> capture = LoadCapture(args);
  if (!capture.ok()) return Fail(capture.status());
  PrintNoiseFloor(*capture);
  worker::SvbrdfOptions options;
  options.basis_fit.lobe_ridge = args.lobe_ridge;
  options.basis_fit.lobe_flat_deg = args.lobe_flat_deg;
  options.basis_fit.lobe_flat_fraction = args.lobe_flat_fraction;
  options.basis_fit.grey_specular = !args.rgb_specular;
  options.lobe_theta_max_deg = args.lobe_theta_max_deg;
  absl::Status status = FitBasesFromTruth(args, options, *capture);
  if (status.ok()) status = FitWeightsFromTruth(options, *capture);
  if (status.ok() && args.ceiling_px > 0 && !args.ceiling_out.empty()) {
    status = WriteCeilingModels(args, options, *capture);
  }
  if (status.ok() && args.run_stage) status = RunStageFromItsStart(options, *capture);
  return status.ok() ? 0 : Fail(status);
}
