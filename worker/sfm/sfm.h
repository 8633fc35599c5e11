// Stage `sfm`: camera poses and intrinsics by structure from motion with the real `colmap` binary
// (COLMAP 3.8, CPU only: docs/DESIGN.md, "Dependencies").
//
// Steps, each a child process run through common::RunSubprocess (its own process group, killed on
// cancel or timeout, output streamed into `workspace_dir`/<step>.log and into progress events):
//   1. `colmap feature_extractor`, once per ingest camera group (--image_list_path with the
//      group's photos, --ImageReader.single_camera 1, the model ChooseCameraModel picks), so that
//      every group is one COLMAP camera with its own intrinsics and image names stay the uploaded
//      file names. Where EXIF gives a focal length (ingest's FocalFromExif) the group gets it as
//      a prior (--ImageReader.camera_params f,cx,cy,0..); ingest's 35 mm rule divides by 36,
//      whereas COLMAP's own EXIF reader divides by 35 (3% too long). For a weak prior (no focal
//      length in EXIF) COLMAP's reader may still find one from its sensor-width database by make
//      and model; else it starts from ingest's typical field of view and estimates the focal.
//   2. `colmap exhaustive_matcher` for up to `exhaustive_max_photos` photos, else
//      `colmap sequential_matcher` (photos in name order, which is capture order for cameras and
//      phones; no vocabulary tree is shipped, so no loop detection).
//   3. `colmap mapper` (distortion estimated for the groups whose model has it, observations
//      beyond `max_reproj_error_px` filtered); when it leaves photos unregistered it is re-run
//      with looser initialisation and registration thresholds (`retry_unregistered`), keeping
//      the attempt that registers the most photos.
//   4. `colmap point_filtering` and `colmap bundle_adjuster` on the kept model: observations
//      beyond `refine_filter_factor` times its mean reprojection error are dropped and the model
//      bundle-adjusted again (the mapper's fixed threshold is loose for accurate features).
// If COLMAP builds several models (photos of unrelated scenes, a capture broken in two), the one
// with the most registered images is kept and the others' photos are reported as unregistered.
// The kept model is also written as a text model to `workspace_dir`/model/.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/formats/colmap_model.h"
#include "common/progress/progress.h"
#include "worker/ingest/ingest.h"

