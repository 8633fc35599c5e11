#include "worker/region/object_region.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <random>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {

bool ObjectRegion::InBox(const Eigen::Vector3d& x) const {
  const Eigen::Vector3d local = axes * (x - center);
  return (local.cwiseAbs() - half_extent).maxCoeff() <= 0;
}

bool ObjectRegion::OnSupport(const Eigen::Vector3d& x) const {
  return std::any_of(support.begin(), support.end(),
                     [&](const Plane& plane) { return plane.Height(x) <= plane_margin; });
}

bool ObjectRegion::Contains(const Eigen::Vector3d& x) const { return InBox(x) && !OnSupport(x); }

bool ObjectRegion::RayMayHit(const Eigen::Vector3d& origin,
                             const Eigen::Vector3d& direction) const {
  // Slab test in the box's frame.
  const Eigen::Vector3d o = axes * (origin - center), d = axes * direction;
  double t_near = 0, t_far = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d(i)) < 1e-300) {
      if (std::abs(o(i)) > half_extent(i)) return false;
      continue;
    }
    double t0 = (-half_extent(i) - o(i)) / d(i), t1 = (half_extent(i) - o(i)) / d(i);
    if (t0 > t1) std::swap(t0, t1);
    t_near = std::max(t_near, t0);
    t_far = std::min(t_far, t1);
    if (t_near > t_far) return false;
  }
  return true;
}

absl::Status RegionOptions::Check(const std::string& section) const {
  auto bad = [&](const std::string& field, const std::string& need, auto value) {
    return absl::InvalidArgumentError(
        absl::StrCat(section, ".", field, " must be ", need, ", got ", value));
  };
  if (!(min_frustum_share > 0 && min_frustum_share <= 1))
    return bad("min_frustum_share", "in (0, 1]", min_frustum_share);
  if (max_planes < 0) return bad("max_planes", ">= 0", max_planes);
  if (!(plane_tolerance > 0 && plane_tolerance < 1))
    return bad("plane_tolerance", "in (0, 1)", plane_tolerance);
  if (!(min_plane_share > 0 && min_plane_share <= 1))
    return bad("min_plane_share", "in (0, 1]", min_plane_share);
  if (!(box_padding >= 0 && box_padding <= 10))
    return bad("box_padding", "in [0, 10]", box_padding);
  if (!(box_margin >= 0 && box_margin <= 10)) return bad("box_margin", "in [0, 10]", box_margin);
  if (!(cluster_voxel > 0)) return bad("cluster_voxel", "> 0", cluster_voxel);
  if (!(min_cluster_share >= 0 && min_cluster_share < 1))
    return bad("min_cluster_share", "in [0, 1)", min_cluster_share);
  if (min_points < 4) return bad("min_points", ">= 4", min_points);
  return absl::OkStatus();
}

Eigen::Vector3d AimPoint(const std::vector<const common::Image*>& images) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const common::Image* image : images) {
    const Eigen::Vector3d d = image->ViewDirectionInWorld().normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * image->CenterInWorld();
  }
  return A.ldlt().solve(b);
}

std::string DescribeRegion(const ObjectRegion& region) {
  const Eigen::Vector3d size = 2 * region.half_extent;
  return absl::StrFormat(
      "object region (%s): box centre (%.4g, %.4g, %.4g), size %.4g x %.4g x %.4g; %d SfM points "
      "inside, %d on %d support plane(s), %d left out",
      region.source, region.center.x(), region.center.y(), region.center.z(), size.x(), size.y(),
      size.z(), region.object_points, region.support_points, region.support.size(),
      region.other_points);
}

absl::StatusOr<ObjectRegion> ParseRegionBox(const std::string& text) {
  const std::vector<std::string> parts = absl::StrSplit(text, ',');
  std::vector<double> v;
  for (const std::string& part : parts) {
    double x = 0;
    if (!absl::SimpleAtod(part, &x) || !std::isfinite(x)) break;
    v.push_back(x);
  }
  if (v.size() != 6 || parts.size() != 6 || !(v[0] < v[3] && v[1] < v[4] && v[2] < v[5])) {
    return absl::InvalidArgumentError(absl::StrCat(
        "mvs.object_region must be \"auto\", \"off\" or a box \"xmin,ymin,zmin,xmax,ymax,zmax\" "
        "in SfM's frame with min < max on each axis, got \"",
        text, "\""));
  }
  ObjectRegion region;
  const Eigen::Vector3d lo(v[0], v[1], v[2]), hi(v[3], v[4], v[5]);
  region.center = (lo + hi) / 2;
  region.half_extent = (hi - lo) / 2;
  region.source = "given box";
  return region;
}

