// The evaluator: compares a reconstructed native model (the result R) with ground truth (T),
// both in the native model format (docs/FORMATS.md), after a similarity alignment of R's
// cameras onto T's (SfM fixes no scale, position or orientation).
//
// What is measured (every figure is also described in EvalReport below):
//   alignment   Umeyama similarity with scale mapping R's cameras onto T's, cameras matched by
//               image name: first their centres, then five points per camera at the object as
//               each camera sees it (its pose errors largely keep the object at the same pixels);
//               applied to R's mesh, normals, cameras and flash before anything.
//   geometry    symmetric point-to-surface distances between area-uniform samples and the other
//               mesh, and shading-normal angles, relative to T's bounding-box diagonal.
//   materials   albedo sum_b w_b rho_d,b at sample points, raw and after the best per-channel
//               scale (the flash calibration kappa is unknown up to an RGB constant, section 6),
//               where T's cameras saw the surface (seen_fraction; *_all figures everywhere);
//               bases matched one to one and their specular tables compared over theta_h.
//   relighting  PSNR of renders of T and of aligned R from T's cameras: co-located flash on
//               held-out photos, a point light off the camera, and a procedural sky; the first
//               two also display-referred (clipped at white, sRGB).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/formats/native_model.h"

namespace svbrdf::common {

struct EvalOptions {
  // Area-uniform sample points drawn on EACH mesh for the geometric, normal and albedo figures.
  int samples = 20000;
  // Seed of the surface samples and of the renders' random streams (same for T and R).
  uint64_t seed = 1;
  // Views rendered for the flash and novel-light PSNRs: at most this many, evenly spread over the
  // held-out (or all) cameras in name order.
  int max_views = 8;
  // Views rendered for the environment-map PSNR (a subset of the above, evenly spread).
  int env_views = 2;
  // Render settings: S x S samples per pixel, and environment samples per pixel.
  int supersampling = 1;
  int env_samples = 32;
  // Environment renders use images downscaled by this integer factor (intrinsics scaled), since
  // they cost env_samples times more than a point-light render.
  int env_downscale = 2;
  // Procedural sky, texels (equirectangular, +z up).
  int env_width = 64;
  int env_height = 32;
  // Specular tables are compared over theta_h in [0, lobe_theta_max_deg] on this many uniformly
  // spaced angles.
  double lobe_theta_max_deg = 60.0;
  int lobe_grid = 61;
  // Closest-point query: nearest triangle centroids examined first, and the most it may grow to.
  int closest_point_candidates = 16;
  int closest_point_max_candidates = 256;
  // PSNR reported when the MSE is 0 (identical renders), and the cap on any PSNR, dB.
  double psnr_cap_db = 100.0;
  // Display-referred PSNRs expose each view as the simulator (capture.target_white) and a
  // camera's auto exposure do: a white Lambertian facing the camera at its distance from the
  // scene's centre, under the truth's flash, shows this linear value; above 1 is clipped.
  double display_grey = 0.5;
  // Materials and shading normals are scored only where the truth's photos saw the surface: a
  // sample point counts when at least `min_seen_views` truth cameras see it in their frame, in
  // front, unoccluded (Embree), at a cosine above `min_seen_cos` (what no photo saw cannot be
  // recovered). The *_all figures score every sample point.
  int min_seen_views = 3;
  double min_seen_cos = 0.15;
  // Minimum number of images present in both models (by name) for the alignment.
  int min_matched_images = 3;

  // Names the first bad field, e.g. "EvalOptions.samples must be >= 100, got 3".
  absl::Status Check() const;
};

// Where R's held-out photos come from (R/split.json), as names of T's images.
struct Split {
  std::vector<std::string> train;
  std::vector<std::string> test;
};

struct EvalReport {
  // Alignment (always present).
  double aligned_scale = 1;  // s of the similarity T_from_R
  int matched_images = 0;    // images present in both models by name
  // Mean camera-centre distance after alignment / T's bbox diagonal (of T's mesh, or of T's
  // camera centres when T has no mesh).
  double camera_center_err_rel = 0;
  int samples = 0;  // surface samples per mesh (EvalOptions::samples)

  // Geometry (null when either model lacks a mesh). Distances / T's bbox diagonal: mean and 95th
  // percentile over the union of T->R and R->T sample distances.
  std::optional<double> geo_mean_dist_rel;
  std::optional<double> geo_p95_dist_rel;
  // The two directions apart: T->R over the truth samples the photos saw (what was seen is
  // there), and R->T (nothing was added: a floor or a closing surface shows here).
  std::optional<double> geo_p95_truth_to_result_seen;
  std::optional<double> geo_p95_result_to_truth;
  // Angle (degrees) between T's shading normal at samples on T and R's interpolated shading normal
  // at the closest point on R.
  // Over the seen samples (see EvalOptions::min_seen_views); *_all over every sample.
  std::optional<double> normal_err_deg_mean;
  std::optional<double> normal_err_deg_median;
  std::optional<double> normal_err_deg_mean_all;
  // Fraction of T's samples that count as seen.
  std::optional<double> seen_fraction;
  // Closest-point queries that could not be certified exact (see MeshClosestPoint).
  int closest_point_uncertified = 0;

