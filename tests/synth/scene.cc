#include "tests/synth/scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/status/status_macros.h"

namespace svbrdf::synth {
namespace {

using nlohmann::json;
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

absl::Status FieldError(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, " ", what));
}

// Reads j[key] into *out when present, checking its JSON type; `path` names the field.
template <typename T>
absl::Status Get(const json& j, const std::string& key, const std::string& path, T* out) {
  if (!j.contains(key)) return absl::OkStatus();
  const json& v = j[key];
  const std::string field = path.empty() ? key : absl::StrCat(path, ".", key);
  if constexpr (std::is_same_v<T, std::string>) {
    if (!v.is_string()) return FieldError(field, "must be a string");
  } else if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) return FieldError(field, "must be true or false");
  } else if constexpr (std::is_integral_v<T>) {
    if (!v.is_number_integer()) return FieldError(field, "must be an integer");
  } else {
    if (!v.is_number()) return FieldError(field, "must be a number");
  }
  *out = v.get<T>();
  return absl::OkStatus();
}

absl::Status GetVec3(const json& j, const std::string& key, const std::string& path,
                     Eigen::Vector3d* out) {
  if (!j.contains(key)) return absl::OkStatus();
  const json& v = j[key];
  const std::string field = absl::StrCat(path, ".", key);
  if (!v.is_array() || v.size() != 3) return FieldError(field, "must be an array of 3 numbers");
  for (int k = 0; k < 3; ++k) {
    if (!v[k].is_number()) return FieldError(absl::StrCat(field, "[", k, "]"), "must be a number");
    (*out)[k] = v[k].get<double>();
  }
  return absl::OkStatus();
}

absl::Status GetRgb(const json& j, const std::string& key, const std::string& path, Rgb* out) {
  Eigen::Vector3d v = out->matrix();
  SVBRDF_RETURN_IF_ERROR(GetVec3(j, key, path, &v));
  *out = v.array();
  return absl::OkStatus();
}

absl::Status ObjectOrAbsent(const json& j, const std::string& key) {
  if (j.contains(key) && !j[key].is_object()) return FieldError(key, "must be an object");
  return absl::OkStatus();
}

absl::Status ParseShape(const json& j, const std::string& base_dir, ShapeSpec* s) {
  const std::string p = "shape";
  SVBRDF_RETURN_IF_ERROR(Get(j, "type", p, &s->type));
  SVBRDF_RETURN_IF_ERROR(Get(j, "radius_m", p, &s->radius_m));
  SVBRDF_RETURN_IF_ERROR(GetVec3(j, "radii_m", p, &s->radii_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "exponent", p, &s->exponent));
  SVBRDF_RETURN_IF_ERROR(Get(j, "subdivisions", p, &s->subdivisions));
  SVBRDF_RETURN_IF_ERROR(Get(j, "octaves", p, &s->octaves));
  SVBRDF_RETURN_IF_ERROR(Get(j, "bumps_per_octave", p, &s->bumps_per_octave));
  SVBRDF_RETURN_IF_ERROR(Get(j, "bump_width_deg", p, &s->bump_width_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "bump_height", p, &s->bump_height));
  SVBRDF_RETURN_IF_ERROR(Get(j, "dents", p, &s->dents));
  SVBRDF_RETURN_IF_ERROR(Get(j, "dent_depth", p, &s->dent_depth));
  SVBRDF_RETURN_IF_ERROR(Get(j, "ply_path", p, &s->ply_path));
  SVBRDF_RETURN_IF_ERROR(Get(j, "ply_size_m", p, &s->ply_size_m));
  if (!s->ply_path.empty() && std::filesystem::path(s->ply_path).is_relative()) {
    s->ply_path = (std::filesystem::path(base_dir) / s->ply_path).string();
  }
  return absl::OkStatus();
}

