// Cameras and poses in COLMAP's conventions: `cam_from_world` maps world points into the camera
// frame (+z forward, +x right, +y down); pixel (0,0) is the top-left corner of the top-left pixel,
// so that pixel's centre is (0.5, 0.5).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

// Eigen 3.4 has no fixed 3x4 typedef; COLMAP (src/util/types.h) adds this same one.
namespace Eigen {
using Matrix3x4d = Matrix<double, 3, 4>;
}  // namespace Eigen

namespace svbrdf::common {

// Intrinsic models, with COLMAP's names and parameter orders:
//   PINHOLE        fx, fy, cx, cy
//   SIMPLE_RADIAL  f, cx, cy, k
//   OPENCV         fx, fy, cx, cy, k1, k2, p1, p2
enum class CameraModel { kPinhole, kSimpleRadial, kOpenCV };

// COLMAP's model name ("PINHOLE", ...) and back; the parse error lists the supported names.
std::string CameraModelName(CameraModel model);
absl::StatusOr<CameraModel> CameraModelFromName(const std::string& name);
int NumCameraParams(CameraModel model);

struct Camera {
  int camera_id = 0;
  CameraModel model = CameraModel::kPinhole;
  int width = 0;               // pixels
  int height = 0;              // pixels
  std::vector<double> params;  // as listed above for `model`

  // Pixel coordinates of a point given in the camera frame (z > 0 expected; the caller checks).
  Eigen::Vector2d ImageFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Unit-length ray direction in the camera frame through `pixel` (distortion undone
  // iteratively, converged to < 1e-10 in normalised coordinates for realistic distortion).
  Eigen::Vector3d CamRayFromImage(const Eigen::Vector2d& pixel) const;
  // Mean focal length in pixels.
  double FocalLength() const;
  absl::Status Validate() const;  // names the bad field

  // A PINHOLE camera with principal point at the image centre.
  static Camera Pinhole(int camera_id, int width, int height, double focal_px);
};

// `camera` for the same photo resized to `width` x `height` pixels (same field of view): with
// sx = width / camera.width and sy = height / camera.height, fx and cx scale by sx, fy and cy by
// sy, and SIMPLE_RADIAL's single f by (sx + sy) / 2; distortion acts on normalised coordinates
// and is unchanged. Resizing to the camera's own size returns an identical camera. Sizes must be
// positive (a programmer invariant: callers derive them from a valid camera).
Camera ResizedCamera(const Camera& camera, int width, int height);

// `camera` (through ResizedCamera) for its image shrunk by an integer `factor`:
// (width / factor) x (height / factor) rounded down, at least 1 x 1; factor <= 1 returns `camera`.
Camera DownscaledCamera(const Camera& camera, int factor);

// `camera` (through ResizedCamera) for its image shrunk to at most `max_width` pixels wide at the
// same aspect ratio: max_width x round(height * max_width / width), at least 1 high; a camera no
// wider is returned as it is. The height is rounded, not floored, so it can be a pixel more than
// DownscaledCamera's for the same width (640 x 479: factor 2 gives 320 x 239, width 320 gives
// 320 x 240).
Camera DownscaledToWidth(const Camera& camera, int max_width);

// Rigid transform b_from_a: x_b = rotation * x_a + translation.
struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  Rigid3d Inverse() const;
  Eigen::Matrix3x4d ToMatrix() const;
};
Rigid3d operator*(const Rigid3d& c_from_b, const Rigid3d& b_from_a);

// A registered photo: which camera took it and where from.
struct Image {
  int image_id = 0;
  int camera_id = 0;
  std::string name;  // file name relative to the photo folder, e.g. "IMG_0001.jpg"
  Rigid3d cam_from_world;

  Eigen::Vector3d CenterInWorld() const;  // camera centre, world frame
  // Viewing direction (+z of the camera) in the world frame.
  Eigen::Vector3d ViewDirectionInWorld() const;
};

// cam_from_world for a camera at `eye_in_world` looking at `target_in_world` with image "up"
// close to `up_in_world`, rolled by `roll_rad` about the viewing axis.
Rigid3d LookAt(const Eigen::Vector3d& eye_in_world, const Eigen::Vector3d& target_in_world,
               const Eigen::Vector3d& up_in_world, double roll_rad = 0.0);

}  // namespace svbrdf::common
