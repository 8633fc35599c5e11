// Photometric depth along the normal, for the geometry rounds: how far each vertex should move
// along its geometric normal so that the training photos that see it agree best with the fitted
// model there. A vertex off the surface by d is seen at points up to d tan(theta) apart from
// photo to photo, which smears the material detail its weights are fitted to; at the right
// depth the samples agree. For each candidate offset the vertex's photos are looked up again at
// the moved point and its weights re-fitted (simplex least squares, bases and shading normal
// fixed); the offset with the least residual, refined by a parabola, is the measurement, and a
// smoothness term fills the vertices whose residual does not tell (flat colour, holes).
// Off by default (range_px 0): from one MVS mesh each, flash calibrated, 3 geometry rounds, it
// lowers the held-out photos' RMSE on `demo` (0.003101 -> 0.003004) and albedo_rmse_scaled
// (0.0357 -> 0.0329), lobe_err_rel 0.076 -> 0.059, normal error 1.09 -> 0.96 deg, but held-out
// PSNR against the truth goes 34.33 -> 34.21 dB; on `small` it is worse in everything (held-out
// 32.76 -> 31.90 dB, albedo 0.0342 -> 0.0363). The measured offsets are small (median 0.1-0.14 px
// on `demo`, 0.02-0.08 after smoothing); smoothness 0.3 instead of 1 gave the same.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "common/render/render.h"
#include "worker/svbrdf/fit.h"
#include "worker/svbrdf/observations.h"

namespace svbrdf::worker {

struct OffsetOptions {
  // Candidate offsets span +-range_px pixels of a typical photo in steps of step_px; 0 = off
  // (2 when on).
  double range_px = 0;
  double step_px = 0.25;
  // Weight of the neighbours in the offset field, relative to the median confidence of a
  // measured vertex (the curvature of its residual at the minimum).
  double smoothness = 1.0;
  int smoothing_iterations = 100;
  int min_samples = 4;  // vertices with fewer samples valid at every candidate are not measured
  absl::Status Check() const;  // names the bad field
};

struct OffsetResult {
  std::vector<double> offsets;        // per vertex, metres along the geometric normal
  int measured = 0;                   // vertices whose residual had an interior minimum
  double median_abs_measured_px = 0;  // of the measurements, in pixels of a typical photo
  double median_abs_px = 0;           // of the smoothed field
};

// `lookup`: the observations' border and saturation tests; `geometric`: the mesh's vertex normals
// (the direction of the offsets); `train`: the training samples of `mesh` (their photos index
// `views`) with the radiance already divided by `radiance_scale`; `normals` the vertices' shading
// normals; `metres_per_px` the size of a pixel at the object (TypicalEdgeLength(.., 1)).
absl::StatusOr<OffsetResult> PhotometricOffsets(
    const OffsetOptions& options, const ObservationOptions& lookup, const common::Mesh& mesh,
    const std::vector<Eigen::Vector3d>& geometric, const std::vector<std::vector<int>>& neighbours,
    double metres_per_px, const common::Materials& materials, const Observations& train,
    const std::vector<Eigen::Vector3d>& normals, std::span<const PhotoView> views,
    const common::Flash& flash, double radiance_scale, const PhotoLoader& load,
    const common::Progress& progress, const common::CancelToken& cancel);

// The minimum of the parabola through (-1, a), (0, b), (1, c), in [-0.5, 0.5] when b is the
// least of the three; 0 when the three are not convex.
double ParabolaMinimum(double a, double b, double c);

}  // namespace svbrdf::worker