absl::Status ParseMaterials(const json& j, MaterialSpec* m) {
  const std::string p = "materials";
  SVBRDF_RETURN_IF_ERROR(Get(j, "feature_size_m", p, &m->feature_size_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "detail_size_m", p, &m->detail_size_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "detail_strength", p, &m->detail_strength));
  SVBRDF_RETURN_IF_ERROR(Get(j, "detail_octaves", p, &m->detail_octaves));
  SVBRDF_RETURN_IF_ERROR(Get(j, "sharpness", p, &m->sharpness));
  if (j.contains("model")) {
    const json& jm = j["model"];
    if (!jm.is_object()) return FieldError("materials.model", "must be an object");
    SVBRDF_RETURN_IF_ERROR(Get(jm, "num_bins", "materials.model", &m->model.num_bins));
    double theta_max_deg = m->model.theta_max_rad * kDegPerRad;
    SVBRDF_RETURN_IF_ERROR(Get(jm, "theta_max_deg", "materials.model", &theta_max_deg));
    m->model.theta_max_rad = theta_max_deg / kDegPerRad;
    SVBRDF_RETURN_IF_ERROR(Get(jm, "f0", "materials.model", &m->model.f0));
  }
  if (j.contains("bases")) {
    if (!j["bases"].is_array()) return FieldError("materials.bases", "must be an array");
    m->bases.clear();
    for (size_t b = 0; b < j["bases"].size(); ++b) {
      const json& jb = j["bases"][b];
      const std::string bp = absl::StrCat("materials.bases[", b, "]");
      if (!jb.is_object()) return FieldError(bp, "must be an object");
      BasisSpec basis;
      basis.name = absl::StrCat("basis", b);
      SVBRDF_RETURN_IF_ERROR(Get(jb, "name", bp, &basis.name));
      SVBRDF_RETURN_IF_ERROR(GetRgb(jb, "diffuse", bp, &basis.diffuse));
      if (jb.contains("specular")) {
        const json& js = jb["specular"];
        const std::string sp = bp + ".specular";
        if (js.is_array()) {  // explicit table
          for (size_t k = 0; k < js.size(); ++k) {
            Eigen::Vector3d v;
            json wrap = {{"v", js[k]}};
            SVBRDF_RETURN_IF_ERROR(GetVec3(wrap, "v", absl::StrCat(sp, "[", k, "]"), &v));
            basis.table.push_back(v.array());
          }
        } else if (js.is_object()) {
          SVBRDF_RETURN_IF_ERROR(Get(js, "type", sp, &basis.lobe));
          SVBRDF_RETURN_IF_ERROR(Get(js, "roughness", sp, &basis.roughness));
          SVBRDF_RETURN_IF_ERROR(GetRgb(js, "scale", sp, &basis.specular_scale));
        } else {
          return FieldError(sp,
                            "must be an object {type, roughness, scale} or a table of RGB values");
        }
      }
      m->bases.push_back(std::move(basis));
    }
  }
  return absl::OkStatus();
}

absl::Status ParseCapture(const json& j, CaptureSpec* c) {
  const std::string p = "capture";
  SVBRDF_RETURN_IF_ERROR(Get(j, "photos", p, &c->photos));
  SVBRDF_RETURN_IF_ERROR(Get(j, "width", p, &c->width));
  SVBRDF_RETURN_IF_ERROR(Get(j, "height", p, &c->height));
  SVBRDF_RETURN_IF_ERROR(Get(j, "focal_35mm", p, &c->focal_35mm));
  SVBRDF_RETURN_IF_ERROR(Get(j, "focal_mm", p, &c->focal_mm));
  SVBRDF_RETURN_IF_ERROR(Get(j, "exif_focal", p, &c->exif_focal));
  SVBRDF_RETURN_IF_ERROR(Get(j, "focal_plane_unit", p, &c->focal_plane_unit));
  SVBRDF_RETURN_IF_ERROR(Get(j, "radial_k", p, &c->radial_k));
  SVBRDF_RETURN_IF_ERROR(Get(j, "portrait_fraction", p, &c->portrait_fraction));
  SVBRDF_RETURN_IF_ERROR(Get(j, "portrait_tag", p, &c->portrait_tag));
  SVBRDF_RETURN_IF_ERROR(Get(j, "distance_min", p, &c->distance_min));
  SVBRDF_RETURN_IF_ERROR(Get(j, "distance_max", p, &c->distance_max));
  SVBRDF_RETURN_IF_ERROR(Get(j, "elevation_min_deg", p, &c->elevation_min_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "elevation_max_deg", p, &c->elevation_max_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "azimuth_jitter_deg", p, &c->azimuth_jitter_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "look_noise_deg", p, &c->look_noise_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "roll_deg", p, &c->roll_deg));
  SVBRDF_RETURN_IF_ERROR(Get(j, "exposure_variation", p, &c->exposure_variation));
  SVBRDF_RETURN_IF_ERROR(Get(j, "exposure_time_s", p, &c->exposure_time_s));
  SVBRDF_RETURN_IF_ERROR(Get(j, "f_number", p, &c->f_number));
  SVBRDF_RETURN_IF_ERROR(Get(j, "iso", p, &c->iso));
  SVBRDF_RETURN_IF_ERROR(GetVec3(j, "flash_offset_m", p, &c->flash_offset_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "flash_falloff_exponent", p, &c->flash_falloff_exponent));
  SVBRDF_RETURN_IF_ERROR(Get(j, "target_white", p, &c->target_white));
  SVBRDF_RETURN_IF_ERROR(Get(j, "vignetting", p, &c->vignetting));
  SVBRDF_RETURN_IF_ERROR(Get(j, "shot_noise", p, &c->shot_noise));
  SVBRDF_RETURN_IF_ERROR(Get(j, "read_noise", p, &c->read_noise));
  SVBRDF_RETURN_IF_ERROR(Get(j, "jpeg_quality", p, &c->jpeg_quality));
  SVBRDF_RETURN_IF_ERROR(Get(j, "format", p, &c->format));
  SVBRDF_RETURN_IF_ERROR(Get(j, "supersampling", p, &c->supersampling));
  SVBRDF_RETURN_IF_ERROR(Get(j, "make", p, &c->make));
  SVBRDF_RETURN_IF_ERROR(Get(j, "model", p, &c->model));
  return absl::OkStatus();
}

