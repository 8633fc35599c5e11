#include "server/service/service_core.h"

#include <sys/random.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/hash/sha256.h"
#include "common/logging/logging.h"
#include "common/names/names.h"
#include "common/status/limit.h"
#include "common/status/status_macros.h"
#include "worker/agent/lease_options.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

// `bytes` bytes from the kernel's CSPRNG as hex. An error, never a weak token, when it fails.
absl::StatusOr<std::string> RandomHex(size_t bytes) {
  std::string raw(bytes, '\0');
  size_t filled = 0;
  while (filled < bytes) {
    const ssize_t n = ::getrandom(raw.data() + filled, bytes - filled, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      return absl::InternalError(absl::StrCat("getrandom failed (", std::strerror(errno),
                                              "): no secure random bytes for a token"));
    }
    filled += static_cast<size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned char c : raw) {
    hex.push_back(kHex[c >> 4]);
    hex.push_back(kHex[c & 15]);
  }
  return hex;
}

absl::StatusOr<std::string> NewTokenSecret() {
  SVBRDF_ASSIGN_OR_RETURN(std::string hex, RandomHex(32));
  return absl::StrCat("svb_", hex);
}

UserLimits UserLimitsOf(const ServiceLimits& limits) {
  UserLimits user;
  user.max_photos_per_job = limits.max_photos_per_job;
  user.max_user_bytes = limits.max_user_bytes;
  user.max_active_jobs = limits.max_active_jobs_per_user;
  return user;
}

std::string UploadIdFor(int64_t job_id, const std::string& name, const std::string& sha256) {
  return absl::StrCat("j", job_id, "-", common::Sha256Hex(name).substr(0, 16), "-", sha256);
}

std::string ArtifactUploadId(const Artifact& a) {
  return absl::StrCat("a", a.job_id, "-", a.attempt, "-", common::Sha256Hex(a.name).substr(0, 16));
}

}  // namespace

std::string StagePhotoFile(BlobStore& blobs, const Photo& photo) {
  std::error_code error;
  absl::StatusOr<std::string> suffix = RandomHex(8);
  if (!suffix.ok()) return "";
  const fs::path dir = fs::temp_directory_path(error) / absl::StrCat("svbrdf-check-", *suffix);
  if (error || !fs::create_directories(dir, error)) return "";
  const fs::path file = dir / photo.name;
  if (std::optional<std::string> local = blobs.LocalFile(photo.sha256)) {
    fs::create_symlink(*local, file, error);
    if (!error) return file.string();
  }
  std::ofstream out(file, std::ios::binary);
  for (int64_t offset = 0; out && offset < photo.size_bytes;) {
    absl::StatusOr<std::string> data = blobs.Read(photo.sha256, offset, 4 << 20);
    if (!data.ok() || data->empty()) break;
    out.write(data->data(), static_cast<std::streamsize>(data->size()));
    offset += static_cast<int64_t>(data->size());
  }
  if (out && out.flush()) return file.string();
  fs::remove_all(dir, error);
  return "";
}

std::string PhotoVerdict::ToJson() const {
  return nlohmann::json{{"accepted", accepted},
                        {"reason", reason},
                        {"warnings", warnings},
                        {"width", width},
                        {"height", height}}
      .dump();
}

PhotoVerdict PhotoVerdict::FromJson(const std::string& json) {
  PhotoVerdict verdict;
  const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_object()) return verdict;
  verdict.accepted = j.value("accepted", true);
  verdict.reason = j.value("reason", std::string());
  if (j.contains("warnings") && j["warnings"].is_array()) {
    for (const auto& w : j["warnings"]) {
      if (w.is_string()) verdict.warnings.push_back(w.get<std::string>());
    }
  }
  verdict.width = j.value("width", 0);
  verdict.height = j.value("height", 0);
  return verdict;
}

absl::Status ServiceLimits::Validate() const {
  if (min_photos_per_job < 1) return absl::InvalidArgumentError("min_photos_per_job must be >= 1");
  if (max_photos_per_job < min_photos_per_job) {
    return absl::InvalidArgumentError("max_photos_per_job must be >= min_photos_per_job");
  }
  if (max_photo_bytes < 1) return absl::InvalidArgumentError("max_photo_bytes must be >= 1");
  if (max_user_bytes < max_photo_bytes) {
    return absl::InvalidArgumentError("max_user_bytes must be >= max_photo_bytes");
  }
  if (max_active_jobs_per_user < 1) {
    return absl::InvalidArgumentError("max_active_jobs_per_user must be >= 1");
  }
  if (min_chunk_bytes < 1 || max_chunk_bytes < min_chunk_bytes) {
    return absl::InvalidArgumentError("need 1 <= min_chunk_bytes <= max_chunk_bytes");
  }
  if (lease_ms < 1000) return absl::InvalidArgumentError("lease_ms must be >= 1000");
  if (retry_cap < 1) return absl::InvalidArgumentError("retry_cap must be >= 1");
  if (stale_upload_ms < 1000) return absl::InvalidArgumentError("stale_upload_ms must be >= 1000");
  if (gc_period_ms < 1000) return absl::InvalidArgumentError("gc_period_ms must be >= 1000");
  if (open_job_expiry_ms != 0 && open_job_expiry_ms < 1000) {
    return absl::InvalidArgumentError("open_job_expiry_ms must be 0 (never) or >= 1000");
  }
  return absl::OkStatus();
}

