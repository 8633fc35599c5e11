// The capture simulator's scene description (scene.json, documented in tests/synth/README.md)
// and its built-in presets. Parsing validates every field and names the bad one.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"

namespace svbrdf::synth {

using common::Rgb;

struct ShapeSpec {
  // "sphere", "superellipsoid", "blob", "concave" or "ply".
  std::string type = "blob";
  double radius_m = 0.1;                     // sphere, blob, concave: base radius
  Eigen::Vector3d radii_m{0.1, 0.08, 0.09};  // superellipsoid
  double exponent = 0.7;                     // superellipsoid shape exponent (1 = ellipsoid)
  int subdivisions = 6;                      // icosphere levels: 20 * 4^n triangles
  int octaves = 3;                           // blob: bump octaves
  int bumps_per_octave = 6;                  // blob
  double bump_width_deg = 35;                // blob: widest bumps
  double bump_height = 0.12;                 // blob: relative height of the widest bumps
  int dents = 8;                             // concave
  double dent_depth = 0.25;                  // concave: relative depth
  std::string ply_path;     // ply: mesh file (resolved against the scene file's folder)
  double ply_size_m = 0.2;  // ply: rescaled so its bbox diagonal is this
};

struct BasisSpec {
  std::string name;
  Rgb diffuse = Rgb::Constant(0.5);
  // Analytic lobe ("ggx" or "beckmann") with roughness alpha and normal-incidence scale, or a
  // table given explicitly (num_bins RGB entries).
  std::string lobe = "ggx";
  double roughness = 0.3;
  Rgb specular_scale = Rgb::Constant(0.04);
  std::vector<Rgb> table;
};

struct MaterialSpec {
  common::LobeModel model;
  std::vector<BasisSpec> bases;
  // Spatial layout: B smooth noise fields, soft-maxed into weights. `feature_size_m` sets the
  // size of the regions; `detail` adds high-frequency mixing (texture for SfM to match) with
  // cells of `detail_size_m`; `sharpness` (>= 1) sharpens region boundaries.
  double feature_size_m = 0.04;
  double detail_size_m = 0.004;
  double detail_strength = 0.6;
  int detail_octaves = 2;  // fBm octaves of the detail (each halves the size)
  double sharpness = 6;
};

struct CaptureSpec {
  int photos = 30;
  int width = 320;
  int height = 240;
  double focal_35mm = 35;  // field of view as a 35 mm-equivalent; focal_px = f35 * max(w,h) / 36
  double focal_mm = 4.3;   // EXIF FocalLength (phone-like); sensor = 36 mm * focal_mm / f35
  // Which EXIF tags carry the focal length: "35mm" (FocalLengthIn35mmFilm and FocalLength, as
  // phones), "focal_plane" (FocalLength, FocalPlaneX/YResolution in focal_plane_unit and
  // PixelX/YDimension, as cameras without a 35 mm tag) or "none" (no focal length at all).
  std::string exif_focal = "35mm";
  int focal_plane_unit = 3;  // FocalPlaneResolutionUnit written: 2 inch, 3 cm, 4 mm
  double radial_k = 0.0;     // SIMPLE_RADIAL k of the true camera, applied to the photos
  // Fraction of the photos shot in portrait (camera rolled by 90 degrees), chosen at random.
  double portrait_fraction = 0;
  // Portrait photos are stored as the sensor's landscape pixels with EXIF Orientation 6, as
  // cameras and phones write them (true: the truth describes the upright image, a second camera
  // of height x width), or sideways without a tag (false, as rodin-a: the landscape camera).
  bool portrait_tag = true;
  double distance_min = 2.5;  // camera distance, in units of the object's bounding radius
  double distance_max = 3.5;
  double elevation_min_deg = -10;  // camera height as elevation above the object's equator
  double elevation_max_deg = 45;
  double azimuth_jitter_deg = 4;
  double look_noise_deg = 2;        // look-at target noise, as an angle
  double roll_deg = 8;              // random roll, uniform in +-roll
  double exposure_variation = 0.3;  // fraction of photos with another shutter/ISO
  double exposure_time_s = 1.0 / 60;
  double f_number = 2.0;
  double iso = 100;
  Eigen::Vector3d flash_offset_m{0.012, -0.006, 0.0};  // flash in the camera frame
  double flash_falloff_exponent = 0;                   // cos^p beam
  // Exposure target: a white Lambertian facing the camera at the mean distance maps to this.
  double target_white = 0.5;
  double vignetting = 0;       // 1 - v * (r / r_corner)^2 falloff
  double shot_noise = 0.0005;  // variance per unit signal at ISO 100
  double read_noise = 0.002;   // standard deviation, linear units
  int jpeg_quality = 92;
  // "jpeg" (8-bit sRGB, clipped at white, as most cameras) or "exr" (linear 32-bit float, not
  // clipped: what merging an exposure bracket or a camera's RAW gives).
  std::string format = "jpeg";
  int supersampling = 2;
  std::string make = "SynthCam";
  std::string model = "Flash One";
};

// A room around the object, off by default (the presets tiny..bench have none: a black
// background). The object rests on the floor, which is the support plane z = the object's lowest
// point (minus `sink`); four walls and an optional ceiling make an axis-aligned box around it.
// Room surfaces are Lambertian with procedural albedo textures (the floor may add a small GGX
// lobe); they are lit by the flash (inverse square, beam falloff, the object's shadow) and by
// the room light, a uniform ambient radiance that also lights the object (tests/synth/README.md).
struct FloorSpec {
  // Parquet: rows of planks along x, staggered per row, each plank its own tone, with grain.
  Rgb albedo{0.55, 0.38, 0.22};   // mean plank albedo, linear RGB in [0, 1]
  double albedo_variation = 0.3;  // relative spread of plank tones (0 = all alike), [0, 0.9]
  double plank_width_m = 0.07;    // across a plank (y)
  double plank_length_m = 0.42;   // along a plank (x)
  double gap_m = 0.002;           // dark joint between planks (albedo x 0.3); 0 = none
  double grain_size_m = 0.003;    // grain cells across the plank; 8x longer along it
  double grain_strength = 0.6;    // relative albedo modulation by grain and pores, [0, 1]
  double specular_scale = 0.02;   // normal-incidence reflectance of a GGX lobe; 0 = matte
  double roughness = 0.25;        // GGX alpha of that lobe, (0.01, 1]
};

struct WallSpec {
  Rgb albedo{0.72, 0.70, 0.64};       // plaster above the dado rail, linear RGB in [0, 1]
  Rgb dado_albedo{0.30, 0.36, 0.42};  // panelled band below the rail
  double dado_height = 0.3;           // rail height as a fraction of the wall height, [0, 1]
  double mottling_size_m = 0.04;      // plaster mottling (fBm) cell size
  double mottling_strength = 0.15;    // relative albedo modulation, [0, 1]
  int paintings = 3;                  // framed pictures per wall (procedural), 0..20
  Rgb ceiling_albedo{0.80, 0.80, 0.78};
};

struct RoomSpec {
  bool enabled = false;
  // Box size, in bounding radii of the object (as capture.distance_*), from the object's centre:
  // walls at x, y = +-wall_distance; the ceiling `height` above the floor.
  double wall_distance = 8;
  double height = 10;
  bool ceiling = true;  // false: open above the walls (black there)
  double sink = 0;      // depth of the object below the floor, in bounding radii, [0, 1)
  // Room light: the linear pixel value a white Lambertian gets from it alone at the base
  // exposure (as capture.target_white is for the flash). Independent of the flash and of r.
  Rgb ambient{0.03, 0.027, 0.024};
  // Every camera must stay this far from floor, walls and ceiling (bounding radii).
  double camera_clearance = 0.3;
  FloorSpec floor;
  WallSpec walls;
};

struct SceneSpec {
  unsigned seed = 1;
  ShapeSpec shape;
  MaterialSpec materials;
  CaptureSpec capture;
  RoomSpec room;
};

// Parses a scene.json file. Errors name the file and the field ("scene.json: shape.radius_m must
// be > 0, got -1").
absl::StatusOr<SceneSpec> ReadSceneFile(const std::string& path);
// Parses JSON text; `source` names it in errors. `base_dir` resolves relative ply paths.
absl::StatusOr<SceneSpec> ParseScene(const std::string& json_text, const std::string& source,
                                     const std::string& base_dir = ".");
// Presets: "tiny", "small", "demo", "bench", "room". Unknown names list the known ones.
absl::StatusOr<SceneSpec> PresetScene(const std::string& name);
std::vector<std::string> PresetNames();
// The scene as JSON (all fields, defaults filled in), e.g. to store beside the output.
std::string SceneToJson(const SceneSpec& scene);
// Checks ranges; names the bad field.
absl::Status ValidateScene(const SceneSpec& scene);

}  // namespace svbrdf::synth
