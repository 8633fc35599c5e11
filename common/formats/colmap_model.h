// COLMAP sparse models (cameras, registered images, 3D points) in COLMAP 3.8's text and binary
// layouts (https://colmap.github.io/format.html). The native model's sparse/ folder
// (docs/FORMATS.md, "Native model") is such a text model; the SfM stage reads what `colmap mapper`
// wrote.
//
// Frames and units: Image::cam_from_world maps world points into the camera frame (images.txt's
// QW QX QY QZ TX TY TZ); points are in the model's world frame, in whatever unit the model has
// (SfM fixes no scale; the simulator writes metres). Pixel coordinates use COLMAP's convention
// (top-left pixel centre at (0.5, 0.5)), as common/camera/camera.h.
//
// Camera models: PINHOLE, SIMPLE_RADIAL and OPENCV are read as they are. SIMPLE_PINHOLE
// (f, cx, cy) and RADIAL (f, cx, cy, k1, k2) are read as the PINHOLE (f, f, cx, cy) and OPENCV
// (f, f, cx, cy, k1, k2, 0, 0) cameras that project identically, and are written back under
// those names. Other models (fisheye, FULL_OPENCV, ...) are an error that says how to re-run
// COLMAP.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/camera/camera.h"

namespace svbrdf::common {

struct Point3D {
  int64_t point3d_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // world frame
  Eigen::Vector3i rgb = Eigen::Vector3i::Zero();  // sRGB-encoded colour, 0-255 per channel
  double error = 0.0;                             // mean reprojection error, pixels
  // Observations as (image_id, point2d_idx): index into points2d[image_id].
  std::vector<std::pair<int, int>> track;
};

struct SparseModel {
  std::map<int, Camera> cameras;  // by camera_id (== Camera::camera_id)
  std::map<int, Image> images;    // by image_id (== Image::image_id); registered images only
  // Per image, its 2D feature positions (pixels) in COLMAP's order; optional: an image with no
  // entry (or an empty one) has no 2D points, and tracks may then not refer to it by index.
  // Which 3D point a 2D point belongs to is stored once, in Point3D::track.
  std::map<int, std::vector<Eigen::Vector2d>> points2d;
  std::vector<Point3D> points3d;

  // The image whose `name` equals `name` exactly, or nullptr. Linear in the number of images.
  const Image* FindImageByName(const std::string& name) const;

  // OK when every camera validates, map keys equal the ids they index, every image names an
  // existing camera and a name COLMAP can read back (non-empty, no whitespace), every track
  // element names an existing image (and, when points2d holds that image, an existing index),
  // point ids are unique, and no 2D point is in two tracks. The message names the offender.
  absl::Status Validate() const;
};

// Reads DIR/cameras.txt, DIR/images.txt and DIR/points3D.txt (the last may be missing: then the
// model has no points). Errors name the file and line ("sparse/images.txt:7: ...") and cover
// syntax, unsupported camera models and references to cameras/images/2D points that do not
// exist.
absl::StatusOr<SparseModel> ReadColmapText(const std::string& dir);

// Writes the three text files, with COLMAP's comment headers, into `dir` (created if needed;
// each file is replaced atomically). Numbers use the shortest form that reads back to the same
// double, so ReadColmapText(WriteColmapText(m)) == m. Fails, writing nothing, if
// model.Validate() fails.
absl::Status WriteColmapText(const std::string& dir, const SparseModel& model);

// Reads DIR/cameras.bin, DIR/images.bin and DIR/points3D.bin as COLMAP 3.8 writes them
// (little-endian). Errors name the file, the byte offset and the record.
absl::StatusOr<SparseModel> ReadColmapBinary(const std::string& dir);

// ReadColmapBinary if DIR/cameras.bin exists, else ReadColmapText; NotFound if neither
// DIR/cameras.bin nor DIR/cameras.txt exists.
absl::StatusOr<SparseModel> ReadColmapModel(const std::string& dir);

}  // namespace svbrdf::common
