#include "server/coverage/coverage_summary.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/camera/up_axis.h"
#include "common/stats/stats.h"

namespace svbrdf::server {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
// Fewer registered photos than this say nothing about directions.
constexpr int kMinRegistered = 3;
// Sparse points taken for normals at most (every k-th beyond): the brute-force neighbour search
// is quadratic, 4000 points take ~0.1 s.
constexpr size_t kMaxNormalPoints = 4000;

struct Shot {
  std::string name;
  Eigen::Vector3d centre;
  double azimuth_deg = 0, elevation_deg = 0;
};

// The point nearest (least squares) to every camera's optical axis: what a walk-around looks at.
// Falls back to the mean of the sparse points when the axes are near parallel.
Eigen::Vector3d LookedAtPoint(const std::vector<const common::Image*>& images,
                              const common::SparseModel& model) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const common::Image* image : images) {
    const Eigen::Vector3d d = image->ViewDirectionInWorld().normalized();
    const Eigen::Matrix3d across = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += across;
    b += across * image->CenterInWorld();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(a);
  if (solver.eigenvalues()(0) > 1e-3 * solver.eigenvalues()(2)) return a.ldlt().solve(b);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const common::Point3D& p : model.points3d) mean += p.xyz;
  return model.points3d.empty() ? mean : Eigen::Vector3d(mean / model.points3d.size());
}

std::string SideOf(double middle_deg) {
  if (middle_deg >= 135 && middle_deg < 225) return "the back";
  if (middle_deg >= 45 && middle_deg < 135) return "the right side";
  if (middle_deg >= 225 && middle_deg < 315) return "the left side";
  return "the front";
}

std::vector<AzimuthGap> FindGaps(std::vector<Shot> shots, double max_gap_deg) {
  std::sort(shots.begin(), shots.end(),
            [](const Shot& a, const Shot& b) { return a.azimuth_deg < b.azimuth_deg; });
  std::vector<AzimuthGap> gaps;
  for (size_t i = 0; i < shots.size(); ++i) {
    const Shot& from = shots[i];
    const Shot& to = shots[(i + 1) % shots.size()];
    double width = to.azimuth_deg - from.azimuth_deg;
    if (i + 1 == shots.size()) width += 360;
    if (width <= max_gap_deg) continue;
    AzimuthGap gap;
    gap.from_deg = from.azimuth_deg;
    gap.to_deg = from.azimuth_deg + width;
    gap.after = from.name;
    gap.before = to.name;
    gap.side = SideOf(std::fmod(from.azimuth_deg + width / 2, 360.0));
    gaps.push_back(gap);
  }
  std::sort(gaps.begin(), gaps.end(), [](const AzimuthGap& a, const AzimuthGap& b) {
    return a.to_deg - a.from_deg > b.to_deg - b.from_deg;
  });
  return gaps;
}

// theta_h of every observation of a sparse point whose neighbours lie on a plane: the angle
// between that plane's normal (turned towards the cameras that see the point) and the direction
// to the observing camera, where the flash is. `smallest` receives each such point's smallest.
std::vector<double> ObservedHalfAngles(const common::SparseModel& model,
                                       const std::map<int, Eigen::Vector3d>& centres,
                                       int neighbours, std::vector<double>* smallest) {
  std::vector<const common::Point3D*> points;
  const size_t stride = model.points3d.size() / kMaxNormalPoints + 1;
  for (size_t i = 0; i < model.points3d.size(); i += stride) points.push_back(&model.points3d[i]);
  std::vector<double> angles;
  if (points.size() <= static_cast<size_t>(neighbours)) return angles;
  std::vector<std::pair<double, size_t>> by_distance(points.size());
  for (const common::Point3D* p : points) {
    for (size_t j = 0; j < points.size(); ++j) {
      by_distance[j] = {(points[j]->xyz - p->xyz).squaredNorm(), j};
    }
    std::nth_element(by_distance.begin(), by_distance.begin() + neighbours, by_distance.end());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int k = 0; k <= neighbours; ++k) mean += points[by_distance[k].second]->xyz;
    mean /= neighbours + 1;
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (int k = 0; k <= neighbours; ++k) {
      const Eigen::Vector3d d = points[by_distance[k].second]->xyz - mean;
      covariance += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
    // No plane (a corner, noise, a thin edge): its normal means nothing.
    if (solver.eigenvalues()(0) > 0.3 * solver.eigenvalues()(1)) continue;
    Eigen::Vector3d normal = solver.eigenvectors().col(0);
    Eigen::Vector3d towards = Eigen::Vector3d::Zero();
    for (const auto& [image_id, unused] : p->track) {
      if (auto it = centres.find(image_id); it != centres.end()) {
        towards += (it->second - p->xyz).normalized();
      }
    }
    if (normal.dot(towards) < 0) normal = -normal;
    double least = 180;
    for (const auto& [image_id, unused] : p->track) {
      if (auto it = centres.find(image_id); it != centres.end()) {
        const double c = std::clamp(normal.dot((it->second - p->xyz).normalized()), -1.0, 1.0);
        angles.push_back(std::acos(c) * kRadToDeg);
        least = std::min(least, angles.back());
      }
    }
    smallest->push_back(least);
  }
  return angles;
}