absl::Status JobOptions::Validate() const {
  if (max_iterations < 0 || max_iterations > 100) {
    return absl::InvalidArgumentError("options.max_iterations must be 0..100");
  }
  if (overrides_json.size() > (64 << 10) || flash_json.size() > (64 << 10)) {
    return absl::InvalidArgumentError("options.overrides_json or flash_json is larger than 64 KiB");
  }
  // The rest as the worker takes it (preset, basis_count, test_fraction, every override key and
  // value), on the pipeline's defaults: what its lease would refuse is refused now.
  worker::JobSpec spec;
  spec.preset = preset;
  spec.basis_count = basis_count;
  spec.max_iterations = max_iterations;
  spec.test_fraction = test_fraction;
  spec.overrides_json = overrides_json;
  spec.flash_json = flash_json;
  const absl::StatusOr<worker::JobConfig> config = worker::ApplyJobSpec(spec, {});
  if (!config.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("options: ", config.status().message()));
  }
  return absl::OkStatus();
}

std::string JobOptions::ToJson() const {
  nlohmann::json j;
  j["preset"] = preset.empty() ? "default" : preset;
  j["basis_count"] = basis_count;
  j["max_iterations"] = max_iterations;
  j["test_fraction"] = test_fraction;
  j["overrides"] = overrides_json.empty() ? nlohmann::json::object()
                                          : nlohmann::json::parse(overrides_json, nullptr, false);
  if (!flash_json.empty()) j["flash"] = flash_json;
  return j.dump();
}

JobOptions JobOptions::FromJson(const std::string& json) {
  JobOptions options;
  const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_object()) return options;
  options.preset = j.value("preset", std::string());
  options.basis_count = j.value("basis_count", 0);
  options.max_iterations = j.value("max_iterations", 0);
  options.test_fraction = j.value("test_fraction", 0.0);
  if (j.contains("overrides") && j["overrides"].is_object() && !j["overrides"].empty()) {
    options.overrides_json = j["overrides"].dump();
  }
  if (j.contains("flash") && j["flash"].is_string()) options.flash_json = j["flash"];
  return options;
}

ServiceCore::ServiceCore(JobStore* jobs, BlobStore* blobs, ServiceLimits limits,
                         JobStore::Clock clock)
    : jobs_(jobs), blobs_(blobs), limits_(limits), clock_(std::move(clock)) {
  notifier_ = std::thread([this] { NotifierLoop(); });
}

ServiceCore::~ServiceCore() {
  Stop();
  {
    std::lock_guard lock(mutex_);
    notifier_exit_ = true;
  }
  wakes_due_.notify_one();
  notifier_.join();
}

void ServiceCore::Start(int64_t period_ms) {
  std::lock_guard lock(mutex_);
  if (maintenance_.joinable()) return;
  stopping_ = false;
  maintenance_ = std::thread([this, period_ms] { MaintenanceLoop(period_ms); });
}

void ServiceCore::Stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    ++generation_;
    // Every subscriber learns of the stop (streams end, telling clients to reconnect).
    for (auto& [job_id, wakes] : subscribers_) {
      for (auto& [id, wake] : wakes) due_wakes_.push_back(std::move(wake));
    }
    subscribers_.clear();
    subscription_jobs_.clear();
    wakes_due_.notify_one();
  }
  changed_.notify_all();
  if (maintenance_.joinable()) maintenance_.join();
}

bool ServiceCore::stopping() const {
  std::lock_guard lock(mutex_);
  return stopping_;
}

void ServiceCore::NotifyJob(int64_t job_id) {
  {
    std::lock_guard lock(mutex_);
    ++generation_;
    auto it = subscribers_.find(job_id);
    if (it != subscribers_.end()) {
      for (auto& [id, wake] : it->second) {
        subscription_jobs_.erase(id);
        due_wakes_.push_back(std::move(wake));
      }
      subscribers_.erase(it);
      wakes_due_.notify_one();
    }
  }
  changed_.notify_all();
}

void ServiceCore::NotifierLoop() {
  std::unique_lock lock(mutex_);
  while (true) {
    wakes_due_.wait(lock, [&] { return notifier_exit_ || !due_wakes_.empty(); });
    if (due_wakes_.empty()) return;  // exit asked and nothing left to run
    std::vector<std::function<void()>> wakes;
    wakes.swap(due_wakes_);
    lock.unlock();
    for (auto& wake : wakes) wake();
    lock.lock();
  }
}

