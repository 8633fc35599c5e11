#include "worker/export/renders.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/image/image_io.h"
#include "common/render/sky.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using common::Camera;
using common::FloatImage;
using common::Rgb;
using common::Rigid3d;
using Eigen::Vector3d;

constexpr double kRadPerDeg = std::numbers::pi / 180.0;

absl::Status WritePng(const fs::path& path, const FloatImage& image) {
  return common::WriteImage(path.string(), image);
}

std::string Stem(const std::string& name) {
  std::string s = fs::path(name).stem().string();
  for (char& c : s) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  }
  return s;
}

// What every render of one WriteRenderSet call shares; all of it outlives the call.
struct RenderContext {
  const RenderSetOptions& options;
  const RenderSetInputs& in;
  const fs::path& root;             // the renders folder
  const common::RenderOptions& ro;  // supersampling and seed
  const common::CancelToken& cancel;
  const std::function<void(const std::string&)>& report;  // counts one render done, [i/n]
};

// The camera of the orbit and sky renders, and the object's bounding sphere.
struct Viewpoint {
  Camera camera;
  Rigid3d pose;
  Vector3d center;
  double radius;
};

// Held-out comparisons: each test photo beside its render and their difference. Writes the first
// test photo with a camera to *view_image (untouched when there is none).
absl::Status WriteHeldOutComparisons(const RenderContext& ctx, RenderSetSummary* summary,
                                     const common::Image** view_image) {
  const common::NativeModel& model = ctx.in.model;
  const common::Flash flash = model.flash.value_or(common::Flash{});
  for (const std::string& name : ctx.in.test_photos) {
    SVBRDF_RETURN_IF_ERROR(ctx.cancel.Check("export: renders"));
    const common::Image* image = model.cameras ? model.cameras->FindImageByName(name) : nullptr;
    if (image == nullptr) {
      summary->warnings.push_back(absl::StrCat("test photo ", name,
                                               ": no camera in the model; "
                                               "not rendered"));
      ctx.report(name);
      continue;
    }
    if (*view_image == nullptr) *view_image = image;
    if (ctx.in.photos_dir.empty()) {
      summary->warnings.push_back("no photo folder given: held-out comparisons skipped");
      break;
    }
    const std::string path = (fs::path(ctx.in.photos_dir) / name).string();
    common::ExifData exif;
    absl::StatusOr<FloatImage> photo = common::ReadImage(path, &exif);
    if (!photo.ok()) {
      summary->warnings.push_back(
          absl::StrCat("test photo ", name, ": ", photo.status().message()));
      ctx.report(name);
      continue;
    }
    HeldOutRender held;
    held.photo = name;
    if (exif.exposure_time_s && exif.f_number && exif.iso && *exif.f_number > 0) {
      held.exposure = *exif.exposure_time_s * *exif.iso / 100.0 / (*exif.f_number * *exif.f_number);
    } else {
      held.exif_missing = true;
      summary->warnings.push_back(absl::StrCat(
          "test photo ", name, ": no ExposureTime/FNumber/ISO in EXIF; rendered with s_k = 1"));
    }
    const Camera& full = model.cameras->cameras.at(image->camera_id);
    // The camera as it sees the stored photo (a photo of another size than the camera model
    // describes is taken as the same view, scaled).
    const Camera at_photo = (photo->width == full.width && photo->height == full.height)
                                ? full
                                : common::ResizedCamera(full, photo->width, photo->height);
    const Camera camera = common::DownscaledToWidth(at_photo, ctx.options.max_width_px);
    const int w = camera.width, h = camera.height;
    const FloatImage small =
        (w == photo->width && h == photo->height) ? *photo : common::Resize(*photo, w, h);
    common::RenderOptions as_photographed = ctx.ro;
    as_photographed.ambient = flash.ambient;  // the room light the photo had
    common::RenderOutput out = ctx.in.renderer.RenderPointLight(
        camera, image->cam_from_world, common::FlashLight(flash, image->cam_from_world),
        as_photographed);
    for (float& v : out.radiance.pixels) v = static_cast<float>(v * held.exposure);
    const FloatImage panel = SideBySide(small, out.radiance, out.coverage, ctx.options.diff_scale,
                                        &held.rmse, &held.saturated_fraction);
    held.file = absl::StrCat("heldout_", Stem(name), ".png");
    SVBRDF_RETURN_IF_ERROR(WritePng(ctx.root / held.file, panel));
    summary->files.push_back(held.file);
    summary->held_out.push_back(held);
    ctx.report(name);
  }
  return absl::OkStatus();
}

