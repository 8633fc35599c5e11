#include "common/camera/up_axis.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace svbrdf::common {
namespace {

// Directions of the hemisphere tried for the first guess (~3 degrees apart).
constexpr int kUpCandidates = 2000;

}  // namespace

Eigen::Vector3d PhotosUp(const std::vector<const Image*>& images, const Eigen::Vector3d& centre) {
  std::vector<Eigen::Vector3d> xs, ys;
  Eigen::Vector3d mean_centre = Eigen::Vector3d::Zero(), mean_up = Eigen::Vector3d::Zero();
  for (const Image* image : images) {
    const Eigen::Quaterniond world_from_cam = image->cam_from_world.rotation.conjugate();
    xs.push_back(world_from_cam * Eigen::Vector3d::UnitX());
    ys.push_back(world_from_cam * Eigen::Vector3d::UnitY());
    mean_up -= ys.back();  // image rows run down
    mean_centre += image->CenterInWorld();
  }
  mean_centre /= images.size();
  Eigen::Vector3d best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int k = 0; k < kUpCandidates; ++k) {  // a Fibonacci spiral over the upper hemisphere
    const double z = (k + 0.5) / kUpCandidates;
    const double phi = k * std::numbers::pi * (3 - std::sqrt(5.0));
    const double r = std::sqrt(1 - z * z);
    const Eigen::Vector3d candidate(r * std::cos(phi), r * std::sin(phi), z);
    double cost = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      cost += std::min(std::pow(xs[i].dot(candidate), 2), std::pow(ys[i].dot(candidate), 2));
    }
    if (cost < best_cost) best_cost = cost, best = candidate;
  }
  Eigen::Matrix3d axes = Eigen::Matrix3d::Zero();
  Eigen::Vector3d upright_up = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < xs.size(); ++i) {
    const bool upright = std::abs(xs[i].dot(best)) < std::abs(ys[i].dot(best));
    const Eigen::Vector3d& horizontal = upright ? xs[i] : ys[i];
    axes += horizontal * horizontal.transpose();
    if (upright) upright_up -= ys[i];
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(axes);
  if (solver.eigenvalues()(1) < 0.1 * solver.eigenvalues()(2)) return mean_up.normalized();
  const Eigen::Vector3d up = solver.eigenvectors().col(0);
  const double sign =
      upright_up.squaredNorm() > 0 ? up.dot(upright_up) : up.dot(mean_centre - centre);
  return sign < 0 ? Eigen::Vector3d(-up) : up;
}

}  // namespace svbrdf::common
