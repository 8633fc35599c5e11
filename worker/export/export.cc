#include "worker/export/export.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "common/camera/up_axis.h"
#include "common/image/image_io.h"
#include "common/status/status_macros.h"
#include "nlohmann/json.hpp"
#include "worker/export/obj.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

// The model's up direction as `axis` says (ExportOptions::up_axis).
Eigen::Vector3d ModelUp(UpAxis axis, const common::NativeModel& model) {
  if (axis == UpAxis::kY) return Eigen::Vector3d::UnitY();
  if (axis == UpAxis::kPhotos && model.cameras && model.cameras->images.size() >= 3) {
    std::vector<const common::Image*> images;
    for (const auto& [id, image] : model.cameras->images) images.push_back(&image);
    const common::Aabb box = common::BoundingBox(*model.mesh);
    return common::PhotosUp(images, 0.5 * (box.min + box.max));
  }
  return Eigen::Vector3d::UnitZ();
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

absl::Status ExportOptions::Check() const {
  SVBRDF_RETURN_IF_ERROR(atlas.Check());
  SVBRDF_RETURN_IF_ERROR(bake.Check());
  SVBRDF_RETURN_IF_ERROR(renders.Check());
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> ReadSplitTest(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open the split file"));
  const nlohmann::json doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  }
  std::vector<std::string> test;
  if (!doc.contains("test")) return test;
  if (!doc["test"].is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": \"test\" must be an array of names"));
  }
  for (const auto& v : doc["test"]) {
    if (!v.is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"test\" holds a non-string"));
    }
    test.push_back(v.get<std::string>());
  }
  return test;
}

std::string ExportSummaryJson(const ExportSummary& s) {
  nlohmann::json j;
  j["charts"] = s.charts;
  j["atlas_vertices"] = s.atlas_vertices;
  j["triangles"] = s.triangles;
  j["atlas_used_fraction"] = s.atlas_used_fraction;
  j["texels_per_m"] = s.texels_per_m;
  j["texture_filled_fraction"] = s.texture_filled_fraction;
  j["bases"] = nlohmann::json::array();
  for (const GgxFit& f : s.fits) {
    j["bases"].push_back({{"ggx_alpha", f.alpha},
                          {"roughness", std::sqrt(f.alpha)},
                          {"scale", f.scale},
                          {"fit_rms_rel", f.rms_rel},
                          {"no_specular", f.empty}});
  }
  j["files"] = s.files;
  j["held_out"] = nlohmann::json::array();
  for (const HeldOutRender& h : s.renders.held_out) {
    j["held_out"].push_back({{"photo", h.photo},
                             {"file", h.file},
                             {"exposure", h.exposure},
                             {"rmse", h.rmse},
                             {"saturated_fraction", h.saturated_fraction}});
  }
  j["warnings"] = s.warnings;
  j["seconds"] = {{"atlas", s.atlas_seconds},
                  {"bake", s.bake_seconds},
                  {"write", s.write_seconds},
                  {"renders", s.render_seconds}};
  return j.dump(2);
}

