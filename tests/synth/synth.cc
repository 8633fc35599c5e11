#include "tests/synth/synth.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/image/image_io.h"
#include "common/logging/logging.h"
#include "common/mesh/ply.h"
#include "common/render/render.h"
#include "common/shapes/shapes.h"
#include "common/status/status_macros.h"
#include "tests/synth/noise.h"
#include "tests/synth/room.h"

namespace svbrdf::synth {
namespace {

namespace fs = std::filesystem;
using common::Camera;
using common::CameraModel;
using common::Mesh;
using common::Rigid3d;
constexpr double kDegToRad = std::numbers::pi / 180.0;

absl::StatusOr<Mesh> BuildShape(const SceneSpec& scene) {
  const ShapeSpec& s = scene.shape;
  Mesh mesh;
  if (s.type == "sphere") {
    mesh = common::MakeIcosphere(s.radius_m, s.subdivisions);
  } else if (s.type == "superellipsoid") {
    mesh = common::MakeSuperellipsoid(s.radii_m, s.exponent, s.subdivisions);
  } else if (s.type == "blob") {
    mesh = common::MakeBlob(s.radius_m,
                            common::RandomBumps(scene.seed, s.octaves, s.bumps_per_octave,
                                                s.bump_width_deg * kDegToRad, s.bump_height),
                            s.subdivisions);
  } else if (s.type == "concave") {
    mesh = common::MakeConcave(s.radius_m, s.dents, s.dent_depth, s.subdivisions);
  } else if (s.type == "ply") {
    auto read = common::ReadPly(s.ply_path);
    if (!read.ok()) {
      return common::Annotate(read.status(), "shape.ply_path");
    }
    mesh = std::move(*read);
    mesh.vertex_properties.clear();
    if (mesh.NumTriangles() == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("shape.ply_path: ", s.ply_path, " has no triangles; give a surface mesh"));
    }
    const common::Aabb box = common::BoundingBox(mesh);
    const double scale = s.ply_size_m / std::max(box.Diagonal().norm(), 1e-12);
    for (auto& p : mesh.positions) p *= scale;
    if (mesh.normals.size() != mesh.positions.size())
      mesh.normals = common::ComputeVertexNormals(mesh);
  } else {
    return absl::InvalidArgumentError(absl::StrCat("shape.type \"", s.type, "\" is not supported"));
  }
  // Centre the object at the origin.
  const common::Aabb box = common::BoundingBox(mesh);
  const Eigen::Vector3d centre = 0.5 * (box.min + box.max);
  for (auto& p : mesh.positions) p -= centre;
  return mesh;
}

common::Materials BuildMaterials(const MaterialSpec& spec) {
  common::Materials m;
  m.model = spec.model;
  for (const BasisSpec& b : spec.bases) {
    common::BasisBrdf basis;
    basis.diffuse = b.diffuse;
    basis.specular = b.table.empty()
                         ? common::TabulateLobe(b.lobe == "ggx" ? common::AnalyticLobe::kGgx
                                                                : common::AnalyticLobe::kBeckmann,
                                                b.roughness, b.specular_scale, m.model)
                         : b.table;
    m.bases.push_back(std::move(basis));
  }
  return m;
}

// Soft-maxed noise fields: smooth regions plus high-frequency mixing for texture.
void AssignWeights(const MaterialSpec& spec, unsigned seed, Mesh* mesh) {
  const size_t nb = spec.bases.size(), nv = mesh->NumVertices();
  std::vector<common::VertexProperty> props(nb);
  for (size_t b = 0; b < nb; ++b) {
    props[b].name = absl::StrCat("w", b);
    props[b].values.resize(nv);
  }
  std::vector<double> field(nb);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d& p = mesh->positions[v];
    double max_field = -1e300;
    for (size_t b = 0; b < nb; ++b) {
      const uint64_t salt = seed * 1000003ULL + b * 7919ULL;
      field[b] = Fbm(p / spec.feature_size_m, salt, 3) +
                 spec.detail_strength * Fbm(p / spec.detail_size_m, salt + 17, spec.detail_octaves);
      max_field = std::max(max_field, field[b]);
    }
    double sum = 0;
    for (size_t b = 0; b < nb; ++b) {
      field[b] = std::exp(spec.sharpness * (field[b] - max_field));
      sum += field[b];
    }
    for (size_t b = 0; b < nb; ++b) props[b].values[v] = static_cast<float>(field[b] / sum);
  }
  mesh->vertex_properties = std::move(props);
}

