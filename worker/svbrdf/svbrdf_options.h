// Options of the svbrdf stage: one geometry's fit (svbrdf_stage.h) and the outer loop around it
// (method.h). Each field says what it is, its unit and range; why each default is what it is,
// with the figures measured for it, is in docs/ACCURACY.md ("Why the svbrdf defaults").
#pragma once

#include "absl/status/status.h"
#include "common/brdf/brdf.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/normals.h"
#include "worker/svbrdf/observations.h"
#include "worker/svbrdf/offsets.h"

namespace svbrdf::worker {

struct SvbrdfOptions {
  // Number of bases B, 0..8; 0 chooses it: trials of B = 1, 2, ... stop at the first B whose
  // next basis lowers the held-out RMSE by less than `bases_min_gain` (relative, [0, 1)), or at
  // max_bases. Each trial runs until an alternation lowers its held-out RMSE by less than
  // `trial_converged_gain` (at most iterations_per_trial alternations), so that B is compared
  // between converged fits; the chosen trial goes on as the final fit.
  int num_bases = 0;
  int max_bases = 5;
  double bases_min_gain = 0.15;
  int iterations_per_trial = 10;
  double trial_converged_gain = 0.02;
  // Each trial of B >= 2 also starts from the best B - 1 fit with one basis split by its lobe
  // (split.h), and keeps whichever start ends with the lower held-out RMSE: k-means of diffuse
  // estimates alone cannot part materials of one albedo. Off by default until a whole `demo` run
  // shows it costs nothing there (figures: docs/ACCURACY.md, "Parting materials of one albedo").
  bool split_bases = false;
  // The final fit ends when the held-out RMSE rises, falls by less than `converged_gain`
  // (relative, [0, 1)) in one alternation, or after max_iterations alternations in all.
  int max_iterations = 40;
  double converged_gain = 0.001;
  // Fraction of photos held out, in (0, 0.5): spread over the capture, never fitted.
  double test_fraction = 0.1;
  // The fit fails when fewer than this fraction ([0, 1)) of the mesh's vertices have at least
  // weight_fit.min_samples training samples: the mesh then faces away from the cameras, or lies
  // mostly outside the photos, and a fit of the rest would pass for a result.
  double min_observed_fraction = 0.25;
  bool refine_normals = true;
  // Fit a uniform room light (RGB, observations.h) with the bases: the photos of a lit room carry
  // it on top of the flash's light, and without a term for it the albedos take it up. It is not
  // part of the exported materials; the held-out renders add it.
  bool fit_ambient = true;
  // Flash calibration: a phone's flash sits 1-2 cm beside the lens, and SfM's free scale leaves
  // that offset unknown in model units. Once B is chosen the offset across the image plane
  // (camera x, y; z is kept) is searched by the training RMSE after one alternation, first in
  // steps of flash_search_step (a fraction of the typical camera distance, (0, 0.2]), then a
  // third of that; each geometry round refines it with the smaller step. Off: the flash stays
  // where given (at the lens without --flash).
  bool calibrate_flash = true;
  // Samples brighter than this (L', after the radiance scale that puts a typical diffuse
  // estimate near 0.4) weigh less in every fit, 1 / (1 + (L' / level)^2): a sharp highlight's
  // residual is large wherever it lands a pixel off, and would decide the least squares. 0 = off.
  double highlight_level = 0;
  double flash_search_step = 0.03;
  // Vertex sampling: vertices carry the material, so their spacing is its resolution. The mesh is
  // remeshed so that an edge spans about `vertex_footprint_px` (> 0) pixels of a typical photo,
  // capped at `max_vertices` (0 keeps the mesh as given); skipped when the mesh is within 20% of
  // that spacing already. `remesh_subdivisions` (0..4) levels of 1-to-4 subdivision make it
  // semi-regular (common::RemeshOptions::subdivision_levels; 0 is isotropic remeshing alone).
  double vertex_footprint_px = 1.5;
  int max_vertices = 200000;
  int remesh_subdivisions = 2;
  // Geometry rounds, 0..10 (method.h): screened Poisson from the fitted vertices and their
  // shading normals, then a new fit on the new mesh, while the held-out photos come closer.
  // `refine_point_weight` ([0, 1000]) is Poisson's point weight there: lower than the mvs
  // stage's 1, because the fitted shading normals are better than the points where few photos
  // see the surface.
  int geometry_rounds = 5;
  double refine_point_weight = 0.05;
  // Polish (>= 0, 0 = off): each geometry's fit goes on once more on its own mesh with the
  // shading normals pulled this firmly toward the geometric ones
  // (NormalFitOptions::geometric_weight), and is judged and written so when that renders the
  // held-out photos closer. The rounds carry the unpolished fit: loose normals move the surface.
  double polish_normal_geometric_weight = 1.0;
  // Blur of the photos, sigma in pixels ([0, 5], 0 = off): pixel area, bilinear lookup and JPEG's
  // 4:2:0 chroma. The fitted weights get one deconvolution step for it (DeblurWeights),
  // alpha = 2 sigma^2 / d^2 for vertices d pixels apart; with deblur_per_vertex the strength
  // follows the depth and obliquity of each vertex's own samples (DeblurStrengths).
  double photo_blur_px = 1.0;
  bool deblur_per_vertex = true;
  // Fit the bases through that blur (Footprint in fit.h) with the deblurred weights. Off: it
  // helps only when the weights are already close to the truth.
  bool basis_footprint = false;
  // The fitted lobes end at lobe_theta_max_deg ((5, 90]; the last bin pinned to 0): under a
  // co-located flash a diffuse term and a broad lobe explain the same photos, and a lobe that
  // must reach 0 lets the samples beyond it fix the albedo (BasisFitOptions::lobe_ridge).
  // lobe_model.theta_max_rad is ignored: Lobe() sets it from the degrees.
  common::LobeModel lobe_model;
  double lobe_theta_max_deg = 60.0;
  common::LobeModel Lobe() const;
  ObservationOptions observations;
  // Photometric depth for the next geometry round (offsets.h): the points given to Poisson are
  // the vertices moved along their normals to where their photos agree best.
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
    f("split_bases", split_bases,
      "also start each B trial from the B - 1 fit with one basis split by its lobe");
    f("iterations_per_trial", iterations_per_trial, "most alternations when trying each B");
    f("trial_converged_gain", trial_converged_gain,
      "a B trial ends when an alternation lowers its held-out RMSE by less than this");
    f("max_iterations", max_iterations,
      "alternations of the final fit, its trial's included (stops when test RMSE rises)");
    f("converged_gain", converged_gain,
      "the final fit also stops when an alternation lowers the held-out RMSE by less than this");
    f("test_fraction", test_fraction, "fraction of photos held out, never fitted");
    f("min_observed_fraction", min_observed_fraction,
      "the fit fails when fewer of the mesh's vertices than this have enough training samples");
    f("refine_normals", refine_normals, "fit per-vertex shading normals");
    f("calibrate_flash", calibrate_flash,
      "search the flash's offset from the lens (camera x, y) by the training RMSE");
    f("highlight_level", highlight_level,
      "samples brighter than this (L', a typical diffuse near 0.4) weigh less in the fits, "
      "1 / (1 + (L' / level)^2); 0 = every sample alike");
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
    f("continue_clipped_peaks", basis_fit.continue_clipped_peaks,
      "where every photo clips a lobe's peak, continue the lobe's flanks into it (a GGX or "
      "Beckmann fit) instead of a flat top at the clip");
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
    f("saturation", observations.saturation, "linear value at which a channel is clipped");
    f("footprint_sigma_px", observations.footprint_sigma_px,
      "sigma (pixels) of what one sample integrates (pixel area + bilinear lookup: 0.5); the "
      "model is averaged over the normals it spans; 0 = point samples");
    f("censor_saturated", observations.censor_saturated,
      "fit clipped channels as lower bounds (the peaks of shiny lobes) instead of dropping them");
    f("normal_geometric_weight", normal_fit.geometric_weight,
      "pull of shading normals toward the geometric normal");
    f("normal_smoothness_weight", normal_fit.smoothness_weight,
      "pull of shading normals toward their neighbours");
    f("min_samples", weight_fit.min_samples, "vertices with fewer samples are coverage holes");
    f("weight_smoothness", weight_fit.smoothness,
      "pull of each vertex's weights toward its neighbours', relative to its own samples");
    f("weight_smoothing_sweeps", weight_fit.smoothing_sweeps,
      "sweeps of the weights' pull toward the neighbours (rings it carries)");
  }
};

}  // namespace svbrdf::worker
