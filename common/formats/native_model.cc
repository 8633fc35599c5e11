#include "common/formats/native_model.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/mesh/ply.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

absl::StatusOr<json> ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open file"));
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not valid JSON; check the syntax"));
  }
  return j;
}

absl::Status WriteTextFile(const std::string& path, const std::string& text) {
  const fs::path tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) return absl::InternalError(absl::StrCat(path, ": cannot write (disk full?)"));
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec)
    return absl::InternalError(absl::StrCat(path, ": cannot rename into place: ", ec.message()));
  return absl::OkStatus();
}

// Reads an [r, g, b] array of numbers at j[key].
absl::StatusOr<Rgb> ReadRgb(const json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(field, " must be an array of 3 numbers"));
  }
  Rgb c;
  for (int k = 0; k < 3; ++k) {
    if (!j[k].is_number()) {
      return absl::InvalidArgumentError(absl::StrCat(field, "[", k, "] must be a number"));
    }
    c[k] = j[k].get<double>();
  }
  return c;
}

json RgbJson(const Rgb& c) { return json::array({c[0], c[1], c[2]}); }

absl::StatusOr<double> ReadNumber(const json& j, const std::string& key, const std::string& field,
                                  std::optional<double> fallback = std::nullopt) {
  if (!j.contains(key)) {
    if (fallback) return *fallback;
    return absl::InvalidArgumentError(absl::StrCat(field, ".", key, " is missing"));
  }
  if (!j[key].is_number()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".", key, " must be a number"));
  }
  return j[key].get<double>();
}

absl::StatusOr<Materials> ParseMaterials(const json& j, std::vector<std::string>* names) {
  if (!j.is_object()) return absl::InvalidArgumentError("top level must be an object");
  if (j.value("format", "") != kMaterialsFormat) {
    return absl::InvalidArgumentError(absl::StrCat("format must be \"", kMaterialsFormat, "\""));
  }
  Materials m;
  if (!j.contains("model") || !j["model"].is_object()) {
    return absl::InvalidArgumentError("model is missing or not an object");
  }
  const json& jm = j["model"];
  SVBRDF_ASSIGN_OR_RETURN(const double bins, ReadNumber(jm, "num_bins", "model"));
  m.model.num_bins = static_cast<int>(bins);
  SVBRDF_ASSIGN_OR_RETURN(const double theta_max_deg,
                          ReadNumber(jm, "theta_max_deg", "model", 90.0));
  m.model.theta_max_rad = theta_max_deg / kDegPerRad;
  if (jm.contains("fresnel")) {
    const json& f = jm["fresnel"];
    const std::string type = f.is_object() ? f.value("type", "") : "";
    if (type == "none") {
      m.model.fresnel = FresnelModel::kNone;
    } else if (type == "schlick") {
      m.model.fresnel = FresnelModel::kSchlick;
      SVBRDF_ASSIGN_OR_RETURN(m.model.f0, ReadNumber(f, "f0", "model.fresnel", 0.04));
    } else {
      return absl::InvalidArgumentError("model.fresnel.type must be \"schlick\" or \"none\"");
    }
  }
  if (jm.contains("shadowing")) {
    const std::string g = jm["shadowing"].is_string() ? jm["shadowing"].get<std::string>() : "";
    if (g == "v-cavity") {
      m.model.shadowing = ShadowingModel::kVCavity;
    } else if (g == "none") {
      m.model.shadowing = ShadowingModel::kNone;
    } else {
      return absl::InvalidArgumentError("model.shadowing must be \"v-cavity\" or \"none\"");
    }
  }
  SVBRDF_RETURN_IF_ERROR(m.model.Validate());
  if (!j.contains("bases") || !j["bases"].is_array()) {
    return absl::InvalidArgumentError("bases is missing or not an array");
  }
  for (size_t b = 0; b < j["bases"].size(); ++b) {
    const json& jb = j["bases"][b];
    const std::string field = absl::StrCat("bases[", b, "]");
    BasisBrdf basis;
    if (!jb.is_object() || !jb.contains("diffuse") || !jb.contains("specular")) {
      return absl::InvalidArgumentError(absl::StrCat(field, " needs \"diffuse\" and \"specular\""));
    }
    SVBRDF_ASSIGN_OR_RETURN(basis.diffuse, ReadRgb(jb["diffuse"], field + ".diffuse"));
    if (!jb["specular"].is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".specular must be an array"));
    }
    for (size_t k = 0; k < jb["specular"].size(); ++k) {
      SVBRDF_ASSIGN_OR_RETURN(
          const Rgb v, ReadRgb(jb["specular"][k], absl::StrCat(field, ".specular[", k, "]")));
      basis.specular.push_back(v);
    }
    if (names) names->push_back(jb.value("name", absl::StrCat("basis", b)));
    m.bases.push_back(std::move(basis));
  }
  SVBRDF_RETURN_IF_ERROR(m.Validate());
  return m;
}

}  // namespace

