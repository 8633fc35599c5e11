// Stage `ingest`: turns a folder of photos as a person uploaded them into the checked, upright,
// grouped set that the later stages work on.
//
// For every regular file in the photo folder (sorted by name; subfolders and hidden files are
// ignored) it:
//   1. rejects names with whitespace (COLMAP's text models cannot hold them), 0-byte files,
//      headers that claim more than `max_megapixels` (decompression bombs: checked from the
//      PNG/JPEG header bytes and common::ReadImageHeader BEFORE any pixel is decoded), files
//      whose header no image reader accepts (text named .jpg, ...), images smaller than
//      `min_size_px` on their short side, and exact byte duplicates of an earlier file (SHA-256);
//   2. decodes the pixels (one photo at a time: at most one full-resolution float image is held,
//      so 100 photos of 12 MP need ~150 MB, not 15 GB), applies the EXIF orientation, measures
//      the saturated fraction, and rejects files whose pixels cannot be decoded (truncated);
//   3. reads ExposureTime, FNumber, ISO, FocalLength, FocalLengthIn35mmFilm, Make and Model and
//      derives the exposure scale s = ExposureTime * ISO/100 / FNumber^2 (docs/FORMATS.md,
//      "Radiometry"); a missing field takes the stated default of IngestOptions and adds a warning;
//   4. writes an 8-bit upright copy for COLMAP to `images_dir`/<the same file name>: JPEG and PNG
//      files whose orientation is 1 are copied byte for byte; others are re-encoded (JPEG stays
//      JPEG; every other format becomes 8-bit PNG data under the original name, which COLMAP's
//      FreeImage and OpenImageIO both recognise by content). Keeping the names keeps the sparse
//      model's image names equal to the uploaded names, which svbrdf-eval and the reports use.
//   5. groups the accepted photos into COLMAP cameras by (Make, Model, focal length and its
//      source, FocalLength in mm, upright size): one group is one set of intrinsics for SfM.
//      A camera's portrait frames rotated upright by their Orientation tag form a group of their
//      own (COLMAP's camera has one width and height); frames stored sideways without a tag
//      share the landscape group (to SfM they are the same camera rolled by 90 degrees).
//
// A rejected photo does not fail the stage while at least `min_photos` remain; each rejection
// carries a reason a photographer can act on (IngestResult::rejected lists every photo) and is
// logged as a warning once per distinct reason: "NAME: rejected: REASON" for a photo alone,
// "12 photos rejected: REASON (first names and N more)" for several with the same reason (each
// photo's own line is at debug level). Fewer than `min_photos` accepted photos is
// FailedPrecondition with a message saying what to do, its rejections grouped the same way.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/image_io.h"
#include "common/progress/progress.h"

namespace svbrdf::worker {

struct IngestOptions {
  // Fewer accepted photos than this fails the job (SfM and the SVBRDF fit need many views).
  int min_photos = 8;
  // Photos whose shorter side (pixels) is below this are rejected: too small to match.
  int min_size_px = 200;
  // Headers claiming more pixels than this (width * height, megapixels) are rejected before
  // decoding (decompression bombs). 100 MP is above every current phone and most cameras.
  double max_megapixels = 100.0;
  // Saturation threshold on linearised values, any channel (docs/FORMATS.md, "Radiometry").
  double saturation_threshold = 0.98;
  // Photos whose brightest pixels (the 99th percentile of the brightest channel, linear) stay
  // below this are rejected as black: a covered lens, a flash that did not fire in the dark
  // (rodin-a's flash photos of a dark bronze all pass). Default 0.01 (sRGB 25 of 255); 0 turns
  // the check off.
  double min_brightness = 0.01;
  // Photos whose blur score (worker/ingest/blur.h: 0 sharp, 1 flat) is above max_blur are
  // rejected as blurred, above warn_blur remarked as soft. Sharp photos measured 0.20-0.43 (a
  // textureless sphere is the softest); a Gaussian blur of 2 px at the measure's scale gives
  // 0.61-0.93. 1 turns either off.
  double max_blur = 0.65;
  double warn_blur = 0.5;
  // Used when a photo's EXIF lacks the field (a warning names the photo): seconds, f-number,
  // ISO. With all three defaults the exposure scale is 1/60 * 1 / 4 = 0.004167.
  double default_exposure_time_s = 1.0 / 60.0;
  double default_f_number = 2.0;
  double default_iso = 100.0;
  // JPEG quality (1-100) of re-encoded copies (rotated JPEGs); other formats become PNG.
  int jpeg_quality = 95;
  // Focal lengths (pixels, upright image) within this relative difference share a camera group.
  double focal_group_tolerance = 0.01;
  // Focal length assumed, in units of the photo's longer side, when EXIF gives none (a weak
  // prior: SfM estimates the focal length). 1.2 is COLMAP's own default: 45 degrees across the
  // longer side, a 43 mm lens on 35 mm film, the geometric middle of the 24-85 mm that cameras
  // without a 35 mm-equivalent tag (not phones, which write it) mostly carry, so such lenses are
  // off by at most a factor 1.9, which COLMAP's focal estimation recovers from.
  double default_focal_factor = 1.2;

