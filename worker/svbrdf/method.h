// The method's outer loop (Nam et al. 2018, section 4): one fit on the initial mesh (RunSvbrdf),
// then geometry rounds -- screened Poisson from the fitted vertices and their shading normals,
// and a new fit on the new mesh from the previous one carried over -- while the held-out photos,
// rendered from their cameras (heldout.h), come closer. Each geometry's fit is judged, and
// written, polished (refitted on its own mesh with firmer shading normals) when that renders the
// held-out photos closer; the rounds go on from the unpolished fit, whose looser normals move
// the surface. The Poisson step is given by the caller: the pipeline runs the mvs stage's.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "common/render/render.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/svbrdf_options.h"
#include "worker/svbrdf/svbrdf_stage.h"

namespace svbrdf::worker {

// The points of geometry round `round` (1-based): the fitted vertices, moved by their
// photometric offsets where those were computed, with their shading normals.
struct OrientedPoints {
  int round = 0;
  std::vector<Eigen::Vector3d> positions, normals;
  double spacing = 0;       // the fitted mesh's mean edge length (model units)
  double point_weight = 0;  // SvbrdfOptions::refine_point_weight, for screened Poisson
};

// Screened Poisson through `points`: the surface of a geometry round.
using SurfaceFromPoints =
    std::function<absl::StatusOr<common::Mesh>(const OrientedPoints&, const common::Progress&)>;

// What the method works on; all of it outlives the call.
struct MethodInputs {
  const common::Mesh& mesh;  // the initial mesh (the mvs stage's, or given)
  std::span<const PhotoView> views;
  const PhotoLoader& load;
  common::Flash flash;        // as given, or at the lens (calibrated by the fit)
  SurfaceFromPoints surface;  // required when SvbrdfOptions::geometry_rounds > 0
};

// One geometry's fit as judged: round 0 is the initial mesh.
struct GeometryRound {
  int round = 0;
  size_t vertices = 0;
  double test_rmse = 0;            // over the fit's own held-out samples
  double rendered = 0;             // held-out photos rendered: the output (polished if better)
  double rendered_unpolished = 0;  // ... the fit itself
  bool polished = false;
  bool kept = false;  // a round: it came closer than the best before it (round 0: true)
  Eigen::Vector3d flash_in_cam = Eigen::Vector3d::Zero();
  int offset_moved = -1;  // vertices the photometric offsets moved; -1 when not measured
  double offset_moved_median_px = 0;
};

// One alternation of one round's fit.
struct RoundIteration {
  int round = 0;
  SvbrdfIteration iteration;
  bool best = false;  // the iteration that round's fit kept
};

struct MethodResult {
  SvbrdfResult fit;  // the output: the last kept geometry's fit, polished when that was closer
  bool polished = false;
  std::vector<GeometryRound> rounds;                 // every geometry judged, kept or not
  std::vector<RoundIteration> iterations;            // every alternation of every round
  std::vector<std::pair<int, double>> bases_trials;  // (B, held-out RMSE) of the first fit
  std::vector<std::string> warnings;                 // a failed round or polish
  // The output's held-out photos rendered, RMSE over the scored pixels (linear values), and a
  // black image's over the same pixels (the photos' own RMS); 0 when nothing was rendered.
  double heldout_rmse = 0;
  double heldout_black_rmse = 0;
  // The photos' working resolution (WorkingScale) and the size of the first one at it.
  double working_scale = 1;
  int working_width = 0, working_height = 0;
};

// The photos' working resolution: the factor (<= 1) by which they are shrunk for the fit so that
// the vertex spacing max_vertices allows on `mesh` spans vertex_footprint_px pixels of a typical
// photo (SvbrdfOptions). Photos finer than the mesh add nothing but memory and time (a vertex
// samples one of its many pixels, and the held-out photos are held whole): a sphere filling half
// of a 50 MP frame works at 0.06 with 200,000 vertices (docs/DESIGN.md). 1 when the budget
// allows that spacing at the photos' own size, or with max_vertices 0.
double WorkingScale(const SvbrdfOptions& options, const common::Mesh& mesh,
                    std::span<const PhotoView> views);

// The photos at `scale` (< 1): cameras resized (common::ResizedCamera), each photo area-averaged
// (common::Resize) as it is loaded, and a pixel that covers any saturated one (a channel >=
// `saturation`) set to 1, so the fit still drops it instead of taking a clipped average.
struct ScaledPhotos {
  std::vector<PhotoView> views;
  PhotoLoader load;
};
ScaledPhotos AtScale(std::span<const PhotoView> views, const PhotoLoader& load, double scale,
                     double saturation);

// Runs the method at the photos' working resolution (WorkingScale).
absl::StatusOr<MethodResult> RunSvbrdfMethod(const SvbrdfOptions& options,
                                             const MethodInputs& inputs,
                                             const common::Progress& progress,
                                             const common::CancelToken& cancel);

// The outer loop's rules apart from what a fit is (RunSvbrdfMethod gives the real steps; tests
// give scripted ones). Each step reports on the progress it is given.
struct MethodSteps {
  std::function<absl::StatusOr<SvbrdfResult>(const common::Progress&)> first_fit;
  // A new geometry from `previous` (an unpolished fit) and its fit: round 1, 2, ...
  std::function<absl::StatusOr<SvbrdfResult>(const SvbrdfResult& previous, int round,
                                             const common::Progress&)>
      refine;
  // The fit polished; empty: no polish.
  std::function<absl::StatusOr<SvbrdfResult>(const SvbrdfResult&, const common::Progress&)> polish;
  // The held-out photos' rendered RMSE of a fit (lower is closer).
  std::function<absl::StatusOr<double>(const SvbrdfResult&, const common::Progress&)> score;
  // A black render's score on the same pixels, once a fit was scored; 0 or empty: no floor.
  std::function<double()> blank_score;
};

// The rules. A fit is judged by its score, or its polish's when lower (the output is then the
// polish). The first fit must score below blank_score, or the stage fails (FAILED_PRECONDITION
// saying so): a model no closer to the held-out photos than a black image is no result.
// Rounds 1..geometry_rounds each refine the last kept fit, unpolished; a round is kept when its
// judged score is lower than the best so far, and the first that is not ends the rounds. A polish
// or a round that fails (not cancelled) leaves a warning and the fit as it was; any other error,
// and a cancellation, is returned.
absl::StatusOr<MethodResult> RunGeometryRounds(int geometry_rounds, const MethodSteps& steps,
                                               const common::Progress& progress);

}  // namespace svbrdf::worker
