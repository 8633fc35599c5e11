// Where the object is in SfM's frame, so that the later stages work on the object and not on the
// room around it (a lit background: floor, walls, other things in the photos).
//
// FindObjectRegion takes the registered cameras and the SfM points:
//   1. the aim point, closest (least squares) to every camera's optical axis, and the cameras'
//      median distance D to it;
//   2. the candidate points: seen by 2 or more photos and inside the view frustum of at least
//      `min_frustum_share` of the share of cameras the best-framed points have. The photographer
//      keeps the object in the frame as they walk around it; a wall or a thing behind it is in
//      the frame only of the cameras facing it;
//   3. support planes (the floor or table the object stands on, a wall behind it): up to
//      `max_planes` planes found by RANSAC (each trial through a point and two of its neighbours)
//      among all points seen twice (inliers within
//      `plane_tolerance` * D), each kept only when it holds at least `min_plane_share` of them,
//      the cameras and the candidates off the plane lie on one side of it (an object's own flat
//      face has the rest of the object behind it), and its inliers spread at least 0.8 times as
//      wide as the candidates above it (a floor reaches beyond the object's footprint; a flat
//      base does not; on a narrow arc of photos the candidates hold the room behind the object
//      too, and 12 photos of rodin-a on 60 degrees give 0.95);
//   4. the object: the candidates above every support plane by more than 2 tolerances, without
//      the stray clusters (voxels of `cluster_voxel` * D joined to their neighbours; a cluster
//      of less than `min_cluster_share` of the points is dropped), bounded by a box (aligned
//      with the first plane's normal, else with the points' principal axes) from their 0.5 and
//      99.5 percentiles, padded on every side by `box_padding` of its size plus `box_margin` * D
//      (the SfM points sample the parts seen at grazing angles, an object's underside, thinly).
//
// Contains() is what the stages keep (inside the box, above the support); RayMayHit() is what a
// photo's mask keeps (the pixel's ray crosses the box).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/formats/colmap_model.h"

namespace svbrdf::worker {

// normal . x + offset = signed height above the plane; the normal points to the cameras' side.
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0;
  double Height(const Eigen::Vector3d& x) const { return normal.dot(x) + offset; }
};

struct ObjectRegion {
  // An oriented box: a point x is inside when |axes.row(i) . (x - center)| <= half_extent(i).
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();  // rows: orthonormal box axes
  Eigen::Vector3d half_extent = Eigen::Vector3d::Zero();
  // Support planes cut away: points at most `plane_margin` above one of them are not the object.
  std::vector<Plane> support;
  double plane_margin = 0;
  // How it was found, for the report: "given box", "sparse points", "sparse points above N
  // plane(s)" or "sparse points, support kept".
  std::string source;
  int object_points = 0;   // SfM points inside
  int support_points = 0;  // SfM points on or below a support plane
  int other_points = 0;    // SfM points outside the box

  bool InBox(const Eigen::Vector3d& x) const;
  // At most plane_margin above one of the support planes (or below it).
  bool OnSupport(const Eigen::Vector3d& x) const;
  bool Contains(const Eigen::Vector3d& x) const;  // in the box and not on the support
  // Whether the ray origin + t * direction (t > 0) crosses the box.
  bool RayMayHit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;
  // The box's corners' bounding sphere radius (a size for tolerances).
  double Radius() const { return half_extent.norm(); }
};

struct RegionOptions {
  // "auto" finds the region from the SfM points; "off" keeps the whole scene; or a box in SfM's
  // frame, "xmin,ymin,zmin,xmax,ymax,zmax" (a point inside is the object; support planes are
  // then not looked for).
  std::string object_region = "auto";
  // Keep the support (the floor or table) under the object: the box reaches down through the
  // first plane and nothing is cut.
  bool keep_support = false;
  // A candidate must be in the frustum of at least this share (0-1) of the cameras that frame
  // the best-framed points (their 99th percentile). Default 0.5.
  double min_frustum_share = 0.5;
  // Up to this many support planes are cut. Default 2 (a floor and a wall).
  int max_planes = 2;
  // Plane inlier distance, in units of the cameras' median distance to the aim point. Default
  // 0.01.
  double plane_tolerance = 0.01;
  // A plane must hold at least this share (0-1) of the points seen twice. Default 0.05 (the
  // `room` preset's floor holds 7-10% of them, rodin-a's 30%; the other tests tell an object's
  // own flat face from a support).
  double min_plane_share = 0.05;
  // Cluster voxel, in units of the cameras' median distance to the aim point. Default 0.1.
  double cluster_voxel = 0.1;
  // Clusters holding less than this share (0-1) of the object's candidates are dropped. Default
  // 0.05.
  double min_cluster_share = 0.05;
  // Box padding on every side, as a share of the box's size along that axis, plus a margin in
  // units of the cameras' median distance to the aim point. Defaults 0.1 and 0.2: the sparse
  // points of the simulator's blobs stop short of the dense mesh by up to 0.08 D (its underside,
  // seen from 10 degrees below at most). Clutter the margin takes in is cut off the mesh as a
  // separate component.
  double box_padding = 0.1;
  double box_margin = 0.2;
  // Fewer candidate points than this: no region is found (the whole scene is kept, with a
  // warning). Default 50.
  int min_points = 50;

  // OK, or InvalidArgument naming the bad field under `section` ("mvs.object_region ...").
  absl::Status Check(const std::string& section) const;
};

// The region of the object in `model`, nullopt for "off" or when it cannot be found (no camera,
// or fewer than min_points candidates: `warnings` then says so). Errors: InvalidArgument for a
// malformed box or bad options.
absl::StatusOr<std::optional<ObjectRegion>> FindObjectRegion(const common::SparseModel& model,
                                                             const RegionOptions& options,
                                                             std::vector<std::string>* warnings);

// "xmin,ymin,zmin,xmax,ymax,zmax" (SfM's frame) as an axis-aligned region; InvalidArgument naming
// mvs.object_region and the expected form otherwise.
absl::StatusOr<ObjectRegion> ParseRegionBox(const std::string& text);

// The point closest (least squares) to every camera's optical axis: where the photographer aimed.
Eigen::Vector3d AimPoint(const std::vector<const common::Image*>& images);

// The region as a JSON object (report.json's mvs.details.object_region): source, center, axes
// (rows), half_extent, support [{normal, offset}], plane_margin and the point counts.
std::string RegionToJson(const ObjectRegion& region);

// A one-line description for logs and reports: source, box centre and size, planes, points.
std::string DescribeRegion(const ObjectRegion& region);

}  // namespace svbrdf::worker