std::string RegionToJson(const ObjectRegion& region) {
  const auto vec = [](const Eigen::Vector3d& v) {
    return nlohmann::json::array({v.x(), v.y(), v.z()});
  };
  nlohmann::json j;
  j["source"] = region.source;
  j["center"] = vec(region.center);
  j["axes"] = nlohmann::json::array(
      {vec(region.axes.row(0)), vec(region.axes.row(1)), vec(region.axes.row(2))});
  j["half_extent"] = vec(region.half_extent);
  j["support"] = nlohmann::json::array();
  for (const Plane& plane : region.support) {
    j["support"].push_back({{"normal", vec(plane.normal)}, {"offset", plane.offset}});
  }
  j["plane_margin"] = region.plane_margin;
  j["object_points"] = region.object_points;
  j["support_points"] = region.support_points;
  j["other_points"] = region.other_points;
  return j.dump();
}

namespace {

struct Scene {
  std::vector<const common::Image*> images;
  std::vector<const common::Camera*> cameras;
  Eigen::Vector3d aim;
  double distance = 0;  // cameras' median distance to the aim point
};

// Whether x projects inside the image of `camera` at `image`, in front of it.
bool InFrame(const common::Camera& camera, const common::Image& image, const Eigen::Vector3d& x) {
  const Eigen::Vector3d p = image.cam_from_world * x;
  if (p.z() <= 0) return false;
  // Far outside the frame a distortion polynomial folds back: test the pinhole bound first.
  const double f = camera.FocalLength();
  if (std::abs(p.x() / p.z()) * f > camera.width || std::abs(p.y() / p.z()) * f > camera.height)
    return false;
  const Eigen::Vector2d uv = camera.ImageFromCam(p);
  return uv.x() >= 0 && uv.y() >= 0 && uv.x() < camera.width && uv.y() < camera.height;
}

// The points seen by two photos or more.
std::vector<Eigen::Vector3d> SeenTwice(const common::SparseModel& model) {
  std::vector<Eigen::Vector3d> seen_twice;
  for (const common::Point3D& point : model.points3d) {
    std::vector<int> ids;
    for (const auto& observation : point.track) ids.push_back(observation.first);
    std::sort(ids.begin(), ids.end());
    if (std::unique(ids.begin(), ids.end()) - ids.begin() >= 2) seen_twice.push_back(point.xyz);
  }
  return seen_twice;
}

// Step 2: the points framed by enough of the cameras.
std::vector<Eigen::Vector3d> FramedPoints(const std::vector<Eigen::Vector3d>& points,
                                          const Scene& scene, const RegionOptions& options) {
  std::vector<double> share(points.size(), 0);
  for (size_t j = 0; j < points.size(); ++j) {
    int framed = 0;
    for (size_t i = 0; i < scene.images.size(); ++i) {
      framed += InFrame(*scene.cameras[i], *scene.images[i], points[j]);
    }
    share[j] = static_cast<double>(framed) / scene.images.size();
  }
  std::vector<double> sorted = share;
  const double best = sorted.empty() ? 0 : common::Quantile(&sorted, 0.99);
  std::vector<Eigen::Vector3d> framed;
  for (size_t j = 0; j < points.size(); ++j) {
    if (share[j] >= options.min_frustum_share * best) framed.push_back(points[j]);
  }
  return framed;
}

Plane PlaneThrough(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  Plane plane;
  plane.normal = (b - a).cross(c - a);
  const double norm = plane.normal.norm();
  if (norm < 1e-300) return {Eigen::Vector3d::Zero(), 0};
  plane.normal /= norm;
  plane.offset = -plane.normal.dot(a);
  return plane;
}

Eigen::Vector3d Centroid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  return mean / static_cast<double>(points.size());
}

