#include "server/jobs/job_store.h"

#include <chrono>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/status/limit.h"

namespace svbrdf::server {

const char* JobStateName(JobState state) {
  switch (state) {
    case JobState::kUploading:
      return "UPLOADING";
    case JobState::kQueued:
      return "QUEUED";
    case JobState::kRunning:
      return "RUNNING";
    case JobState::kSucceeded:
      return "SUCCEEDED";
    case JobState::kFailed:
      return "FAILED";
    case JobState::kCancelled:
      return "CANCELLED";
  }
  return "UNKNOWN";
}

std::optional<JobState> JobStateFromName(std::string_view name) {
  for (JobState s : {JobState::kUploading, JobState::kQueued, JobState::kRunning,
                     JobState::kSucceeded, JobState::kFailed, JobState::kCancelled}) {
    if (JobStateName(s) == name) return s;
  }
  return std::nullopt;
}

bool IsTerminal(JobState state) {
  return state == JobState::kSucceeded || state == JobState::kFailed ||
         state == JobState::kCancelled;
}

const char* RoleName(Role role) {
  switch (role) {
    case Role::kUser:
      return "user";
    case Role::kAdmin:
      return "admin";
    case Role::kWorker:
      return "worker";
  }
  return "user";
}

std::optional<Role> RoleFromName(std::string_view name) {
  for (Role r : {Role::kUser, Role::kAdmin, Role::kWorker}) {
    if (RoleName(r) == name) return r;
  }
  return std::nullopt;
}

int64_t JobStore::SystemClockMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

namespace job_rules {
namespace {
std::string JobLabel(const Job& job) {
  return absl::StrCat("job ", job.id, " is ", JobStateName(job.state));
}
}  // namespace

absl::Status CheckUserName(const std::string& name) {
  if (name.empty() || name.size() > 64) {
    return absl::InvalidArgumentError("user name must be 1-64 characters");
  }
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '-';
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat("user name '", name, "' may contain only letters, digits, '_', '.', '-'"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckUploading(const Job& job) {
  if (job.state != JobState::kUploading) {
    return absl::FailedPreconditionError(absl::StrCat(
        JobLabel(job), ": photos can only be added before CommitJob; create a new job"));
  }
  return absl::OkStatus();
}

absl::Status CheckActiveJobs(const Job& job, int active_jobs, const UserLimits& limits) {
  if (active_jobs >= limits.max_active_jobs) {
    return common::LimitExceeded(
        common::kLimitActiveJobs,
        absl::StrCat("job ", job.id, ": limit max_active_jobs_per_user (", limits.max_active_jobs,
                     ") reached: wait for a queued or running job to finish, or cancel one"));
  }
  return absl::OkStatus();
}

absl::Status CheckPhotoQuota(const Job& job, bool new_name, int photo_count, int64_t user_bytes,
                             int64_t replaced_bytes, int64_t size_bytes, const UserLimits& limits) {
  if (new_name && photo_count >= limits.max_photos_per_job) {
    return common::LimitExceeded(
        common::kLimitPhotosPerJob,
        absl::StrCat("job ", job.id, " has ", photo_count,
                     " photos, the limit max_photos_per_job; commit it or start another job"));
  }
  if (user_bytes - replaced_bytes + size_bytes > limits.max_user_bytes) {
    return common::LimitExceeded(common::kLimitUserBytes,
                                 absl::StrCat("limit max_user_bytes (", limits.max_user_bytes,
                                              ") reached: the owner of job ", job.id, " stores ",
                                              user_bytes, " bytes of photos and this one has ",
                                              size_bytes, "; delete old jobs to make room"));
  }
  return absl::OkStatus();
}

absl::Status CheckCommit(const Job& job, const std::vector<Photo>& photos) {
  if (job.state != JobState::kUploading) {
    return absl::FailedPreconditionError(
        absl::StrCat(JobLabel(job), ": only an UPLOADING job can be committed"));
  }
  if (photos.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("job ", job.id, " has no photos; upload them before committing"));
  }
  for (const Photo& photo : photos) {
    if (!photo.complete()) {
      return absl::FailedPreconditionError(
          absl::StrCat("photo ", photo.name, " of job ", job.id,
                       " is not completely uploaded; resume it (QueryUpload gives the offset) and "
                       "commit again"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckCancel(const Job& job) {
  if (IsTerminal(job.state)) {
    return absl::FailedPreconditionError(
        absl::StrCat(JobLabel(job), " already; there is nothing to cancel"));
  }
  return absl::OkStatus();
}

absl::Status CheckRetry(const Job& job) {
  if (job.state != JobState::kFailed && job.state != JobState::kCancelled) {
    return absl::FailedPreconditionError(
        absl::StrCat(JobLabel(job), ": only FAILED or CANCELLED jobs can be retried"));
  }
  return absl::OkStatus();
}

absl::Status CheckDelete(const Job& job) {
  if (job.state == JobState::kQueued || job.state == JobState::kRunning) {
    return absl::FailedPreconditionError(
        absl::StrCat(JobLabel(job), ": cancel it before deleting it"));
  }
  return absl::OkStatus();
}

absl::Status CheckFence(const Job& job, int attempt, bool allow_cancelled) {
  const bool state_ok =
      job.state == JobState::kRunning || (allow_cancelled && job.state == JobState::kCancelled);
  if (attempt != job.attempt || !state_ok) {
    return absl::AbortedError(absl::StrCat("lease of job ", job.id, " attempt ", attempt,
                                           " is no longer valid (job is ", JobStateName(job.state),
                                           " on attempt ", job.attempt, "); drop the job"));
  }
  return absl::OkStatus();
}

std::string StatePayload(std::optional<JobState> from, JobState to, int attempt,
                         const std::string& reason) {
  nlohmann::json j;
  j["from"] = from ? std::string(JobStateName(*from)) : std::string();
  j["to"] = std::string(JobStateName(to));
  j["attempt"] = attempt;
  j["reason"] = reason;
  return j.dump();
}

std::string ArtifactPayload(const Artifact& artifact) {
  nlohmann::json j;
  j["name"] = artifact.name;
  j["media_type"] = artifact.media_type;
  j["size_bytes"] = artifact.size_bytes;
  j["sha256"] = artifact.sha256;
  return j.dump();
}

std::string PhotoPayload(const Photo& photo, bool deleted) {
  nlohmann::json j;
  j["name"] = photo.name;
  if (deleted) {
    j["deleted"] = true;
  } else {
    j["verdict"] = nlohmann::json::parse(photo.verdict_json, nullptr, false);
  }
  return j.dump();
}

std::string LeaseExpiredReason(const Job& job) {
  std::string reason = absl::StrCat("lease expired on attempt ", job.attempt, ": worker '",
                                    job.worker_id, "' stopped sending heartbeats");
  if (job.attempt >= job.max_attempts) {
    absl::StrAppend(&reason, "; the retry cap (", job.max_attempts,
                    " attempts) is reached; RetryJob runs it again");
  } else {
    absl::StrAppend(&reason, "; re-queued");
  }
  return reason;
}

}  // namespace job_rules
}  // namespace svbrdf::server
