#include "worker/agent/agent.h"

#include <grpcpp/grpcpp.h>
#include <spdlog/sinks/base_sink.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "common/logging/logging.h"
#include "common/names/names.h"
#include "common/status/status_macros.h"
#include "proto/grpc_status.h"
#include "svbrdf/v1/worker.grpc.pb.h"
#include "worker/agent/lease_options.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// common::Stage is svbrdf.v1.Stage, value for value (and agent_test checks the names).
static_assert(static_cast<int>(common::Stage::kFetch) == v1::STAGE_FETCH &&
              static_cast<int>(common::Stage::kIngest) == v1::STAGE_INGEST &&
              static_cast<int>(common::Stage::kSfm) == v1::STAGE_SFM &&
              static_cast<int>(common::Stage::kMvs) == v1::STAGE_MVS &&
              static_cast<int>(common::Stage::kSvbrdf) == v1::STAGE_SVBRDF &&
              static_cast<int>(common::Stage::kExport) == v1::STAGE_EXPORT &&
              static_cast<int>(common::Stage::kUpload) == v1::STAGE_UPLOAD &&
              v1::Stage_MAX == v1::STAGE_UPLOAD);
v1::Stage ToProto(common::Stage stage) { return static_cast<v1::Stage>(stage); }

constexpr size_t kChunkBytes = 1 << 20;   // UploadArtifact chunks (the API's maximum)
constexpr size_t kMaxLogLine = 4096;      // HeartbeatRequest.log_lines limit
constexpr size_t kMaxPendingLines = 500;  // lines kept while the server is unreachable

// Worth calling again after a pause: the server is down, restarting or overloaded.
bool IsTransient(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::DEADLINE_EXCEEDED ||
         code == grpc::StatusCode::CANCELLED || code == grpc::StatusCode::UNKNOWN;
}

// Doubling delays from initial_s up to max_s between tries of a call to the server.
class Backoff {
 public:
  Backoff(double initial_s, double max_s) : initial_s_(initial_s), max_s_(max_s) {}
  // The delay the next Sleep() waits, seconds.
  double next_s() const { return next_s_; }
  // The delay to wait now (then the next one doubles).
  std::chrono::duration<double> Take() {
    const double now_s = next_s_;
    next_s_ = std::min(2 * next_s_, max_s_);
    return std::chrono::duration<double>(now_s);
  }
  void Sleep() { std::this_thread::sleep_for(Take()); }
  void Reset() { next_s_ = initial_s_; }

 private:
  double initial_s_, max_s_;
  double next_s_ = initial_s_;
};

std::string Truncated(std::string line) {
  if (line.size() > kMaxLogLine) line.resize(kMaxLogLine);
  return line;
}

// Copies the pipeline's log lines (info and above of "pipeline", warnings and above of the
// stages) to whoever is registered: the job running now.
class JobLogSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  void SetTarget(std::function<void(std::string)> target) {
    std::lock_guard lock(target_mutex_);
    target_ = std::move(target);
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    const std::string_view logger(msg.logger_name.data(), msg.logger_name.size());
    const auto min_level = logger == "pipeline" ? spdlog::level::info : spdlog::level::warn;
    if (msg.level < min_level) return;
    std::string line = std::string(logger) + ": ";
    if (msg.level >= spdlog::level::warn) {
      const auto name = spdlog::level::to_string_view(msg.level);
      line += std::string(name.data(), name.size()) + ": ";
    }
    line.append(msg.payload.data(), msg.payload.size());
    std::lock_guard lock(target_mutex_);
    if (target_) target_(std::move(line));
  }
  void flush_() override {}

 private:
  std::mutex target_mutex_;
  std::function<void(std::string)> target_;
};

JobLogSink& PipelineLogSink() {
  static const std::shared_ptr<JobLogSink> sink = [] {
    auto shared = std::make_shared<JobLogSink>();
    for (const char* name : {"pipeline", "ingest", "sfm", "mvs", "svbrdf"}) {
      common::GetLogger(name)->sinks().push_back(shared);
    }
    return shared;
  }();
  return *sink;
}

// Why a job stopped before its end.
enum class StopReason { kNone, kCancelled, kAborted, kDrained };
enum class Phase { kFetching, kRunning, kUploading };
enum class Outcome { kCompleted, kFailed, kDropped, kReturned };