// Sum of the outer products of the points' offsets from `mean`.
Eigen::Matrix3d Scatter(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& mean) {
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) scatter += (p - mean) * (p - mean).transpose();
  return scatter;
}

// Least-squares plane through the points (the normal is the covariance's smallest axis).
Plane FitPlane(const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Vector3d mean = Centroid(points);
  const Eigen::Matrix3d cov = Scatter(points, mean);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  Plane plane;
  plane.normal = solver.eigenvectors().col(0);
  plane.offset = -plane.normal.dot(mean);
  return plane;
}

// The points of `points` within `tolerance` of `plane`.
std::vector<Eigen::Vector3d> Inliers(const std::vector<Eigen::Vector3d>& points, const Plane& plane,
                                     double tolerance) {
  std::vector<Eigen::Vector3d> inliers;
  for (const Eigen::Vector3d& p : points) {
    if (std::abs(plane.Height(p)) <= tolerance) inliers.push_back(p);
  }
  return inliers;
}

// RANSAC: the plane with the most points within `tolerance` (fixed seed: same input, same plane).
// Each trial plane runs through a random point and two of its neighbours within `reach` (three
// points drawn from anywhere are all on a floor holding 10% of them once in 1000 trials, a point
// and two of its neighbours about one time in ten), then is refitted to its inliers twice (three
// close points tilt it).
Plane BestPlane(const std::vector<Eigen::Vector3d>& points, double tolerance, double reach) {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  Plane best;
  size_t best_count = 0;
  std::vector<size_t> near;
  for (int iteration = 0; iteration < 1000; ++iteration) {
    const Eigen::Vector3d& a = points[pick(rng)];
    near.clear();
    for (size_t j = 0; j < points.size(); ++j) {
      if ((points[j] - a).squaredNorm() <= reach * reach) near.push_back(j);
    }
    if (near.size() < 3) continue;
    std::uniform_int_distribution<size_t> pick_near(0, near.size() - 1);
    Plane plane = PlaneThrough(a, points[near[pick_near(rng)]], points[near[pick_near(rng)]]);
    if (plane.normal.isZero()) continue;
    std::vector<Eigen::Vector3d> inliers = Inliers(points, plane, tolerance);
    for (int refit = 0; refit < 2 && inliers.size() >= 3; ++refit) {
      const Plane refined = FitPlane(inliers);
      // Keep the trial's side: the caller orients it.
      plane =
          refined.normal.dot(plane.normal) < 0 ? Plane{-refined.normal, -refined.offset} : refined;
      inliers = Inliers(points, plane, tolerance);
    }
    if (inliers.size() > best_count) best_count = inliers.size(), best = plane;
  }
  return best;
}

// The spread of points along the plane: the 90th percentile distance from their centroid.
double SpreadInPlane(const std::vector<Eigen::Vector3d>& points, const Plane& plane) {
  if (points.empty()) return 0;
  const Eigen::Vector3d mean = Centroid(points);
  std::vector<double> distances;
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d d = p - mean;
    distances.push_back((d - plane.normal.dot(d) * plane.normal).norm());
  }
  return common::Quantile(&distances, 0.9);
}

// Points of `points` more than `margin` above `plane`.
std::vector<Eigen::Vector3d> Above(const std::vector<Eigen::Vector3d>& points, const Plane& plane,
                                   double margin) {
  std::vector<Eigen::Vector3d> above;
  for (const Eigen::Vector3d& p : points) {
    if (plane.Height(p) > margin) above.push_back(p);
  }
  return above;
}

