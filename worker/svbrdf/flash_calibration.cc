#include "worker/svbrdf/flash_calibration.h"

#include <Eigen/Dense>

#include "absl/strings/str_format.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {

Eigen::Vector2d QuadraticMinimum(double f00, double fp0, double fm0, double f0p, double f0m,
                                 double fpp) {
  const double bx = 0.5 * (fp0 - fm0), by = 0.5 * (f0p - f0m);
  const double dxx = fp0 + fm0 - 2 * f00, dyy = f0p + f0m - 2 * f00;  // second derivatives
  const double dxy = fpp - f00 - bx - by - 0.5 * dxx - 0.5 * dyy;
  Eigen::Vector2d x;
  if (dxx > 0 && dyy > 0 && dxx * dyy > dxy * dxy) {
    x = Eigen::Matrix2d{{dxx, dxy}, {dxy, dyy}}.inverse() * Eigen::Vector2d(-bx, -by);
  } else {
    // Not convex along an axis: step toward its lower side.
    x.x() = dxx > 0 ? -bx / dxx : (fp0 < fm0 ? 1 : -1);
    x.y() = dyy > 0 ? -by / dyy : (f0p < f0m ? 1 : -1);
  }
  return x.cwiseMax(-2).cwiseMin(2);
}

absl::StatusOr<FlashCalibration> CalibrateFlash(const FitProblem& problem, const FitState& from,
                                                int num_bases, const FlashSearch& search,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel) {
  Observations none;  // Continue's held-out set: unused here
  none.Index(problem.train->NumVertices());
  // The room light stays as `from` has it: fitted per offset it takes up part of what a
  // misplaced flash leaves (g = r^2 moves with the flash), and flattens the search.
  SvbrdfOptions held_light = *problem.options;
  held_light.fit_ambient = false;
  int evaluations = 0;
  const int total = 6 * static_cast<int>(search.steps.size()) + 1;
  const auto flash_at = [&](const Eigen::Vector2d& offset) {
    common::Flash moved = search.flash;
    moved.position_in_cam.head<2>() += offset;
    return moved;
  };
  const auto rmse_at = [&](const Eigen::Vector2d& offset) -> absl::StatusOr<double> {
    const Observations moved =
        WithFlash(*problem.train, *problem.mesh, search.views, search.flash, flash_at(offset));
    FitProblem at_offset = problem;
    at_offset.options = &held_light;
    at_offset.train = &moved;
    at_offset.test = &none;
    FitRun trial;
    trial.num_bases = num_bases;
    trial.current = from;
    SVBRDF_RETURN_IF_ERROR(Continue(at_offset, {1, 0}, common::Progress(), cancel, &trial));
    const double rmse = trial.history.back().train_rmse;
    ++evaluations;
    progress.Report(
        common::Stage::kSvbrdf, static_cast<double>(evaluations) / total,
        absl::StrFormat("flash calibration [%d/%d] offset (%.4g, %.4g): train RMSE %.6f",
                        evaluations, total, offset.x(), offset.y(), rmse));
    return rmse;
  };
  // The best offset evaluated is the answer (the quadratics' minima are evaluated too).
  FlashCalibration result;
  Eigen::Vector2d best = Eigen::Vector2d::Zero();
  double best_rmse = 1e300;
  const auto evaluate = [&](const Eigen::Vector2d& offset) -> absl::StatusOr<double> {
    SVBRDF_ASSIGN_OR_RETURN(const double rmse, rmse_at(offset));
    if (evaluations == 1) result.rmse_before = rmse;
    if (rmse < best_rmse) {
      best_rmse = rmse;
      best = offset;
    }
    return rmse;
  };
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const double h : search.steps) {
    SVBRDF_ASSIGN_OR_RETURN(const double f00, evaluate(centre));
    const Eigen::Vector2d around[5] = {{h, 0}, {-h, 0}, {0, h}, {0, -h}, {h, h}};
    double f[5];
    for (int i = 0; i < 5; ++i) {
      SVBRDF_ASSIGN_OR_RETURN(f[i], evaluate(centre + around[i]));
    }
    centre += h * QuadraticMinimum(f00, f[0], f[1], f[2], f[3], f[4]);
  }
  SVBRDF_RETURN_IF_ERROR(evaluate(centre).status());
  result.rmse_after = best_rmse;
  result.flash = flash_at(best);
  return result;
}

}  // namespace svbrdf::worker