absl::StatusOr<Materials> ReadMaterialsJson(const std::string& path,
                                            std::vector<std::string>* basis_names) {
  SVBRDF_ASSIGN_OR_RETURN(const json j, ReadJsonFile(path));
  return [&]() -> absl::StatusOr<Materials> {
    auto m = ParseMaterials(j, basis_names);
    if (!m.ok()) return Annotate(m.status(), path);
    return m;
  }();
}

absl::Status WriteMaterialsJson(const std::string& path, const Materials& materials,
                                const std::vector<std::string>& basis_names) {
  SVBRDF_RETURN_IF_ERROR(Annotate(materials.Validate(), path));
  json model = {
      {"num_bins", materials.model.num_bins},
      {"theta_max_deg", materials.model.theta_max_rad * kDegPerRad},
      {"bin_mapping", "theta_h_k = theta_max * (k / (num_bins - 1))^2"},
      {"shadowing", materials.model.shadowing == ShadowingModel::kVCavity ? "v-cavity" : "none"},
  };
  model["fresnel"] = materials.model.fresnel == FresnelModel::kSchlick
                         ? json{{"type", "schlick"}, {"f0", materials.model.f0}}
                         : json{{"type", "none"}};
  json bases = json::array();
  for (size_t b = 0; b < materials.bases.size(); ++b) {
    json spec = json::array();
    for (const Rgb& v : materials.bases[b].specular) spec.push_back(RgbJson(v));
    bases.push_back({{"name", b < basis_names.size() ? basis_names[b] : absl::StrCat("basis", b)},
                     {"diffuse", RgbJson(materials.bases[b].diffuse)},
                     {"specular", spec}});
  }
  const json j = {{"format", kMaterialsFormat}, {"model", model}, {"bases", bases}};
  return WriteTextFile(path, j.dump(1) + "\n");
}

namespace {

// flash.json's object; `path` names it in errors (the file, or where the text came from).
absl::StatusOr<Flash> FlashFromJson(const json& j, const std::string& path) {
  Flash flash;
  const auto fail = [&](const absl::Status& s) { return Annotate(s, path); };
  if (!j.is_object()) return fail(absl::InvalidArgumentError("top level must be an object"));
  if (j.contains("position_in_cam_m")) {
    auto p = ReadRgb(j["position_in_cam_m"], "position_in_cam_m");
    if (!p.ok()) return fail(p.status());
    flash.position_in_cam = p->matrix();
  }
  if (j.contains("intensity")) {
    auto c = ReadRgb(j["intensity"], "intensity");
    if (!c.ok()) return fail(c.status());
    flash.intensity = *c;
  }
  if (j.contains("ambient")) {
    auto c = ReadRgb(j["ambient"], "ambient");
    if (!c.ok()) return fail(c.status());
    if ((*c < 0).any()) return fail(absl::InvalidArgumentError("ambient must be >= 0"));
    flash.ambient = *c;
  }
  auto e = ReadNumber(j, "falloff_exponent", "flash", 0.0);
  if (!e.ok()) return fail(e.status());
  flash.falloff_exponent = *e;
  if (flash.falloff_exponent < 0) {
    return fail(absl::InvalidArgumentError("falloff_exponent must be >= 0"));
  }
  auto v = ReadNumber(j, "vignetting", "flash", 0.0);
  if (!v.ok()) return fail(v.status());
  flash.vignetting = *v;
  if (!(flash.vignetting >= 0 && flash.vignetting < 1)) {
    return fail(absl::InvalidArgumentError(
        "vignetting must be in [0, 1) (the share of light lost in the image's corners)"));
  }
  return flash;
}

}  // namespace