// Step 3: one support plane, found among all the points (a floor reaches far beyond the frame
// of most photos) and judged against the candidates, or nullopt. On success both sets keep only
// the points more than `margin` above it.
std::optional<Plane> CutSupportPlane(const Scene& scene, const RegionOptions& options,
                                     double margin, std::vector<Eigen::Vector3d>* all,
                                     std::vector<Eigen::Vector3d>* candidates) {
  const double tolerance = options.plane_tolerance * scene.distance;
  if (all->size() < 3) return std::nullopt;
  Plane plane = BestPlane(*all, tolerance, 0.2 * scene.distance);
  if (plane.normal.isZero()) return std::nullopt;
  int cameras_above = 0;
  for (const common::Image* image : scene.images) {
    cameras_above += plane.Height(image->CenterInWorld()) > 0;
  }
  if (2 * cameras_above < static_cast<int>(scene.images.size())) {
    plane = {-plane.normal, -plane.offset};
    cameras_above = static_cast<int>(scene.images.size()) - cameras_above;
  }
  const std::vector<Eigen::Vector3d> inliers = Inliers(*all, plane, tolerance);
  std::vector<Eigen::Vector3d> above, below;
  for (const Eigen::Vector3d& p : *candidates) {
    const double h = plane.Height(p);
    if (std::abs(h) > tolerance) (h > 0 ? above : below).push_back(p);
  }
  const bool big = inliers.size() >= options.min_plane_share * all->size();
  const bool cameras_one_side = cameras_above >= 0.9 * scene.images.size();
  const bool rest_one_side = above.size() >= 4 * below.size();
  const bool wider = SpreadInPlane(inliers, plane) > 0.8 * SpreadInPlane(above, plane);
  if (!big || !cameras_one_side || !rest_one_side || !wider) return std::nullopt;
  *all = Above(*all, plane, margin);
  *candidates = Above(*candidates, plane, margin);
  return plane;
}

// Step 4a: the points of the object's cluster. Points are binned into voxels of `voxel` and the
// voxels joined to their 26 neighbours; clusters holding less than `min_share` of the points are
// stray (a lamp, a corner of a painting framed by many photos) and dropped.
std::vector<Eigen::Vector3d> MainClusters(const std::vector<Eigen::Vector3d>& points, double voxel,
                                          double min_share) {
  using Cell = std::array<int64_t, 3>;
  std::map<Cell, std::vector<size_t>> cells;
  for (size_t j = 0; j < points.size(); ++j) {
    const Eigen::Vector3d v = (points[j] / voxel).array().floor();
    cells[{static_cast<int64_t>(v.x()), static_cast<int64_t>(v.y()), static_cast<int64_t>(v.z())}]
        .push_back(j);
  }
  std::map<Cell, int> cluster_of;
  std::vector<size_t> cluster_size;
  for (const auto& cell : cells) {
    if (cluster_of.count(cell.first)) continue;
    const int id = static_cast<int>(cluster_size.size());
    cluster_size.push_back(0);
    std::vector<Cell> stack = {cell.first};
    cluster_of[cell.first] = id;
    while (!stack.empty()) {
      const Cell c = stack.back();
      stack.pop_back();
      cluster_size[id] += cells[c].size();
      for (int n = 0; n < 27; ++n) {
        const Cell next = {c[0] + n % 3 - 1, c[1] + n / 3 % 3 - 1, c[2] + n / 9 - 1};
        if (cells.count(next) && !cluster_of.count(next)) {
          cluster_of[next] = id;
          stack.push_back(next);
        }
      }
    }
  }
  std::vector<Eigen::Vector3d> kept;
  for (const auto& cell : cells) {
    if (cluster_size[cluster_of[cell.first]] < min_share * points.size()) continue;
    for (size_t j : cell.second) kept.push_back(points[j]);
  }
  return kept;
}

// Step 4b: the box around `points`, aligned with `up` when given, else with their principal axes.
void BoundingBox(const std::vector<Eigen::Vector3d>& points,
                 const std::optional<Eigen::Vector3d>& up, const Eigen::Vector2d& padding,
                 ObjectRegion* region) {
  const Eigen::Vector3d mean = Centroid(points);
  const Eigen::Matrix3d cov = Scatter(points, mean);
  if (up) {
    // Principal axes of the spread across `up`, so the box stands on the support.
    const Eigen::Matrix3d across = Eigen::Matrix3d::Identity() - *up * up->transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(across * cov * across);
    const Eigen::Vector3d a = solver.eigenvectors().col(2);
    region->axes.row(0) = a.transpose();
    region->axes.row(1) = up->cross(a).transpose();
    region->axes.row(2) = up->transpose();
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
    region->axes = solver.eigenvectors().transpose();
  }
  Eigen::Vector3d lo, hi;
  for (int i = 0; i < 3; ++i) {
    std::vector<double> along;
    for (const Eigen::Vector3d& p : points) along.push_back(region->axes.row(i).dot(p - mean));
    lo(i) = common::Quantile(&along, 0.005);
    hi(i) = common::Quantile(&along, 0.995);
  }
  const Eigen::Vector3d pad = (padding(0) * (hi - lo)).array() + padding(1);
  lo -= pad;
  hi += pad;
  region->center = mean + region->axes.transpose() * ((lo + hi) / 2);
  region->half_extent = (hi - lo) / 2;
}

}  // namespace