void AddAdvice(const CoverageOptions& options, CaptureCoverage* c) {
  if (!c->unregistered.empty()) {
    c->advice.push_back(absl::StrFormat(
        "%d of %d photos do not register with the others yet (%s): take shots in between them "
        "and their neighbours, each overlapping the last by about 70%%",
        c->unregistered.size(), c->photos, absl::StrJoin(c->unregistered, ", ")));
  }
  for (const AzimuthGap& gap : c->gaps) {
    c->advice.push_back(absl::StrFormat(
        "no photo from %s of the object (%.0f to %.0f degrees to the right of your first shot, "
        "between %s and %s): walk around %s and take a shot every 10-15 degrees",
        gap.side, gap.from_deg, std::fmod(gap.to_deg, 360.0), gap.after, gap.before, gap.side));
  }
  if (c->elevation_max_deg < options.above_deg) {
    c->advice.push_back(absl::StrFormat(
        "no shot from above (the highest is %.0f degrees up): take more shots from above, a ring "
        "looking down at the object from about 45 degrees",
        c->elevation_max_deg));
  }
  if (c->theta_h_observations > 0 && c->highlight_fraction < options.min_highlight_fraction) {
    c->advice.push_back(absl::StrFormat(
        "few highlights (%.0f%% of the surface is seen within %.0f degrees of square): take "
        "shots facing the object's surfaces straight on, so that the flash reflects into the "
        "lens",
        100 * c->highlight_fraction, options.highlight_deg));
  }
}

}  // namespace

CaptureCoverage SummarizeCoverage(const common::SparseModel& model,
                                  const std::vector<std::string>& photo_names,
                                  const CoverageOptions& options) {
  CaptureCoverage coverage;
  coverage.photos = static_cast<int>(photo_names.size());
  std::vector<const common::Image*> images;  // upload order
  for (const std::string& name : photo_names) {
    if (const common::Image* image = model.FindImageByName(name)) {
      images.push_back(image);
    } else {
      coverage.unregistered.push_back(name);
    }
  }
  coverage.registered = static_cast<int>(images.size());
  if (coverage.registered < kMinRegistered) {
    coverage.note = absl::StrFormat(
        "%d of %d photos register together so far; directions need at least %d: keep shooting "
        "around the object, each shot overlapping the last by about 70%%",
        coverage.registered, coverage.photos, kMinRegistered);
    return coverage;
  }
  const Eigen::Vector3d centre = LookedAtPoint(images, model);
  const Eigen::Vector3d up = common::PhotosUp(images, centre);
  auto horizontal = [&](const Eigen::Vector3d& v) { return Eigen::Vector3d(v - v.dot(up) * up); };
  const Eigen::Vector3d first = horizontal(images[0]->CenterInWorld() - centre).normalized();
  const Eigen::Vector3d right = (-first).cross(up);
  std::vector<Shot> shots;
  std::map<int, Eigen::Vector3d> centres;
  coverage.elevation_min_deg = 90;
  coverage.elevation_max_deg = -90;
  for (const common::Image* image : images) {
    const Eigen::Vector3d v = image->CenterInWorld() - centre;
    const Eigen::Vector3d h = horizontal(v);
    double azimuth = std::atan2(h.dot(right), h.dot(first)) * kRadToDeg;
    if (azimuth < 0) azimuth += 360;
    const double elevation = std::asin(std::clamp(v.normalized().dot(up), -1.0, 1.0)) * kRadToDeg;
    shots.push_back({image->name, image->CenterInWorld(), azimuth, elevation});
    centres[image->image_id] = image->CenterInWorld();
    coverage.elevation_min_deg = std::min(coverage.elevation_min_deg, elevation);
    coverage.elevation_max_deg = std::max(coverage.elevation_max_deg, elevation);
  }
  coverage.gaps = FindGaps(shots, options.max_gap_deg);
  std::vector<double> smallest;
  std::vector<double> angles =
      ObservedHalfAngles(model, centres, options.normal_neighbours, &smallest);
  if (!angles.empty()) {
    coverage.theta_h_observations = static_cast<int>(angles.size());
    coverage.highlight_fraction =
        static_cast<double>(std::count_if(smallest.begin(), smallest.end(),
                                          [&](double a) { return a < options.highlight_deg; })) /
        smallest.size();
    coverage.theta_h_p5_deg = common::Quantile(&angles, 0.05);
    coverage.theta_h_median_deg = common::Quantile(&angles, 0.5);
    coverage.theta_h_p95_deg = common::Quantile(&angles, 0.95);
  }
  AddAdvice(options, &coverage);
  return coverage;
}