// Rejects keys of a section that the parser does not know (a typo would silently do nothing).
absl::Status KnownKeys(const json& j, const std::string& path,
                       const std::vector<std::string>& keys) {
  for (const auto& item : j.items()) {
    if (std::find(keys.begin(), keys.end(), item.key()) == keys.end()) {
      return FieldError(absl::StrCat(path, ".", item.key()),
                        absl::StrCat("is not a known field; expected ", absl::StrJoin(keys, ", ")));
    }
  }
  return absl::OkStatus();
}

absl::Status ParseFloor(const json& j, FloorSpec* f) {
  const std::string p = "room.floor";
  SVBRDF_RETURN_IF_ERROR(
      KnownKeys(j, p,
                {"albedo", "albedo_variation", "plank_width_m", "plank_length_m", "gap_m",
                 "grain_size_m", "grain_strength", "specular_scale", "roughness"}));
  SVBRDF_RETURN_IF_ERROR(GetRgb(j, "albedo", p, &f->albedo));
  SVBRDF_RETURN_IF_ERROR(Get(j, "albedo_variation", p, &f->albedo_variation));
  SVBRDF_RETURN_IF_ERROR(Get(j, "plank_width_m", p, &f->plank_width_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "plank_length_m", p, &f->plank_length_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "gap_m", p, &f->gap_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "grain_size_m", p, &f->grain_size_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "grain_strength", p, &f->grain_strength));
  SVBRDF_RETURN_IF_ERROR(Get(j, "specular_scale", p, &f->specular_scale));
  SVBRDF_RETURN_IF_ERROR(Get(j, "roughness", p, &f->roughness));
  return absl::OkStatus();
}

absl::Status ParseWalls(const json& j, WallSpec* w) {
  const std::string p = "room.walls";
  SVBRDF_RETURN_IF_ERROR(KnownKeys(j, p,
                                   {"albedo", "dado_albedo", "dado_height", "mottling_size_m",
                                    "mottling_strength", "paintings", "ceiling_albedo"}));
  SVBRDF_RETURN_IF_ERROR(GetRgb(j, "albedo", p, &w->albedo));
  SVBRDF_RETURN_IF_ERROR(GetRgb(j, "dado_albedo", p, &w->dado_albedo));
  SVBRDF_RETURN_IF_ERROR(Get(j, "dado_height", p, &w->dado_height));
  SVBRDF_RETURN_IF_ERROR(Get(j, "mottling_size_m", p, &w->mottling_size_m));
  SVBRDF_RETURN_IF_ERROR(Get(j, "mottling_strength", p, &w->mottling_strength));
  SVBRDF_RETURN_IF_ERROR(Get(j, "paintings", p, &w->paintings));
  SVBRDF_RETURN_IF_ERROR(GetRgb(j, "ceiling_albedo", p, &w->ceiling_albedo));
  return absl::OkStatus();
}

absl::Status ParseRoom(const json& j, RoomSpec* r) {
  const std::string p = "room";
  SVBRDF_RETURN_IF_ERROR(KnownKeys(j, p,
                                   {"enabled", "wall_distance", "height", "ceiling", "sink",
                                    "ambient", "camera_clearance", "floor", "walls"}));
  SVBRDF_RETURN_IF_ERROR(Get(j, "enabled", p, &r->enabled));
  SVBRDF_RETURN_IF_ERROR(Get(j, "wall_distance", p, &r->wall_distance));
  SVBRDF_RETURN_IF_ERROR(Get(j, "height", p, &r->height));
  SVBRDF_RETURN_IF_ERROR(Get(j, "ceiling", p, &r->ceiling));
  SVBRDF_RETURN_IF_ERROR(Get(j, "sink", p, &r->sink));
  SVBRDF_RETURN_IF_ERROR(GetRgb(j, "ambient", p, &r->ambient));
  SVBRDF_RETURN_IF_ERROR(Get(j, "camera_clearance", p, &r->camera_clearance));
  for (const char* key : {"floor", "walls"}) {
    if (j.contains(key) && !j[key].is_object()) {
      return FieldError(absl::StrCat(p, ".", key), "must be an object");
    }
  }
  if (j.contains("floor")) SVBRDF_RETURN_IF_ERROR(ParseFloor(j["floor"], &r->floor));
  if (j.contains("walls")) SVBRDF_RETURN_IF_ERROR(ParseWalls(j["walls"], &r->walls));
  return absl::OkStatus();
}