uint64_t ServiceCore::SubscribeEvents(int64_t job_id, int64_t after_seq,
                                      std::function<void()> wake) {
  uint64_t id = 0;
  {
    std::lock_guard lock(mutex_);
    id = next_subscription_++;
    if (stopping_) {
      due_wakes_.push_back(std::move(wake));
      wakes_due_.notify_one();
      return id;
    }
    subscribers_[job_id][id] = std::move(wake);
    subscription_jobs_[id] = job_id;
  }
  // An event written before the subscription took hold would wake nobody: look once.
  absl::StatusOr<Job> job = jobs_->GetJob(job_id);
  if (!job.ok() || job->last_event_seq > after_seq) NotifyJob(job_id);
  return id;
}

void ServiceCore::Unsubscribe(uint64_t subscription) {
  std::lock_guard lock(mutex_);
  auto it = subscription_jobs_.find(subscription);
  if (it == subscription_jobs_.end()) return;
  auto job = subscribers_.find(it->second);
  if (job != subscribers_.end()) {
    job->second.erase(subscription);
    if (job->second.empty()) subscribers_.erase(job);
  }
  subscription_jobs_.erase(it);
}

void ServiceCore::ExpireOpenJobs() {
  const int64_t hours = limits_.open_job_expiry_ms / 3'600'000;
  const std::string idle =
      hours > 0 ? absl::StrCat(hours, " h") : absl::StrCat(limits_.open_job_expiry_ms / 1000, " s");
  absl::StatusOr<std::vector<Job>> expired = jobs_->ExpireOpenJobs(
      clock_() - limits_.open_job_expiry_ms,
      absl::StrCat("expired: no photo and no commit for ", idle,
                   " (svbrdf-server --open-job-expiry-hours); upload the capture to a new job"));
  if (!expired.ok()) {
    common::GetLogger("server")->error("expiring open jobs: {}", expired.status().ToString());
    return;
  }
  for (const Job& job : *expired) {
    common::GetLogger("server")->info("job {}: open for {} without a change, CANCELLED", job.id,
                                      idle);
    NotifyJob(job.id);
    if (job_changed_) job_changed_(job.id);
  }
}

void ServiceCore::MaintenanceLoop(int64_t period_ms) {
  auto log = common::GetLogger("server");
  int64_t next_gc_ms = 0, next_expiry_ms = 0;
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    lock.unlock();
    if (clock_() >= next_gc_ms) {
      next_gc_ms = clock_() + limits_.gc_period_ms;
      absl::StatusOr<GarbageStats> garbage = CollectGarbage();
      if (!garbage.ok()) {
        log->error("collecting garbage: {}", garbage.status().ToString());
      } else if (garbage->blobs_removed > 0 || garbage->uploads_removed > 0) {
        log->info("collected {} unreferenced blobs and {} dead partial uploads",
                  garbage->blobs_removed, garbage->uploads_removed);
      }
    }
    if (limits_.open_job_expiry_ms > 0 && clock_() >= next_expiry_ms) {
      next_expiry_ms = clock_() + std::min<int64_t>(60'000, limits_.open_job_expiry_ms / 4);
      ExpireOpenJobs();
    }
    absl::StatusOr<std::vector<Job>> expired = jobs_->ExpireLeases();
    if (!expired.ok()) {
      log->error("expiring leases: {}", expired.status().ToString());
    } else if (!expired->empty()) {
      for (const Job& job : *expired) {
        log->warn(
            "job {}: {} -> {}", job.id,
            common::LogSafe(job.failure_reason.empty() ? "lease expired" : job.failure_reason),
            JobStateName(job.state));
        NotifyJob(job.id);
      }
    }
    lock.lock();
    changed_.wait_for(lock, std::chrono::milliseconds(period_ms), [&] { return stopping_; });
  }
}

// ---- Users and tokens ----

absl::StatusOr<User> ServiceCore::Authenticate(const std::string& authorization) {
  constexpr std::string_view kBearer = "Bearer ";
  if (authorization.empty()) {
    return absl::UnauthenticatedError(
        "no credentials: send 'authorization: Bearer <token>' (gRPC metadata or HTTP header; "
        "svbrdf --token, or SVBRDF_TOKEN)");
  }
  if (authorization.size() <= kBearer.size() ||
      !absl::StartsWithIgnoreCase(authorization, "bearer ")) {
    return absl::UnauthenticatedError(
        "the authorization metadata or header must be 'Bearer <token>'");
  }
  return jobs_->Authenticate(common::Sha256Hex(authorization.substr(kBearer.size())));
}