  // OK, or InvalidArgument naming the bad field ("ingest.min_photos must be >= 1, got 0").
  absl::Status Check() const;

  // Calls f(name, field, help) for every field, for config files and --help (pipeline/config).
  template <typename F>
  void VisitFields(F&& f) {
    f("min_photos", min_photos, "fewer accepted photos than this fail the job");
    f("min_size_px", min_size_px, "photos whose short side is below this (pixels) are rejected");
    f("max_megapixels", max_megapixels,
      "headers claiming more pixels than this (MP) are rejected before decoding");
    f("saturation_threshold", saturation_threshold,
      "linear value (any channel) at or above which a pixel counts as saturated");
    f("min_brightness", min_brightness,
      "photos whose 99th-percentile linear value stays below this are rejected as black");
    f("max_blur", max_blur, "photos whose blur score (0 sharp, 1 flat) is above this are rejected");
    f("warn_blur", warn_blur, "photos whose blur score is above this get a warning (soft)");
    f("default_exposure_time_s", default_exposure_time_s,
      "ExposureTime (s) assumed when EXIF lacks it (warning)");
    f("default_f_number", default_f_number, "FNumber assumed when EXIF lacks it (warning)");
    f("default_iso", default_iso, "ISO assumed when EXIF lacks it (warning)");
    f("jpeg_quality", jpeg_quality, "JPEG quality (1-100) of re-encoded (rotated) JPEG copies");
    f("focal_group_tolerance", focal_group_tolerance,
      "relative focal-length difference within which photos share a camera");
    f("default_focal_factor", default_focal_factor,
      "focal length (x the longer side) assumed when EXIF gives none: a weak prior");
  }
};

// Where a photo's focal length (pixels) comes from, best first.
enum class FocalSource {
  kExif35mm,    // FocalLengthIn35mmFilm * max(w, h) / 36
  kFocalPlane,  // FocalLength (mm) * FocalPlaneXResolution (px/mm) * width / PixelXDimension
  kTypicalFov,  // IngestOptions::default_focal_factor * max(w, h): a weak prior
};
// "exif_35mm", "focal_plane", "typical_fov" (report.json's names).
std::string FocalSourceName(FocalSource source);

struct FocalEstimate {
  double focal_px = 0;  // pixels; the same for the stored and the upright image
  FocalSource source = FocalSource::kTypicalFov;
  // Only a starting value (kTypicalFov): SfM is to estimate the focal length, not trust it.
  bool weak() const { return source == FocalSource::kTypicalFov; }
  // Longer side of the sensor (mm) when EXIF tells it (35 mm-equivalent and real focal length,
  // or the focal-plane resolution); crop factor = 36 / sensor_width_mm.
  std::optional<double> sensor_width_mm;
  // Why a better source was not used ("" when none was missing), for the report.
  std::string note;
};

// The focal length of a photo from its EXIF: FocalLengthIn35mmFilm when present; else FocalLength
// with the sensor's pixel density (FocalPlaneXResolution in FocalPlaneResolutionUnit: 2 = inch,
// 3 = cm, 4 = mm, 5 = um), which counts pixels of the image the camera recorded, so the focal
// length is scaled by stored_width / PixelXDimension (the recorded width); without
// PixelXDimension the photo may have been resized since (by an unknown factor) and the
// focal-plane tags are not used; else `default_focal_factor` * max(w, h), weak. `stored_width`
// and `stored_height` are the pixels as stored, before EXIF orientation.
FocalEstimate FocalFromExif(const common::ExifData& exif, int stored_width, int stored_height,
                            double default_focal_factor);

// One accepted photo.
struct IngestedPhoto {
  std::string name;         // file name in the photo folder, e.g. "IMG_0001.jpg"
  std::string source_path;  // the uploaded file
  std::string sfm_path;     // the 8-bit upright copy COLMAP reads (images_dir/name)
  std::string format;       // OpenImageIO format name ("jpeg", "png", "tiff", "openexr", "raw")
  int width = 0;            // upright pixels (after EXIF orientation)
  int height = 0;
  common::ExifData exif;  // as read (orientation as stored in the file)
  // s = ExposureTime * ISO/100 / FNumber^2, with defaults for missing fields.
  double exposure_scale = 0;
  bool exposure_from_exif = false;  // all three fields were present
  // Focal length in pixels of the upright image (FocalFromExif; the 35 mm frame is 36 mm wide,
  // while COLMAP's own reader divides by 35), with its source; empty only for photos that
  // RunIngest did not describe.
  std::optional<double> focal_px;
  FocalEstimate focal;
  // The encoding clips at white: false for float pixels (EXR, float TIFF), which measure above it.
  bool clips = true;
  double saturated_fraction = 0;  // pixels with any channel >= saturation_threshold (if it clips)
  double blur = 0;                // BlurScore (worker/ingest/blur.h)
  int group = 0;                  // index into IngestResult::groups
  std::string sha256;             // hex digest of the file's bytes
};

// Photos that share intrinsics (one COLMAP camera).
struct CameraGroup {
  std::string make;   // "" when EXIF lacks it
  std::string model;  // "" when EXIF lacks it
  int width = 0;      // upright pixels
  int height = 0;
  std::optional<double> focal_px;  // prior (pixels), empty when unknown
  FocalSource focal_source = FocalSource::kTypicalFov;
  bool focal_weak = true;                 // focal_px is only a starting value
  std::optional<double> focal_length_mm;  // EXIF FocalLength (the real lens), mm
  std::optional<double> sensor_width_mm;  // longer side of the sensor, when EXIF tells it
  std::vector<std::string> members;       // photo names, sorted
  std::string Describe() const;           // "SynthCam Flash One 320x240 f=311.1px (exif_35mm)"
};

struct RejectedPhoto {
  std::string name;    // file name in the photo folder
  std::string reason;  // what is wrong and what to do
};

struct IngestResult {
  std::vector<IngestedPhoto> photos;  // accepted, sorted by name
  std::vector<CameraGroup> groups;
  std::vector<RejectedPhoto> rejected;
  std::vector<std::string> warnings;  // missing EXIF and the like
  std::string images_dir;             // where the COLMAP copies are
  int files_seen = 0;                 // regular files considered