absl::Status Positive(double v, const std::string& field) {
  if (!(v > 0) || !std::isfinite(v)) return FieldError(field, absl::StrCat("must be > 0, got ", v));
  return absl::OkStatus();
}
absl::Status InRange(double v, double lo, double hi, const std::string& field) {
  if (!(v >= lo && v <= hi)) {
    return FieldError(field, absl::StrCat("must be in [", lo, ", ", hi, "], got ", v));
  }
  return absl::OkStatus();
}

absl::Status RgbInRange(const Rgb& v, double lo, double hi, const std::string& field) {
  for (int c = 0; c < 3; ++c) SVBRDF_RETURN_IF_ERROR(InRange(v[c], lo, hi, field));
  return absl::OkStatus();
}

// Ranges of the room's fields. Whether the cameras stay inside the room depends on the object's
// size and the camera path: BuildTruth checks that on the planned shots.
absl::Status ValidateRoom(const RoomSpec& r, const CaptureSpec& c) {
  SVBRDF_RETURN_IF_ERROR(InRange(r.camera_clearance, 0, 10, "room.camera_clearance"));
  // Every camera is at most distance_max from the centre, horizontally too.
  SVBRDF_RETURN_IF_ERROR(InRange(r.wall_distance, c.distance_max + r.camera_clearance, 1000,
                                 "room.wall_distance (capture.distance_max + "
                                 "room.camera_clearance at least)"));
  SVBRDF_RETURN_IF_ERROR(InRange(r.height, 2, 1000, "room.height"));
  SVBRDF_RETURN_IF_ERROR(InRange(r.sink, 0, 0.99, "room.sink"));
  SVBRDF_RETURN_IF_ERROR(RgbInRange(r.ambient, 0, 10, "room.ambient"));
  const FloorSpec& f = r.floor;
  SVBRDF_RETURN_IF_ERROR(RgbInRange(f.albedo, 0, 1, "room.floor.albedo"));
  SVBRDF_RETURN_IF_ERROR(InRange(f.albedo_variation, 0, 0.9, "room.floor.albedo_variation"));
  SVBRDF_RETURN_IF_ERROR(Positive(f.plank_width_m, "room.floor.plank_width_m"));
  SVBRDF_RETURN_IF_ERROR(Positive(f.plank_length_m, "room.floor.plank_length_m"));
  SVBRDF_RETURN_IF_ERROR(InRange(f.gap_m, 0, 0.5 * f.plank_width_m,
                                 "room.floor.gap_m (half room.floor.plank_width_m at most)"));
  SVBRDF_RETURN_IF_ERROR(Positive(f.grain_size_m, "room.floor.grain_size_m"));
  SVBRDF_RETURN_IF_ERROR(InRange(f.grain_strength, 0, 1, "room.floor.grain_strength"));
  SVBRDF_RETURN_IF_ERROR(InRange(f.specular_scale, 0, 1, "room.floor.specular_scale"));
  if (!(f.roughness > 0.01 && f.roughness <= 1)) {
    return FieldError("room.floor.roughness",
                      absl::StrCat("must be in (0.01, 1], got ", f.roughness));
  }
  const WallSpec& w = r.walls;
  SVBRDF_RETURN_IF_ERROR(RgbInRange(w.albedo, 0, 1, "room.walls.albedo"));
  SVBRDF_RETURN_IF_ERROR(RgbInRange(w.dado_albedo, 0, 1, "room.walls.dado_albedo"));
  SVBRDF_RETURN_IF_ERROR(RgbInRange(w.ceiling_albedo, 0, 1, "room.walls.ceiling_albedo"));
  SVBRDF_RETURN_IF_ERROR(InRange(w.dado_height, 0, 1, "room.walls.dado_height"));
  SVBRDF_RETURN_IF_ERROR(Positive(w.mottling_size_m, "room.walls.mottling_size_m"));
  SVBRDF_RETURN_IF_ERROR(InRange(w.mottling_strength, 0, 1, "room.walls.mottling_strength"));
  SVBRDF_RETURN_IF_ERROR(InRange(w.paintings, 0, 20, "room.walls.paintings"));
  return absl::OkStatus();
}

BasisSpec Basis(const std::string& name, Rgb diffuse, const std::string& lobe, double roughness,
                double scale) {
  BasisSpec b;
  b.name = name;
  b.diffuse = diffuse;
  b.lobe = lobe;
  b.roughness = roughness;
  b.specular_scale = Rgb::Constant(scale);
  return b;
}

json RgbJson(const Rgb& c) { return json::array({c[0], c[1], c[2]}); }

