// Capture feedback while shooting: after photos arrive in (or leave) an open job, a quick,
// incremental COLMAP run on small copies of its accepted photos, summarised as a "coverage"
// event (coverage_summary.h) that the capture app shows.
//
// Cheap by construction: each photo is shrunk once (longer side max_image_size_px, upright, its
// EXIF focal length kept) and its SIFT features extracted once; COLMAP's database is kept per
// job, so the exhaustive matcher only matches pairs with the new photos; the mapper then runs
// from scratch on the current photos (a retake or deletion leaves the set). Runs are one at a
// time on one thread, with one COLMAP thread; photos that arrive during a run are covered by the
// next, so a burst of uploads costs one run per finished run, not per photo. Figures:
// docs/BENCHMARKS.md, "Coverage while shooting".
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "common/progress/progress.h"
#include "server/blobs/blob_store.h"
#include "server/coverage/coverage_summary.h"
#include "server/jobs/job_store.h"

namespace svbrdf::server {

class ServiceCore;

struct CoverageMonitorOptions {
  std::string workspace_root;  // one folder per open job below it (created)
  std::string colmap_binary = "colmap";
  // The copies' longer side and their SIFT features: 34 of rodin-a's first 40 photos register at
  // 1000 px / 2048, 19 at 800 px / 1024 (the full SfM, 3200 px / 8192: 58 of the first 60).
  int max_image_size_px = 1000;
  int max_num_features = 2048;
  double step_timeout_s = 600;  // per COLMAP call
  CoverageOptions summary;
};

class CoverageMonitor {
 public:
  // `core` records the events; `jobs` and `blobs` give the photos. All must outlive the monitor.
  CoverageMonitor(JobStore* jobs, BlobStore* blobs, ServiceCore* core,
                  CoverageMonitorOptions options);
  ~CoverageMonitor();  // Stop()

  // Starts the thread that runs the updates. Stop() cancels a COLMAP call in flight and joins.
  void Start();
  void Stop();

  // Marks the job for an update (for ServiceCore's job-changed listener: quick). When the job
  // whose run is in flight is no longer UPLOADING (committed, cancelled, deleted), the run is
  // stopped: its COLMAP would only compete with the job's own.
  void JobChanged(int64_t job_id);

  // One update now, on this thread: the summary it recorded. FailedPrecondition when the job is
  // no longer UPLOADING (its workspace is removed); Internal when COLMAP fails; Cancelled when
  // `cancel` fires (default: Stop()).
  absl::StatusOr<CaptureCoverage> Update(int64_t job_id);
  absl::StatusOr<CaptureCoverage> Update(int64_t job_id, const common::CancelToken& cancel);

  // Removes the workspaces of jobs that are no longer UPLOADING (committed, cancelled, gone).
  void RemoveFinishedWorkspaces();

 private:
  void Loop();

  JobStore* jobs_;
  BlobStore* blobs_;
  ServiceCore* core_;
  CoverageMonitorOptions options_;
  common::CancelToken cancel_;  // Stop()
  std::mutex mutex_;
  int64_t running_job_ = 0;  // whose run is in flight (0: none), and its own cancel
  std::shared_ptr<common::CancelToken> run_cancel_;
  std::condition_variable wake_;
  std::deque<int64_t> pending_;  // jobs to update, in the order they changed
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace svbrdf::server
