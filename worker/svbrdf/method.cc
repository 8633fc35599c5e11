#include "worker/svbrdf/method.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/heldout.h"

namespace svbrdf::worker {
namespace {

// The fit's held-out RMSE over its own samples at its best iteration.
double BestTestRmse(const SvbrdfResult& fit) {
  return fit.best_iteration > 0 ? fit.history[fit.best_iteration - 1].test_rmse : 1e300;
}

// A fit as judged, and the polish that is the output when it renders closer.
struct Judged {
  std::optional<SvbrdfResult> polished;  // empty: the fit itself is the output
  double rendered = 0;                   // of the output
  double unpolished = 0;                 // of the fit itself
};

// The fit's score, and its polish's when there is one (the fit's share of `progress` first,
// then the polish's).
absl::StatusOr<Judged> Judge(const MethodSteps& steps, const SvbrdfResult& fit,
                             const common::Progress& progress, std::vector<std::string>* warnings) {
  Judged judged;
  SVBRDF_ASSIGN_OR_RETURN(judged.unpolished, steps.score(fit, progress));
  judged.rendered = judged.unpolished;
  if (!steps.polish) return judged;
  absl::StatusOr<SvbrdfResult> polished = steps.polish(fit, progress);
  if (!polished.ok()) {
    if (polished.status().code() == absl::StatusCode::kCancelled) return polished.status();
    warnings->push_back(absl::StrCat("the polish failed, the fit is kept unpolished: ",
                                     polished.status().message()));
    return judged;
  }
  SVBRDF_ASSIGN_OR_RETURN(const double polished_rendered, steps.score(*polished, progress));
  progress.Report(common::Stage::kSvbrdf, 1.0,
                  absl::StrFormat("polished (firmer shading normals): held-out rendered %.5f "
                                  "against %.5f unpolished",
                                  polished_rendered, judged.unpolished));
  if (polished_rendered < judged.unpolished) {
    judged.polished = std::move(*polished);
    judged.rendered = polished_rendered;
  }
  return judged;
}

GeometryRound RoundRow(const SvbrdfResult& fit, int round, const Judged& judged) {
  GeometryRound row;
  row.round = round;
  row.vertices = fit.mesh.NumVertices();
  row.test_rmse = BestTestRmse(fit);
  row.rendered = judged.rendered;
  row.rendered_unpolished = judged.unpolished;
  row.polished = judged.polished.has_value();
  row.kept = round == 0;
  row.flash_in_cam = fit.flash.position_in_cam;
  if (!fit.offsets.offsets.empty()) {
    row.offset_moved = fit.offsets.significant;
    row.offset_moved_median_px = fit.offsets.median_abs_measured_px;
  }
  return row;
}

void AddIterations(const SvbrdfResult& fit, int round, std::vector<RoundIteration>* out) {
  for (const SvbrdfIteration& it : fit.history) {
    out->push_back({round, it, it.iteration == fit.best_iteration});
  }
}

// The options of geometry round `round` (0: the first fit). The photometric offsets only move
// the points of the next round's Poisson, so the last round does not measure them.
SvbrdfOptions RoundOptions(const SvbrdfOptions& options, int round) {
  SvbrdfOptions round_options = options;
  if (round >= options.geometry_rounds) round_options.offsets.range_px = 0;
  return round_options;
}

// A fit once more on its own mesh, its shading normals pulled firmly toward the geometric ones
// (SvbrdfOptions::polish_normal_geometric_weight); the flash and the offsets stay as they are.
SvbrdfOptions PolishOptions(const SvbrdfOptions& options) {
  SvbrdfOptions polish = options;
  polish.offsets.range_px = 0;
  polish.calibrate_flash = false;  // the rounds calibrated it
  polish.normal_fit.geometric_weight = options.polish_normal_geometric_weight;
  return polish;
}

// Round `round`'s oriented points from a fit.
OrientedPoints PointsOf(const SvbrdfResult& fit, int round, double point_weight) {
  OrientedPoints points;
  points.round = round;
  points.positions = fit.refined_positions.empty() ? fit.mesh.positions : fit.refined_positions;
  points.normals = fit.normals;
  points.spacing = common::MeanEdgeLength(fit.mesh);
  points.point_weight = point_weight;
  return points;
}

}  // namespace

absl::StatusOr<MethodResult> RunGeometryRounds(int geometry_rounds, const MethodSteps& steps,
                                               const common::Progress& progress) {
  // Shares of the stage: the first fit two, each round one (most runs keep most rounds).
  const double total = 2.0 + geometry_rounds;
  const auto share = [&](double begin, double end, const std::string& prefix) {
    return common::ProgressPart(progress, common::Stage::kSvbrdf, begin / total, end / total,
                                prefix);
  };
  // Within a share, the fit takes the first 70%, its judging (renders, polish) the rest.
  const auto fit_part = [](const common::Progress& p) {
    return common::ProgressPart(p, common::Stage::kSvbrdf, 0, 0.7);
  };
  const auto judge_part = [](const common::Progress& p) {
    return common::ProgressPart(p, common::Stage::kSvbrdf, 0.7, 1);
  };
  MethodResult result;
  const common::Progress first = share(0, 2, "");
  SVBRDF_ASSIGN_OR_RETURN(SvbrdfResult fit, steps.first_fit(fit_part(first)));
  SVBRDF_ASSIGN_OR_RETURN(Judged best, Judge(steps, fit, judge_part(first), &result.warnings));
  if (const double blank = steps.blank_score ? steps.blank_score() : 0;
      blank > 0 && !(best.rendered < blank)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the fitted model renders the held-out photos no closer than a black image does (RMSE "
        "%.4f against %.4f): the mesh and cameras do not explain the photos. Check report.json "
        "(svbrdf observed_vertex_fraction, sfm registered), that the flash lights the object in "
        "every photo, and that neighbouring photos overlap (README: capturing an object)",
        best.rendered, blank));
  }
  result.rounds.push_back(RoundRow(fit, 0, best));
  AddIterations(fit, 0, &result.iterations);
  result.bases_trials = fit.bases_trials;
  for (int round = 1; round <= geometry_rounds; ++round) {
    const common::Progress this_round =
        share(1 + round, 2 + round, absl::StrCat("round ", round, "/", geometry_rounds, ": "));
    absl::StatusOr<SvbrdfResult> refined = steps.refine(fit, round, fit_part(this_round));
    if (!refined.ok()) {
      if (refined.status().code() == absl::StatusCode::kCancelled) return refined.status();
      result.warnings.push_back(
          absl::StrCat("geometry refinement round ", round,
                       " failed, the previous mesh is kept: ", refined.status().message()));
      break;
    }
    SVBRDF_ASSIGN_OR_RETURN(Judged judged,
                            Judge(steps, *refined, judge_part(this_round), &result.warnings));
    const bool closer = judged.rendered < best.rendered;
    result.rounds.push_back(RoundRow(*refined, round, judged));
    result.rounds.back().kept = closer;
    AddIterations(*refined, round, &result.iterations);
    if (!closer) break;
    fit = *std::move(refined);
    best = std::move(judged);
  }
  result.heldout_rmse = best.rendered;
  result.heldout_black_rmse = steps.blank_score ? steps.blank_score() : 0;
  result.polished = best.polished.has_value();
  result.fit = result.polished ? *std::move(best.polished) : std::move(fit);
  progress.Report(common::Stage::kSvbrdf, 1.0,
                  absl::StrFormat("%d of %d geometry rounds kept; held-out photos rendered: "
                                  "RMSE %.5f",
                                  static_cast<int>(
                                      std::count_if(result.rounds.begin() + 1, result.rounds.end(),
                                                    [](const GeometryRound& r) { return r.kept; })),
                                  geometry_rounds, best.rendered));
  return result;
}