// The viewpoint of the orbit and sky renders: `view_image`'s camera, else the model's first
// camera, else a default view from above the object's side.
Viewpoint OrbitViewpoint(const RenderSetOptions& options, const common::NativeModel& model,
                         const common::Image* view_image) {
  Viewpoint view;
  const common::Aabb box = common::BoundingBox(*model.mesh);
  view.center = 0.5 * (box.min + box.max);
  view.radius = std::max(0.5 * box.Diagonal().norm(), 1e-6);
  if (view_image == nullptr && model.cameras && !model.cameras->images.empty()) {
    view_image = &model.cameras->images.begin()->second;
  }
  if (view_image != nullptr) {
    const Camera& full = model.cameras->cameras.at(view_image->camera_id);
    view.camera = common::DownscaledToWidth(full, options.max_width_px);
    view.pose = view_image->cam_from_world;
  } else {
    const int w = std::min(320, options.max_width_px), h = std::max(1, w * 3 / 4);
    const double dist = 3 * view.radius;
    const Vector3d eye =
        view.center + dist * Vector3d(std::cos(-1.0) * std::cos(0.5),
                                      std::sin(-1.0) * std::cos(0.5), std::sin(0.5));
    view.camera = Camera::Pinhole(1, w, h, 0.5 * h / std::tan(std::asin(1 / 3.0) * 1.15));
    view.pose = common::LookAt(eye, view.center, Vector3d::UnitZ());
  }
  return view;
}

// The orbit: options.light_frames renders with a point light circling the object.
absl::Status WriteLightFrames(const RenderContext& ctx, const Viewpoint& view,
                              RenderSetSummary* summary) {
  const RenderSetOptions& options = ctx.options;
  const Vector3d& center = view.center;
  const Vector3d eye = view.pose.Inverse().translation;
  const double start_az = std::atan2(eye.y() - center.y(), eye.x() - center.x());
  const double light_dist = 3 * view.radius, elev = options.light_elevation_deg * kRadPerDeg;
  for (int k = 0; k < options.light_frames; ++k) {
    SVBRDF_RETURN_IF_ERROR(ctx.cancel.Check("export: renders"));
    const double az = start_az + 2 * std::numbers::pi * k / options.light_frames;
    common::PointLight light;
    light.position_in_world =
        center + light_dist * Vector3d(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az),
                                       std::sin(elev));
    light.intensity =
        Rgb::Constant(options.light_white * std::numbers::pi * light_dist * light_dist);
    const common::RenderOutput out =
        ctx.in.renderer.RenderPointLight(view.camera, view.pose, light, ctx.ro);
    const std::string file = absl::StrFormat("light_%02d.png", k);
    SVBRDF_RETURN_IF_ERROR(WritePng(ctx.root / file, out.radiance));
    summary->files.push_back(file);
    ctx.report(file);
  }
  return absl::OkStatus();
}

// The object under a procedural sky (when options.env_samples > 0).
absl::Status WriteSkyRender(const RenderContext& ctx, const Viewpoint& view,
                            RenderSetSummary* summary) {
  const RenderSetOptions& options = ctx.options;
  if (options.env_samples > 0) {
    SVBRDF_RETURN_IF_ERROR(ctx.cancel.Check("export: renders"));
    SVBRDF_ASSIGN_OR_RETURN(const common::EnvironmentMap sky,
                            common::EnvironmentMap::Create(
                                common::MakeProceduralSky(options.env_width, options.env_height)));
    common::RenderOptions eo = ctx.ro;
    eo.env_samples = options.env_samples;
    const common::RenderOutput out =
        ctx.in.renderer.RenderEnvironment(view.camera, view.pose, sky, eo);
    SVBRDF_RETURN_IF_ERROR(WritePng(ctx.root / "sky.png", out.radiance));
    summary->files.push_back("sky.png");
    ctx.report("sky.png");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status RenderSetOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& range, double v) {
    return absl::InvalidArgumentError(
        absl::StrCat("renders.", field, " must be ", range, ", got ", v));
  };
  if (max_width_px < 16 || max_width_px > 8192)
    return bad("max_width_px", "in [16, 8192]", max_width_px);
  if (supersampling < 1 || supersampling > 8)
    return bad("supersampling", "in [1, 8]", supersampling);
  if (!(diff_scale > 0) || !std::isfinite(diff_scale)) return bad("diff_scale", "> 0", diff_scale);
  if (light_frames < 0 || light_frames > 360)
    return bad("light_frames", "in [0, 360]", light_frames);
  if (!(light_elevation_deg > -90 && light_elevation_deg < 90)) {
    return bad("light_elevation_deg", "in (-90, 90)", light_elevation_deg);
  }
  if (!(light_white > 0) || !std::isfinite(light_white))
    return bad("light_white", "> 0", light_white);
  if (env_samples < 0 || env_samples > 4096) return bad("env_samples", "in [0, 4096]", env_samples);
  if (env_width < 2 || env_width > 8192) return bad("env_width", "in [2, 8192]", env_width);
  if (env_height < 1 || env_height > 4096) return bad("env_height", "in [1, 4096]", env_height);
  return absl::OkStatus();
}