struct Shot {
  Rigid3d cam_from_world;  // of the sensor's (landscape) image, as rendered
  PhotoExposure exposure;
  bool portrait = false;  // camera rolled by 90 degrees
};

// For a photo stored with EXIF Orientation 6 (shown turned 90 degrees clockwise): upright pixel
// (x_u, y_u) = (H - y_s, x_s) of stored pixel (x_s, y_s) in a W x H image, so in camera
// coordinates (x right, y down) upright = (-y_stored, x_stored, z).
const Eigen::Quaterniond& UprightFromStoredCam() {
  static const Eigen::Quaterniond rotation(
      Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()));
  return rotation;
}

// The true camera of the upright image of a tagged portrait photo: `camera` turned by 90 degrees
// (radial distortion is unchanged by the turn).
Camera PortraitCamera(const Camera& camera) {
  Camera portrait = camera;
  portrait.camera_id = 2;
  portrait.width = camera.height;
  portrait.height = camera.width;
  portrait.params[1] = camera.params[2];
  portrait.params[2] = camera.params[1];
  return portrait;
}

// Camera path: a ring around the object with a slow up-and-down, jittered like a hand-held
// walk-around; distances, look-at target and roll vary per shot.
std::vector<Shot> PlanShots(const SceneSpec& scene, double bounding_radius) {
  const CaptureSpec& c = scene.capture;
  std::mt19937 rng(scene.seed * 7 + 3);
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> gauss(0, 1);
  // Portrait shots from a generator of their own, so that the other draws stay as they were.
  std::mt19937 portrait_rng(scene.seed * 11 + 5);
  std::vector<Shot> shots;
  for (int k = 0; k < c.photos; ++k) {
    const double azimuth =
        2 * std::numbers::pi * k / c.photos + c.azimuth_jitter_deg * kDegToRad * gauss(rng);
    const double wave = 0.5 + 0.5 * std::sin(2 * std::numbers::pi * k / c.photos + 0.7);
    const double elevation =
        (c.elevation_min_deg + (c.elevation_max_deg - c.elevation_min_deg) *
                                   std::clamp(wave + 0.1 * gauss(rng), 0.0, 1.0)) *
        kDegToRad;
    const double distance =
        bounding_radius * (c.distance_min + (c.distance_max - c.distance_min) * u01(rng));
    const Eigen::Vector3d eye =
        distance * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                   std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    const Eigen::Vector3d target = distance * std::tan(c.look_noise_deg * kDegToRad) *
                                   Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)) /
                                   std::sqrt(3.0);
    const double roll = c.roll_deg * kDegToRad * (2 * u01(rng) - 1);
    Shot shot;
    shot.portrait = u01(portrait_rng) < c.portrait_fraction;
    shot.cam_from_world = common::LookAt(eye, target, Eigen::Vector3d::UnitZ(),
                                         roll + (shot.portrait ? std::numbers::pi / 2 : 0.0));
    shot.exposure = {c.exposure_time_s, c.f_number, c.iso};
    if (u01(rng) < c.exposure_variation) {
      switch (static_cast<int>(u01(rng) * 3)) {
        case 0:
          shot.exposure.iso *= 2;
          break;
        case 1:
          shot.exposure.exposure_time_s /= 2;
          break;
        default:
          shot.exposure.exposure_time_s *= 2;
          break;
      }
    }
    shots.push_back(shot);
  }
  return shots;
}