// One lease, shared by the job thread and its heartbeat thread.
class Job {
 public:
  explicit Job(const v1::Lease& lease) : lease_(lease) {}

  const v1::Lease& lease() const { return lease_; }
  const std::string& id() const { return lease_.job_id(); }
  uint32_t attempt() const { return lease_.attempt(); }
  const common::CancelToken& cancel() const { return cancel_; }

  // The first reason wins; stops the pipeline.
  void Stop(StopReason reason) {
    std::lock_guard lock(mutex_);
    if (stop_ == StopReason::kNone) stop_ = reason;
    cancel_.Cancel();
    cv_.notify_all();
  }
  StopReason stop() const {
    std::lock_guard lock(mutex_);
    return stop_;
  }
  // Drain stops a job unless it is already uploading its result.
  void DrainUnlessUploading() {
    std::lock_guard lock(mutex_);
    if (phase_ == Phase::kUploading || stop_ != StopReason::kNone) return;
    stop_ = StopReason::kDrained;
    cancel_.Cancel();
    cv_.notify_all();
  }
  // Enters the upload phase; false if the job was stopped first.
  bool StartUploading() {
    std::lock_guard lock(mutex_);
    if (stop_ != StopReason::kNone) return false;
    phase_ = Phase::kUploading;
    return true;
  }
  void SetPhase(Phase phase) {
    std::lock_guard lock(mutex_);
    phase_ = phase;
  }
  Phase phase() const {
    std::lock_guard lock(mutex_);
    return phase_;
  }

  void SetProgress(const common::ProgressEvent& event) {
    std::lock_guard lock(mutex_);
    v1::Progress progress;
    const std::string stage = common::StageName(event.stage);
    progress.set_stage(stage);
    progress.set_stage_id(ToProto(event.stage));
    progress.set_fraction(std::clamp(event.fraction, 0.0, 1.0));
    job_fraction_ = std::max(job_fraction_, common::JobFraction(event.stage, event.fraction));
    progress.set_job_fraction(job_fraction_);
    progress.set_message(event.message);
    for (const auto& [key, value] : event.metrics) (*progress.mutable_metrics())[key] = value;
    if (event.stage != last_stage_) {
      last_stage_ = event.stage;
      AddLogLocked(absl::StrCat("stage ", stage, ": ", event.message));
    }
    progress_ = std::move(progress);
  }
  void AddLog(std::string line) {
    std::lock_guard lock(mutex_);
    AddLogLocked(std::move(line));
  }
  // The progress and pending lines for a heartbeat (the lines are taken).
  void TakeHeartbeat(v1::HeartbeatRequest* request) {
    std::lock_guard lock(mutex_);
    request->set_job_id(lease_.job_id());
    request->set_attempt(lease_.attempt());
    if (progress_) *request->mutable_progress() = *progress_;
    for (std::string& line : lines_) request->add_log_lines(std::move(line));
    lines_.clear();
  }
  // Puts back lines of a heartbeat that did not arrive.
  void ReturnLines(const v1::HeartbeatRequest& request) {
    std::lock_guard lock(mutex_);
    for (int i = request.log_lines_size() - 1; i >= 0; --i) {
      if (lines_.size() < kMaxPendingLines) lines_.push_front(request.log_lines(i));
    }
  }

  // Heartbeat thread: waits `interval` or until the job ends / stops.
  bool WaitForNextBeat(std::chrono::milliseconds interval) {
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, interval, [&] { return finished_ || stop_ != StopReason::kNone; });
    return !finished_ && stop_ == StopReason::kNone;
  }
  void Finish() {
    std::lock_guard lock(mutex_);
    finished_ = true;
    cv_.notify_all();
  }

 private:
  void AddLogLocked(std::string line) {
    if (lines_.size() >= kMaxPendingLines) lines_.pop_front();
    lines_.push_back(Truncated(std::move(line)));
  }

  const v1::Lease lease_;
  common::CancelToken cancel_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  StopReason stop_ = StopReason::kNone;
  Phase phase_ = Phase::kFetching;
  bool finished_ = false;
  std::optional<v1::Progress> progress_;
  double job_fraction_ = 0;  // the attempt's, forward only
  std::optional<common::Stage> last_stage_;
  std::deque<std::string> lines_;
};

