// Progress reporting and cooperative cancellation for long-running stages (STYLE.md: "Long loops
// check the cancel token and report [i/n] progress"). Pure C++; the worker agent turns events into
// heartbeats, the CLI into log lines.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"

namespace svbrdf::common {

// The stages of a job, in the order they run: the worker agent's (fetch the photos, upload the
// results) around the pipeline's. The proto's svbrdf.v1.Stage lists the same, value for value
// (worker/agent/agent_test.cc checks).
enum class Stage { kFetch = 1, kIngest, kSfm, kMvs, kSvbrdf, kExport, kUpload };
inline constexpr Stage kAllStages[] = {Stage::kFetch,  Stage::kIngest, Stage::kSfm,   Stage::kMvs,
                                       Stage::kSvbrdf, Stage::kExport, Stage::kUpload};
std::string StageName(Stage stage);  // "fetch", "ingest", "sfm", "mvs", "svbrdf", ...
std::optional<Stage> StageFromName(std::string_view name);

// The whole job's completion when `stage` is `fraction` done: the earlier stages' shares plus
// this one's share of it. The shares are the stages' times on the demo capture (about 45% SfM,
// 12% MVS, 38% svbrdf; docs/BENCHMARKS.md); a job that stops early jumps to 1 at its end.
double JobFraction(Stage stage, double fraction);

// One progress report. `fraction` is the stage's own completion in [0, 1].
struct ProgressEvent {
  Stage stage = Stage::kIngest;
  double fraction = 0;  // [0, 1] within the stage
  std::string message;  // human-readable, e.g. "[12/40] depth map of IMG_0012.jpg"
  std::map<std::string, double> metrics;  // per-stage figures, e.g. {"registered": 38}
};

// Thread-safe fan-out of progress events to one sink (which may be empty: events are dropped).
class Progress {
 public:
  using Sink = std::function<void(const ProgressEvent&)>;
  Progress() = default;
  explicit Progress(Sink sink) : sink_(std::make_shared<Sink>(std::move(sink))) {}

  void Report(const ProgressEvent& event) const;
  void Report(Stage stage, double fraction, const std::string& message) const {
    Report(ProgressEvent{stage, fraction, message, {}});
  }

 private:
  std::shared_ptr<Sink> sink_;
  std::shared_ptr<std::mutex> mutex_ = std::make_shared<std::mutex>();
};

// A part of a stage's work, reported as a share of it: the part's fractions [0, 1] map to
// [begin, end] of `stage` and never go below what the part reported last (a part may restart its
// own count, as the svbrdf stage's B trials do); messages get `prefix`. Every event is reported
// as `stage`: the mvs code's Poisson solve inside the svbrdf stage's geometry rounds is svbrdf
// work.
Progress ProgressPart(const Progress& whole, Stage stage, double begin, double end,
                      std::string prefix = {});

// Set once by whoever wants the work stopped (a signal handler, the agent on a cancelled lease);
// polled by stages. Cheap to check in inner loops.
class CancelToken {
 public:
  void Cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool IsCancelled() const { return cancelled_.load(std::memory_order_relaxed); }
  // OK, or CANCELLED with "`what` cancelled" for the caller to return.
  absl::Status Check(const std::string& what) const;

 private:
  std::atomic<bool> cancelled_{false};
};

}  // namespace svbrdf::common
