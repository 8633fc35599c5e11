// Progress reporting and cooperative cancellation for long-running stages (STYLE.md: "Long loops
// check the cancel token and report [i/n] progress"). Pure C++; the worker agent turns events into
// heartbeats, the CLI into log lines.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/status.h"

namespace svbrdf::common {

// One progress report. `fraction` is the stage's own completion in [0, 1].
struct ProgressEvent {
  std::string stage;    // "ingest", "sfm", "mvs", ...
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
  void Report(const std::string& stage, double fraction, const std::string& message) const {
    Report(ProgressEvent{stage, fraction, message, {}});
  }

 private:
  std::shared_ptr<Sink> sink_;
  std::shared_ptr<std::mutex> mutex_ = std::make_shared<std::mutex>();
};

// A part of a stage's work, reported as a share of it: the part's fractions [0, 1] map to
// [begin, end] of `stage` and never go below what the part reported last (a part may restart its
// own count, as the svbrdf stage's B trials do); messages get `prefix`. Every event is reported
// as `stage`: a sub-step's own name (the Poisson solve inside the svbrdf stage) is not a stage of
// the job.
Progress ProgressPart(const Progress& whole, std::string stage, double begin, double end,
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