FloatImage SideBySide(const FloatImage& photo, const FloatImage& render, const FloatImage& coverage,
                      double diff_scale, double* rmse, double* saturated_fraction) {
  const int w = render.width, h = render.height;
  FloatImage out = FloatImage::Filled(3 * w, h, 3, 0.f);
  // Saturated pixels, grown by kSaturationMarginPx: JPEG's chroma subsampling and ringing pull
  // clipped channels next to a clipped pixel down to ~0.93, so they are not trustworthy either.
  std::vector<char> hot(static_cast<size_t>(w) * h, 0), clipped_mask(hot.size(), 0);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      hot[static_cast<size_t>(y) * w + x] =
          std::max({photo.at(x, y, 0), photo.at(x, y, 1), photo.at(x, y, 2)}) >= kSaturatedLevel;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!hot[static_cast<size_t>(y) * w + x]) continue;
      for (int yy = std::max(0, y - kSaturationMarginPx);
           yy <= std::min(h - 1, y + kSaturationMarginPx); ++yy) {
        for (int xx = std::max(0, x - kSaturationMarginPx);
             xx <= std::min(w - 1, x + kSaturationMarginPx); ++xx) {
          clipped_mask[static_cast<size_t>(yy) * w + xx] = 1;
        }
      }
    }
  }
  double se = 0;
  size_t count = 0, covered = 0, saturated = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float cov = coverage.at(x, y, 0);
      const bool clipped = clipped_mask[static_cast<size_t>(y) * w + x] != 0;
      for (int c = 0; c < 3; ++c) {
        const float p = photo.at(x, y, c), r = render.at(x, y, c);
        out.at(x, y, c) = p;
        out.at(w + x, y, c) = r;
        out.at(2 * w + x, y, c) = cov > 0 ? static_cast<float>(std::abs(p - r) * diff_scale) : 0.f;
        if (cov >= 1 && !clipped) se += double(p - r) * (p - r);
      }
      if (cov > 0 && clipped) {
        out.at(2 * w + x, y, 0) = out.at(2 * w + x, y, 2) = 0.25f;  // dim magenta: saturated
        out.at(2 * w + x, y, 1) = 0.f;
      }
      covered += cov >= 1;
      saturated += cov >= 1 && clipped;
      count += cov >= 1 && !clipped;
    }
  }
  if (rmse != nullptr) *rmse = count > 0 ? std::sqrt(se / (3.0 * count)) : 0.0;
  if (saturated_fraction != nullptr) {
    *saturated_fraction = covered > 0 ? double(saturated) / covered : 0.0;
  }
  return out;
}

absl::StatusOr<RenderSetSummary> WriteRenderSet(const RenderSetOptions& options,
                                                const RenderSetInputs& in,
                                                const std::string& out_dir,
                                                const common::Progress& progress,
                                                const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (!in.model.mesh || !in.model.materials) {
    return absl::InvalidArgumentError("renders: the model needs mesh.ply and materials.json");
  }
  const auto start = std::chrono::steady_clock::now();
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(out_dir, ": cannot create: ", ec.message()));
  const fs::path root(out_dir);
  RenderSetSummary summary;
  common::RenderOptions ro;
  ro.supersampling = options.supersampling;
  ro.seed = options.seed;
  const int total = static_cast<int>(in.test_photos.size()) + options.light_frames +
                    (options.env_samples > 0 ? 1 : 0);
  int done = 0;
  const std::function<void(const std::string&)> report = [&](const std::string& what) {
    ++done;
    progress.Report(common::Stage::kExport, total > 0 ? double(done) / total : 1.0,
                    absl::StrCat("[", done, "/", total, "] ", what));
  };
  const RenderContext ctx{options, in, root, ro, cancel, report};

  const common::Image* view_image = nullptr;
  SVBRDF_RETURN_IF_ERROR(WriteHeldOutComparisons(ctx, &summary, &view_image));
  const Viewpoint view = OrbitViewpoint(options, in.model, view_image);
  SVBRDF_RETURN_IF_ERROR(WriteLightFrames(ctx, view, &summary));
  SVBRDF_RETURN_IF_ERROR(WriteSkyRender(ctx, view, &summary));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace svbrdf::worker
