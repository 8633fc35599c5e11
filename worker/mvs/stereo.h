// The numerical core of the mvs stage, exposed for unit tests and for mvs.cc: views prepared for
// stereo (undistorted pinhole images at reduced resolution), the NCC photometric cost, PatchMatch
// stereo on one reference view, geometric consistency filtering and fusion of depth maps into an
// oriented point cloud. Not a stable API: the stage's interface is worker/mvs/mvs.h.
//
// Frames: every view keeps COLMAP's cam_from_world (R, t); depths are z-depths in the view's
// camera frame (metres, or the model's unit); normals of depth maps are unit vectors in the camera
// frame pointing toward the camera (n . ray < 0). Pixels follow COLMAP: pixel (x, y) has its
// centre at (x + 0.5, y + 0.5).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/camera/camera.h"
#include "common/image/float_image.h"
#include "common/progress/progress.h"

namespace svbrdf::worker {

// One photo as stereo sees it: an undistorted PINHOLE image of at most max_image_size_px on its
// longer side, as perceptual (sRGB-encoded) grey levels, with a foreground mask.
struct StereoView {
  std::string name;
  int width = 0;                                        // pixels
  int height = 0;                                       // pixels
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();      // pinhole intrinsics of this image
  Eigen::Matrix3d K_inv = Eigen::Matrix3d::Identity();  // its inverse
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();      // cam_from_world rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();          // cam_from_world translation
  std::vector<float> grey;    // width * height, sRGB-encoded luminance in [0, 1]
  std::vector<uint8_t> mask;  // width * height; 1 = object (not near-black background)
  std::vector<std::array<uint8_t, 3>> rgb;  // width * height, 8-bit sRGB colour

  Eigen::Vector3d CenterInWorld() const { return -R.transpose() * t; }
  // World point seen at continuous pixel (u, v) at z-depth `depth`.
  Eigen::Vector3d WorldFromPixel(double u, double v, double depth) const;
  float Grey(int x, int y) const { return grey[static_cast<size_t>(y) * width + x]; }
  bool Foreground(int x, int y) const { return mask[static_cast<size_t>(y) * width + x] != 0; }
};

// Undistorts `linear_rgb` (the photo as COLMAP saw it, linear RGB, camera.width x camera.height)
// into a StereoView: the image is first box-shrunk toward the output size, then resampled through
// the camera model so that the result is an exact pinhole view with the same pose. Pixels whose
// grey level (sRGB-encoded) is below `black_level` are background (mask 0); the mask is then
// eroded by `mask_erode_px` pixels. Fails when the image size does not match the camera.
absl::StatusOr<StereoView> PrepareStereoView(const common::Camera& camera,
                                             const common::Image& image,
                                             const common::FloatImage& linear_rgb,
                                             int max_image_size_px, float black_level,
                                             int mask_erode_px = 0);

// Normalised cross-correlation of two sample sets, accumulated one pair at a time.
struct NccAccumulator {
  double n = 0, sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  void Add(double a, double b) {
    n += 1;
    sa += a;
    sb += b;
    saa += a * a;
    sbb += b * b;
    sab += a * b;
  }
  // NCC in [-1, 1]; -1 (worst) when either set has variance below min_variance (no texture).
  double Ncc(double min_variance = 1e-6) const;
};

// A depth map of one reference view with its normals and photometric costs.
struct DepthMap {
  int width = 0;
  int height = 0;
  std::vector<float> depth;             // z-depth; 0 = no estimate
  std::vector<Eigen::Vector3f> normal;  // camera frame, toward the camera
  std::vector<float> cost;              // aggregated 1 - NCC in [0, 2]; 2 = invalid

  size_t Index(int x, int y) const { return static_cast<size_t>(y) * width + x; }
};

struct PatchMatchParams {
  double min_depth = 0;  // z-depth range searched (model units), min_depth > 0
  double max_depth = 0;
  int patch_radius_px = 5;   // NCC window half size, pixels
  int patch_step_px = 2;     // sample every this many pixels inside the window
  int iterations = 4;        // red-black sweeps (each: propagation + refinement)
  int num_best = 3;          // cost = mean of the best num_best source views' costs
  int refinement_steps = 3;  // perturbation rounds per pixel per sweep (scale halves each time)
  double min_triangulation_angle_deg = 1.0;  // a source sampling a point at a smaller angle counts
                                             // as invalid for that point
  uint64_t seed = 1;                         // random initialisation and refinement
};

// A plane through a pixel's ray, in the reference camera's frame.
struct PlaneHypothesis {
  double depth;                   // along the camera's z axis, model units
  Eigen::Vector3d normal_in_cam;  // unit
};

// Photometric cost of the plane hypothesis at pixel (x, y) of `ref`: the mean of the best
// params.num_best values of 1 - NCC over `sources`, windows warped by the plane-induced
// homography. 2 when no source sees the window.
float PlaneCost(const StereoView& ref, const std::vector<const StereoView*>& sources,
                const PatchMatchParams& params, int x, int y, const PlaneHypothesis& plane);

// PatchMatch stereo (random init, red-black propagation of planes, random refinement) on the
// foreground pixels of `ref` against `sources`. Multithreaded (TBB). Returns CANCELLED if `cancel`
// fires (checked between half-sweeps).
absl::StatusOr<DepthMap> RunPatchMatch(const StereoView& ref,
                                       const std::vector<const StereoView*>& sources,
                                       const PatchMatchParams& params,
                                       const common::CancelToken* cancel = nullptr);

// An oriented, coloured point (fused.ply's layout).
struct FusedPoint {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // unit, world frame, away from the surface
  std::array<uint8_t, 3> rgb = {0, 0, 0};
};

struct FusionParams {
  float max_cost = 0.6f;               // pixels with a photometric cost above are dropped
  int min_consistent_views = 2;        // other views that must agree with a pixel
  double max_reprojection_px = 1.0;    // forward-backward reprojection error, pixels
  double max_relative_depth = 0.01;    // |depth difference| / depth
  double max_normal_angle_deg = 30.0;  // normals of agreeing pixels differ by at most this
  double voxel_size = 0;               // points are averaged per voxel of this size (model units);
                                       // 0 = the median pixel footprint
};

// Geometric consistency filtering and fusion: a pixel of view i survives when at least
// min_consistent_views of `neighbours[i]` hold a depth that reprojects onto it; its point is the
// mean of the agreeing back-projections, its normal their mean normal. Survivors are merged per
// voxel. `depth_maps[i]` belongs to `views[i]`.
std::vector<FusedPoint> FuseDepthMaps(const std::vector<StereoView>& views,
                                      const std::vector<DepthMap>& depth_maps,
                                      const std::vector<std::vector<int>>& neighbours,
                                      const FusionParams& params);

// Writes COLMAP's fused.ply layout: binary little-endian, float x y z, float nx ny nz, uchar red
// green blue. The file is written beside `path` and renamed into place.
absl::Status WriteFusedPly(const std::string& path, const std::vector<FusedPoint>& points);

}  // namespace svbrdf::worker