// The job's flash calibration as a file in its scratch folder `dir`, as `run --flash` takes it;
// "" when the job has none.
std::string WriteJobFlash(const JobConfig& config, const fs::path& dir) {
  if (config.flash_json.empty()) return "";
  const std::string path = (dir / "flash.json").string();
  std::ofstream(path) << config.flash_json;
  return path;
}

}  // namespace

absl::Status AgentOptions::Check() const {
  if (server.empty()) return absl::InvalidArgumentError("--server is required (host:port)");
  if (token.empty()) {
    return absl::InvalidArgumentError(
        "no worker token; pass --token-file (svbrdf-server writes DATA_DIR/worker.token)");
  }
  if (worker_id.empty() || worker_id.size() > 128) {
    return absl::InvalidArgumentError("--worker-id must be 1-128 characters");
  }
  if (scratch_dir.empty()) return absl::InvalidArgumentError("--scratch-dir is required");
  if (min_free_scratch_bytes < 0) {
    return absl::InvalidArgumentError("min_free_scratch_bytes must be >= 0");
  }
  if (lease_wait_ms < 0 || lease_wait_ms > 60'000) {
    return absl::InvalidArgumentError("lease_wait_ms must be in 0..60000");
  }
  if (max_heartbeat_interval_ms < 100) {
    return absl::InvalidArgumentError("max_heartbeat_interval_ms must be >= 100");
  }
  if (initial_backoff_s <= 0 || max_backoff_s < initial_backoff_s) {
    return absl::InvalidArgumentError("backoff: need 0 < initial_backoff_s <= max_backoff_s");
  }
  if (finish_retry_s < 0) return absl::InvalidArgumentError("finish_retry_s must be >= 0");
  if (max_jobs < 0) return absl::InvalidArgumentError("max_jobs must be >= 0");
  return base_options.Check();
}

