#include "tests/synth/scene.h"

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
  SVBRDF_RETURN_IF_ERROR(Get(j, "supersampling", p, &c->supersampling));
  SVBRDF_RETURN_IF_ERROR(Get(j, "make", p, &c->make));
  SVBRDF_RETURN_IF_ERROR(Get(j, "model", p, &c->model));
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
  SVBRDF_RETURN_IF_ERROR(InRange(c.supersampling, 1, 8, "capture.supersampling"));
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
        key != "capture" && key != "comment") {
      return fail(absl::InvalidArgumentError(
          absl::StrCat("unknown top-level field \"", key,
                       "\"; expected seed, preset, shape, materials, capture")));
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
  for (const char* key : {"shape", "materials", "capture"}) {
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

std::vector<std::string> PresetNames() { return {"tiny", "small", "demo", "bench"}; }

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
        {"supersampling", c.supersampling},
        {"make", c.make},
        {"model", c.model}}},
  };
  return j.dump(2) + "\n";
}

}  // namespace svbrdf::synth