namespace svbrdf::worker {

struct SfmOptions {
  // The COLMAP executable, looked up on PATH.
  std::string colmap_binary = "colmap";
  // Threads for COLMAP's extraction, matching and mapping; -1 = all cores.
  int num_threads = 2;
  // SIFT: images are downscaled so that their longer side is at most this (pixels).
  int max_image_size_px = 3200;
  // SIFT: most features kept per image.
  int max_num_features = 8192;
  // Pass the EXIF focal length (ingest's focal_px) to COLMAP as a prior.
  bool use_exif_focal_prior = true;
  // COLMAP camera model of every camera group: "auto" (ChooseCameraModel: RADIAL, k1 and k2
  // estimated, for cameras with a large sensor, SIMPLE_PINHOLE otherwise), or one of
  // SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV for all groups (distortion estimated for the
  // last three). Phones correct lens distortion before writing JPEG/HEIC, and around a small
  // object the features sit near the image centre, where k and the focal length cannot be told
  // apart: refining k there shortens the focal length by a few percent (docs/ACCURACY.md).
  std::string camera_model = "auto";
  // "auto": a group whose sensor is at least this wide (mm; from EXIF's 35 mm-equivalent and real
  // focal length, or its focal-plane resolution) gets RADIAL. 15 mm takes Micro Four Thirds
  // (17.3), APS-C (23.5) and full frame (36), whose lenses' distortion stays in JPEGs and raw
  // conversions, and leaves phones (4-10 mm, crop factor 4-7) and most compacts at pinhole.
  double distortion_min_sensor_mm = 15;
  // "auto" without a sensor size: a real focal length (EXIF FocalLength, mm) at least this long
  // gets RADIAL: phone lenses are 2-10 mm, so such a lens sits on a large sensor.
  double distortion_min_focal_mm = 15;
  // Exhaustive matching up to this many photos (~0.18 s per pair on 2 cores), sequential above.
  int exhaustive_max_photos = 60;
  // Sequential matching: each photo is matched with this many following photos (and, by
  // quadratic overlap, with photos 2^k further on).
  int sequential_overlap = 20;
  // COLMAP's Mapper.init_min_tri_angle, degrees. COLMAP's default (16) asks the first pair to be
  // 16 degrees apart; 30 photos around an object are 12 degrees apart, and that default failed
  // on the simulator's small capture.
  double init_min_tri_angle_deg = 8.0;
  // COLMAP's Mapper.filter_max_reproj_error, pixels: observations with a larger reprojection
  // error are dropped after each bundle adjustment. COLMAP's default (4) keeps matches that
  // flash highlights and JPEG blocks shift by 1-4 px; SIFT on the simulator's photos is
  // accurate to ~0.15 px (figures: docs/ACCURACY.md).
  double max_reproj_error_px = 1.5;
  // After mapping, observations beyond this times the model's mean reprojection error (at most
  // max_reproj_error_px) are dropped and the model is bundle-adjusted again; 0 = off. At 1.5 px
  // the mapper keeps observations that are not fixed to the surface (flash highlights that move
  // with the camera), and they pull the focal length short; default 2 removes much of that for
  // 3-5% of the points (figures: docs/ACCURACY.md).
  double refine_filter_factor = 2.0;
  // Re-run the mapper once with looser thresholds (init angle / 2, fewer pose inliers) when photos
  // stay unregistered; the better attempt is kept.
  bool retry_unregistered = true;
  // Wall-clock limits per COLMAP call, seconds (0 = none).
  double feature_timeout_s = 1800;
  double matching_timeout_s = 7200;
  double mapper_timeout_s = 7200;
  // The stage fails when the largest model registers fewer than this fraction of the photos, or
  // fewer than `min_registered` photos.
  double min_registered_fraction = 0.5;
  int min_registered = 5;

  // OK, or InvalidArgument naming the bad field ("sfm.num_threads must be -1 or >= 1, got 0").
  absl::Status Check() const;