absl::StatusOr<Flash> ReadFlashJson(const std::string& path) {
  SVBRDF_ASSIGN_OR_RETURN(const json j, ReadJsonFile(path));
  return FlashFromJson(j, path);
}

absl::StatusOr<Flash> ParseFlashJson(const std::string& text, const std::string& where) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": not valid JSON; check the syntax"));
  }
  return FlashFromJson(j, where);
}

absl::Status WriteFlashJson(const std::string& path, const Flash& flash) {
  const json j = {
      {"position_in_cam_m", json::array({flash.position_in_cam.x(), flash.position_in_cam.y(),
                                         flash.position_in_cam.z()})},
      {"intensity", RgbJson(flash.intensity)},
      {"falloff_exponent", flash.falloff_exponent},
      {"falloff_model", "cos(angle to the camera's +z axis)^falloff_exponent"},
      {"ambient", RgbJson(flash.ambient)},
      {"vignetting", flash.vignetting},
      {"vignetting_model", "1 - vignetting * (r / r_corner)^2 of each pixel's light"},
  };
  return WriteTextFile(path, j.dump(1) + "\n");
}

std::vector<std::vector<float>> MeshWeights(const Mesh& mesh, int num_bases) {
  std::vector<std::vector<float>> w(num_bases);
  for (int b = 0; b < num_bases; ++b) {
    const VertexProperty* p = mesh.FindProperty(absl::StrCat("w", b));
    if (p) {
      w[b] = p->values;
    } else {
      w[b].assign(mesh.NumVertices(), num_bases == 1 ? 1.f : 0.f);
    }
  }
  return w;
}

absl::StatusOr<NativeModel> ReadNativeModel(const std::string& dir) {
  if (!fs::is_directory(dir)) {
    return absl::NotFoundError(absl::StrCat(dir, ": not a directory; pass a model directory"));
  }
  NativeModel model;
  const fs::path root(dir);
  if (fs::exists(root / "mesh.ply")) {
    SVBRDF_ASSIGN_OR_RETURN(model.mesh, ReadPly((root / "mesh.ply").string()));
  }
  if (fs::exists(root / "materials.json")) {
    SVBRDF_ASSIGN_OR_RETURN(
        model.materials, ReadMaterialsJson((root / "materials.json").string(), &model.basis_names));
  }
  if (fs::is_directory(root / "sparse")) {
    SVBRDF_ASSIGN_OR_RETURN(model.cameras, ReadColmapModel((root / "sparse").string()));
  }
  if (fs::exists(root / "flash.json")) {
    SVBRDF_ASSIGN_OR_RETURN(model.flash, ReadFlashJson((root / "flash.json").string()));
  }
  if (model.mesh && model.materials) {
    const size_t nb = model.materials->bases.size();
    for (size_t b = 0; b < nb; ++b) {
      if (nb > 1 && model.mesh->FindProperty(absl::StrCat("w", b)) == nullptr) {
        return absl::InvalidArgumentError(absl::StrCat((root / "mesh.ply").string(),
                                                       ": no vertex property w", b,
                                                       " but materials.json has ", nb, " bases"));
      }
    }
  }
  return model;
}

absl::Status WriteNativeModel(const std::string& dir, const NativeModel& model) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    return absl::InternalError(absl::StrCat(dir, ": cannot create directory: ", ec.message()));
  const fs::path root(dir);
  if (model.mesh) SVBRDF_RETURN_IF_ERROR(WritePly((root / "mesh.ply").string(), *model.mesh));
  if (model.materials) {
    SVBRDF_RETURN_IF_ERROR(WriteMaterialsJson((root / "materials.json").string(), *model.materials,
                                              model.basis_names));
  }
  if (model.cameras)
    SVBRDF_RETURN_IF_ERROR(WriteColmapText((root / "sparse").string(), *model.cameras));
  if (model.flash)
    SVBRDF_RETURN_IF_ERROR(WriteFlashJson((root / "flash.json").string(), *model.flash));
  return absl::OkStatus();
}

}  // namespace svbrdf::common
