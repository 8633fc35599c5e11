// Stage `svbrdf` (Nam et al. 2018, section 4): from calibrated photos and a mesh, the alternating
// optimisation of basis BRDFs, per-vertex blending weights and shading normals, on the training
// photos, with the held-out photos deciding when to stop (and how many bases to use).
// Steps: vertex sampling (remesh to ~1.5 px edges), observations (Embree visibility), the split,
// B trials from a k-means start (each run to convergence), the alternation (the chosen trial
// goes on), one deblur step on the weights. Geometry refinement (screened Poisson from the
// fitted shading normals, then this stage again from the previous fit carried over, see
// SvbrdfStart; SvbrdfOptions::geometry_rounds) is run by the pipeline driver (worker/pipeline),
// which owns the mvs stage's Poisson.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "common/render/render.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/normals.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/offsets.h"

namespace svbrdf::worker {

struct SvbrdfOptions {
  // Number of bases B; 0 chooses it: trials of B = 1, 2, ... stop at the first B whose next
  // basis lowers the held-out RMSE by less than `bases_min_gain` (relative), or at max_bases.
  // Measured gains: a true material 60-71% (`small` 1 -> 2, `demo` 2 -> 3), one basis too many
  // 8.1-8.6% (blur and JPEG mismatch it soaks up); 15% sits between them with margin.
  // Each trial runs until an alternation lowers its held-out RMSE by less than
  // `trial_converged_gain` (at most iterations_per_trial): compared after 3 alternations, an
  // extra basis won only by converging faster (4 for 3 materials on `demo`'s MVS mesh).
  // The chosen trial goes on as the final fit, up to max_iterations alternations in all.
  int num_bases = 0;
  int max_bases = 5;
  double bases_min_gain = 0.15;
  int iterations_per_trial = 10;
  double trial_converged_gain = 0.02;
  // The final fit ends when the held-out RMSE rises, or falls by less than `converged_gain`
  // (relative) in one alternation (on `demo` it falls by < 0.1% per alternation after ~20 and
  // rises only after ~40), or after max_iterations.
  int max_iterations = 40;
  double converged_gain = 0.001;
  // Fraction of photos held out (deterministic, spread over the capture); never used to fit.
  double test_fraction = 0.1;
  bool refine_normals = true;
  // Flash calibration: a phone's flash sits 1-2 cm beside the lens, and SfM's
  // arbitrary scale leaves that offset unknown in the model's units even when it is known in
  // metres. Once B is chosen, the offset across the image plane (camera x, y; z is kept) is
  // searched from the given flash by a 2D quadratic through the training RMSE after one
  // alternation at six offsets (steps of flash_search_step times the typical camera distance,
  // then a third of that), and the samples are collected again there; each geometry round
  // refines it with the smaller step. On `demo` (flash 13 mm off, 1.8 deg; svbrdf stage from one
  // MVS mesh) it ends at 0.120, -0.054 against the true 0.126, -0.063 (model units): held-out
  // PSNR 33.5 -> 34.3 dB, normal error 2.4 -> 1.1 deg, novel light 31.5 -> 33.8 dB, lobe_err_rel
  // 0.095 -> 0.076, for 13 + 3 x 7 one-alternation evaluations (+70 s). Off: the flash stays
  // where given (at the lens without --flash).
  bool calibrate_flash = true;
  double flash_search_step = 0.03;
  // Vertex sampling: the mesh is remeshed so that an edge spans about `vertex_footprint_px`
  // pixels of a typical photo (the median over photos of median depth / focal length), capped
  // at `max_vertices` (vertices carry the material, so their spacing is its resolution).
  // Skipped when the mesh is within 20% of that spacing already; max_vertices 0 keeps the mesh.
  // On `demo` 1.5 px is 183-194k vertices: with a budget of 200000 (so the footprint decides
  // there) held-out PSNR 34.76 -> 34.95 dB, lobe 0.081 -> 0.059, albedo 0.0315 -> 0.0318 against
  // the budget of 150000, for 1.3x the stage's time. On `bench` (1024x768 photos) the budget
  // decides: 300000 took the stage to 0.98 of SfM's time, too close to the benchmark's limit.
  double vertex_footprint_px = 1.5;
  int max_vertices = 200000;
  // Levels of 1-to-4 subdivision in that remeshing (common::RemeshOptions::subdivision_levels;
  // 0 is isotropic remeshing alone). At 2, 99% of the vertices have valence 6 (80% isotropic)
  // and the budget is filled (demo: 148k vertices against 133k); from one demo MVS mesh the
  // held-out photos render closer (RMSE 0.01799 -> 0.01789): 34.50 -> 34.57 dB, lobe 0.067 ->
  // 0.060. On the true surface it scores the same as isotropic (35.16 / 35.15 dB).
  int remesh_subdivisions = 2;
  // Geometry refinement rounds (run by the pipeline driver, which has the mvs stage's Poisson):
  // the fitted vertices with their shading normals -> screened Poisson -> a new fit on the new
  // mesh with B fixed, from the previous fit carried over; rounds go on while the held-out
  // photos, rendered over one fixed set of pixels, come closer (the outer loop of the method;
  // heldout.h), the last better one is kept; this is the most run. 0 = none. From one `demo` MVS
  // mesh (refine_point_weight 0.05) 3 / 5 allowed: all 3 kept / 4 of 5 kept, held-out 34.90 /
  // 34.89 dB, albedo_rmse_scaled 0.0304 / 0.0301 (the underside's surface improves slowly), for
  // 205 / 276 s.
  int geometry_rounds = 5;
  // Screened Poisson's point weight in those rounds (the mvs stage's poisson_point_weight, 1,
  // is for its first mesh, whose normals are PCA estimates). The rounds' normals are the fitted
  // shading normals, better than the points where few photos see the surface at a spread of
  // angles: on `demo` the underside (below -30 deg of elevation) kept 0.30 px of error with 1.
  // svbrdf stage from one `demo` MVS mesh, 3 rounds, 1 / 0.25 / 0.05 / 0.01: held-out PSNR
  // 34.79 / 34.83 / 34.90 / 34.84 dB, albedo_rmse_scaled 0.0316 / 0.0311 / 0.0304 / 0.0305.
  double refine_point_weight = 0.05;
  // Each geometry's fit (the first and every round's) is judged, and written, polished: it goes
  // on once more on its own mesh with the shading normals pulled this firmly toward the
  // geometric ones (NormalFitOptions::geometric_weight), when that renders the held-out photos
  // closer; the rounds carry the unpolished fit. The rounds need loose normals to move the surface;
  // once it stops moving, the Poisson surface's normals are the better ones where many photos
  // see it (demo, final surface of a whole run: geometric normals 0.70 deg off where >= 12
  // cameras face it, fitted shading normals 1.09). Polished once after the rounds, svbrdf stage
  // from one `demo` MVS mesh (4 rounds kept), no polish / 0.5 / 1 / 3: held-out 34.89 / 34.99
  // / 35.01 dB / not kept (rendered 0.01765 against 0.01764), albedo_rmse_scaled 0.0301 / 0.0299 /
  // 0.0299, normal error 1.01 / 0.81 / 0.72 deg, lobe_err_rel 0.069 / 0.085 / 0.085, novel
  // light 34.75 / 34.99 / 35.05 dB; the stage took 283 s against 276. Looser normals in the rounds
  // (normal_geometric_weight 0.05) with it: 35.00 dB, albedo 0.0295; at 0.02 and each round judged
  // polished (all 5 kept, the polished rendered RMSE 0.01822 (MVS mesh, unpolished) -> 0.01787 ->
  // 0.01772 -> 0.01760 -> 0.01748 -> 0.01745): 35.13 dB, albedo 0.0296, lobe 0.075, the stage 377
  // s. 0 = no polish.
  double polish_normal_geometric_weight = 1.0;
  // Blur of the photos, sigma in pixels (pixel area 1/12 px^2, bilinear lookup 1/6, JPEG 4:2:0
  // chroma, which carries most of what tells the materials apart, 1/3 plus its upsampling): the
  // fitted weights get one deconvolution step for it (DeblurWeights), alpha = 2 sigma^2 / d^2 for
  // vertices d pixels apart. On `demo` with the true bases and normals the held-out PSNR goes
  // from 35.2 dB to 36.9 at alpha 0.41 (0.8 px) and 37.25 at 0.6 (~1 px); from the MVS mesh, 0.8
  // -> 1.0 px gave 33.06 -> 33.19 dB and albedo_rmse_scaled 0.0368 -> 0.0360. 0 = off.
  double photo_blur_px = 1.0;
  // The deblur's strength per vertex (DeblurStrengths: the blur as the vertex's own samples see
  // it, through their depth and obliquity) instead of one for the mesh from a typical photo's
  // scale. svbrdf stage on `demo`, one for the mesh / per vertex: from one MVS mesh 34.54 /
  // 34.53 dB, albedo_rmse_scaled 0.0322 / 0.0317 (median alpha 0.64 / 0.79); on the true mesh
  // 36.04 / 36.01 dB, 0.0281 / 0.0274. For the mesh, photo_blur_px 1.1 / 1.2 there gave 35.93 /
  // 35.68 dB, 0.0278 / 0.0276; per vertex 0.7 / 0.8 / 1.2 gave 35.63 / 35.87 / 35.78 dB.
  // (The cotangent Laplacian in place of the neighbours' mean, against its drift on a remeshed
  // Poisson surface's irregular layout, was tried: 35.00 against 35.04 dB there.)
  bool deblur_per_vertex = true;
  // Fit the bases through the same blur (Footprint in fit.h): each sample is modelled as its
  // vertex and its neighbours seen together, with the deblurred weights. With the TRUE weights
  // and normals on `demo` it helps a lot (held-out PSNR 40.3 -> 45.7 dB, lobe_err_rel 0.137 ->
  // 0.112, albedo_rmse_scaled 0.016 -> 0.0095 at alpha 0.6); in the joint fit, whose weights are
  // still 0.06 RMS off, it does not (deterministic runs with grey lobes: 33.08 -> 32.97 dB,
  // lobe_err_rel 0.113 -> 0.153), so it is off.
  bool basis_footprint = false;
  // The fitted lobes end at lobe_theta_max_deg (60 by default, the last bin pinned to 0). Under
  // a co-located flash a diffuse term and a broad lobe explain the same photos; a lobe that must
  // reach 0 lets the samples beyond theta_max fix the albedo. See BasisFitOptions::lobe_ridge.
  // lobe_model.theta_max_rad is ignored: Lobe() sets it from the degrees.
  common::LobeModel lobe_model;
  double lobe_theta_max_deg = 60.0;
  common::LobeModel Lobe() const;
  ObservationOptions observations;
  // Photometric depth for the next geometry round (offsets.h): the points given to Poisson are
  // the vertices moved along their normals to where their photos agree best, where that is
  // significant (figures in offsets.h).
  OffsetOptions offsets;
  BasisFitOptions basis_fit;
  WeightFitOptions weight_fit;
  NormalFitOptions normal_fit;
  absl::Status Check() const;  // names the bad field

