// One geometry's fit (Nam et al. 2018, section 4): from calibrated photos and a mesh, the basis
// BRDFs, per-vertex blending weights and shading normals, fitted on the training photos with the
// held-out photos deciding when to stop and how many bases to use. Steps, in RunSvbrdf: vertex
// sampling (remesh to ~1.5 px edges), observations (Embree visibility) and the split, the start
// (B trials from a k-means clustering, or a previous fit carried over), the flash calibration,
// the alternation (alternation.h), photometric offsets for the next geometry round, and one
// deblur step on the weights. The outer loop of geometry rounds around it is in method.h.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "common/render/render.h"
#include "worker/svbrdf/alternation.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/offsets.h"
#include "worker/svbrdf/svbrdf_options.h"

namespace svbrdf::worker {

struct SvbrdfResult {
  common::Mesh mesh;  // the mesh the materials live on (after vertex sampling), with its normals
  common::Materials materials;
  Weights weights;                       // V x B
  std::vector<Eigen::Vector3d> normals;  // shading normals, unit
  // The room light L_a the fit found (SvbrdfOptions::fit_ambient, observations.h), per unit of
  // the flash's intensity: renders of the photos add rho_d * ambient * intensity * radiance_scale
  // to the flash's light. Not part of the materials, which describe the object under any light.
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();
  double ambient_share = 0;              // of the light the model predicts for the training samples
  std::vector<SvbrdfIteration> history;  // of the final fit
  int best_iteration = 0;                // the one kept (1-based; 0 = the initial clustering)
  std::vector<std::pair<int, double>> bases_trials;  // (B, held-out RMSE) when B was chosen
  std::vector<std::string> train, test;              // photo names
  int weight_holes = 0, normal_holes = 0;
  size_t train_samples = 0, test_samples = 0;
  // Vertices with at least weight_fit.min_samples training samples, of all, under the first
  // flash (SvbrdfOptions::min_observed_fraction).
  double observed_vertex_fraction = 0;
  // The samples were divided by this before fitting (1 when the flash is calibrated): without a
  // flash calibration and with SfM's arbitrary scale, L' is known only up to a constant, and
  // albedos must stay <= 1. The flash's intensity times this renders the result as the photos.
  double radiance_scale = 1;
  // The flash the fit used: the given one, or its calibrated offset (calibrate_flash), in the
  // model's units, intensity as given (times radiance_scale it renders the photos).
  common::Flash flash;
  bool flash_calibrated = false;
  double flash_rmse_before = 0, flash_rmse_after = 0;  // training RMSE at the start and the end
  // The vertices moved by their photometric offsets (SvbrdfOptions::offsets), the points for the
  // next geometry round; empty when off.
  std::vector<Eigen::Vector3d> refined_positions;
  OffsetResult offsets;
  double deblur_alpha = 0;  // the DeblurWeights step applied to `weights`
  Weights fitted_weights;   // `weights` before that step (what a geometry round goes on from)
  // Visibility pass (for its rays per second) and coverage: the theta_h range each vertex's
  // training samples span under its shading normal, as medians over the vertices with samples.
  size_t occlusion_rays = 0;
  double occlusion_seconds = 0;
  SampleCounts sample_counts;  // of the last collection (the final geometry and flash)
  double coverage_min_theta_h_deg = 0, coverage_max_theta_h_deg = 0;
  double coverage_near_peak_fraction = 0;  // vertices with a sample at theta_h < 10 degrees
};

// The factor RunSvbrdf divides the samples by: 1 when the median per-sample albedo estimate
// L' pi / cos_i (brightest channel) is in [0.01, 1], i.e. the flash calibration is plausible,
// else the factor that puts that median at 0.4.
double RadianceScale(const Observations& observations, const std::vector<Eigen::Vector3d>& normals);

// Per-vertex strength of DeblurWeights: alpha = 2 sigma^2 / d^2 for d the vertex's mean distance
// to its neighbours and sigma^2 the photos' blur of `blur_px` pixels in metres squared at its
// training samples: (depth / focal)^2, times (1 + 1/cos^2) / 2 for the stretch across an oblique
// view (cos = geometric normal . view), averaged with each sample's weight in the vertex's least
// squares (~cos^2, the flash being near the lens). Capped at 1; 0 where a vertex has no samples.
std::vector<double> DeblurStrengths(const Observations& train, const common::Mesh& mesh,
                                    const std::vector<Eigen::Vector3d>& geometric,
                                    std::span<const PhotoView> views,
                                    const std::vector<std::vector<int>>& neighbours,
                                    double blur_px);

// Edge length (metres) that spans `footprint_px` pixels of a typical view: footprint_px times
// the median over views of (median depth of the vertices in front of the camera / focal length).
// 0 when no vertex is in front of any camera.
double TypicalEdgeLength(const common::Mesh& mesh, std::span<const PhotoView> views,
                         double footprint_px);

// Weights (renormalised to sum 1) and shading normals of `from` (a fitted mesh) at the vertices
// of `to`, by barycentric interpolation at the closest point of `from`.
absl::Status CarryOver(const common::Mesh& from, const Weights& weights,
                       const std::vector<Eigen::Vector3d>& normals, const common::Mesh& to,
                       Weights* to_weights, std::vector<Eigen::Vector3d>* to_normals);

// Deterministic split: every round(1/fraction)-th photo in name order, starting half a period
// in, is held out (at least one when there are >= 4 photos).
void SplitPhotos(const std::vector<std::string>& names, double test_fraction,
                 std::vector<std::string>* train, std::vector<std::string>* test);

// A fit to go on from (geometry rounds): its materials, and the weights and shading normals of
// the vertices of `mesh`, which RunSvbrdf carries over to its own (resampled) mesh by
// interpolation at the closest point. B is that of `materials`.
struct SvbrdfStart {
  const common::Mesh* mesh = nullptr;
  common::Materials materials;
  Weights weights;
  std::vector<Eigen::Vector3d> normals;
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();
  double radiance_scale = 1;  // the samples' scale of that fit (SvbrdfResult::radiance_scale)
  // The new mesh is `mesh` itself (the polish of each geometry's fit): not remeshed.
  bool same_mesh = false;
};

// `fit` to go on from: its mesh (which must outlive the start), materials, own weights (not the
// deblurred output), shading normals, room light and radiance scale.
SvbrdfStart StartFrom(const SvbrdfResult& fit, bool same_mesh);

// What RunSvbrdf fits; all of it outlives the call.
struct FitInputs {
  const common::Mesh& mesh;
  std::span<const PhotoView> views;
  const PhotoLoader& load;
  common::Flash flash;                 // the flash the photos were taken under (or a first guess)
  const SvbrdfStart* start = nullptr;  // a fit to go on from, instead of the B trials
};

absl::StatusOr<SvbrdfResult> RunSvbrdf(const SvbrdfOptions& options, const FitInputs& inputs,
                                       const common::Progress& progress,
                                       const common::CancelToken& cancel);

}  // namespace svbrdf::worker