json RoomToJson(const RoomSpec& r) {
  return {
      {"enabled", r.enabled},
      {"wall_distance", r.wall_distance},
      {"height", r.height},
      {"ceiling", r.ceiling},
      {"sink", r.sink},
      {"ambient", RgbJson(r.ambient)},
      {"camera_clearance", r.camera_clearance},
      {"floor",
       {{"albedo", RgbJson(r.floor.albedo)},
        {"albedo_variation", r.floor.albedo_variation},
        {"plank_width_m", r.floor.plank_width_m},
        {"plank_length_m", r.floor.plank_length_m},
        {"gap_m", r.floor.gap_m},
        {"grain_size_m", r.floor.grain_size_m},
        {"grain_strength", r.floor.grain_strength},
        {"specular_scale", r.floor.specular_scale},
        {"roughness", r.floor.roughness}}},
      {"walls",
       {{"albedo", RgbJson(r.walls.albedo)},
        {"dado_albedo", RgbJson(r.walls.dado_albedo)},
        {"dado_height", r.walls.dado_height},
        {"mottling_size_m", r.walls.mottling_size_m},
        {"mottling_strength", r.walls.mottling_strength},
        {"paintings", r.walls.paintings},
        {"ceiling_albedo", RgbJson(r.walls.ceiling_albedo)}}},
  };
}

}  // namespace

absl::Status ValidateScene(const SceneSpec& s) {
  const ShapeSpec& sh = s.shape;
  static const std::vector<std::string> kShapes = {"sphere", "superellipsoid", "blob", "concave",
                                                   "ply"};
  if (std::find(kShapes.begin(), kShapes.end(), sh.type) == kShapes.end()) {
    return FieldError("shape.type", absl::StrCat("must be one of ", absl::StrJoin(kShapes, ", "),
                                                 "; got \"", sh.type, "\""));
  }
  SVBRDF_RETURN_IF_ERROR(Positive(sh.radius_m, "shape.radius_m"));
  for (int k = 0; k < 3; ++k) SVBRDF_RETURN_IF_ERROR(Positive(sh.radii_m[k], "shape.radii_m"));
  SVBRDF_RETURN_IF_ERROR(InRange(sh.exponent, 0.1, 3, "shape.exponent"));
  SVBRDF_RETURN_IF_ERROR(InRange(sh.subdivisions, 0, 9, "shape.subdivisions"));
  SVBRDF_RETURN_IF_ERROR(InRange(sh.octaves, 0, 6, "shape.octaves"));
  SVBRDF_RETURN_IF_ERROR(InRange(sh.dent_depth, 0, 0.7, "shape.dent_depth"));
  if (sh.type == "ply" && sh.ply_path.empty()) {
    return FieldError("shape.ply_path", "is required when shape.type is \"ply\"");
  }
  SVBRDF_RETURN_IF_ERROR(Positive(sh.ply_size_m, "shape.ply_size_m"));

  const MaterialSpec& m = s.materials;
  SVBRDF_RETURN_IF_ERROR(common::Annotate(m.model.Validate(), "materials"));
  if (m.bases.empty() || m.bases.size() > 6) {
    return FieldError("materials.bases",
                      absl::StrCat("must list 1 to 6 bases, got ", m.bases.size()));
  }
  for (size_t b = 0; b < m.bases.size(); ++b) {
    const BasisSpec& basis = m.bases[b];
    const std::string bp = absl::StrCat("materials.bases[", b, "]");
    for (int c = 0; c < 3; ++c)
      SVBRDF_RETURN_IF_ERROR(InRange(basis.diffuse[c], 0, 1, bp + ".diffuse"));
    if (basis.table.empty()) {
      if (basis.lobe != "ggx" && basis.lobe != "beckmann") {
        return FieldError(
            bp + ".specular.type",
            absl::StrCat("must be \"ggx\" or \"beckmann\", got \"", basis.lobe, "\""));
      }
      if (!(basis.roughness > 0.01 && basis.roughness <= 1)) {
        return FieldError(bp + ".specular.roughness",
                          absl::StrCat("must be in (0.01, 1], got ", basis.roughness));
      }
      for (int c = 0; c < 3; ++c) {
        SVBRDF_RETURN_IF_ERROR(InRange(basis.specular_scale[c], 0, 1, bp + ".specular.scale"));
      }
    } else if (static_cast<int>(basis.table.size()) != m.model.num_bins) {
      return FieldError(bp + ".specular", absl::StrCat("table has ", basis.table.size(),
                                                       " entries but materials.model.num_bins is ",
                                                       m.model.num_bins));
    }
  }
  SVBRDF_RETURN_IF_ERROR(Positive(m.feature_size_m, "materials.feature_size_m"));
  SVBRDF_RETURN_IF_ERROR(Positive(m.detail_size_m, "materials.detail_size_m"));
  SVBRDF_RETURN_IF_ERROR(InRange(m.detail_strength, 0, 10, "materials.detail_strength"));
  SVBRDF_RETURN_IF_ERROR(InRange(m.detail_octaves, 1, 4, "materials.detail_octaves"));
  SVBRDF_RETURN_IF_ERROR(InRange(m.sharpness, 0.1, 100, "materials.sharpness"));

  const CaptureSpec& c = s.capture;
  SVBRDF_RETURN_IF_ERROR(InRange(c.photos, 1, 2000, "capture.photos"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.width, 16, 8192, "capture.width"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.height, 16, 8192, "capture.height"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.focal_35mm, 8, 300, "capture.focal_35mm"));
  SVBRDF_RETURN_IF_ERROR(Positive(c.focal_mm, "capture.focal_mm"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.radial_k, -0.5, 0.5, "capture.radial_k"));
  if (c.exif_focal != "35mm" && c.exif_focal != "focal_plane" && c.exif_focal != "none") {
    return FieldError(
        "capture.exif_focal",
        absl::StrCat("must be \"35mm\", \"focal_plane\" or \"none\", got \"", c.exif_focal, "\""));
  }
  SVBRDF_RETURN_IF_ERROR(InRange(c.focal_plane_unit, 2, 4, "capture.focal_plane_unit"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.portrait_fraction, 0, 1, "capture.portrait_fraction"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.distance_min, 1.2, 100, "capture.distance_min"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.distance_max, c.distance_min, 100, "capture.distance_max"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.elevation_min_deg, -89, 89, "capture.elevation_min_deg"));
  SVBRDF_RETURN_IF_ERROR(
      InRange(c.elevation_max_deg, c.elevation_min_deg, 89, "capture.elevation_max_deg"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.exposure_variation, 0, 1, "capture.exposure_variation"));
  SVBRDF_RETURN_IF_ERROR(Positive(c.exposure_time_s, "capture.exposure_time_s"));
  SVBRDF_RETURN_IF_ERROR(Positive(c.f_number, "capture.f_number"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.iso, 25, 102400, "capture.iso"));
  SVBRDF_RETURN_IF_ERROR(
      InRange(c.flash_offset_m.norm(), 0, 0.2, "capture.flash_offset_m (length)"));
  SVBRDF_RETURN_IF_ERROR(
      InRange(c.flash_falloff_exponent, 0, 100, "capture.flash_falloff_exponent"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.target_white, 0.01, 10, "capture.target_white"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.vignetting, 0, 1, "capture.vignetting"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.shot_noise, 0, 1, "capture.shot_noise"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.read_noise, 0, 1, "capture.read_noise"));
  SVBRDF_RETURN_IF_ERROR(InRange(c.jpeg_quality, 1, 100, "capture.jpeg_quality"));
  if (c.format != "jpeg" && c.format != "exr") {
    return FieldError("capture.format",
                      absl::StrCat("must be \"jpeg\" or \"exr\", got \"", c.format, "\""));
  }
  SVBRDF_RETURN_IF_ERROR(InRange(c.supersampling, 1, 8, "capture.supersampling"));
  // A disabled room is not checked: its fields do nothing.
  if (s.room.enabled) SVBRDF_RETURN_IF_ERROR(ValidateRoom(s.room, c));
  return absl::OkStatus();
}