// The EXIF block of one photo: exposure, camera, the focal tags capture.exif_focal asks for and
// the orientation of a tagged portrait shot.
common::ExifData PhotoExif(const CaptureSpec& c, const Shot& shot) {
  common::ExifData exif;
  exif.exposure_time_s = shot.exposure.exposure_time_s;
  exif.f_number = shot.exposure.f_number;
  exif.iso = shot.exposure.iso;
  exif.make = c.make;
  exif.model = c.model;
  exif.orientation = shot.portrait && c.portrait_tag ? 6 : 1;
  if (c.exif_focal == "35mm") {
    exif.focal_length_mm = c.focal_mm;
    exif.focal_length_35mm = c.focal_35mm;
  } else if (c.exif_focal == "focal_plane") {
    exif.focal_length_mm = c.focal_mm;
    // Square pixels: the sensor's longer side (36 mm / crop factor) holds max(w, h) pixels.
    const double sensor_mm = 36.0 * c.focal_mm / c.focal_35mm;
    const double mm_per_unit = c.focal_plane_unit == 2 ? 25.4 : c.focal_plane_unit == 3 ? 10 : 1;
    const double px_per_unit = std::max(c.width, c.height) / sensor_mm * mm_per_unit;
    exif.focal_plane_x_resolution = px_per_unit;
    exif.focal_plane_y_resolution = px_per_unit;
    exif.focal_plane_resolution_unit = c.focal_plane_unit;
    exif.pixel_x_dimension = c.width;
    exif.pixel_y_dimension = c.height;
  }
  return exif;
}

double BoundingRadius(const Mesh& mesh) {
  double r = 0;
  for (const auto& p : mesh.positions) r = std::max(r, p.norm());
  return r;
}

std::string PhotoName(const CaptureSpec& capture, int k) {
  return absl::StrFormat("IMG_%04d.%s", k + 1, capture.format == "exr" ? "exr" : "jpg");
}

// The room around the object: its floor touches the object's lowest point (less room.sink).
Room MakeRoom(const SceneSpec& scene, const Mesh& object) {
  double min_z = std::numeric_limits<double>::infinity();
  for (const auto& p : object.positions) min_z = std::min(min_z, p.z());
  return Room(scene.room, min_z, BoundingRadius(object), scene.seed, scene.materials.model);
}

// L_a: the room light's radiance in the flash's units, so that a white Lambertian (radiance
// 1 * L_a) reaches room.ambient at the base exposure.
Rgb AmbientRadiance(const SceneSpec& scene) {
  const CaptureSpec& c = scene.capture;
  return scene.room.ambient / PhotoExposure{c.exposure_time_s, c.f_number, c.iso}.Scale();
}

// Every camera stays room.camera_clearance away from the floor, walls and ceiling; the error
// names the photo and the field to change.
absl::Status CheckCamerasInRoom(const SceneSpec& scene, const Room& room,
                                const std::vector<Shot>& shots, double radius) {
  const double clearance_m = scene.room.camera_clearance * radius;
  for (size_t k = 0; k < shots.size(); ++k) {
    const Eigen::Vector3d eye = shots[k].cam_from_world.Inverse().translation;
    RoomSurface nearest = RoomSurface::kNone;
    const double d = room.Clearance(eye, &nearest);
    if (d >= clearance_m) continue;
    const char* what = "floor";
    const char* advice = "raise capture.elevation_min_deg or lower room.sink";
    if (nearest == RoomSurface::kWall) {
      what = "nearest wall";
      advice = "raise room.wall_distance or lower capture.distance_max";
    } else if (nearest == RoomSurface::kCeiling) {
      what = "ceiling";
      advice = "raise room.height or lower capture.elevation_max_deg";
    }
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: the camera is %.3f m %s the %s, closer than room.camera_clearance (%.3f m); %s",
        PhotoName(scene.capture, static_cast<int>(k)), std::abs(d), d < 0 ? "beyond" : "from", what,
        clearance_m, advice));
  }
  return absl::OkStatus();
}

