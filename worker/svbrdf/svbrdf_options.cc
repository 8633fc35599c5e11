#include "worker/svbrdf/svbrdf_options.h"

#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/mesh/mesh.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {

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
  if (!(min_observed_fraction >= 0 && min_observed_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_observed_fraction must be in [0, 1), got ", min_observed_fraction));
  }
  if (!(flash_search_step > 0 && flash_search_step <= 0.2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("flash_search_step must be in (0, 0.2], got ", flash_search_step));
  }
  if (!(highlight_level >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("highlight_level must be >= 0 (0 = off), got ", highlight_level));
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

}  // namespace svbrdf::worker