  // Materials (null when either lacks a mesh or materials). RMSE over T's samples and 3 channels
  // of the albedo sum_b w_b rho_d,b, raw and with R scaled per channel by albedo_scale, over the
  // seen samples; *_all over every sample (the scale is fitted on the seen ones).
  std::optional<double> albedo_rmse;
  std::optional<double> albedo_rmse_scaled;
  std::optional<double> albedo_rmse_scaled_all;
  std::optional<Rgb> albedo_scale;  // s_c = sum aR aT / sum aR^2
  int bases_truth = 0;
  std::optional<int> bases_result;
  // Mean over matched basis pairs of ||s T_R - T_T|| / ||T_T|| over theta_h in the compared range.
  std::optional<double> lobe_err_rel;
  std::vector<double> lobe_err_per_basis;  // lobe error of each matched pair
  // Mean over matched pairs of the share of the light T's lobe reflects under a light along the
  // normal that R's puts elsewhere: integral |s T_R - T_T| cos sin dtheta_h / integral T_T cos sin
  // over the compared range (summed over channels). What decides how a sharp lobe looks: a peak
  // a little too narrow or too high costs little, a missing or misplaced highlight much.
  std::optional<double> lobe_err_energy;
  std::vector<double> lobe_err_energy_per_basis;
  // basis_match[b] = R's basis matched to T's basis b, or -1 (when R has fewer bases).
  std::vector<int> basis_match;

  // Relighting (null when either lacks a mesh or materials, or no view could be rendered).
  // T and the aligned R are rendered from T's cameras (R's split.json test photos, else all of
  // T's, at most max_views evenly spread) with the same seed. PSNR = 10 log10(peak^2 / MSE) on
  // linear RGB over the pixels whose truth coverage is 1, pooled over views, peak = 99th
  // percentile of the truth values there; MSE 0 gives psnr_cap_db (100 dB), as does anything
  // above it.
  // Flashes: each model's own flash.json (R without one uses T's). R's flash lives in R's units:
  // after the similarity its offset from the lens scales by s and its intensity by s^2, so that
  // the inverse-square law gives R the irradiance it was fitted with.
  std::optional<double> heldout_psnr_db;
  std::vector<std::string> heldout_views;  // names of T's images rendered
  std::string heldout_source;              // "split.json test" or "all truth cameras"
  std::optional<double> novel_light_psnr_db;
  std::string novel_light;  // where the light was
  // Environment map: R's reflectance is relative to its flash (I_R f_R = I_T f_T on the photos),
  // so R's render is multiplied per channel by I_R / I_T (aligned intensities) before comparing.
  std::optional<double> env_psnr_db;
  std::vector<std::string> env_views;
  // The flash and novel-light PSNRs on what a person sees: both renders divided by the view's
  // display white (EvalOptions::display_grey), clipped at 1, sRGB-encoded; peak 1. One misplaced
  // sharp highlight that the linear figure is decided by counts here only as far as it shows.
  std::optional<double> heldout_psnr_display_db;
  std::optional<double> novel_light_psnr_display_db;
  std::string environment;  // what the sky was

  // Things a reader should know (missing parts, fallbacks).
  std::vector<std::string> warnings;
};

// Compares `result` with `truth`. Needs both models' cameras (sparse/) and >= min_matched_images
// images with the same names; every other part is optional and its figures are null when either
// model lacks it. `split` lists R's held-out photos (nullptr: render all of T's cameras, capped).
// Errors are InvalidArgument/FailedPrecondition messages saying what is missing and what to do.
absl::StatusOr<EvalReport> Evaluate(const NativeModel& truth, const NativeModel& result,
                                    const Split* split, const EvalOptions& options);

// Reads both directories (and R/split.json if present) and calls Evaluate. Errors name the
// directory or the file that is missing or malformed.
absl::StatusOr<EvalReport> EvaluateDirectories(const std::string& truth_dir,
                                               const std::string& result_dir,
                                               const EvalOptions& options);

// {"train": [...], "test": [...]} (lists of image names; either may be absent).
absl::StatusOr<Split> ReadSplitJson(const std::string& path);

// The report as a JSON object (keys as the EvalReport fields; null where a figure is absent),
// pretty-printed, and as a table for people.
std::string ReportToJson(const EvalReport& report);
std::string ReportToTable(const EvalReport& report);

}  // namespace svbrdf::common