  const IngestedPhoto* Find(const std::string& name) const;  // nullptr if not accepted
};

// One photo's checks on its own, as RunIngest makes them (steps 1-3; not the duplicate check,
// which needs the whole set), for the server's check on arrival: `rejected` holds the reason a
// photographer can act on, `warnings` what would be remarked of an accepted one (missing EXIF
// exposure fields, saturation, softness). `path` must be named as the photo is.
struct PhotoCheck {
  std::optional<std::string> rejected;
  std::vector<std::string> warnings;
  int width = 0, height = 0;  // upright, when it decoded
};
PhotoCheck CheckPhoto(const IngestOptions& options, const std::string& path);

// Ingests every regular, non-hidden file of `photos_dir` and writes COLMAP's copies into
// `images_dir` (created; files of earlier runs with the same names are replaced). Errors:
// NotFound when `photos_dir` does not exist, InvalidArgument for bad options, FailedPrecondition
// when fewer than options.min_photos photos are accepted (the message lists the rejections),
// Cancelled when `cancel` fires, PermissionDenied when `images_dir` cannot be written. On
// FailedPrecondition, `partial_result` (if not null) receives what was found (the rejections),
// so that the report can list them.
absl::StatusOr<IngestResult> RunIngest(const IngestOptions& options, const std::string& photos_dir,
                                       const std::string& images_dir,
                                       const common::Progress& progress,
                                       const common::CancelToken& cancel,
                                       IngestResult* partial_result = nullptr);

}  // namespace svbrdf::worker