absl::StatusOr<std::string> ServiceCore::IssueToken(int64_t user_id, const std::string& label) {
  SVBRDF_ASSIGN_OR_RETURN(const std::string token, NewTokenSecret());
  SVBRDF_RETURN_IF_ERROR(jobs_->AddToken(user_id, common::Sha256Hex(token), label).status());
  return token;
}

absl::Status ServiceCore::CheckAdmin(const User& caller) const {
  if (caller.role != Role::kAdmin) {
    return absl::PermissionDeniedError(
        absl::StrCat("user '", caller.name, "' is not an admin; ask an admin to do this"));
  }
  return absl::OkStatus();
}

absl::Status ServiceCore::CheckClient(const User& caller) const {
  if (caller.role == Role::kWorker) {
    return absl::PermissionDeniedError(absl::StrCat(
        "user '", caller.name,
        "' is a worker: a worker token may only call WorkerService; use a user token"));
  }
  return absl::OkStatus();
}

absl::Status ServiceCore::CheckWorker(const User& caller) const {
  if (caller.role != Role::kWorker && caller.role != Role::kAdmin) {
    return absl::PermissionDeniedError(
        absl::StrCat("user '", caller.name, "' is not a worker; use a worker token"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::pair<std::string, TokenInfo>> ServiceCore::CreateToken(
    const User& caller, const std::string& user_name, const std::string& label) {
  SVBRDF_RETURN_IF_ERROR(CheckAdmin(caller));
  if (label.size() > 200) return absl::InvalidArgumentError("token label is over 200 characters");
  SVBRDF_ASSIGN_OR_RETURN(User user, jobs_->FindUser(user_name));
  SVBRDF_ASSIGN_OR_RETURN(const std::string token, NewTokenSecret());
  SVBRDF_ASSIGN_OR_RETURN(TokenInfo info,
                          jobs_->AddToken(user.id, common::Sha256Hex(token), label));
  return std::make_pair(token, info);
}

absl::StatusOr<User> ServiceCore::CreateUser(const User& caller, const std::string& name,
                                             Role role) {
  SVBRDF_RETURN_IF_ERROR(CheckAdmin(caller));
  return jobs_->CreateUser(name, role);
}

absl::StatusOr<std::vector<User>> ServiceCore::ListUsers(const User& caller) {
  SVBRDF_RETURN_IF_ERROR(CheckAdmin(caller));
  return jobs_->ListUsers();
}

absl::Status ServiceCore::RevokeToken(const User& caller, int64_t token_id) {
  SVBRDF_RETURN_IF_ERROR(CheckAdmin(caller));
  return jobs_->RevokeToken(token_id);
}

// ---- Jobs ----

absl::StatusOr<Job> ServiceCore::OwnedJob(const User& caller, int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(CheckClient(caller));
  absl::StatusOr<Job> job = jobs_->GetJob(job_id);
  // Another user's job looks exactly like a missing one.
  if (job.ok() && job->owner_id != caller.id && caller.role != Role::kAdmin) {
    return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  }
  return job;
}

absl::StatusOr<Job> ServiceCore::CreateJob(const User& caller, const std::string& name,
                                           const JobOptions& options, int priority,
                                           const std::string& request_id) {
  SVBRDF_RETURN_IF_ERROR(CheckClient(caller));
  if (name.size() > 200) return absl::InvalidArgumentError("job name is over 200 characters");
  if (priority < -100 || priority > 100) {
    return absl::InvalidArgumentError("priority must be in [-100, 100]");
  }
  SVBRDF_RETURN_IF_ERROR(options.Validate());
  if (request_id.size() > 64 || !std::all_of(request_id.begin(), request_id.end(),
                                             [](char c) { return c > 32 && c < 127; })) {
    return absl::InvalidArgumentError(
        "request_id must be at most 64 printable ASCII characters without spaces (a UUID)");
  }
  NewJob spec;
  spec.owner_id = caller.id;
  spec.name = name;
  spec.options_json = options.ToJson();
  spec.priority = priority;
  spec.retry_cap = limits_.retry_cap;
  spec.request_id = request_id;
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->CreateJob(spec));
  common::GetLogger("server")->info("job {}: created by {} ('{}')", job.id, caller.name,
                                    common::LogSafe(name));
  NotifyJob(job.id);
  return job;
}

absl::StatusOr<Job> ServiceCore::GetJob(const User& caller, int64_t job_id) {
  return OwnedJob(caller, job_id);
}

absl::StatusOr<std::vector<Photo>> ServiceCore::ListPhotos(const User& caller, int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  return jobs_->ListPhotos(job_id);
}

absl::StatusOr<JobPage> ServiceCore::ListJobs(const User& caller, JobQuery query, bool all_users) {
  SVBRDF_RETURN_IF_ERROR(CheckClient(caller));
  if (all_users) {
    SVBRDF_RETURN_IF_ERROR(CheckAdmin(caller));
    query.owner_id.reset();
  } else {
    query.owner_id = caller.id;
  }
  return jobs_->ListJobs(query);
}

absl::StatusOr<Job> ServiceCore::CommitJob(const User& caller, int64_t job_id) {
  SVBRDF_ASSIGN_OR_RETURN(Job job, OwnedJob(caller, job_id));
  if (job.state == JobState::kUploading && job.photo_count < limits_.min_photos_per_job) {
    return absl::FailedPreconditionError(absl::StrCat("job ", job_id, " has ", job.photo_count,
                                                      " photos; at least ",
                                                      limits_.min_photos_per_job, " are needed"));
  }
  SVBRDF_ASSIGN_OR_RETURN(job, jobs_->CommitJob(job_id, UserLimitsOf(limits_)));
  common::GetLogger("server")->info("job {}: committed with {} photos", job_id, job.photo_count);
  NotifyJob(job_id);
  if (job_changed_) job_changed_(job_id);
  return job;
}

absl::StatusOr<Job> ServiceCore::CancelJob(const User& caller, int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  SVBRDF_ASSIGN_OR_RETURN(Job job,
                          jobs_->CancelJob(job_id, absl::StrCat("cancelled by ", caller.name)));
  common::GetLogger("server")->info("job {}: cancelled by {}", job_id, caller.name);
  NotifyJob(job_id);
  if (job_changed_) job_changed_(job_id);
  return job;
}

absl::StatusOr<Job> ServiceCore::RetryJob(const User& caller, int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->RetryJob(job_id, UserLimitsOf(limits_)));
  NotifyJob(job_id);
  return job;
}

absl::Status ServiceCore::DeleteJob(const User& caller, int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  std::vector<Photo> photos = jobs_->ListPhotos(job_id).value_or(std::vector<Photo>{});
  SVBRDF_ASSIGN_OR_RETURN(std::vector<std::string> candidates, jobs_->DeleteJob(job_id));
  for (const Photo& photo : photos) {
    (void)blobs_->RemoveUpload(UploadIdFor(job_id, photo.name, photo.sha256));
  }
  int freed = 0;
  for (const std::string& sha : candidates) freed += RemoveIfUnreferenced(sha) ? 1 : 0;
  common::GetLogger("server")->info("job {}: deleted by {} ({} blobs freed)", job_id, caller.name,
                                    freed);
  NotifyJob(job_id);  // its watchers end
  if (job_changed_) job_changed_(job_id);
  return absl::OkStatus();
}

bool ServiceCore::RemoveIfUnreferenced(const std::string& sha256) {
  // Under blob_mutex_, no upload can make the blob visible and claim it between the check and
  // the removal (FinishPhotoUpload and FinishArtifactUpload hold it too).
  std::lock_guard lock(blob_mutex_);
  absl::StatusOr<bool> referenced = jobs_->BlobReferenced(sha256);
  if (!referenced.ok() || *referenced) return false;
  absl::Status removed = blobs_->Remove(sha256);
  if (!removed.ok()) {
    common::GetLogger("server")->warn("blob {}: {}", sha256, removed.ToString());
    return false;
  }
  return true;
}

absl::StatusOr<GarbageStats> ServiceCore::CollectGarbage() {
  GarbageStats stats;
  SVBRDF_ASSIGN_OR_RETURN(std::vector<std::string> blobs, blobs_->ListBlobs());
  for (const std::string& sha : blobs) stats.blobs_removed += RemoveIfUnreferenced(sha) ? 1 : 0;
  SVBRDF_ASSIGN_OR_RETURN(std::vector<UploadInfo> uploads, blobs_->ListUploads());
  const int64_t now = clock_();
  for (const UploadInfo& upload : uploads) {
    if (upload.open || !UploadIsDead(upload, now)) continue;
    if (blobs_->RemoveUpload(upload.upload_id).ok()) ++stats.uploads_removed;
  }
  return stats;
}

bool ServiceCore::UploadIsDead(const UploadInfo& upload, int64_t now_ms) {
  if (now_ms - upload.modified_ms > limits_.stale_upload_ms) return true;
  const std::string& id = upload.upload_id;
  // Upload ids: "j<job>-..." (UploadIdFor), "a<job>-<attempt>-..." (ArtifactUploadId), "put-..."
  // (a blob store Put, which is never left open by a live call).
  if (absl::StartsWith(id, "put-")) return true;
  if (id.size() < 2 || (id[0] != 'j' && id[0] != 'a')) return false;
  const std::vector<std::string> parts = absl::StrSplit(id.substr(1), '-');
  int64_t job_id = 0;
  if (parts.size() < 2 || !absl::SimpleAtoi(parts[0], &job_id)) return false;
  absl::StatusOr<Job> job = jobs_->GetJob(job_id);
  if (!job.ok()) return absl::IsNotFound(job.status());
  if (id[0] == 'j') return job->state != JobState::kUploading;
  int attempt = 0;
  return !absl::SimpleAtoi(parts[1], &attempt) || attempt != job->attempt ||
         job->state != JobState::kRunning;
}

absl::StatusOr<ServiceStats> ServiceCore::Stats() {
  ServiceStats stats;
  SVBRDF_ASSIGN_OR_RETURN(stats.queue, jobs_->GetQueueStats());
  const int64_t now = clock_();
  std::lock_guard lock(mutex_);
  for (const auto& [id, seen_ms] : workers_seen_ms_) stats.workers += now - seen_ms < 60'000;
  stats.stages = stage_times_;
  return stats;
}

absl::StatusOr<int64_t> ServiceCore::JobsWantingAWorker(const User& caller) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_ASSIGN_OR_RETURN(const QueueStats queue, jobs_->GetQueueStats());
  return static_cast<int64_t>(queue.queued) + queue.running;
}

void ServiceCore::TrackStage(int64_t job_id, const std::string& stage) {
  const int64_t now = clock_();
  std::lock_guard lock(mutex_);
  auto it = running_stages_.find(job_id);
  if (it != running_stages_.end() && it->second.stage == stage) return;
  if (it != running_stages_.end()) {
    StageTime& time = stage_times_[it->second.stage];
    time.seconds += static_cast<double>(now - it->second.since_ms) / 1000;
    ++time.runs;
    running_stages_.erase(it);
  }
  if (!stage.empty()) running_stages_[job_id] = {stage, now};
}

std::string ServiceCore::UserName(int64_t user_id) {
  absl::StatusOr<User> user = jobs_->GetUser(user_id);
  return user.ok() ? user->name : std::string();
}

// ---- Photo uploads ----

absl::StatusOr<PhotoUpload> ServiceCore::BeginPhotoUpload(const User& caller, int64_t job_id,
                                                          const std::string& name,
                                                          int64_t size_bytes,
                                                          const std::string& sha256,
                                                          int64_t write_offset) {
  SVBRDF_RETURN_IF_ERROR(common::CheckPhotoName(name));
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  if (size_bytes < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo ", name, ": size ", size_bytes, " bytes; an empty file is no photo"));
  }
  if (size_bytes > limits_.max_photo_bytes) {
    return common::LimitExceeded(
        common::kLimitPhotoBytes,
        absl::StrCat("photo ", name, ": ", size_bytes, " bytes exceeds the limit max_photo_bytes (",
                     limits_.max_photo_bytes, ")"));
  }
  if (write_offset < 0 || write_offset > size_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo ", name, ": write_offset must be in [0, size_bytes]"));
  }
  SVBRDF_ASSIGN_OR_RETURN(Job job, OwnedJob(caller, job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(job));
  PhotoUpload upload;
  // The store checks the quotas in the declaring transaction, and completes the photo at once
  // only when the job's owner has these very bytes already (never on another user's hash).
  SVBRDF_ASSIGN_OR_RETURN(
      upload.photo, jobs_->DeclarePhoto(job_id, name, size_bytes, sha256, UserLimitsOf(limits_)));
  if (upload.photo.complete()) {
    (void)blobs_->RemoveUpload(UploadIdFor(job_id, name, sha256));
    upload.deduplicated = true;
    NotifyJob(job_id);
    SVBRDF_ASSIGN_OR_RETURN(upload.photo, CheckOnArrival(upload.photo));
    return upload;
  }
  SVBRDF_ASSIGN_OR_RETURN(upload.writer, blobs_->OpenUpload(UploadIdFor(job_id, name, sha256),
                                                            size_bytes, sha256, write_offset));
  upload.photo.committed_bytes = upload.writer->committed_bytes();
  return upload;
}

absl::Status ServiceCore::CheckChunk(const PhotoUpload& upload, size_t chunk_bytes) const {
  const int64_t n = static_cast<int64_t>(chunk_bytes);
  if (n > limits_.max_chunk_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("chunk of ", n, " bytes is over the ",
                                                   limits_.max_chunk_bytes, "-byte maximum"));
  }
  const int64_t committed = upload.writer ? upload.writer->committed_bytes() : 0;
  const bool last = committed + n >= upload.photo.size_bytes;
  if (n < limits_.min_chunk_bytes && !last) {
    return absl::InvalidArgumentError(
        absl::StrCat("chunk of ", n, " bytes is under the ", limits_.min_chunk_bytes,
                     "-byte minimum (only the chunk that ends the photo may be shorter)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Photo> ServiceCore::FinishPhotoUpload(PhotoUpload& upload) {
  if (upload.deduplicated) return upload.photo;
  {
    std::lock_guard blob_lock(blob_mutex_);
    absl::StatusOr<BlobInfo> stored = upload.writer->Finish();
    upload.writer.reset();
    if (!stored.ok()) {
      return common::Annotate(stored.status(), absl::StrCat("photo ", upload.photo.name));
    }
    SVBRDF_ASSIGN_OR_RETURN(upload.photo,
                            jobs_->CompletePhoto(upload.photo.job_id, upload.photo.name));
  }
  NotifyJob(upload.photo.job_id);
  SVBRDF_ASSIGN_OR_RETURN(upload.photo, CheckOnArrival(upload.photo));
  return upload.photo;
}

absl::StatusOr<Photo> ServiceCore::CheckOnArrival(const Photo& photo) {
  if (!checker_ || !photo.complete() || !photo.verdict_json.empty()) return photo;
  const std::string file = StagePhotoFile(*blobs_, photo);
  if (file.empty()) {
    common::GetLogger("server")->warn("job {}: photo {} not checked on arrival (no scratch space)",
                                      photo.job_id, photo.name);
    return photo;  // the pipeline checks it anyway
  }
  const PhotoVerdict verdict = checker_(file);
  std::error_code error;
  fs::remove_all(fs::path(file).parent_path(), error);
  absl::StatusOr<Photo> checked =
      jobs_->SetPhotoVerdict(photo.job_id, photo.name, photo.sha256, verdict.ToJson());
  if (!checked.ok()) return photo;  // deleted or replaced while it was checked
  NotifyJob(photo.job_id);
  if (job_changed_) job_changed_(photo.job_id);
  return *checked;
}

absl::Status ServiceCore::DeletePhoto(const User& caller, int64_t job_id, const std::string& name) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  SVBRDF_ASSIGN_OR_RETURN(Photo photo, jobs_->DeletePhoto(job_id, name));
  (void)blobs_->RemoveUpload(UploadIdFor(job_id, name, photo.sha256));
  RemoveIfUnreferenced(photo.sha256);
  common::GetLogger("server")->info("job {}: photo {} deleted by {}", job_id, name, caller.name);
  NotifyJob(job_id);
  if (job_changed_) job_changed_(job_id);
  return absl::OkStatus();
}

absl::StatusOr<Photo> ServiceCore::QueryUpload(const User& caller, int64_t job_id,
                                               const std::string& name) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  SVBRDF_ASSIGN_OR_RETURN(Photo photo, jobs_->GetPhoto(job_id, name));
  if (!photo.complete()) {
    photo.committed_bytes =
        blobs_->QueryUpload(UploadIdFor(job_id, name, photo.sha256)).value_or(0);
  }
  return photo;
}

// ---- Events ----

absl::StatusOr<std::vector<Event>> ServiceCore::ListEvents(const User& caller, int64_t job_id,
                                                           int64_t after_seq, int limit) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  return jobs_->ListEvents(job_id, after_seq, limit);
}

absl::StatusOr<bool> ServiceCore::EventsFinished(const User& caller, int64_t job_id,
                                                 int64_t after_seq) {
  SVBRDF_ASSIGN_OR_RETURN(Job job, OwnedJob(caller, job_id));
  return IsTerminal(job.state) && job.last_event_seq <= after_seq;
}

absl::Status ServiceCore::AddJobEvent(int64_t job_id, std::string_view kind,
                                      const std::string& payload_json) {
  SVBRDF_RETURN_IF_ERROR(jobs_->AppendEvent(job_id, kind, payload_json).status());
  NotifyJob(job_id);
  return absl::OkStatus();
}

// ---- Artifacts ----

absl::StatusOr<std::vector<Artifact>> ServiceCore::ListArtifacts(const User& caller,
                                                                 int64_t job_id) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  return jobs_->ListArtifacts(job_id);
}