struct Agent::Impl {
  explicit Impl(AgentOptions o) : options(std::move(o)), log(common::GetLogger("agent")) {
    if (!options.run_pipeline) {
      options.run_pipeline =
          [](const PipelineOptions& p, const PipelineInputs& i, const common::Progress& progress,
             const common::CancelToken& cancel) { return RunPipeline(p, i, progress, cancel); };
    }
    grpc::ChannelArguments args;
    // Reconnect soon after a server restart (gRPC's default backoff grows to 120 s).
    args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 500);
    args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 500);
    args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 5000);
    std::shared_ptr<grpc::ChannelCredentials> credentials;
    if (options.tls_ca_pem.empty()) {
      credentials = grpc::InsecureChannelCredentials();
    } else {
      grpc::SslCredentialsOptions ssl;
      ssl.pem_root_certs = options.tls_ca_pem;
      credentials = grpc::SslCredentials(ssl);
    }
    stub = v1::WorkerService::NewStub(grpc::CreateCustomChannel(options.server, credentials, args));
  }

  void Authorize(grpc::ClientContext* context, std::chrono::milliseconds timeout) const {
    context->AddMetadata("authorization", "Bearer " + options.token);
    context->set_deadline(std::chrono::system_clock::now() + timeout);
  }

  bool draining() const { return draining_.load(); }

  // Sleeps `seconds` or until Drain().
  void SleepUnlessDraining(double seconds) {
    std::unique_lock lock(mutex);
    cv.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return draining(); });
  }

  void Drain() {
    std::lock_guard lock(mutex);
    draining_ = true;
    if (acquire_context != nullptr) acquire_context->TryCancel();
    if (current_job != nullptr) current_job->DrainUnlessUploading();
    cv.notify_all();
  }

  absl::Status Run() {
    if (absl::Status valid = options.Check(); !valid.ok()) return valid;
    std::error_code error;
    fs::create_directories(options.scratch_dir, error);
    if (error) {
      return absl::FailedPreconditionError(absl::StrCat(
          "cannot create the scratch dir ", options.scratch_dir, ": ", error.message()));
    }
    log->info("worker {} asking {} for work (scratch dir {})", options.worker_id, options.server,
              options.scratch_dir);
    Backoff backoff(options.initial_backoff_s, options.max_backoff_s);
    int failures = 0;
    while (!draining()) {
      if (options.max_jobs > 0 && stats().leases >= options.max_jobs) break;
      v1::AcquireLeaseRequest request;
      request.set_worker_id(options.worker_id);
      request.set_wait_ms(static_cast<uint32_t>(options.lease_wait_ms));
      v1::AcquireLeaseResponse response;
      grpc::ClientContext context;
      Authorize(&context, std::chrono::milliseconds(options.lease_wait_ms) + 15s);
      {
        std::lock_guard lock(mutex);
        if (draining()) break;
        acquire_context = &context;
      }
      const grpc::Status status = stub->AcquireLease(&context, request, &response);
      {
        std::lock_guard lock(mutex);
        acquire_context = nullptr;
      }
      if (!status.ok()) {
        if (draining()) break;
        const grpc::StatusCode code = status.error_code();
        if (code == grpc::StatusCode::UNAUTHENTICATED ||
            code == grpc::StatusCode::PERMISSION_DENIED ||
            code == grpc::StatusCode::INVALID_ARGUMENT) {
          return FromGrpcStatus(status, absl::StrCat("AcquireLease at ", options.server,
                                                     " (check --token-file and --worker-id)"));
        }
        if (failures++ == 0 || failures % 10 == 0) {
          log->warn("server {} unreachable ({}: {}); retrying with backoff (try {})",
                    options.server, static_cast<int>(code), status.error_message(), failures);
        }
        SleepUnlessDraining(backoff.Take().count());
        continue;
      }
      if (failures > 0) log->info("server {} reachable again", options.server);
      failures = 0;
      backoff.Reset();
      if (!response.has_lease()) continue;
      RunJob(response.lease());
    }
    log->info("worker {} stopping: {} leases, {} completed, {} failed, {} dropped",
              options.worker_id, stats().leases, stats().completed, stats().failed,
              stats().dropped);
    return absl::OkStatus();
  }

  void RunJob(const v1::Lease& lease) {
    Job job(lease);
    {
      std::lock_guard lock(mutex);
      ++stats_.leases;
      current_job = &job;
      if (draining()) job.DrainUnlessUploading();  // leased while the drain began: hand it back
    }
    log->info("job {}: leased (attempt {}, {} photos, name '{}')", job.id(), job.attempt(),
              lease.photos_size(), lease.job_name());
    const auto interval = std::chrono::milliseconds(std::clamp<int64_t>(
        lease.heartbeat_interval_ms() > 0 ? lease.heartbeat_interval_ms() : 10'000, 100,
        options.max_heartbeat_interval_ms));
    std::thread heartbeats([&] {
      while (job.WaitForNextBeat(interval)) SendHeartbeat(job);
    });
    // Job ids are opaque: only [A-Za-z0-9_-] of them go into the path.
    std::string safe_id = job.id().substr(0, 64);
    for (char& c : safe_id) {
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
    }
    const fs::path dir = fs::path(options.scratch_dir) / absl::StrCat(safe_id, "-", job.attempt());
    const Outcome outcome = Work(job, dir);
    job.Finish();
    heartbeats.join();
    {
      std::lock_guard lock(mutex);
      current_job = nullptr;
      switch (outcome) {
        case Outcome::kCompleted:
          ++stats_.completed;
          break;
        case Outcome::kFailed:
          ++stats_.failed;
          break;
        case Outcome::kReturned:
          ++stats_.failed;
          ++stats_.returned;
          break;
        case Outcome::kDropped:
          ++stats_.dropped;
          break;
      }
    }
    if (!options.keep_scratch) {
      std::error_code error;
      fs::remove_all(dir, error);
    }
  }

  // One heartbeat; sets the job's stop reason on `cancel` or ABORTED.
  void SendHeartbeat(Job& job) {
    v1::HeartbeatRequest request;
    job.TakeHeartbeat(&request);
    v1::HeartbeatResponse response;
    grpc::ClientContext context;
    Authorize(&context, 10s);
    const grpc::Status status = stub->Heartbeat(&context, request, &response);
    if (status.ok()) {
      if (response.cancel()) {
        log->info("job {}: cancelled by its owner; stopping the pipeline", job.id());
        job.Stop(StopReason::kCancelled);
      }
      return;
    }
    if (status.error_code() == grpc::StatusCode::ABORTED ||
        status.error_code() == grpc::StatusCode::NOT_FOUND ||
        status.error_code() == grpc::StatusCode::FAILED_PRECONDITION) {
      log->warn("job {}: lease of attempt {} lost ({}); dropping the job", job.id(), job.attempt(),
                status.error_message());
      job.Stop(StopReason::kAborted);
      return;
    }
    log->warn("job {}: heartbeat failed ({}); retrying", job.id(), status.error_message());
    job.ReturnLines(request);
  }

  Outcome Work(Job& job, const fs::path& dir) {
    const fs::path photos_dir = dir / "photos";
    const fs::path out_dir = dir / "out";
    std::error_code error;
    fs::remove_all(dir, error);
    fs::create_directories(photos_dir, error);
    if (!error) fs::create_directories(out_dir, error);
    if (error) {
      return Fail(job,
                  absl::StrCat("worker ", options.worker_id, ": cannot create ", dir.string(), ": ",
                               error.message()),
                  /*retryable=*/true);
    }

    const v1::PipelineOptions& proto = job.lease().options();
    JobSpec spec{proto.preset(),
                 static_cast<int>(proto.basis_count()),
                 static_cast<int>(proto.max_iterations()),
                 proto.test_fraction(),
                 proto.overrides_json(),
                 proto.flash_json()};
    absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, options.base_options);
    if (!config.ok()) {
      return Fail(job, absl::StrCat("pipeline options: ", config.status().message()),
                  /*retryable=*/false);
    }
    for (const std::string& note : config->notes) job.AddLog(note);

    // ---- Photos ----
    const int n = job.lease().photos_size();
    for (int i = 0; i < n; ++i) {
      const v1::Photo& photo = job.lease().photos(i);
      job.SetProgress({common::Stage::kFetch,
                       static_cast<double>(i) / n,
                       absl::StrCat("[", i + 1, "/", n, "] ", photo.name()),
                       {}});
      absl::Status fetched = FetchPhoto(job, photo, photos_dir);
      if (job.stop() != StopReason::kNone) return Stopped(job, "fetching the photos");
      if (!fetched.ok()) {
        return Fail(job, std::string(fetched.message()), IsTransientTransferFault(fetched.code()));
      }
    }
    log->info("job {}: fetched {} photos", job.id(), n);

    // ---- Pipeline ----
    job.SetPhase(Phase::kRunning);
    PipelineInputs inputs;
    inputs.photos_dir = photos_dir.string();
    inputs.out_dir = out_dir.string();
    inputs.stop_after = config->stop_after;
    inputs.flash_path = WriteJobFlash(*config, dir);
    common::Progress progress([&job](const common::ProgressEvent& e) { job.SetProgress(e); });
    PipelineLogSink().SetTarget([&](std::string line) {
      job.AddLog(WithoutWorkerPaths(std::move(line), {dir.string(), options.scratch_dir}));
    });
    const absl::Status status =
        options.run_pipeline(config->options, inputs, progress, job.cancel());
    PipelineLogSink().SetTarget(nullptr);
    for (std::string& warning : ReportWarnings(out_dir / "report.json")) {
      job.AddLog("warning: " + WithoutWorkerPaths(warning, {dir.string(), options.scratch_dir}));
    }
    if (job.stop() != StopReason::kNone) return Stopped(job, "the pipeline");
    if (!status.ok()) {
      log->warn("job {}: pipeline failed: {}", job.id(), std::string(status.message()));
      // The report says what happened; the owner can download it from the failed job.
      if (fs::exists(out_dir / "report.json")) {
        ResultFile report{"report.json", (out_dir / "report.json").string(), "application/json", 0};
        if (absl::Status uploaded = UploadArtifact(job, report); !uploaded.ok()) {
          if (job.stop() != StopReason::kNone) return Stopped(job, "uploading the report");
          log->warn("job {}: report.json not uploaded: {}", job.id(),
                    std::string(uploaded.message()));
        }
      }
      // Retried only when the pipeline says the fault was the machine's, or the scratch disk
      // ran full (another worker may have room).
      const bool retryable = common::IsRetryable(status) ||
                             DiskNearlyFull(dir.string(), options.min_free_scratch_bytes);
      return Fail(job, std::string(status.message()), retryable);
    }

    // ---- Result ----
    if (!job.StartUploading()) return Stopped(job, "the pipeline");
    absl::StatusOr<std::vector<ResultFile>> files =
        ListResultFiles(out_dir.string(), options.skip_dirs);
    if (!files.ok()) return Fail(job, std::string(files.status().message()), true);
    int64_t total_bytes = 0;
    for (size_t i = 0; i < files->size(); ++i) {
      const ResultFile& file = (*files)[i];
      job.SetProgress({common::Stage::kUpload,
                       static_cast<double>(i) / files->size(),
                       absl::StrCat("[", i + 1, "/", files->size(), "] ", file.name),
                       {}});
      absl::Status uploaded = UploadArtifact(job, file);
      if (job.stop() != StopReason::kNone) return Stopped(job, "uploading the result");
      if (!uploaded.ok()) {
        return Fail(job, std::string(uploaded.message()),
                    IsTransientTransferFault(uploaded.code()));
      }
      total_bytes += file.size_bytes;
    }
    job.SetProgress(
        {common::Stage::kUpload, 1.0, absl::StrCat(files->size(), " artifacts uploaded"), {}});
    job.AddLog(
        absl::StrCat("uploaded ", files->size(), " artifacts (", total_bytes / 1024, " KiB)"));
    SendHeartbeat(job);  // the last lines and progress before the end
    if (job.stop() != StopReason::kNone) return Stopped(job, "uploading the result");
    absl::Status completed = Finish(job, [&](grpc::ClientContext* context) {
      v1::CompleteJobRequest request;
      request.set_job_id(job.id());
      request.set_attempt(job.attempt());
      v1::CompleteJobResponse response;
      return stub->CompleteJob(context, request, &response);
    });
    if (!completed.ok()) {
      log->warn("job {}: CompleteJob: {}", job.id(), std::string(completed.message()));
      return Outcome::kDropped;
    }
    log->info("job {}: completed (attempt {}, {} artifacts)", job.id(), job.attempt(),
              files->size());
    return Outcome::kCompleted;
  }

  // The job stopped early: by its owner or a lost lease (nothing more is called), or by Drain()
  // (handed back for another attempt).
  Outcome Stopped(Job& job, const std::string& during) {
    switch (job.stop()) {
      case StopReason::kCancelled:
        log->info("job {}: cancelled during {}; dropped", job.id(), during);
        return Outcome::kDropped;
      case StopReason::kAborted:
        log->info("job {}: lease lost during {}; dropped", job.id(), during);
        return Outcome::kDropped;
      default:
        break;
    }
    const Outcome failed =
        Fail(job,
             absl::StrCat("worker ", options.worker_id, " was stopped (drain) during ", during,
                          "; the job runs again on another attempt"),
             /*retryable=*/true);
    return failed == Outcome::kFailed ? Outcome::kReturned : failed;
  }

  // `reason` goes to the job's owner: the worker's paths are taken out of it.
  Outcome Fail(Job& job, const std::string& worker_reason, bool retryable) {
    log->warn("job {}: failing attempt {} ({}): {}", job.id(), job.attempt(),
              retryable ? "retryable" : "not retryable", worker_reason);
    const std::string reason = WithoutWorkerPaths(worker_reason, {options.scratch_dir});
    absl::Status failed = Finish(job, [&](grpc::ClientContext* context) {
      v1::FailJobRequest request;
      request.set_job_id(job.id());
      request.set_attempt(job.attempt());
      request.set_reason(reason.empty() ? "the worker failed without a reason" : reason);
      request.set_retryable(retryable);
      v1::FailJobResponse response;
      return stub->FailJob(context, request, &response);
    });
    if (!failed.ok()) {
      log->warn("job {}: FailJob: {}", job.id(), std::string(failed.message()));
      return Outcome::kDropped;
    }
    return Outcome::kFailed;
  }

  // CompleteJob / FailJob, retried while the server is unreachable (finish_retry_s).
  template <typename Call>
  absl::Status Finish(Job& job, Call call) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(options.finish_retry_s);
    Backoff backoff(options.initial_backoff_s, options.max_backoff_s);
    while (true) {
      grpc::ClientContext context;
      Authorize(&context, 30s);
      const grpc::Status status = call(&context);
      if (status.ok()) return absl::OkStatus();
      if (!IsTransient(status.error_code()) ||
          Clock::now() + std::chrono::duration<double>(backoff.next_s()) > deadline) {
        if (status.error_code() == grpc::StatusCode::ABORTED) job.Stop(StopReason::kAborted);
        return FromGrpcStatus(status, absl::StrCat("job ", job.id()));
      }
      backoff.Sleep();
    }
  }

  // Fetches one photo into photos_dir (resuming a broken stream from its offset); verifies size
  // and sha256, fetching once more from the start on a mismatch.
  absl::Status FetchPhoto(Job& job, const v1::Photo& photo, const fs::path& photos_dir) {
    if (absl::Status name = common::CheckPhotoName(photo.name()); !name.ok()) return name;
    absl::Status status;
    for (int round = 0; round < 2; ++round) {
      status = FetchPhotoOnce(job, photo, photos_dir);
      if (status.code() != absl::StatusCode::kDataLoss) return status;
      log->warn("job {}: {}", job.id(), std::string(status.message()));
    }
    return status;
  }

  absl::Status FetchPhotoOnce(Job& job, const v1::Photo& photo, const fs::path& photos_dir) {
    const fs::path path = photos_dir / photo.name();
    const fs::path part = path.string() + ".part";
    std::FILE* file = std::fopen(part.c_str(), "wb");
    if (file == nullptr) {
      return absl::InternalError(
          absl::StrCat("cannot write ", part.string(), ": ", std::strerror(errno)));
    }
    common::Sha256 hasher;
    int64_t offset = 0;
    int tries = 0;
    Backoff backoff(options.initial_backoff_s, options.max_backoff_s);
    absl::Status result;
    while (true) {
      if (job.stop() != StopReason::kNone) {
        result = absl::CancelledError("stopped");
        break;
      }
      v1::FetchPhotoRequest request;
      request.set_job_id(job.id());
      request.set_attempt(job.attempt());
      request.set_name(photo.name());
      request.set_offset(offset);
      grpc::ClientContext context;
      Authorize(&context, 60s + std::chrono::milliseconds(photo.size_bytes() / 1000));
      auto reader = stub->FetchPhoto(&context, request);
      v1::FetchPhotoResponse message;
      bool write_failed = false, out_of_order = false;
      while (reader->Read(&message)) {
        if (message.offset() != offset) {
          out_of_order = true;
          context.TryCancel();
          break;
        }
        const std::string& data = message.data();
        if (std::fwrite(data.data(), 1, data.size(), file) != data.size()) {
          write_failed = true;
          context.TryCancel();
          break;
        }
        hasher.Update(data);
        offset += static_cast<int64_t>(data.size());
        if (job.stop() != StopReason::kNone) {
          context.TryCancel();
          break;
        }
      }
      const grpc::Status status = reader->Finish();
      if (write_failed) {
        result = absl::ResourceExhaustedError(
            absl::StrCat("worker ", options.worker_id, ": cannot write ", part.string(), " (",
                         std::strerror(errno), "); free space in the scratch dir"));
        break;
      }
      if (out_of_order) {
        result = absl::DataLossError(
            absl::StrCat("photo ", photo.name(), ": the server sent data out of order"));
        break;
      }
      if (job.stop() != StopReason::kNone) {
        result = absl::CancelledError("stopped");
        break;
      }
      if (status.ok()) break;
      if (status.error_code() == grpc::StatusCode::ABORTED) {
        job.Stop(StopReason::kAborted);
        result = FromGrpcStatus(status, "FetchPhoto");
        break;
      }
      if (!IsTransient(status.error_code()) || ++tries >= 6) {
        result = FromGrpcStatus(status, absl::StrCat("fetching photo ", photo.name()));
        break;
      }
      log->warn("job {}: fetching {} broke at byte {} ({}); resuming", job.id(), photo.name(),
                offset, status.error_message());
      backoff.Sleep();
    }
    const bool closed = std::fclose(file) == 0;
    if (!result.ok()) return result;
    if (!closed) {
      return absl::ResourceExhaustedError(
          absl::StrCat("cannot write ", part.string(), ": ", std::strerror(errno)));
    }
    const std::string sha = hasher.FinalHex();
    if (offset != photo.size_bytes() || sha != photo.sha256()) {
      return absl::DataLossError(absl::StrCat(
          "photo ", photo.name(), ": fetched ", offset, " bytes with sha256 ", sha,
          ", the server declared ", photo.size_bytes(), " bytes with sha256 ", photo.sha256()));
    }
    std::error_code error;
    fs::rename(part, path, error);
    if (error) {
      return absl::InternalError(
          absl::StrCat("cannot rename ", part.string(), ": ", error.message()));
    }
    return absl::OkStatus();
  }

  // Hashes the file, then streams it: header, chunks of at most 1 MiB. ABORTED means either a
  // lost lease or an earlier stream of the same artifact still open on the server: a heartbeat
  // tells which.
  absl::Status UploadArtifact(Job& job, ResultFile file) {
    common::Sha256 hasher;
    int64_t size = 0;
    {
      std::ifstream in(file.path, std::ios::binary);
      if (!in) return absl::InternalError(absl::StrCat("cannot read ", file.path));
      std::string buffer(kChunkBytes, '\0');
      while (in.read(buffer.data(), static_cast<std::streamsize>(buffer.size())) ||
             in.gcount() > 0) {
        hasher.Update(buffer.data(), static_cast<size_t>(in.gcount()));
        size += in.gcount();
      }
      if (in.bad()) return absl::InternalError(absl::StrCat("cannot read ", file.path));
    }
    file.size_bytes = size;
    const std::string sha = hasher.FinalHex();
    const auto deadline = Clock::now() + std::chrono::duration<double>(options.finish_retry_s);
    Backoff backoff(options.initial_backoff_s, options.max_backoff_s);
    while (true) {
      if (job.stop() != StopReason::kNone) return absl::CancelledError("stopped");
      grpc::ClientContext context;
      Authorize(&context, 120s + std::chrono::milliseconds(size / 1000));
      v1::UploadArtifactResponse response;
      auto writer = stub->UploadArtifact(&context, &response);
      v1::UploadArtifactRequest header;
      v1::ArtifactHeader* h = header.mutable_header();
      h->set_job_id(job.id());
      h->set_attempt(job.attempt());
      h->mutable_artifact()->set_name(file.name);
      h->mutable_artifact()->set_media_type(file.media_type);
      h->mutable_artifact()->set_size_bytes(size);
      h->mutable_artifact()->set_sha256(sha);
      bool open = writer->Write(header);
      std::ifstream in(file.path, std::ios::binary);
      std::string buffer(kChunkBytes, '\0');
      int64_t sent = 0;
      while (open && sent < size && job.stop() == StopReason::kNone) {
        in.read(buffer.data(),
                static_cast<std::streamsize>(std::min<int64_t>(kChunkBytes, size - sent)));
        const std::streamsize got = in.gcount();
        if (got <= 0) break;
        v1::UploadArtifactRequest chunk;
        chunk.set_chunk(buffer.data(), static_cast<size_t>(got));
        open = writer->Write(chunk);
        sent += got;
      }
      if (job.stop() != StopReason::kNone) context.TryCancel();
      if (open) writer->WritesDone();
      const grpc::Status status = writer->Finish();
      if (job.stop() != StopReason::kNone) return absl::CancelledError("stopped");
      if (status.ok()) {
        if (sent != size) {
          return absl::InternalError(absl::StrCat(file.path, " changed while uploading"));
        }
        return absl::OkStatus();
      }
      const bool late = Clock::now() + std::chrono::duration<double>(backoff.next_s()) > deadline;
      if (status.error_code() == grpc::StatusCode::ABORTED && !late) {
        SendHeartbeat(job);  // sets the stop reason when the lease is gone
        if (job.stop() != StopReason::kNone) return absl::CancelledError("stopped");
      } else if (!IsTransient(status.error_code()) || late) {
        return FromGrpcStatus(status, absl::StrCat("uploading artifact ", file.name));
      }
      log->warn("job {}: uploading {} failed ({}); retrying", job.id(), file.name,
                status.error_message());
      backoff.Sleep();
    }
  }

  static std::vector<std::string> ReportWarnings(const fs::path& report_path) {
    std::vector<std::string> warnings;
    std::ifstream in(report_path);
    if (!in) return warnings;
    const nlohmann::json report = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (!report.is_object() || !report.contains("warnings")) return warnings;
    for (const auto& w : report["warnings"]) {
      if (w.is_string()) warnings.push_back(w.get<std::string>());
    }
    return warnings;
  }

  AgentStats stats() const {
    std::lock_guard lock(mutex);
    return stats_;
  }

  AgentOptions options;
  std::shared_ptr<spdlog::logger> log;
  std::unique_ptr<v1::WorkerService::Stub> stub;
  mutable std::mutex mutex;
  std::condition_variable cv;
  std::atomic<bool> draining_{false};
  grpc::ClientContext* acquire_context = nullptr;  // the long poll in flight
  Job* current_job = nullptr;
  AgentStats stats_;
};

Agent::Agent(AgentOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}
Agent::~Agent() = default;
absl::Status Agent::Run() { return impl_->Run(); }
void Agent::Drain() { impl_->Drain(); }
AgentStats Agent::stats() const { return impl_->stats(); }

}  // namespace svbrdf::worker