// truth/room.ply (floor, walls, ceiling; inward normals) and truth/room.json (the support
// plane and the room box in the truth frame, the room light).
absl::Status WriteRoomTruth(const fs::path& truth_dir, const Room& room, const Rgb& ambient) {
  SVBRDF_RETURN_IF_ERROR(common::WritePly((truth_dir / "room.ply").string(), room.ToMesh()));
  const auto vec = [](const Eigen::Vector3d& v) {
    return nlohmann::json::array({v[0], v[1], v[2]});
  };
  const Rgb& pixel = room.spec().ambient;
  const nlohmann::json j = {
      {"format", "svbrdf.synth.room.v1"},
      {"frame", "truth (the frame of sparse/ and mesh.ply), metres"},
      {"support_plane",
       {{"normal", {0.0, 0.0, 1.0}},
        {"offset", -room.floor_z()},
        {"comment", "points x on the plane: normal . x + offset = 0; the object is above it"}}},
      {"box_min", vec(room.box_min())},
      {"box_max", vec(room.box_max())},
      {"ceiling", room.spec().ceiling},
      {"room_mesh", "room.ply"},
      {"ambient_pixel_white", {pixel[0], pixel[1], pixel[2]}},
      {"ambient_radiance", {ambient[0], ambient[1], ambient[2]}},
  };
  std::ofstream out(truth_dir / "room.json");
  out << j.dump(2) << "\n";
  if (!out) {
    return absl::InternalError(
        absl::StrCat((truth_dir / "room.json").string(), ": cannot write; check the disk"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<common::NativeModel> BuildTruth(const SceneSpec& scene) {
  SVBRDF_RETURN_IF_ERROR(ValidateScene(scene));
  SVBRDF_ASSIGN_OR_RETURN(Mesh mesh, BuildShape(scene));
  AssignWeights(scene.materials, scene.seed, &mesh);
  common::NativeModel truth;
  truth.materials = BuildMaterials(scene.materials);
  for (const BasisSpec& b : scene.materials.bases) truth.basis_names.push_back(b.name);

  const CaptureSpec& c = scene.capture;
  const double radius = BoundingRadius(mesh);
  Camera camera;
  camera.camera_id = 1;
  camera.model = CameraModel::kSimpleRadial;
  camera.width = c.width;
  camera.height = c.height;
  const double focal_px = c.focal_35mm * std::max(c.width, c.height) / 36.0;
  camera.params = {focal_px, c.width / 2.0, c.height / 2.0, c.radial_k};

  common::SparseModel sparse;
  sparse.cameras[1] = camera;
  const std::vector<Shot> shots = PlanShots(scene, radius);
  for (int k = 0; k < c.photos; ++k) {
    common::Image image;
    image.image_id = k + 1;
    image.camera_id = 1;
    image.name = PhotoName(c, k);
    image.cam_from_world = shots[k].cam_from_world;
    if (shots[k].portrait && c.portrait_tag) {
      // What the pipeline sees after turning the photo upright.
      sparse.cameras[2] = PortraitCamera(camera);
      image.camera_id = 2;
      image.cam_from_world.rotation = UprightFromStoredCam() * image.cam_from_world.rotation;
      image.cam_from_world.translation = UprightFromStoredCam() * image.cam_from_world.translation;
    }
    sparse.images[image.image_id] = image;
  }
  truth.cameras = std::move(sparse);
  if (scene.room.enabled) {
    SVBRDF_RETURN_IF_ERROR(CheckCamerasInRoom(scene, MakeRoom(scene, mesh), shots, radius));
  }

  // Flash: exposed so that a white Lambertian facing the camera at the mean distance reaches
  // target_white at the base exposure: s * (1/pi) * I / d^2 = target.
  common::Flash flash;
  flash.position_in_cam = c.flash_offset_m;
  flash.falloff_exponent = c.flash_falloff_exponent;
  flash.vignetting = c.vignetting;
  const double d_mean = radius * 0.5 * (c.distance_min + c.distance_max);
  const double s_base = PhotoExposure{c.exposure_time_s, c.f_number, c.iso}.Scale();
  flash.intensity =
      common::Rgb::Constant(c.target_white * std::numbers::pi * d_mean * d_mean / s_base);
  truth.flash = flash;
  truth.mesh = std::move(mesh);
  return truth;
}

absl::StatusOr<SynthSummary> Synthesize(const SceneSpec& scene, const std::string& out_dir,
                                        const std::function<void(int, int)>& progress) {
  auto log = common::GetLogger("synth");
  SVBRDF_ASSIGN_OR_RETURN(common::NativeModel truth, BuildTruth(scene));
  const fs::path root(out_dir), photos = root / "photos";
  std::error_code ec;
  fs::create_directories(photos, ec);
  if (ec)
    return absl::InternalError(absl::StrCat(photos.string(), ": cannot create: ", ec.message()));
  SVBRDF_RETURN_IF_ERROR(common::WriteNativeModel((root / "truth").string(), truth));
  {
    std::ofstream out(root / "scene.json");
    out << SceneToJson(scene);
  }
  std::optional<Room> room;  // none: a black background, as without a room section
  if (scene.room.enabled) {
    room.emplace(MakeRoom(scene, *truth.mesh));
    SVBRDF_RETURN_IF_ERROR(WriteRoomTruth(root / "truth", *room, AmbientRadiance(scene)));
  }

  SVBRDF_ASSIGN_OR_RETURN(auto renderer, common::Renderer::Create(*truth.mesh, *truth.materials));
  const CaptureSpec& c = scene.capture;
  const std::vector<Shot> shots = PlanShots(scene, BoundingRadius(*truth.mesh));
  const Camera& camera = truth.cameras->cameras.at(1);
  common::RenderOptions options;
  options.supersampling = c.supersampling;
  options.seed = scene.seed;

  SynthSummary summary;
  summary.vertices = static_cast<int>(truth.mesh->NumVertices());
  summary.triangles = static_cast<int>(truth.mesh->NumTriangles());
  const auto start = std::chrono::steady_clock::now();
  size_t object_pixels = 0, saturated = 0;
  // A linear float photo has no white to clip at.
  const double white = c.format == "exr" ? std::numeric_limits<double>::infinity() : 1.0;
  for (int k = 0; k < c.photos; ++k) {
    const Shot& shot = shots[k];
    const common::PointLight light = common::FlashLight(*truth.flash, shot.cam_from_world);
    common::RenderOutput out =
        room ? RenderWithRoom({renderer.get(), &*room, &camera, shot.cam_from_world, light,
                               AmbientRadiance(scene)},
                              options)
             : renderer->RenderPointLight(camera, shot.cam_from_world, light, options);
    // Sensor: exposure, vignetting, shot + read noise, clipping. Noise is seeded per photo.
    std::mt19937 rng(scene.seed * 1315423911u + k);
    std::normal_distribution<float> gauss(0.f, 1.f);
    const double s = shot.exposure.Scale();
    const double gain = shot.exposure.iso / 100.0;
    common::FloatImage& img = out.radiance;
    for (int y = 0; y < img.height; ++y) {
      for (int x = 0; x < img.width; ++x) {
        const double vignette =
            common::VignetteFactor(c.vignetting, c.width, c.height, x + 0.5, y + 0.5);
        bool clipped = false;
        for (int ch = 0; ch < 3; ++ch) {
          float& v = img.at(x, y, ch);
          const double signal = std::max(0.0, v * s * vignette);
          const double sigma =
              std::sqrt(c.shot_noise * gain * signal + c.read_noise * c.read_noise);
          const double noisy = signal + sigma * gauss(rng);
          clipped |= noisy >= white;
          v = static_cast<float>(std::clamp(noisy, 0.0, white));
        }
        if (out.coverage.pixels[static_cast<size_t>(y) * img.width + x] > 0) {
          ++object_pixels;
          saturated += clipped;
        }
      }
    }
    common::ExifData exif = PhotoExif(c, shot);
    common::WriteOptions write;
    write.jpeg_quality = c.jpeg_quality;
    write.exif = exif;
    SVBRDF_RETURN_IF_ERROR(common::WriteImage((photos / PhotoName(c, k)).string(), img, write));
    ++summary.photos;
    if (progress) progress(k + 1, c.photos);
  }
  summary.render_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.saturated_fraction = object_pixels ? static_cast<double>(saturated) / object_pixels : 0;
  log->info(
      "wrote {} photos of {}x{} ({} triangles) to {} in {:.1f} s; {:.2f}% of object pixels "
      "saturated",
      summary.photos, c.width, c.height, summary.triangles, photos.string(), summary.render_seconds,
      100 * summary.saturated_fraction);
  return summary;
}

}  // namespace svbrdf::synth