absl::StatusOr<std::optional<ObjectRegion>> FindObjectRegion(const common::SparseModel& model,
                                                             const RegionOptions& options,
                                                             std::vector<std::string>* warnings) {
  SVBRDF_RETURN_IF_ERROR(options.Check("mvs"));
  if (options.object_region == "off") return std::nullopt;
  if (options.object_region != "auto") return ParseRegionBox(options.object_region);
  Scene scene;
  for (const auto& [id, image] : model.images) {
    const auto camera = model.cameras.find(image.camera_id);
    if (camera == model.cameras.end()) continue;
    scene.images.push_back(&image);
    scene.cameras.push_back(&camera->second);
  }
  if (scene.images.empty()) return std::nullopt;
  scene.aim = AimPoint(scene.images);
  std::vector<double> distances;
  for (const common::Image* image : scene.images) {
    distances.push_back((image->CenterInWorld() - scene.aim).norm());
  }
  scene.distance = common::Median(distances);

  ObjectRegion region;
  std::vector<Eigen::Vector3d> all = SeenTwice(model);
  std::vector<Eigen::Vector3d> points = FramedPoints(all, scene, options);
  if (static_cast<int>(points.size()) < options.min_points) {
    warnings->push_back(
        absl::StrCat("the object's region was not found: only ", points.size(),
                     " SfM points are framed by most photos (need ", options.min_points,
                     "); the whole scene is kept (give mvs.object_region as a box to choose it)"));
    return std::nullopt;
  }
  region.plane_margin = 2 * options.plane_tolerance * scene.distance;
  for (int k = 0; k < options.max_planes; ++k) {
    const std::optional<Plane> plane =
        CutSupportPlane(scene, options, region.plane_margin, &all, &points);
    if (!plane) break;
    region.support.push_back(*plane);
  }
  if (static_cast<int>(points.size()) < options.min_points) {
    warnings->push_back(absl::StrCat("the object's region was not found: ", points.size(),
                                     " SfM points are left above the support; the whole scene "
                                     "is kept (give mvs.object_region as a box to choose it)"));
    return std::nullopt;
  }
  points = MainClusters(points, options.cluster_voxel * scene.distance, options.min_cluster_share);
  BoundingBox(points,
              region.support.empty() ? std::nullopt
                                     : std::optional<Eigen::Vector3d>(region.support[0].normal),
              Eigen::Vector2d(options.box_padding, options.box_margin * scene.distance), &region);
  if (options.keep_support && !region.support.empty()) {
    // The box reaches down through the first plane, and nothing is cut.
    const Plane& floor = region.support[0];
    const double top = region.half_extent.z();
    const double bottom = std::min(-top, -floor.Height(region.center) - region.plane_margin);
    region.center += floor.normal * (top + bottom) / 2;
    region.half_extent.z() = (top - bottom) / 2;
    region.support.clear();
    region.source = "sparse points, support kept";
  }
  if (region.source.empty()) {
    region.source = region.support.empty()
                        ? "sparse points"
                        : absl::StrCat("sparse points above ", region.support.size(), " plane(s)");
  }
  for (const common::Point3D& point : model.points3d) {
    if (region.OnSupport(point.xyz)) {
      ++region.support_points;
    } else if (region.InBox(point.xyz)) {
      ++region.object_points;
    } else {
      ++region.other_points;
    }
  }
  return region;
}

}  // namespace svbrdf::worker
