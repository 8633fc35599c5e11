#include "worker/agent/lease_options.h"

#include <sys/statvfs.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <system_error>
#include <variant>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/formats/native_model.h"
#include "common/names/names.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

absl::Status ApplyPreset(const std::string& preset, PipelineOptions* options) {
  if (preset.empty() || preset == "default") return absl::OkStatus();
  if (preset == "fast") {
    options->sfm.max_image_size_px = 1600;
    options->sfm.max_num_features = 4096;
    options->mvs.max_image_size_px = 320;
    options->mvs.poisson_depth = 7;
    return absl::OkStatus();
  }
  if (preset == "quality") {
    options->mvs.max_image_size_px = 800;
    options->mvs.poisson_depth = 9;
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(
      absl::StrCat("preset \"", preset, "\" is unknown; use default, fast or quality"));
}

constexpr const char* kWorkerOnlyOptions[] = {"sfm.colmap_binary",
                                              "sfm.num_threads",
                                              "sfm.feature_timeout_s",
                                              "sfm.matching_timeout_s",
                                              "sfm.mapper_timeout_s",
                                              "mvs.use_colmap_cuda",
                                              "mvs.colmap",
                                              "mvs.poisson_num_threads",
                                              "mvs.poisson_timeout_s"};

// Refuses overrides of the worker's own settings (IsWorkerOnlyOption).
absl::Status RefuseWorkerOnlyOptions(const json& overrides) {
  for (const auto& [stage, section] : overrides.items()) {
    if (!section.is_object()) continue;  // ApplyConfigJson names the wrong type
    for (const auto& [key, value] : section.items()) {
      const std::string name = absl::StrCat(stage, ".", key);
      if (IsWorkerOnlyOption(name)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "overrides_json: \"", name,
            "\" is a setting of the worker machine, not of a job; its operator sets it"));
      }
    }
  }
  return absl::OkStatus();
}

// Takes the agent's own "pipeline" section out of the overrides.
absl::Status TakePipelineSection(json& overrides, JobConfig* config) {
  auto it = overrides.find("pipeline");
  if (it == overrides.end()) return absl::OkStatus();
  if (!it->is_object()) {
    return absl::InvalidArgumentError(
        "overrides_json: \"pipeline\" must be an object like {\"stop_after\": \"mvs\"}");
  }
  for (const auto& [key, value] : it->items()) {
    if (key != "stop_after") {
      return absl::InvalidArgumentError(absl::StrCat("overrides_json: unknown option \"pipeline.",
                                                     key, "\"; the only one is stop_after"));
    }
    if (!value.is_string()) {
      return absl::InvalidArgumentError(
          "overrides_json: \"pipeline.stop_after\" must be a stage name such as \"mvs\"");
    }
    absl::StatusOr<Stage> stage = PipelineStageFromName(value.get<std::string>());
    if (!stage.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("overrides_json: pipeline.stop_after: ", stage.status().message()));
    }
    config->stop_after = *stage;
  }
  overrides.erase(it);
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<JobConfig> ApplyJobSpec(const JobSpec& spec, const PipelineOptions& base) {
  JobConfig config;
  config.options = base;
  SVBRDF_RETURN_IF_ERROR(ApplyPreset(spec.preset, &config.options));
  if (!spec.preset.empty() && spec.preset != "default") {
    config.notes.push_back(absl::StrCat("preset ", spec.preset));
  }
  if (!spec.flash_json.empty()) {
    SVBRDF_RETURN_IF_ERROR(common::ParseFlashJson(spec.flash_json, "flash_json").status());
    config.flash_json = spec.flash_json;
    config.notes.push_back("flash calibration given with the job: albedo in absolute units");
  }
  if (!spec.overrides_json.empty()) {
    json overrides;
    try {
      overrides = json::parse(spec.overrides_json);
    } catch (const json::parse_error& e) {
      return absl::InvalidArgumentError(
          absl::StrCat("overrides_json: not valid JSON (", e.what(), "); fix the syntax"));
    }
    if (!overrides.is_object()) {
      return absl::InvalidArgumentError(
          "overrides_json must be a JSON object like {\"sfm\": {...}, \"mvs\": {...}}");
    }
    SVBRDF_RETURN_IF_ERROR(TakePipelineSection(overrides, &config));
    SVBRDF_RETURN_IF_ERROR(RefuseWorkerOnlyOptions(overrides));
    SVBRDF_RETURN_IF_ERROR(ApplyConfigJson(overrides.dump(), "overrides_json", &config.options));
  }
  // The svbrdf stage's settings, by key: a build whose pipeline has no svbrdf section (or not
  // these fields) runs without them and says so.
  std::vector<OptionField> fields = ListOptions(&config.options);
  auto set = [&](const char* key, const char* proto_name, double value, bool is_int) {
    if (value == 0) return;
    for (OptionField& f : fields) {
      if (f.key != key) continue;
      if (is_int && std::holds_alternative<int*>(f.field)) {
        *std::get<int*>(f.field) = static_cast<int>(value);
        return;
      }
      if (!is_int && std::holds_alternative<double*>(f.field)) {
        *std::get<double*>(f.field) = value;
        return;
      }
    }
    config.notes.push_back(absl::StrCat(proto_name, "=", value, " not applied: this worker's ",
                                        "pipeline has no option ", key));
  };
  set("svbrdf.num_bases", "basis_count", spec.basis_count, true);
  set("svbrdf.max_iterations", "max_iterations", spec.max_iterations, true);
  set("svbrdf.test_fraction", "test_fraction", spec.test_fraction, false);
  SVBRDF_RETURN_IF_ERROR(config.options.Check());
  if (config.stop_after != PipelineInputs{}.stop_after) {
    config.notes.push_back(
        absl::StrCat("stopping after stage ", common::StageName(config.stop_after)));
  }
  return config;
}

