// Relit previews of an exported model (OUT/result/renders/):
// - per held-out photo, a side-by-side PNG: the photo | the model rendered from that photo's camera
//   under its flash | |photo - render| x diff_scale (shown only where the model covers the pixel).
//   Exposure as docs/FORMATS.md, "Radiometry": the render (radiance for the flash intensity kappa
//   of flash.json) is multiplied by s_k = ExposureTime * ISO/100 / FNumber^2 read from the photo's
//   EXIF, so it is directly comparable with the photo's linear pixel values.
// - the object under a point light orbiting it (light_frames PNGs, one viewpoint).
// - the object under a procedural sky (one PNG, same viewpoint).
// Everything is linear radiance until the PNG edge (sRGB there, values clipped to [0, 1]).
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/formats/native_model.h"
#include "common/image/float_image.h"
#include "common/progress/progress.h"
#include "common/render/render.h"

namespace svbrdf::worker {

struct RenderSetOptions {
  // Renders (and the photos beside them) are downscaled so that they are at most this wide,
  // pixels (intrinsics scaled with them); in [16, 8192].
  int max_width_px = 480;
  // S x S samples per pixel for point-light renders; in [1, 8].
  int supersampling = 2;
  // Factor applied to |photo - render| in the third panel so that small errors are visible; > 0.
  double diff_scale = 4.0;
  // Frames of the orbiting point light (0 = none); in [0, 360]. The light circles the up axis
  // (+z) at `light_elevation_deg` above the object's centre, at 3 bounding radii, starting at the
  // viewpoint's azimuth; its intensity makes a white Lambertian facing it at that distance
  // reach radiance `light_white`.
  int light_frames = 8;
  double light_elevation_deg = 35.0;
  double light_white = 0.8;
  // The sky render (off when env_samples = 0): samples per pixel in [0, 4096], map texels.
  int env_samples = 64;
  int env_width = 128;
  int env_height = 64;
  uint64_t seed = 1;

  absl::Status Check() const;  // InvalidArgument naming the field
};

// A photo pixel with any channel at or above this linear level is saturated (docs/FORMATS.md,
// "Radiometry"), and so is every pixel within kSaturationMarginPx of one (JPEG's 4:2:0 chroma and
// ringing spread a clip: on the tiny capture, channels next to clipped pixels decode to 0.91-0.97
// while the true value is 1.2-1.4). Their true values are unknown, so they are left out of the
// RMSE and shown dim magenta in the difference panel.
inline constexpr float kSaturatedLevel = 0.98f;
inline constexpr int kSaturationMarginPx = 2;

// photo | render | scaled difference, side by side (3 * width x height), from a linear photo
// already at the render's size, the exposed render and its coverage. `rmse` (optional) gets the
// root mean square linear difference over pixels the model covers fully and the photo does not
// saturate; `saturated_fraction` (optional) the fraction of covered pixels left out for that.
common::FloatImage SideBySide(const common::FloatImage& photo, const common::FloatImage& render,
                              const common::FloatImage& coverage, double diff_scale,
                              double* rmse = nullptr, double* saturated_fraction = nullptr);

struct HeldOutRender {
  std::string photo;              // name, as in split.json
  std::string file;               // written PNG, relative to the renders folder
  double exposure = 1;            // s_k used
  double rmse = 0;                // linear, over covered unsaturated pixels
  double saturated_fraction = 0;  // of covered pixels
  bool exif_missing = false;
};

struct RenderSetSummary {
  std::vector<HeldOutRender> held_out;
  std::vector<std::string> files;     // every PNG written, relative to the renders folder
  std::vector<std::string> warnings;  // e.g. a test photo without a camera, or without EXIF
  double seconds = 0;
};

// What the renders are made of; all of it outlives the call.
struct RenderSetInputs {
  const common::NativeModel& model;
  const common::Renderer& renderer;             // of model's mesh and materials
  const std::string& photos_dir;                // the held-out photos' folder; may be empty
  const std::vector<std::string>& test_photos;  // names, as in split.json; may be empty
};

// Writes the renders of `model` (mesh + materials required; cameras and flash for the held-out
// comparisons) into `out_dir` (created). `photos_dir` and `test_photos` may be empty: then only
// the orbit and sky renders are made, from the first camera (or a default view when the model has
// no cameras). A test photo that is missing, unreadable or without a camera is a warning, not an
// error (the other outputs are still useful). Errors: InvalidArgument for bad options or a model
// without mesh/materials, Internal for write failures, CANCELLED.
absl::StatusOr<RenderSetSummary> WriteRenderSet(const RenderSetOptions& options,
                                                const RenderSetInputs& in,
                                                const std::string& out_dir,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel);

}  // namespace svbrdf::worker