  // Calls f(name, field, help) for the fields a config file and the command line set.
  template <typename F>
  void VisitFields(F&& f) {
    f("num_bases", num_bases, "number of basis BRDFs; 0 chooses it by held-out error");
    f("max_bases", max_bases, "largest B tried when num_bases is 0");
    f("bases_min_gain", bases_min_gain,
      "B stops growing when one more basis lowers the held-out RMSE by less than this");
    f("iterations_per_trial", iterations_per_trial, "most alternations when trying each B");
    f("trial_converged_gain", trial_converged_gain,
      "a B trial ends when an alternation lowers its held-out RMSE by less than this");
    f("max_iterations", max_iterations,
      "alternations of the final fit, its trial's included (stops when test RMSE rises)");
    f("converged_gain", converged_gain,
      "the final fit also stops when an alternation lowers the held-out RMSE by less than this");
    f("test_fraction", test_fraction, "fraction of photos held out, never fitted");
    f("refine_normals", refine_normals, "fit per-vertex shading normals");
    f("calibrate_flash", calibrate_flash,
      "search the flash's offset from the lens (camera x, y) by the training RMSE");
    f("flash_search_step", flash_search_step,
      "first step of that search, as a fraction of the typical camera distance");
    f("vertex_footprint_px", vertex_footprint_px,
      "the mesh is remeshed to edges of about this many pixels of a typical photo");
    f("max_vertices", max_vertices, "vertex budget of that remeshing (0 keeps the mesh as given)");
    f("remesh_subdivisions", remesh_subdivisions,
      "0-4: that remeshing is semi-regular, a coarse mesh split 1-to-4 this many times (valence 6 "
      "almost everywhere); 0 remeshes isotropically");
    f("geometry_rounds", geometry_rounds,
      "rounds of Poisson from the shading normals and refit (kept while the held-out photos' "
      "rendered error falls)");
    f("refine_point_weight", refine_point_weight,
      "screened Poisson's point weight in the geometry rounds (against the shading normals)");
    f("polish_normal_geometric_weight", polish_normal_geometric_weight,
      "each geometry's fit is refitted on its own mesh with this pull of the shading normals "
      "toward the geometric normal, and written so if the held-out photos render closer; 0 = off");
    f("photo_blur_px", photo_blur_px,
      "blur of the photos (sigma, pixels) the fitted weights are deblurred for; 0 = off");
    f("deblur_per_vertex", deblur_per_vertex,
      "deblur each vertex for the blur of its own samples (depth, obliquity) instead of one "
      "strength for the mesh");
    f("basis_footprint", basis_footprint,
      "fit the bases through the photos' blur (photo_blur_px) with the deblurred weights");
    f("lobe_bins", lobe_model.num_bins, "entries of each basis' specular table");
    f("lobe_theta_max_deg", lobe_theta_max_deg, "theta_h where the tables end (degrees)");
    f("lobe_ridge", basis_fit.lobe_ridge,
      "preference for less lobe energy among equally good fits (diffuse/specular ambiguity)");
    f("lobe_flat_deg", basis_fit.lobe_flat_deg, "the lobe tables are flat below this theta_h");
    f("lobe_flat_fraction", basis_fit.lobe_flat_fraction,
      "each lobe table is also flat below this fraction of its width (theta_h holding half its "
      "mass)");
    f("grey_specular", basis_fit.grey_specular,
      "one lobe table per basis for all channels (dielectrics); false for coloured highlights");
    f("offset_range_px", offsets.range_px,
      "geometry rounds move vertices along the normal by up to this (pixels) to where the photos "
      "agree; 0 = off");
    f("offset_step_px", offsets.step_px, "step of that search (pixels)");
    f("offset_smoothness", offsets.smoothness, "pull of those offsets toward their neighbours'");
    f("offset_patch_rings", offsets.patch_rings, "rings of neighbours measured with each vertex");
    f("offset_significance", offsets.significance,
      "residual drop, in noise variances, for a patch to move");
    f("min_cos", observations.min_cos, "samples more grazing than this cosine are dropped");
    f("saturation", observations.saturation, "linear value at which a sample is saturated");
    f("normal_geometric_weight", normal_fit.geometric_weight,
      "pull of shading normals toward the geometric normal");
    f("normal_smoothness_weight", normal_fit.smoothness_weight,
      "pull of shading normals toward their neighbours");
    f("min_samples", weight_fit.min_samples, "vertices with fewer samples are coverage holes");
  }
};

struct SvbrdfIteration {
  int iteration = 0;
  double train_rmse = 0;  // over training samples, L' units
  double test_rmse = 0;   // over held-out samples
};

struct SvbrdfResult {
  common::Mesh mesh;  // the mesh the materials live on (after vertex sampling), with its normals
  common::Materials materials;
  Weights weights;                       // V x B
  std::vector<Eigen::Vector3d> normals;  // shading normals, unit
  std::vector<SvbrdfIteration> history;  // of the final fit
  int best_iteration = 0;                // the one kept (1-based; 0 = the initial clustering)
  std::vector<std::pair<int, double>> bases_trials;  // (B, held-out RMSE) when B was chosen
  std::vector<std::string> train, test;              // photo names
  int weight_holes = 0, normal_holes = 0;
  size_t train_samples = 0, test_samples = 0;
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

// K-means centres of `points` (k of them, some equal if there are fewer distinct points).
// Deterministic: the lowest within-cluster sum of squares of Lloyd runs from farthest-point seeding
// and from 8 k-means++ seedings with fixed seeds (on a 20000-point subsample), refined on all the
// points. Farthest-point seeding alone put a centre on outliers (9 bright vertices of 178k, or a
// dark 3%) and merged two materials; the fit from there stalled at twice the training RMSE. svbrdf
// stage on three `demo` surfaces (true cameras, B = 3, no rounds), that seeding / this: held-out
// PSNR 30.84 / 35.19, 34.71 / 35.11 and 34.44 / 35.03 dB, albedo_rmse_scaled 0.0445 / 0.0311,
// 0.0322 / 0.0320 and 0.0297 / 0.0296. Where the old seeding had found the materials (the pipeline
// on `demo` from its MVS mesh) the result is the same: 34.78 / 34.79 dB.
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

// A fit to go on from (geometry rounds): its materials, and the weights and shading normals of
// the vertices of `mesh`, which RunSvbrdf carries over to its own (resampled) mesh by
// interpolation at the closest point. B is that of `materials`.
struct SvbrdfStart {
  const common::Mesh* mesh = nullptr;
  common::Materials materials;
  Weights weights;
  std::vector<Eigen::Vector3d> normals;
  double radiance_scale = 1;  // the samples' scale of that fit (SvbrdfResult::radiance_scale)
  // The new mesh is `mesh` itself (the polish of each geometry's fit): not remeshed.
  bool same_mesh = false;
};

// `fit` to go on from: its mesh (which must outlive the start), materials, own weights (not the
// deblurred output), shading normals and radiance scale.
SvbrdfStart StartFrom(const SvbrdfResult& fit, bool same_mesh);

// `start` (optional) replaces the B trials and the clustering.
absl::StatusOr<SvbrdfResult> RunSvbrdf(const SvbrdfOptions& options, const common::Mesh& mesh,
                                       std::span<const PhotoView> views, const common::Flash& flash,
                                       const PhotoLoader& load, const common::Progress& progress,
                                       const common::CancelToken& cancel,
                                       const SvbrdfStart* start = nullptr);

}  // namespace svbrdf::worker
