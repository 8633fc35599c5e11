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
// bases with the true weights and normals). demo at 1.5 px: held-out PSNR 54.3 (a), 35.2 (b),
// 37.1 (c, alpha 0.5); alpha 0.41: 36.9, 0.6: 37.25.
//
//   svbrdf_fit_check --truth CAPTURE/truth --photos CAPTURE/photos [--stage]
//                    [--ceiling-px P --ceiling-out DIR [--deblur-alpha A]]
//                    [--lobe-ridge R --lobe-theta-max-deg D]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>

#include "absl/strings/str_format.h"
#include "common/formats/native_model.h"
#include "common/image/image_io.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/normals.h"
#include "worker/svbrdf/svbrdf_stage.h"

namespace {

namespace fs = std::filesystem;
using namespace svbrdf;

void PrintBases(const char* title, const common::Materials& materials) {
  for (size_t b = 0; b < materials.bases.size(); ++b) {
    const auto& basis = materials.bases[b];
    std::printf("  %s basis %zu: albedo %.4f %.4f %.4f, T(0) %.4f, T(mid) %.4f\n", title, b,
                basis.diffuse[0], basis.diffuse[1], basis.diffuse[2], basis.specular.front()[1],
                basis.specular[basis.specular.size() / 4][1]);
  }
}

int Fail(const absl::Status& status) {
  std::fprintf(stderr, "svbrdf_fit_check: %s\n", std::string(status.message()).c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Noise floor and fits from the true start on a simulator capture."};
  std::string truth_dir, photos_dir;
  bool run_stage = false;
  app.add_option("--truth", truth_dir, "the capture's truth/ model directory")->required();
  app.add_option("--photos", photos_dir, "the capture's photos/")->required();
  app.add_flag("--stage", run_stage, "also run the whole stage (RunSvbrdf) from its own start");
  double ceiling_px = 0;
  std::string ceiling_out;
  app.add_option("--ceiling-px", ceiling_px,
                 "vertex sampling (pixels) of the ceiling models; needs --ceiling-out");
  app.add_option("--ceiling-out", ceiling_out, "where the ceiling models are written");
  double deblur_alpha = 0.5;
  app.add_option("--deblur-alpha", deblur_alpha,
                 "alpha of DIR/deblurred: 0.25, 0.41, 0.5, 0.6 or 0.75");
  double lobe_ridge = worker::BasisFitOptions().lobe_ridge;
  app.add_option("--lobe-ridge", lobe_ridge, "svbrdf.lobe_ridge of the fits");
  double lobe_theta_max_deg = worker::SvbrdfOptions().lobe_theta_max_deg;
  app.add_option("--lobe-theta-max-deg", lobe_theta_max_deg,
                 "svbrdf.lobe_theta_max_deg of the fits");
  bool rgb_specular = false;
  app.add_flag("--rgb-specular", rgb_specular, "fit a lobe table per channel (grey_specular off)");
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<common::NativeModel> truth = common::ReadNativeModel(truth_dir);
  if (!truth.ok()) return Fail(truth.status());
  if (!truth->mesh || !truth->materials || !truth->cameras || !truth->flash) {
    return Fail(absl::InvalidArgumentError("the truth needs mesh, materials, sparse and flash"));
  }
  std::vector<worker::PhotoView> views;
  std::vector<std::string> paths;
  for (const auto& [id, image] : truth->cameras->images) {
    const std::string path = (fs::path(photos_dir) / image.name).string();
    absl::StatusOr<common::ExifData> exif = common::ReadExif(path);
    if (!exif.ok()) return Fail(exif.status());
    worker::PhotoView view;
    view.name = image.name;
    view.camera = truth->cameras->cameras.at(image.camera_id);
    view.cam_from_world = image.cam_from_world;
    view.exposure_scale = exif->exposure_time_s.value_or(1.0 / 60) * exif->iso.value_or(100) / 100 /
                          std::pow(exif->f_number.value_or(2.0), 2);
    views.push_back(view);
    paths.push_back(path);
  }
  const worker::PhotoLoader load = [&](size_t k) { return common::ReadImage(paths[k]); };
  const common::Mesh& mesh = *truth->mesh;
  const common::Materials& materials = *truth->materials;
  const int num_bases = static_cast<int>(materials.bases.size());
  absl::StatusOr<worker::Observations> obs = worker::CollectObservations(
      {}, mesh, {views, load}, *truth->flash, common::Progress(), common::CancelToken());
  if (!obs.ok()) return Fail(obs.status());

  const auto columns = common::MeshWeights(mesh, num_bases);
  worker::Weights weights(mesh.NumVertices(), std::vector<float>(num_bases));
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    for (int b = 0; b < num_bases; ++b) weights[v][b] = columns[b][v];
  }
  const std::vector<Eigen::Vector3d> normals =
      mesh.normals.empty() ? common::ComputeVertexNormals(mesh) : mesh.normals;
  std::printf("%zu samples on %zu vertices from %zu photos\n", obs->samples.size(),
              mesh.NumVertices(), views.size());
  std::printf("true model RMSE (noise floor): %.5f\n",
              worker::ModelRmse(materials, *obs, normals, weights));
  PrintBases("truth", materials);
  // Radiometry per photo: the median ratio of observed to true-model radiance (green, where the
  // prediction is not dark). A photo off by a few percent (exposure, flash) biases its vertices.
  {
    std::vector<std::vector<double>> ratios(views.size());
    for (const worker::Observation& o : obs->samples) {
      const common::Rgb p =
          worker::PredictSample(materials, weights[o.vertex], normals[o.vertex], o);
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

  worker::SvbrdfOptions options;
  options.basis_fit.lobe_ridge = lobe_ridge;
  options.basis_fit.grey_specular = !rgb_specular;
  options.lobe_theta_max_deg = lobe_theta_max_deg;
  absl::StatusOr<common::Materials> bases =
      worker::FitBases(options.basis_fit, options.Lobe(), num_bases, {*obs, normals, weights});
  if (!bases.ok()) return Fail(bases.status());
  std::printf("bases fitted with true weights+normals: RMSE %.5f\n",
              worker::ModelRmse(*bases, *obs, normals, weights));
  PrintBases("fit", *bases);
  // The same with the photos' footprint modelled (Footprint): DIR/bases_footprint_A has those
  // bases with the true weights and normals, for svbrdf-eval's lobe_err_rel.
  const auto truth_neighbours = worker::VertexNeighbours(mesh);
  for (double alpha : {0.0, 0.25, 0.41, 0.6}) {
    absl::StatusOr<common::Materials> blurred_fit =
        worker::FitBases(options.basis_fit, options.Lobe(), num_bases, {*obs, normals, weights},
                         worker::Footprint{&truth_neighbours, alpha});
    if (!blurred_fit.ok()) return Fail(blurred_fit.status());
    std::printf("bases fitted with true weights+normals, footprint alpha %.2f:\n", alpha);
    PrintBases("fit", *blurred_fit);
    if (!ceiling_out.empty()) {
      common::NativeModel model = *truth;
      model.materials = *blurred_fit;
      const absl::Status written = common::WriteNativeModel(
          (fs::path(ceiling_out) / absl::StrFormat("bases_footprint_%.2f", alpha)).string(), model);
      if (!written.ok()) return Fail(written);
    }
  }
  absl::StatusOr<worker::WeightFitResult> fitted_weights =
      worker::FitWeights(options.weight_fit, materials, *obs, normals, weights);
  if (!fitted_weights.ok()) return Fail(fitted_weights.status());
  double weight_err = 0;
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    for (int b = 0; b < num_bases; ++b) {
      weight_err += std::pow(fitted_weights->weights[v][b] - weights[v][b], 2);
    }
  }
  std::printf(
      "weights fitted with true bases+normals: RMSE %.5f, weight RMS error %.4f, holes %d\n",
      worker::ModelRmse(materials, *obs, normals, fitted_weights->weights),
      std::sqrt(weight_err / (mesh.NumVertices() * num_bases)), fitted_weights->holes);

  // Where the weight error sits. Per vertex (holes excluded): the squared weight error and the
  // truth's 1-ring mean.
  std::vector<double> squared_error(mesh.NumVertices(), 0.0);
  std::vector<std::vector<double>> truth_mean(mesh.NumVertices(),
                                              std::vector<double>(num_bases, 0.0));
  const auto counted = [&](size_t v) {
    return !fitted_weights->hole[v] && !truth_neighbours[v].empty();
  };
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    for (int b = 0; b < num_bases; ++b) {
      squared_error[v] += std::pow(fitted_weights->weights[v][b] - weights[v][b], 2);
      for (int j : truth_neighbours[v]) truth_mean[v][b] += weights[j][b];
      if (!truth_neighbours[v].empty()) truth_mean[v][b] /= truth_neighbours[v].size();
    }
  }
  // The weight RMS error over the vertices whose key falls in each [edges[e], edges[e+1]).
  const auto print_by = [&](const char* what, const std::vector<double>& edges, auto key) {
    for (size_t e = 0; e + 1 < edges.size(); ++e) {
      double sum = 0;
      size_t count = 0;
      for (size_t v = 0; v < mesh.NumVertices(); ++v) {
        const double k = key(v);
        if (!counted(v) || k < edges[e] || k >= edges[e + 1]) continue;
        sum += squared_error[v];
        ++count;
      }
      std::printf("  %s %g..%g: %zu vertices, weight RMS error %.4f\n", what, edges[e],
                  edges[e + 1], count, count ? std::sqrt(sum / (count * num_bases)) : 0.0);
    }
  };
  print_by("samples", {0, 4, 8, 12, 16, 24, 1e9},
           [&](size_t v) { return static_cast<double>(obs->OfVertex(v).size()); });
  // ... and by how fast the truth varies there (RMS of w - mean_neighbours(w)).
  print_by("truth variation", {0, 0.01, 0.03, 0.06, 0.1, 1e9}, [&](size_t v) {
    double variation = 0;
    for (int b = 0; b < num_bases; ++b) variation += std::pow(weights[v][b] - truth_mean[v][b], 2);
    return std::sqrt(variation / num_bases);
  });
  // Is the weight error the photos' blur? Compare the fitted weights with the truth blurred as
  // DeblurWeights models it: (1 - a) w + a mean_neighbours(w).
  for (double alpha : {0.0, 0.25, 0.5, 1.0}) {
    double sum = 0;
    size_t count = 0;
    for (size_t v = 0; v < mesh.NumVertices(); ++v) {
      if (!counted(v)) continue;
      for (int b = 0; b < num_bases; ++b) {
        const double blurred = (1 - alpha) * weights[v][b] + alpha * truth_mean[v][b];
        sum += std::pow(fitted_weights->weights[v][b] - blurred, 2);
      }
      ++count;
    }
    std::printf("  fitted vs truth blurred with alpha %.2f: RMS difference %.4f\n", alpha,
                std::sqrt(sum / (count * num_bases)));
  }

  if (ceiling_px > 0 && !ceiling_out.empty()) {
    const double edge = worker::TypicalEdgeLength(mesh, views, ceiling_px);
    absl::StatusOr<common::Mesh> coarse = common::RemeshToEdgeLength(mesh, edge);
    if (!coarse.ok()) return Fail(coarse.status());
    coarse->vertex_properties.clear();
    coarse->normals.clear();
    worker::Weights sampled;
    std::vector<Eigen::Vector3d> coarse_normals;
    absl::Status carried =
        worker::CarryOver(mesh, weights, normals, *coarse, &sampled, &coarse_normals);
    if (!carried.ok()) return Fail(carried);
    coarse->normals = coarse_normals;
    absl::StatusOr<worker::Observations> coarse_obs = worker::CollectObservations(
        {}, *coarse, {views, load}, *truth->flash, common::Progress(), common::CancelToken());
    if (!coarse_obs.ok()) return Fail(coarse_obs.status());
    absl::StatusOr<worker::WeightFitResult> fitted =
        worker::FitWeights(options.weight_fit, materials, *coarse_obs, coarse_normals, sampled);
    if (!fitted.ok()) return Fail(fitted.status());
    std::printf("ceiling at %.2f px (edge %.3g m, %zu vertices): RMSE sampled %.5f, fitted %.5f\n",
                ceiling_px, edge, coarse->NumVertices(),
                worker::ModelRmse(materials, *coarse_obs, coarse_normals, sampled),
                worker::ModelRmse(materials, *coarse_obs, coarse_normals, fitted->weights));
    const auto neighbours = worker::VertexNeighbours(*coarse);
    const auto weight_error = [&](const worker::Weights& w) {
      double sum = 0;
      for (size_t v = 0; v < w.size(); ++v) {
        if (fitted->hole[v]) continue;
        for (int b = 0; b < num_bases; ++b) sum += std::pow(w[v][b] - sampled[v][b], 2);
      }
      return std::sqrt(sum / ((w.size() - fitted->holes) * num_bases));
    };
    std::printf("  fitted weights: RMS error %.4f\n", weight_error(fitted->weights));
    worker::Weights deblurred = fitted->weights;
    for (double alpha : {0.25, 0.41, 0.5, 0.6, 0.75}) {
      worker::Weights w = fitted->weights;
      worker::DeblurWeights(neighbours, fitted->hole, alpha, &w);
      std::printf("  deblurred (alpha %.2f): RMS error %.4f, RMSE %.5f\n", alpha, weight_error(w),
                  worker::ModelRmse(materials, *coarse_obs, coarse_normals, w));
      if (alpha == deblur_alpha) deblurred = w;
    }
    for (const auto& [name, w] : {std::pair{"sampled", &sampled},
                                  {"fitted", &fitted->weights},
                                  {"deblurred", &deblurred}}) {
      common::NativeModel model = *truth;
      model.mesh = worker::MeshWithWeights(*coarse, *w);
      const absl::Status written =
          common::WriteNativeModel((fs::path(ceiling_out) / name).string(), model);
      if (!written.ok()) return Fail(written);
    }
  }

  if (run_stage) {
    common::Mesh bare = mesh;
    bare.vertex_properties.clear();
    bare.normals.clear();
    absl::StatusOr<worker::SvbrdfResult> result = worker::RunSvbrdf(
        options, {bare, views, load, *truth->flash}, common::Progress(), common::CancelToken());
    if (!result.ok()) return Fail(result.status());
    std::printf("stage: B=%zu, best iteration %d, train %.5f test %.5f\n",
                result->materials.bases.size(), result->best_iteration,
                result->history[result->best_iteration - 1].train_rmse,
                result->history[result->best_iteration - 1].test_rmse);
    PrintBases("stage", result->materials);
  }
  return 0;
}
