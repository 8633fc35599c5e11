// The run report (OUT/report.json, docs/FORMATS.md, "Result directory"): per-stage seconds and peak
// memory, the photos that were rejected and why, SfM figures, MVS and mesh sizes, warnings. It is
// written after every stage and when a stage fails, so a failed job still says what happened.
//
// JSON layout (keys are stable; absent stages are absent):
//   {"status": "ok" | "failed" | "cancelled", "error": "...", "failed_stage": "sfm",
//    "stop_after": "sfm",
//    "ingest": {"status", "seconds", "peak_rss_mb", "files", "accepted", "cameras": [...]},
//    "sfm":    {"status", "seconds", "peak_rss_mb", "registered", "total", "reproj_err_px",
//               "points", "models", "source": "colmap" | "given", "unregistered": [...]},
//    "mvs":    {"status", "seconds", "peak_rss_mb", "points", "depth_maps",
//               "seconds_per_depth_map"},
//    "mesh":   {"vertices", "triangles", "source": "mvs" | "given"},
//    "svbrdf": {"status", "seconds", "peak_rss_mb", "bases", "best_iteration", "train_photos",
//               "test_photos", "train_samples", "test_samples", "weight_holes", "normal_holes",
//               "iterations": [{"iteration", "train_rmse", "test_rmse"}],
//               "bases_trials": [{"bases", "test_rmse"}]},
//    "export": {"status", "seconds", "peak_rss_mb", "details": {worker/export's summary}},
//    "photos": [{"name", "exposure_scale", "exposure_from_exif", "camera", "saturated_fraction", "blur"}],
//    "rejected": [{"name", "reason"}], "warnings": [...]}
// Stage status: "ok", "failed", "given" (replaced by --cameras / --mesh).
// peak_rss_mb is the larger of this process's peak during the stage (VmHWM, reset at the stage's
// start where the kernel allows) and the peak of the child processes (COLMAP) if it rose.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "worker/ingest/ingest.h"
#include "worker/sfm/sfm.h"

namespace svbrdf::worker {

struct StageReport {
  std::string status;  // "ok", "failed", "given"
  double seconds = 0;
  double peak_rss_mb = 0;
  std::string error;                      // when failed
  std::map<std::string, double> figures;  // "registered", "points", ...
  // Lists of rows, e.g. svbrdf's "iterations": [{"iteration": 1, "train_rmse": ..}, ...].
  std::map<std::string, std::vector<std::map<std::string, double>>> tables;
  // A JSON object written under "details" (export: ExportSummaryJson).
  std::string details_json;
  std::vector<std::string> unregistered;  // sfm only
  std::string source;                     // sfm/mesh: "colmap", "given", "mvs"
};

struct Report {
  std::string status = "running";  // "ok", "failed", "cancelled"
  std::string error;
  std::string failed_stage;
  std::string stop_after;
  // In run order; the key is the stage name ("ingest", "sfm", "mvs", "mesh").
  std::vector<std::pair<std::string, StageReport>> stages;
  int files_seen = 0;
  std::vector<IngestedPhoto> photos;
  std::vector<CameraGroup> cameras;
  std::vector<SfmCamera> sfm_cameras;  // what SfM made of each camera group
  std::vector<RejectedPhoto> rejected;
  std::vector<std::string> warnings;

  // The stage called `name`, appended if absent.
  StageReport& Stage(const std::string& name);
  const StageReport* FindStage(const std::string& name) const;
  std::string ToJson() const;
};

// Writes report.ToJson() to `path` atomically (write beside, rename).
absl::Status WriteReport(const std::string& path, const Report& report);

// Measures one stage: wall-clock seconds and peak resident memory (see the header comment).
class StageMeter {
 public:
  StageMeter();  // starts the clock, resets the peak where possible
  double Seconds() const;
  double PeakRssMb() const;

 private:
  double start_s_ = 0;
  double children_peak_before_mb_ = 0;
};

}  // namespace svbrdf::worker
