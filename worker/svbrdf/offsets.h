// Photometric depth along the normal, for the geometry rounds: how far each vertex should move
// along its geometric normal so that the training photos that see it agree best with the fitted
// model there. A vertex off the surface by d is seen at points up to d tan(theta) apart from
// photo to photo, which smears the material detail its weights are fitted to; at the right
// depth the samples agree. For each candidate offset the vertex's photos are looked up again at
// the moved point and its weights re-fitted (simplex least squares, bases and shading normal
// fixed). A vertex is measured with its neighbours (a patch of patch_rings), and moved only where
// the patch's residual drops significantly below its value at offset 0: noise always finds a
// minimum somewhere, and without that test every vertex moves a little. Moved patches are those
// MVS left inside or outside the surface; a smoothness term joins them to the rest. Measured
// effects are in docs/ACCURACY.md.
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
  // Candidate offsets span +-range_px pixels of a typical photo in steps of step_px; 0 = off.
  double range_px = 2;
  double step_px = 0.25;
  // Weight of the neighbours in the offset field, relative to the median confidence of a
  // measured vertex (the curvature of its residual at the minimum).
  double smoothness = 1.0;
  int smoothing_iterations = 100;
  // A vertex is measured with its neighbours up to patch_rings edges away, and moved only where
  // that patch's residual drops by more than `significance` times its noise variance.
  int patch_rings = 2;
  double significance = 10;
  int min_samples = 4;  // vertices with fewer samples valid at every candidate are not measured
  absl::Status Check() const;  // names the bad field
};

struct OffsetResult {
  std::vector<double> offsets;  // per vertex, metres along the geometric normal
  int measured = 0;             // vertices whose patch's residual had an interior minimum
  int significant = 0;          // of those, the ones whose patch's photos say it is off
  // Of the significant measurements, in pixels of a typical photo (+ = outward).
  double median_measured_px = 0;
  double median_abs_measured_px = 0;
  double median_abs_px = 0;  // of the smoothed field
};

// The fit the offsets are measured against; all of it outlives the call.
struct OffsetInputs {
  const common::Mesh& mesh;
  const std::vector<Eigen::Vector3d>& geometric;  // the mesh's vertex normals: the offsets' axis
  const std::vector<std::vector<int>>& neighbours;
  double metres_per_px;  // the size of a pixel at the object (TypicalEdgeLength(.., 1))
  const common::Materials& materials;
  // The training samples of `mesh` (their photos index `views`), the radiance already divided
  // by `radiance_scale`.
  const Observations& train;
  const std::vector<Eigen::Vector3d>& normals;  // shading normals
  std::span<const PhotoView> views;
  const common::Flash& flash;
  double radiance_scale;
  const PhotoLoader& load;
  Eigen::Vector3f ambient = Eigen::Vector3f::Zero();  // the fit's room light
};

// `lookup`: the observations' border and saturation tests.
absl::StatusOr<OffsetResult> PhotometricOffsets(const OffsetOptions& options,
                                                const ObservationOptions& lookup,
                                                const OffsetInputs& inputs,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel);

// The minimum of the parabola through (-1, a), (0, b), (1, c), in [-0.5, 0.5] when b is the
// least of the three; 0 when the three are not convex.
double ParabolaMinimum(double a, double b, double c);

}  // namespace svbrdf::worker