std::string CaptureCoverage::ToJson() const {
  nlohmann::json gap_list = nlohmann::json::array();
  for (const AzimuthGap& g : gaps) {
    gap_list.push_back({{"from_deg", g.from_deg},
                        {"to_deg", g.to_deg},
                        {"after", g.after},
                        {"before", g.before},
                        {"side", g.side}});
  }
  return nlohmann::json{{"photos", photos},
                        {"registered", registered},
                        {"unregistered", unregistered},
                        {"gaps", gap_list},
                        {"elevation_min_deg", elevation_min_deg},
                        {"elevation_max_deg", elevation_max_deg},
                        {"theta_h_observations", theta_h_observations},
                        {"theta_h_p5_deg", theta_h_p5_deg},
                        {"theta_h_median_deg", theta_h_median_deg},
                        {"theta_h_p95_deg", theta_h_p95_deg},
                        {"highlight_fraction", highlight_fraction},
                        {"advice", advice},
                        {"note", note}}
      .dump();
}

CaptureCoverage CaptureCoverage::FromJson(const std::string& json) try {
  CaptureCoverage c;
  const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_object()) return c;
  auto strings = [&](const char* key) {
    std::vector<std::string> out;
    if (j.contains(key) && j[key].is_array()) {
      for (const auto& s : j[key]) {
        if (s.is_string()) out.push_back(s.get<std::string>());
      }
    }
    return out;
  };
  c.photos = j.value("photos", 0);
  c.registered = j.value("registered", 0);
  c.unregistered = strings("unregistered");
  if (j.contains("gaps") && j["gaps"].is_array()) {
    for (const auto& g : j["gaps"]) {
      if (!g.is_object()) continue;
      c.gaps.push_back({g.value("from_deg", 0.0), g.value("to_deg", 0.0),
                        g.value("after", std::string()), g.value("before", std::string()),
                        g.value("side", std::string())});
    }
  }
  c.elevation_min_deg = j.value("elevation_min_deg", 0.0);
  c.elevation_max_deg = j.value("elevation_max_deg", 0.0);
  c.theta_h_observations = j.value("theta_h_observations", 0);
  c.theta_h_p5_deg = j.value("theta_h_p5_deg", 0.0);
  c.theta_h_median_deg = j.value("theta_h_median_deg", 0.0);
  c.theta_h_p95_deg = j.value("theta_h_p95_deg", 0.0);
  c.highlight_fraction = j.value("highlight_fraction", 0.0);
  c.advice = strings("advice");
  c.note = j.value("note", std::string());
  return c;
} catch (const nlohmann::json::exception&) {
  return {};  // a field of the wrong type: not a payload this code wrote
}

}  // namespace svbrdf::server