double WorkingScale(const SvbrdfOptions& options, const common::Mesh& mesh,
                    std::span<const PhotoView> views) {
  if (options.max_vertices <= 0) return 1;
  const double metres_per_px = TypicalEdgeLength(mesh, views, 1.0);
  // The edge of an equilateral mesh with max_vertices on the mesh's area (2 / (sqrt(3) e^2)
  // vertices per unit area), as SampleVertices computes it.
  const double budget_edge =
      std::sqrt(2 * common::SurfaceArea(mesh) / (std::sqrt(3.0) * options.max_vertices));
  if (!(metres_per_px > 0) || !(budget_edge > 0)) return 1;
  return std::min(1.0, options.vertex_footprint_px * metres_per_px / budget_edge);
}

namespace {

// Marks clipped (all channels 1) each pixel of `shrunk` whose area holds a clipped pixel of
// `full` (Resize averages the area each output pixel covers), per clipped pixel: no full-size
// mask, which would be 200 MB at 50 MP.
void KeepClipped(const common::FloatImage& full, double saturation, common::FloatImage* shrunk) {
  const int w = shrunk->width, h = shrunk->height;
  const double sx = static_cast<double>(w) / full.width, sy = static_cast<double>(h) / full.height;
  for (int y = 0; y < full.height; ++y) {
    for (int x = 0; x < full.width; ++x) {
      const float* rgb = &full.pixels[full.Index(x, y, 0)];
      if (std::max({rgb[0], rgb[1], rgb[2]}) < saturation) continue;
      const int x_end = std::min(w, static_cast<int>(std::ceil((x + 1) * sx)));
      const int y_end = std::min(h, static_cast<int>(std::ceil((y + 1) * sy)));
      for (int oy = static_cast<int>(y * sy); oy < y_end; ++oy) {
        for (int ox = static_cast<int>(x * sx); ox < x_end; ++ox) {
          std::fill_n(&shrunk->pixels[shrunk->Index(ox, oy, 0)], 3, 1.f);
        }
      }
    }
  }
}

}  // namespace