absl::StatusOr<SceneSpec> ParseScene(const std::string& json_text, const std::string& source,
                                     const std::string& base_dir) {
  const json j = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": not valid JSON; check the syntax"));
  }
  const auto fail = [&](const absl::Status& s) { return common::Annotate(s, source); };
  if (!j.is_object()) return fail(absl::InvalidArgumentError("top level must be an object"));
  for (const auto& [key, value] : j.items()) {
    if (key != "seed" && key != "preset" && key != "shape" && key != "materials" &&
        key != "capture" && key != "room" && key != "comment") {
      return fail(absl::InvalidArgumentError(
          absl::StrCat("unknown top-level field \"", key,
                       "\"; expected seed, preset, shape, materials, capture, room")));
    }
  }
  SceneSpec scene;
  // A scene may start from a preset and override fields.
  if (j.contains("preset")) {
    if (!j["preset"].is_string()) return fail(FieldError("preset", "must be a string"));
    auto preset = PresetScene(j["preset"].get<std::string>());
    if (!preset.ok()) return fail(preset.status());
    scene = *preset;
  }
  if (auto s = Get(j, "seed", "", &scene.seed); !s.ok()) return fail(s);
  for (const char* key : {"shape", "materials", "capture", "room"}) {
    if (auto s = ObjectOrAbsent(j, key); !s.ok()) return fail(s);
  }
  if (j.contains("shape")) {
    if (auto s = ParseShape(j["shape"], base_dir, &scene.shape); !s.ok()) return fail(s);
  }
  if (j.contains("materials")) {
    if (auto s = ParseMaterials(j["materials"], &scene.materials); !s.ok()) return fail(s);
  }
  if (j.contains("capture")) {
    if (auto s = ParseCapture(j["capture"], &scene.capture); !s.ok()) return fail(s);
  }
  if (j.contains("room")) {
    if (auto s = ParseRoom(j["room"], &scene.room); !s.ok()) return fail(s);
  }
  if (auto s = ValidateScene(scene); !s.ok()) return fail(s);
  return scene;
}