absl::StatusOr<Artifact> ServiceCore::GetArtifact(const User& caller, int64_t job_id,
                                                  const std::string& name) {
  SVBRDF_RETURN_IF_ERROR(OwnedJob(caller, job_id).status());
  return jobs_->GetArtifact(job_id, name);
}

absl::StatusOr<std::string> ServiceCore::ReadBlob(const std::string& sha256, int64_t offset,
                                                  int64_t max_bytes) {
  return blobs_->Read(sha256, offset, max_bytes);
}

// ---- Worker side ----

absl::StatusOr<std::optional<Job>> ServiceCore::AcquireLease(const User& caller,
                                                             const std::string& worker_id,
                                                             int64_t wait_ms) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  if (worker_id.empty() || worker_id.size() > 128) {
    return absl::InvalidArgumentError("worker_id must be 1-128 characters");
  }
  wait_ms = std::clamp<int64_t>(wait_ms, 0, limits_.max_lease_wait_ms);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  std::unique_lock lock(mutex_);
  while (true) {
    workers_seen_ms_[worker_id] = clock_();
    const uint64_t seen = generation_;
    if (stopping_) return absl::UnavailableError("server shutting down; ask again later");
    lock.unlock();
    SVBRDF_ASSIGN_OR_RETURN(std::optional<Job> job,
                            jobs_->AcquireLease(worker_id, limits_.lease_ms));
    if (job) {
      common::GetLogger("server")->info("job {}: leased to {} (attempt {})", job->id,
                                        common::LogSafe(worker_id), job->attempt);
      NotifyJob(job->id);
      return job;
    }
    lock.lock();
    if (!changed_.wait_until(lock, deadline, [&] { return generation_ != seen; })) {
      return std::optional<Job>();
    }
  }
}

