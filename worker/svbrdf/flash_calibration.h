// The flash's offset from the lens (SvbrdfOptions::calibrate_flash). A phone's flash sits 1-2 cm
// beside the lens, and SfM's free scale leaves that offset unknown in model units even when it
// is known in metres; it is found from the photos themselves, by the training RMSE.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "common/render/render.h"
#include "worker/svbrdf/alternation.h"
#include "worker/svbrdf/observations.h"

namespace svbrdf::worker {

// Where the search starts and how it steps.
struct FlashSearch {
  std::span<const PhotoView> views;  // the training samples' photos
  common::Flash flash;        // the starting flash (the training samples were taken under it)
  std::vector<double> steps;  // one pass of the six-point quadratic per step (model units)
};

struct FlashCalibration {
  common::Flash flash;  // the best offset evaluated, across the image plane (camera x, y)
  double rmse_before = 0, rmse_after = 0;  // training RMSE at the start and at the end
};

// The offset minimising the training RMSE after one alternation from `from`: in each pass the
// RMSE at the centre and five points around it (WithFlash moves the samples' flash) gives a 2D
// quadratic whose minimum is the next centre. problem.test is not used.
absl::StatusOr<FlashCalibration> CalibrateFlash(const FitProblem& problem, const FitState& from,
                                                int num_bases, const FlashSearch& search,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel);

// The minimum of the quadratic through f at (0, 0), (+-1, 0), (0, +-1) and (1, 1), at most 2 from
// the origin per axis; where that quadratic is not convex, each axis' parabola on its own.
Eigen::Vector2d QuadraticMinimum(double f00, double fp0, double fm0, double f0p, double f0m,
                                 double fpp);

}  // namespace svbrdf::worker