absl::StatusOr<ExportSummary> ExportModel(const ExportOptions& options,
                                          const common::NativeModel& model,
                                          const HeldOutPhotos& photos, const std::string& out_dir,
                                          const common::Progress& progress,
                                          const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (!model.mesh || !model.materials) {
    return absl::InvalidArgumentError(
        "export: the model needs mesh.ply and materials.json (run the svbrdf stage first)");
  }
  const common::Mesh& mesh = *model.mesh;
  const common::Materials& materials = *model.materials;
  ExportSummary summary;
  const fs::path root(out_dir);
  std::error_code ec;
  fs::create_directories(root, ec);
  if (ec) return absl::InternalError(absl::StrCat(out_dir, ": cannot create: ", ec.message()));

  if (options.write_glb || options.write_obj) {
    progress.Report(common::Stage::kExport, 0.0, "[1/4] UV atlas");
    auto t0 = std::chrono::steady_clock::now();
    SVBRDF_ASSIGN_OR_RETURN(const AtlasMesh atlas, BuildAtlas(options.atlas, mesh));
    const ExportMesh export_mesh = MakeExportMesh(atlas, mesh);
    summary.atlas_seconds = SecondsSince(t0);
    summary.charts = atlas.num_charts;
    summary.atlas_vertices = static_cast<int>(atlas.uv.size());
    summary.triangles = static_cast<int>(atlas.triangles.size());
    summary.atlas_used_fraction = atlas.used_fraction;
    summary.texels_per_m = atlas.texels_per_m;
    SVBRDF_RETURN_IF_ERROR(cancel.Check("export"));

    progress.Report(common::Stage::kExport, 0.1, "[2/4] texture baking");
    t0 = std::chrono::steady_clock::now();
    // Dilation fills at least the gutters, whatever bake.dilation_px says.
    BakeOptions bake = options.bake;
    bake.dilation_px = std::max(bake.dilation_px, options.atlas.gutter_px);
    SVBRDF_ASSIGN_OR_RETURN(const BakedTextures textures,
                            BakeTextures(bake, atlas, export_mesh, mesh, materials, cancel));
    summary.bake_seconds = SecondsSince(t0);
    summary.fits = textures.fits;
    summary.texture_filled_fraction = textures.filled_fraction;
    for (size_t b = 0; b < textures.fits.size(); ++b) {
      if (textures.fits[b].rms_rel > 0.25) {
        summary.warnings.push_back(
            absl::StrCat("basis ", b, ": its lobe is far from GGX (relative RMS residual ",
                         textures.fits[b].rms_rel, "); the glTF roughness only approximates it"));
      }
    }

    progress.Report(common::Stage::kExport, 0.2, "[3/4] writing glTF and OBJ");
    t0 = std::chrono::steady_clock::now();
    // The textures go to obj/ (they belong there), or to a scratch folder when no OBJ is asked.
    const fs::path tex_dir = options.write_obj ? root / "obj" : root / ".export-textures";
    fs::create_directories(tex_dir, ec);
    if (ec) {
      return absl::InternalError(absl::StrCat(tex_dir.string(), ": cannot create: ", ec.message()));
    }
    const ObjTextureNames names;
    SVBRDF_RETURN_IF_ERROR(
        common::WriteImage((tex_dir / names.base_color).string(), textures.base_color));
    SVBRDF_RETURN_IF_ERROR(
        WriteDataPng((tex_dir / names.metallic_roughness).string(), textures.metallic_roughness));
    SVBRDF_RETURN_IF_ERROR(WriteDataPng((tex_dir / names.normal).string(), textures.normal));
    if (options.write_glb) {
      TexturePngs pngs;
      SVBRDF_ASSIGN_OR_RETURN(pngs.base_color,
                              ReadFileBytes((tex_dir / names.base_color).string()));
      SVBRDF_ASSIGN_OR_RETURN(pngs.metallic_roughness,
                              ReadFileBytes((tex_dir / names.metallic_roughness).string()));
      SVBRDF_ASSIGN_OR_RETURN(pngs.normal, ReadFileBytes((tex_dir / names.normal).string()));
      GlbOptions glb;
      glb.up = ModelUp(options.up_axis, model);
      SVBRDF_RETURN_IF_ERROR(WriteGlb((root / "model.glb").string(), export_mesh, pngs, glb));
      summary.files.push_back("model.glb");
    }
    if (options.write_obj) {
      SVBRDF_RETURN_IF_ERROR(WriteObj(tex_dir.string(), export_mesh, names));
      for (const std::string& f : {std::string("model.obj"), std::string("model.mtl"),
                                   names.base_color, names.metallic_roughness, names.normal}) {
        summary.files.push_back("obj/" + f);
      }
    } else {
      fs::remove_all(tex_dir, ec);
    }
    summary.write_seconds = SecondsSince(t0);
  }

  if (options.write_renders) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("export"));
    progress.Report(common::Stage::kExport, 0.3, "[4/4] renders");
    SVBRDF_ASSIGN_OR_RETURN(auto renderer, common::Renderer::Create(mesh, materials));
    // Sub-progress of the renders maps onto [0.3, 1].
    const common::Progress render_progress([&progress](const common::ProgressEvent& e) {
      common::ProgressEvent scaled = e;
      scaled.fraction = 0.3 + 0.7 * e.fraction;
      scaled.message = absl::StrCat("[4/4] renders ", e.message);
      progress.Report(scaled);
    });
    SVBRDF_ASSIGN_OR_RETURN(
        summary.renders,
        WriteRenderSet(options.renders, {model, *renderer, photos.photos_dir, photos.test},
                       (root / "renders").string(), render_progress, cancel));
    summary.render_seconds = summary.renders.seconds;
    for (const std::string& f : summary.renders.files) summary.files.push_back("renders/" + f);
    for (const std::string& w : summary.renders.warnings) summary.warnings.push_back(w);
  }
  progress.Report(common::Stage::kExport, 1.0,
                  absl::StrCat("done: ", summary.files.size(), " files"));
  return summary;
}

}  // namespace svbrdf::worker