absl::StatusOr<SceneSpec> ReadSceneFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    return absl::NotFoundError(absl::StrCat(path, ": cannot open the scene file; check the path"));
  }
  std::stringstream text;
  text << in.rdbuf();
  return ParseScene(text.str(), path, std::filesystem::path(path).parent_path().string());
}

std::vector<std::string> PresetNames() {
  return {"tiny", "small", "demo", "bench", "room", "shiny"};
}

// One GGX lobe of a two-lobe table: alpha and the scale of its normal-incidence peak.
struct GgxLobe {
  double alpha;
  Rgb scale;
};

// A measured-like lobe: a sharp GGX peak on a broad GGX haze (two-lobe fits describe measured
// metals and glossy paints far better than one), tabulated on `model`'s bins.
BasisSpec TwoLobeBasis(const std::string& name, Rgb diffuse, GgxLobe sharp, GgxLobe haze,
                       const common::LobeModel& model) {
  BasisSpec b;
  b.name = name;
  b.diffuse = diffuse;
  const auto peak =
      common::TabulateLobe(common::AnalyticLobe::kGgx, sharp.alpha, sharp.scale, model);
  const auto wide = common::TabulateLobe(common::AnalyticLobe::kGgx, haze.alpha, haze.scale, model);
  for (size_t k = 0; k < peak.size(); ++k) b.table.push_back(peak[k] + wide[k]);
  return b;
}

absl::StatusOr<SceneSpec> PresetScene(const std::string& name) {
  SceneSpec s;
  const BasisSpec cream = Basis("cream glaze", Rgb(0.78, 0.72, 0.60), "ggx", 0.18, 0.05);
  const BasisSpec blue = Basis("blue paint", Rgb(0.10, 0.20, 0.55), "beckmann", 0.35, 0.03);
  const BasisSpec red = Basis("red plastic", Rgb(0.60, 0.12, 0.08), "ggx", 0.10, 0.06);
  const BasisSpec green = Basis("matte green", Rgb(0.18, 0.45, 0.16), "beckmann", 0.6, 0.015);
  if (name == "tiny") {
    s.shape.subdivisions = 5;
    s.materials.bases = {cream, blue};
    s.materials.detail_size_m = 0.008;
    s.capture.photos = 12;
    s.capture.width = 160;
    s.capture.height = 120;
    s.capture.supersampling = 1;
  } else if (name == "small") {
    s.shape.subdivisions = 6;
    s.materials.bases = {cream, blue};
    s.capture.photos = 30;
    s.capture.width = 320;
    s.capture.height = 240;
  } else if (name == "demo") {
    s.shape.subdivisions = 7;
    s.materials.bases = {cream, blue, red};
    s.materials.detail_size_m = 0.003;
    s.capture.photos = 40;
    s.capture.width = 640;
    s.capture.height = 480;
  } else if (name == "bench") {
    s.shape.subdivisions = 8;
    s.shape.octaves = 4;
    s.shape.bumps_per_octave = 8;
    s.materials.bases = {cream, blue, red, green};
    s.materials.detail_size_m = 0.002;
    s.capture.photos = 60;
    s.capture.width = 1024;
    s.capture.height = 768;
  } else if (name == "room") {
    // demo's object resting on a parquet floor in a lit room, shot with a full-frame camera as
    // rodin-a was: a 35 mm lens with barrel distortion, no 35 mm-equivalent focal length in EXIF
    // (FocalLength and the focal plane's resolution only), a quarter of the frames in portrait
    // (Orientation tag). The cameras stay above the floor (elevation >= 0).
    s.shape.subdivisions = 7;
    s.materials.bases = {cream, blue, red};
    s.materials.detail_size_m = 0.003;
    s.capture.photos = 40;
    s.capture.width = 640;
    s.capture.height = 480;
    s.capture.radial_k = -0.1;
    s.capture.elevation_min_deg = 0;
    s.capture.focal_mm = 35;
    s.capture.exif_focal = "focal_plane";
    s.capture.portrait_fraction = 0.25;
    s.capture.make = "SynthCam";
    s.capture.model = "Full Frame";
    s.room.enabled = true;
  } else if (name == "shiny") {
    // Lobes unlike the other presets' broad analytic ones: a brass-like metal with almost no
    // diffuse and a peak of T(0) ~ 120 that saturates every 8-bit photo it shows in, a black
    // lacquer sharper still (T(0) ~ 70, half its mass within 1 degree), a fabric and a dark rubber,
    // on a concave shape that shadows itself. demo's camera otherwise.
    const common::LobeModel& m = s.materials.model;
    s.shape.type = "concave";
    s.shape.subdivisions = 7;
    s.materials.bases = {
        TwoLobeBasis("brass", Rgb(0.03, 0.025, 0.015), {0.05, Rgb(0.95, 0.78, 0.45)},
                     {0.3, Rgb(0.12, 0.09, 0.05)}, m),
        TwoLobeBasis("black lacquer", Rgb(0.02, 0.02, 0.025), {0.015, Rgb::Constant(0.05)},
                     {0.2, Rgb::Constant(0.02)}, m),
        Basis("fabric", Rgb(0.45, 0.30, 0.22), "beckmann", 0.7, 0.02),
        Basis("rubber", Rgb(0.06, 0.06, 0.065), "ggx", 0.45, 0.03)};
    s.materials.detail_size_m = 0.003;
    s.capture.photos = 40;
    s.capture.width = 640;
    s.capture.height = 480;
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown preset \"", name, "\"; known presets: ", absl::StrJoin(PresetNames(), ", ")));
  }
  return s;
}

