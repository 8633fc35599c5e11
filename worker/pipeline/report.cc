#include "worker/pipeline/report.h"

#include <sys/resource.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "absl/strings/str_cat.h"

namespace svbrdf::worker {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// VmHWM of this process, MB (0 when /proc is unavailable).
double SelfPeakMb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

double ChildrenPeakMb() {
  rusage usage{};
  getrusage(RUSAGE_CHILDREN, &usage);
  return usage.ru_maxrss / 1024.0;  // kB on Linux
}

}  // namespace

StageMeter::StageMeter() {
  // Writing 5 to clear_refs resets VmHWM to the current RSS (Linux >= 4.0); if the kernel or a
  // sandbox refuses, the peak is the process's peak so far, an upper bound.
  std::ofstream("/proc/self/clear_refs") << "5";
  children_peak_before_mb_ = ChildrenPeakMb();
  start_s_ = NowSeconds();
}

double StageMeter::Seconds() const { return NowSeconds() - start_s_; }

double StageMeter::PeakRssMb() const {
  double peak = SelfPeakMb();
  const double children = ChildrenPeakMb();
  if (children > children_peak_before_mb_) peak = std::max(peak, children);
  return peak;
}

StageReport& Report::Stage(const std::string& name) {
  for (auto& [stage_name, stage] : stages) {
    if (stage_name == name) return stage;
  }
  stages.emplace_back(name, StageReport{});
  return stages.back().second;
}

const StageReport* Report::FindStage(const std::string& name) const {
  for (const auto& [stage_name, stage] : stages) {
    if (stage_name == name) return &stage;
  }
  return nullptr;
}

namespace {

// report.json's ingest "cameras": one entry per camera group, with where its focal came from.
json CameraGroupsJson(const std::vector<CameraGroup>& cameras) {
  json list = json::array();
  auto optional = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  for (const CameraGroup& g : cameras) {
    list.push_back({{"make", g.make},
                    {"model", g.model},
                    {"width", g.width},
                    {"height", g.height},
                    {"photos", g.members.size()},
                    {"focal_px", optional(g.focal_px)},
                    {"focal_source", FocalSourceName(g.focal_source)},
                    {"focal_weak", g.focal_weak},
                    {"focal_length_mm", optional(g.focal_length_mm)},
                    {"sensor_width_mm", optional(g.sensor_width_mm)}});
  }
  return list;
}

// report.json's sfm "cameras": the model, prior and result of each camera group.
json SfmCamerasJson(const std::vector<SfmCamera>& cameras) {
  json list = json::array();
  for (const SfmCamera& c : cameras) {
    list.push_back({{"camera", c.group},
                    {"model", c.model},
                    {"model_reason", c.model_reason},
                    {"prior_focal_px", c.prior_focal_px},
                    {"prior_source", c.prior_source},
                    {"prior_weak", c.prior_weak},
                    {"registered", c.registered},
                    {"focal_px", c.focal_px},
                    {"k1", c.k1},
                    {"k2", c.k2}});
  }
  return list;
}

}  // namespace

std::string Report::ToJson() const {
  json j = json::object();
  j["status"] = status;
  if (!error.empty()) j["error"] = error;
  if (!failed_stage.empty()) j["failed_stage"] = failed_stage;
  if (!stop_after.empty()) j["stop_after"] = stop_after;
  for (const auto& [name, stage] : stages) {
    json s = json::object();
    if (!stage.status.empty()) s["status"] = stage.status;
    if (name != "mesh") {
      s["seconds"] = stage.seconds;
      s["peak_rss_mb"] = stage.peak_rss_mb;
    }
    if (!stage.error.empty()) s["error"] = stage.error;
    if (!stage.source.empty()) s["source"] = stage.source;
    for (const auto& [key, value] : stage.figures) {
      // Counts as integers, measurements as numbers.
      if (value == static_cast<double>(static_cast<long long>(value)) && key != "reproj_err_px" &&
          key.find("seconds") == std::string::npos) {
        s[key] = static_cast<long long>(value);
      } else {
        s[key] = value;
      }
    }
    for (const auto& [key, rows] : stage.tables) {
      json list = json::array();
      for (const auto& row : rows) list.push_back(json(row));
      s[key] = list;
    }
    if (!stage.details_json.empty()) {
      s["details"] = json::parse(stage.details_json, nullptr, /*allow_exceptions=*/false);
    }
    if (name == "sfm") {
      s["unregistered"] = stage.unregistered;
      if (!sfm_cameras.empty()) s["cameras"] = SfmCamerasJson(sfm_cameras);
    }
    if (name == "ingest") {
      s["files"] = files_seen;
      s["accepted"] = photos.size();
      s["cameras"] = CameraGroupsJson(cameras);
    }
    j[name] = s;
  }
  json photo_list = json::array();
  for (const IngestedPhoto& p : photos) {
    photo_list.push_back({{"name", p.name},
                          {"exposure_scale", p.exposure_scale},
                          {"exposure_from_exif", p.exposure_from_exif},
                          {"camera", p.group},
                          {"focal_px", p.focal_px ? json(*p.focal_px) : json(nullptr)},
                          {"focal_source", FocalSourceName(p.focal.source)},
                          {"width", p.width},
                          {"height", p.height},
                          {"saturated_fraction", p.saturated_fraction},
                          {"blur", p.blur},
                          {"sha256", p.sha256}});
  }
  j["photos"] = photo_list;
  json rejected_list = json::array();
  for (const RejectedPhoto& r : rejected) {
    rejected_list.push_back({{"name", r.name}, {"reason", r.reason}});
  }
  j["rejected"] = rejected_list;
  j["warnings"] = warnings;
  return j.dump(2) + "\n";
}

absl::Status WriteReport(const std::string& path, const Report& report) {
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::trunc);
    out << report.ToJson();
    if (!out) {
      return absl::PermissionDeniedError(
          absl::StrCat(temp, ": cannot be written; check that the output folder is writable"));
    }
  }
  std::error_code error;
  fs::rename(temp, path, error);
  if (error) {
    return absl::PermissionDeniedError(absl::StrCat(path, ": ", error.message()));
  }
  return absl::OkStatus();
}

}  // namespace svbrdf::worker
