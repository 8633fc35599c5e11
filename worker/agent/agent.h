// The worker agent behind `svbrdf-worker serve` (docs/DESIGN.md, "The service"; the protocol is
// svbrdf.v1.WorkerService in proto/svbrdf/v1/worker.proto, server/README.md "For the worker
// agent"). This header includes no gRPC or generated code; agent.cc is the only worker code that
// does.
//
// The loop, one job at a time:
//   AcquireLease (long poll) -> FetchPhoto each photo into SCRATCH/<job>-<attempt>/photos
//   (resumed from the last offset on a broken stream; size and sha256 verified) -> the pipeline
//   in-process (worker/pipeline/pipeline.h) on SCRATCH/<job>-<attempt>/out, with the lease's
//   options (lease_options.h) -> every file of the result (ListResultFiles: OUT/ without the
//   sfm/ and mvs/ work folders; OUT/report.json last) uploaded with UploadArtifact, in chunks of
//   at most 1 MiB, with its media type and sha256 -> CompleteJob.
//   A pipeline failure uploads OUT/report.json (it says what went wrong) and calls
//   FailJob(reason, IsRetryable(code)).
// Throughout the job a Heartbeat goes out every min(lease.heartbeat_interval_ms,
// max_heartbeat_interval_ms) with the latest progress and the log lines since the previous one.
//   - reply `cancel`: the pipeline is stopped through its CancelToken (which ends COLMAP's
//     process groups) and nothing more is called for the lease;
//   - ABORTED on any call (the lease was lost: expired and re-queued, or the job finished): the
//     job is dropped the same way, nothing is uploaded;
//   - UNAVAILABLE (the server is down or restarting): retried; the lease decides.
// Drain() (SIGTERM): no new lease; a job in its pipeline or fetch is stopped and handed back
// with FailJob(retryable) so that it runs again at once elsewhere; a job already uploading its
// result finishes. Then Run() returns OK.
// When the server cannot be reached, AcquireLease is retried with exponential backoff
// (initial_backoff_s doubling to max_backoff_s, reset by any answer).
//
// Ownership: the agent owns its scratch folders (removed after each job unless keep_scratch).
// Thread-safety: Run() once, from one thread; Drain() and stats() from any thread.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/progress/progress.h"
#include "worker/pipeline/options.h"
#include "worker/pipeline/pipeline.h"

namespace svbrdf::worker {

// The pipeline as the agent calls it (RunPipeline's signature minus the report); tests pass a
// stand-in.
using PipelineRunner =
    std::function<absl::Status(const PipelineOptions&, const PipelineInputs&,
                               const common::Progress&, const common::CancelToken&)>;

struct AgentOptions {
  std::string server;            // "host:port" of svbrdf-server (required)
  std::string token;             // bearer token of a WORKER (or ADMIN) user (required)
  std::string tls_ca_pem;        // PEM root certificates: connect with TLS; empty = plaintext
  std::string worker_id;         // 1-128 characters, shown in the server's logs (required)
  std::string scratch_dir;       // parent of the per-job folders; created if missing (required)
  PipelineOptions base_options;  // the worker's own settings, under each lease's options
  int lease_wait_ms = 30'000;    // AcquireLease long poll, 0..60000 ms
  // Heartbeats go out at least this often, even when the lease allows longer, so that a cancel
  // reaches the pipeline within ~this time (the service promises 5 s). Milliseconds, >= 100.
  int max_heartbeat_interval_ms = 2'000;
  double initial_backoff_s = 0.5;  // first retry delay when the server is unreachable, seconds
  double max_backoff_s = 15;       // cap of the doubling delay, seconds
  // How long CompleteJob / FailJob / uploads are retried while the server is unreachable, s.
  double finish_retry_s = 120;
  bool keep_scratch = false;  // keep SCRATCH/<job>-<attempt> after the job (debugging)
  // A pipeline that fails with less than this free on the scratch disk is handed back for another
  // attempt (another worker may have room), whatever its error. Bytes, >= 0; default 256 MiB.
  int64_t min_free_scratch_bytes = int64_t{256} << 20;
  int max_jobs = 0;  // return after this many leases (0 = never; tests)
  // Top-level folders of OUT that are work, not results: not uploaded.
  std::vector<std::string> skip_dirs = {"sfm", "mvs"};
  PipelineRunner run_pipeline;  // empty = RunPipeline

  // InvalidArgument naming the bad field.
  absl::Status Check() const;
};

// What became of the leases so far.
struct AgentStats {
  int leases = 0;     // leases received
  int completed = 0;  // CompleteJob accepted
  int failed = 0;     // FailJob accepted (retryable or not)
  int dropped = 0;    // cancelled by the owner, lease lost (ABORTED), or the server unreachable
  int returned = 0;   // handed back by Drain() (counted in failed too)
};

class Agent {
 public:
  explicit Agent(AgentOptions options);
  ~Agent();
  Agent(const Agent&) = delete;
  Agent& operator=(const Agent&) = delete;

  // Serves leases until Drain() (OK) or max_jobs leases (OK). Returns an error only for what no
  // retry can fix: bad options (InvalidArgument), a token the server refuses
  // (UNAUTHENTICATED, PERMISSION_DENIED), an unusable scratch dir.
  absl::Status Run();
  // Asks Run() to finish the current job cleanly and return. Thread-safe, returns at once; not
  // async-signal-safe (call it from a thread that waits for the signal).
  void Drain();
  AgentStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace svbrdf::worker