absl::StatusOr<std::vector<Photo>> ServiceCore::LeasedPhotos(const User& caller, int64_t job_id,
                                                             int attempt) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->GetJob(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, attempt, /*allow_cancelled=*/false));
  return jobs_->ListPhotos(job_id);
}

absl::StatusOr<Job> ServiceCore::Heartbeat(const User& caller, int64_t job_id, int attempt,
                                           const std::string& progress_json,
                                           const std::vector<std::string>& log_lines) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->RenewLease(job_id, attempt, limits_.lease_ms));
  {
    std::lock_guard lock(mutex_);
    workers_seen_ms_[job.worker_id] = clock_();
  }
  if (job.state != JobState::kRunning) {
    TrackStage(job_id, "");
    return job;
  }
  if (!progress_json.empty() && progress_json != job.progress_json) {
    const nlohmann::json progress = nlohmann::json::parse(progress_json, nullptr, false);
    if (progress.is_object() && progress.contains("stage") && progress["stage"].is_string()) {
      TrackStage(job_id, progress["stage"].get<std::string>());
    }
  }
  // One transaction for all of a heartbeat's events (each is an fsync'd commit otherwise).
  std::vector<NewEvent> events;
  for (const std::string& line : log_lines) {
    nlohmann::json payload;
    payload["message"] = line.substr(0, 4096);
    events.push_back({std::string(kEventLog), payload.dump()});
  }
  if (!progress_json.empty() && progress_json != job.progress_json) {
    events.push_back({std::string(kEventProgress), progress_json});
  }
  if (events.empty()) return job;
  SVBRDF_RETURN_IF_ERROR(jobs_->AppendEvents(job_id, events).status());
  NotifyJob(job_id);
  return job;
}