  // Calls f(name, field, help) for every field (config files, --help).
  template <typename F>
  void VisitFields(F&& f) {
    f("colmap_binary", colmap_binary, "COLMAP executable (looked up on PATH)");
    f("num_threads", num_threads, "threads for COLMAP (-1 = all cores)");
    f("max_image_size_px", max_image_size_px, "SIFT downscales images to this longer side (px)");
    f("max_num_features", max_num_features, "most SIFT features per image");
    f("use_exif_focal_prior", use_exif_focal_prior, "give COLMAP the EXIF focal length as a prior");
    f("camera_model", camera_model,
      "COLMAP camera model: auto (RADIAL for large sensors, else SIMPLE_PINHOLE), "
      "SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
    f("distortion_min_sensor_mm", distortion_min_sensor_mm,
      "auto: sensors at least this wide (mm) get lens distortion estimated (RADIAL)");
    f("distortion_min_focal_mm", distortion_min_focal_mm,
      "auto, sensor size unknown: EXIF FocalLength at least this (mm) gets RADIAL");
    f("exhaustive_max_photos", exhaustive_max_photos,
      "exhaustive matching up to this many photos, sequential above");
    f("sequential_overlap", sequential_overlap, "sequential matching: neighbours per photo");
    f("init_min_tri_angle_deg", init_min_tri_angle_deg,
      "COLMAP Mapper.init_min_tri_angle (degrees)");
    f("max_reproj_error_px", max_reproj_error_px,
      "COLMAP Mapper.filter_max_reproj_error: observations beyond it are dropped (px)");
    f("refine_filter_factor", refine_filter_factor,
      "after mapping, drop observations beyond this times the mean reprojection error and "
      "bundle-adjust again (0 = off)");
    f("retry_unregistered", retry_unregistered,
      "re-run the mapper with looser thresholds when photos stay unregistered");
    f("feature_timeout_s", feature_timeout_s, "time limit of feature extraction (s, 0 = none)");
    f("matching_timeout_s", matching_timeout_s, "time limit of matching (s, 0 = none)");
    f("mapper_timeout_s", mapper_timeout_s, "time limit of one mapper run (s, 0 = none)");
    f("min_registered_fraction", min_registered_fraction,
      "fail when fewer than this fraction of the photos are registered");
    f("min_registered", min_registered, "fail when fewer photos than this are registered");
  }
};

// One ingest camera group as SfM modelled it.
struct SfmCamera {
  int group = 0;              // index into IngestResult::groups
  std::string model;          // COLMAP camera model: SIMPLE_PINHOLE, RADIAL, ...
  std::string model_reason;   // why (ChooseCameraModel)
  double prior_focal_px = 0;  // the focal length COLMAP started from, pixels
  // Where that came from: ingest's FocalSourceName, or "colmap_sensor_database" when COLMAP's own
  // EXIF reader found the sensor width of the camera's make and model (for a weak ingest prior).
  std::string prior_source;
  bool prior_weak = true;  // COLMAP was to estimate the focal length (no prior)
  int registered = 0;      // photos of the group in the model
  double focal_px = 0;     // found (mean focal length), 0 when none registered
  double k1 = 0, k2 = 0;   // radial distortion found (0 for pinhole models)
};

struct SfmResult {
  common::SparseModel model;              // the largest model (registered images only)
  int registered = 0;                     // images in `model`
  int total = 0;                          // photos given to SfM
  double reproj_err_px = 0;               // mean reprojection error over all observations, pixels
  int num_models = 0;                     // models COLMAP built (before keeping the largest)
  int points = 0;                         // 3D points in `model`
  std::vector<std::string> unregistered;  // photo names not in `model`, sorted
  std::vector<std::string> warnings;
  std::vector<SfmCamera> cameras;  // one per ingest group (RunSfm only)
  std::string model_dir;           // text copy of `model` (workspace_dir/model)
  double feature_seconds = 0, matching_seconds = 0, mapper_seconds = 0;
};

// Runs COLMAP on `photos` (their sfm_path copies, all in photos.images_dir) inside
// `workspace_dir` (created; an earlier database.db and sparse/ there are replaced).
// Errors: InvalidArgument for bad options; NotFound when COLMAP is not installed; Internal when a
// COLMAP step fails (the message quotes its last lines and names the log); DeadlineExceeded on a
// step timeout; Cancelled; FailedPrecondition, in words a photographer understands, when too
// few photos register ("only 4 of 40 photos could be matched: take photos with more overlap
// (about 70%) and more texture"). On FailedPrecondition `partial_result` (if not null) receives
// what was found (registered, total, unregistered names).
absl::StatusOr<SfmResult> RunSfm(const SfmOptions& options, const IngestResult& photos,
                                 const std::string& workspace_dir, const common::Progress& progress,
                                 const common::CancelToken& cancel,
                                 SfmResult* partial_result = nullptr);

// Uses a given COLMAP text (or binary) model instead of running SfM (`--cameras DIR`: known
// poses, e.g. from a rig). Its images are matched to `photos` by name; photos it lacks are
// unregistered, images it has that were not accepted are dropped with a warning. Fails with
// InvalidArgument when the model cannot be read or shares no image name with the photos.
absl::StatusOr<SfmResult> LoadKnownCameras(const std::string& model_dir, const IngestResult& photos,
                                           const std::string& workspace_dir);

struct CameraModelChoice {
  std::string model;   // COLMAP name
  std::string reason;  // "sensor 36.0 mm wide (>= 15 mm)", "sfm.camera_model", ...
};
// The COLMAP camera model of `group` under options.camera_model (see there).
CameraModelChoice ChooseCameraModel(const SfmOptions& options, const CameraGroup& group);

// Mean reprojection error of `model` over all observations (sum of point error * track length /
// total track length), pixels; 0 without points.
double MeanReprojectionError(const common::SparseModel& model);

}  // namespace svbrdf::worker