std::string SceneToJson(const SceneSpec& s) {
  const auto rgb = [](const Rgb& c) { return json::array({c[0], c[1], c[2]}); };
  const auto vec = [](const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); };
  json bases = json::array();
  for (const BasisSpec& b : s.materials.bases) {
    json jb = {{"name", b.name}, {"diffuse", rgb(b.diffuse)}};
    if (b.table.empty()) {
      jb["specular"] = {
          {"type", b.lobe}, {"roughness", b.roughness}, {"scale", rgb(b.specular_scale)}};
    } else {
      json t = json::array();
      for (const Rgb& v : b.table) t.push_back(rgb(v));
      jb["specular"] = t;
    }
    bases.push_back(jb);
  }
  const ShapeSpec& sh = s.shape;
  const CaptureSpec& c = s.capture;

  json j = {
      {"seed", s.seed},
      {"shape",
       {{"type", sh.type},
        {"radius_m", sh.radius_m},
        {"radii_m", vec(sh.radii_m)},
        {"exponent", sh.exponent},
        {"subdivisions", sh.subdivisions},
        {"octaves", sh.octaves},
        {"bumps_per_octave", sh.bumps_per_octave},
        {"bump_width_deg", sh.bump_width_deg},
        {"bump_height", sh.bump_height},
        {"dents", sh.dents},
        {"dent_depth", sh.dent_depth},
        {"ply_path", sh.ply_path},
        {"ply_size_m", sh.ply_size_m}}},
      {"materials",
       {{"model",
         {{"num_bins", s.materials.model.num_bins},
          {"theta_max_deg", s.materials.model.theta_max_rad * kDegPerRad},
          {"f0", s.materials.model.f0}}},
        {"bases", bases},
        {"feature_size_m", s.materials.feature_size_m},
        {"detail_size_m", s.materials.detail_size_m},
        {"detail_strength", s.materials.detail_strength},
        {"detail_octaves", s.materials.detail_octaves},
        {"sharpness", s.materials.sharpness}}},
      {"capture",
       {{"photos", c.photos},
        {"width", c.width},
        {"height", c.height},
        {"focal_35mm", c.focal_35mm},
        {"focal_mm", c.focal_mm},
        {"exif_focal", c.exif_focal},
        {"focal_plane_unit", c.focal_plane_unit},
        {"radial_k", c.radial_k},
        {"portrait_fraction", c.portrait_fraction},
        {"portrait_tag", c.portrait_tag},
        {"distance_min", c.distance_min},
        {"distance_max", c.distance_max},
        {"elevation_min_deg", c.elevation_min_deg},
        {"elevation_max_deg", c.elevation_max_deg},
        {"azimuth_jitter_deg", c.azimuth_jitter_deg},
        {"look_noise_deg", c.look_noise_deg},
        {"roll_deg", c.roll_deg},
        {"exposure_variation", c.exposure_variation},
        {"exposure_time_s", c.exposure_time_s},
        {"f_number", c.f_number},
        {"iso", c.iso},
        {"flash_offset_m", vec(c.flash_offset_m)},
        {"flash_falloff_exponent", c.flash_falloff_exponent},
        {"target_white", c.target_white},
        {"vignetting", c.vignetting},
        {"shot_noise", c.shot_noise},
        {"read_noise", c.read_noise},
        {"jpeg_quality", c.jpeg_quality},
        {"format", c.format},
        {"supersampling", c.supersampling},
        {"make", c.make},
        {"model", c.model}}},
      {"room", RoomToJson(s.room)},
  };
  return j.dump(2) + "\n";
}

}  // namespace svbrdf::synth