bool IsWorkerOnlyOption(const std::string& key) {
  return std::find(std::begin(kWorkerOnlyOptions), std::end(kWorkerOnlyOptions), key) !=
         std::end(kWorkerOnlyOptions);
}

bool IsTransientTransferFault(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kInternal:
    case absl::StatusCode::kResourceExhausted:
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kUnknown:
    case absl::StatusCode::kDataLoss:
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kPermissionDenied:
      return true;
    default:
      return false;
  }
}

bool DiskNearlyFull(const std::string& path, int64_t min_free_bytes) {
  struct statvfs fs_stats {};
  if (::statvfs(path.c_str(), &fs_stats) != 0) return false;
  const auto free_bytes =
      static_cast<int64_t>(fs_stats.f_bavail) * static_cast<int64_t>(fs_stats.f_frsize);
  return free_bytes < min_free_bytes;
}

std::string WithoutWorkerPaths(std::string text, std::vector<std::string> dirs) {
  std::sort(dirs.begin(), dirs.end(),
            [](const std::string& a, const std::string& b) { return a.size() > b.size(); });
  for (std::string dir : dirs) {
    while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
    if (dir.size() <= 1) continue;  // "" or "/": not a worker path
    text = absl::StrReplaceAll(text, {{dir + "/", ""}});
    text = absl::StrReplaceAll(text, {{dir, "."}});
  }
  return text;
}

absl::StatusOr<std::vector<ResultFile>> ListResultFiles(const std::string& out_dir,
                                                        const std::vector<std::string>& skip_dirs) {
  std::error_code error;
  if (!fs::is_directory(out_dir, error)) {
    return absl::NotFoundError(absl::StrCat("result folder ", out_dir, " does not exist"));
  }
  std::vector<ResultFile> files;
  const fs::path root(out_dir);
  fs::recursive_directory_iterator it(root, error), end;
  if (error) {
    return absl::InternalError(absl::StrCat("cannot list ", out_dir, ": ", error.message()));
  }
  for (; it != end; it.increment(error)) {
    if (error) {
      return absl::InternalError(absl::StrCat("cannot list ", out_dir, ": ", error.message()));
    }
    const fs::path relative = it->path().lexically_relative(root);
    if (it.depth() == 0 && it->is_directory(error) &&
        std::find(skip_dirs.begin(), skip_dirs.end(), relative.string()) != skip_dirs.end()) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_symlink(error) || !it->is_regular_file(error)) continue;
    ResultFile file;
    file.name = relative.generic_string();
    if (!common::CheckArtifactName(file.name).ok()) continue;
    file.path = it->path().string();
    file.media_type = MediaTypeFor(file.name);
    file.size_bytes = static_cast<int64_t>(it->file_size(error));
    if (error) continue;  // vanished while listing
    files.push_back(std::move(file));
  }
  std::sort(files.begin(), files.end(), [](const ResultFile& a, const ResultFile& b) {
    const bool a_report = a.name == "report.json", b_report = b.name == "report.json";
    if (a_report != b_report) return b_report;
    return a.name < b.name;
  });
  return files;
}

std::string MediaTypeFor(const std::string& name) {
  std::string ext = fs::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::pair<const char*, const char*> kTypes[] = {
      {".json", "application/json"},
      {".glb", "model/gltf-binary"},
      {".gltf", "model/gltf+json"},
      {".obj", "model/obj"},
      {".mtl", "model/mtl"},
      {".ply", "application/x-ply"},
      {".png", "image/png"},
      {".jpg", "image/jpeg"},
      {".jpeg", "image/jpeg"},
      {".exr", "image/x-exr"},
      {".tif", "image/tiff"},
      {".tiff", "image/tiff"},
      {".txt", "text/plain"},
      {".log", "text/plain"},
      {".csv", "text/csv"},
      {".html", "text/html"},
      {".db", "application/vnd.sqlite3"},
  };
  for (const auto& [extension, type] : kTypes) {
    if (ext == extension) return type;
  }
  return "application/octet-stream";
}

}  // namespace svbrdf::worker