ScaledPhotos AtScale(std::span<const PhotoView> views, const PhotoLoader& load, double scale,
                     double saturation) {
  ScaledPhotos scaled;
  for (const PhotoView& view : views) {
    PhotoView v = view;
    v.camera = common::ResizedCamera(
        view.camera, std::max(1, static_cast<int>(std::lround(view.camera.width * scale))),
        std::max(1, static_cast<int>(std::lround(view.camera.height * scale))));
    scaled.views.push_back(v);
  }
  scaled.load = [load, sizes = scaled.views,
                 saturation](size_t k) -> absl::StatusOr<common::FloatImage> {
    SVBRDF_ASSIGN_OR_RETURN(const common::FloatImage full, load(k));
    const int w = sizes[k].camera.width, h = sizes[k].camera.height;
    common::FloatImage image = common::Resize(full, w, h);
    if (sizes[k].clips) KeepClipped(full, saturation, &image);
    return image;
  };
  return scaled;
}

absl::StatusOr<MethodResult> RunSvbrdfMethod(const SvbrdfOptions& options,
                                             const MethodInputs& given,
                                             const common::Progress& progress,
                                             const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (options.geometry_rounds > 0 && !given.surface) {
    return absl::InvalidArgumentError("geometry rounds need a surface reconstruction (Poisson)");
  }
  const double scale = WorkingScale(options, given.mesh, given.views);
  std::optional<ScaledPhotos> scaled;
  if (scale < 1) {
    scaled = AtScale(given.views, given.load, scale, options.observations.saturation);
    progress.Report(common::Stage::kSvbrdf, 0,
                    absl::StrFormat("working resolution: the photos at %.0f%% (%dx%d), where "
                                    "svbrdf.max_vertices spans svbrdf.vertex_footprint_px",
                                    100 * scale, scaled->views[0].camera.width,
                                    scaled->views[0].camera.height));
  }
  const MethodInputs inputs{given.mesh,
                            scaled ? std::span<const PhotoView>(scaled->views) : given.views,
                            scaled ? scaled->load : given.load, given.flash, given.surface};
  // Every model is scored on the held-out photos of the first fit's split (the split depends
  // on the photo names alone, so it is the same for every round).
  std::optional<HeldOutScorer> scorer;
  double blank = 0;  // a black render's score on the scorer's pixels
  MethodSteps steps;
  steps.first_fit = [&](const common::Progress& p) {
    return RunSvbrdf(RoundOptions(options, 0),
                     {inputs.mesh, inputs.views, inputs.load, inputs.flash}, p, cancel);
  };
  steps.refine = [&](const SvbrdfResult& previous, int round,
                     const common::Progress& p) -> absl::StatusOr<SvbrdfResult> {
    SVBRDF_ASSIGN_OR_RETURN(
        const common::Mesh mesh,
        inputs.surface(PointsOf(previous, round, options.refine_point_weight),
                       common::ProgressPart(p, common::Stage::kSvbrdf, 0, 0.2, "Poisson: ")));
    const SvbrdfStart start = StartFrom(previous, /*same_mesh=*/false);
    return RunSvbrdf(RoundOptions(options, round),
                     {mesh, inputs.views, inputs.load, previous.flash, &start},
                     common::ProgressPart(p, common::Stage::kSvbrdf, 0.2, 1), cancel);
  };
  if (options.polish_normal_geometric_weight > 0) {
    steps.polish = [&](const SvbrdfResult& fit, const common::Progress& p) {
      const SvbrdfStart start = StartFrom(fit, /*same_mesh=*/true);
      return RunSvbrdf(PolishOptions(options),
                       {fit.mesh, inputs.views, inputs.load, fit.flash, &start}, p, cancel);
    };
  }
  steps.score = [&](const SvbrdfResult& fit, const common::Progress& p) -> absl::StatusOr<double> {
    if (!scorer) {
      SVBRDF_ASSIGN_OR_RETURN(scorer, HeldOutScorer::Create(inputs.views, fit.test, inputs.load,
                                                            options.observations.saturation));
    }
    if (scorer->Empty()) return BestTestRmse(fit);  // no test photo: the samples' figure
    p.Report(common::Stage::kSvbrdf, 0, "rendering the held-out photos");
    SVBRDF_ASSIGN_OR_RETURN(const RenderedHeldOut scored, scorer->Score(fit, cancel));
    if (scored.pixels == 0) return BestTestRmse(fit);
    blank = scored.blank_rmse;
    p.Report(common::Stage::kSvbrdf, 0,
             absl::StrFormat("held-out photos rendered: RMSE %.5f over %d pixels", scored.rmse,
                             static_cast<int>(scored.pixels)));
    return scored.rmse;
  };
  steps.blank_score = [&] { return blank; };
  SVBRDF_ASSIGN_OR_RETURN(MethodResult result,
                          RunGeometryRounds(options.geometry_rounds, steps, progress));
  result.working_scale = scale;
  if (!inputs.views.empty()) {
    result.working_width = inputs.views[0].camera.width;
    result.working_height = inputs.views[0].camera.height;
  }
  return result;
}

}  // namespace svbrdf::worker