absl::StatusOr<ArtifactUpload> ServiceCore::BeginArtifactUpload(const User& caller,
                                                                const Artifact& artifact) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_RETURN_IF_ERROR(common::CheckArtifactName(artifact.name));
  SVBRDF_RETURN_IF_ERROR(CheckSha256(artifact.sha256));
  if (artifact.size_bytes < 0) return absl::InvalidArgumentError("artifact size must be >= 0");
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->GetJob(artifact.job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(job, artifact.attempt, /*allow_cancelled=*/false));
  ArtifactUpload upload;
  upload.artifact = artifact;
  // The bytes always travel: a declared hash alone would let a worker attach any stored blob
  // (another user's photo) to a job as its result.
  SVBRDF_ASSIGN_OR_RETURN(
      upload.writer,
      blobs_->OpenUpload(ArtifactUploadId(artifact), artifact.size_bytes, artifact.sha256, 0));
  return upload;
}

absl::StatusOr<Artifact> ServiceCore::FinishArtifactUpload(ArtifactUpload& upload) {
  std::lock_guard blob_lock(blob_mutex_);
  absl::StatusOr<BlobInfo> stored = upload.writer->Finish();
  upload.writer.reset();
  if (!stored.ok()) {
    return common::Annotate(stored.status(), absl::StrCat("artifact ", upload.artifact.name));
  }
  SVBRDF_ASSIGN_OR_RETURN(Artifact artifact, jobs_->AddArtifact(upload.artifact));
  NotifyJob(artifact.job_id);
  return artifact;
}

absl::Status ServiceCore::CompleteJob(const User& caller, int64_t job_id, int attempt) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_RETURN_IF_ERROR(jobs_->CompleteJob(job_id, attempt).status());
  TrackStage(job_id, "");
  common::GetLogger("server")->info("job {}: succeeded on attempt {}", job_id, attempt);
  NotifyJob(job_id);
  return absl::OkStatus();
}

absl::Status ServiceCore::FailJob(const User& caller, int64_t job_id, int attempt,
                                  const std::string& reason, bool retryable) {
  SVBRDF_RETURN_IF_ERROR(CheckWorker(caller));
  SVBRDF_ASSIGN_OR_RETURN(Job job, jobs_->FailJob(job_id, attempt, reason, retryable));
  TrackStage(job_id, "");
  common::GetLogger("server")->warn("job {}: attempt {} failed ({}) -> {}", job_id, attempt,
                                    common::LogSafe(reason), JobStateName(job.state));
  NotifyJob(job_id);
  return absl::OkStatus();
}

}  // namespace svbrdf::server
