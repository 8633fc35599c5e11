#include "server/jobs/memory_job_store.h"

#include <algorithm>
#include <set>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"

namespace svbrdf::server {

MemoryJobStore::MemoryJobStore(Clock clock) : clock_(std::move(clock)) {}

absl::StatusOr<User> MemoryJobStore::CreateUser(const std::string& name, Role role) {
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUserName(name));
  std::lock_guard lock(mutex_);
  for (const auto& [id, user] : users_) {
    if (user.name == name)
      return absl::AlreadyExistsError(absl::StrCat("user '", name, "' exists"));
  }
  User user{next_user_id_++, name, role, clock_()};
  users_[user.id] = user;
  return user;
}

absl::StatusOr<User> MemoryJobStore::GetUser(int64_t user_id) {
  std::lock_guard lock(mutex_);
  auto it = users_.find(user_id);
  if (it == users_.end()) return absl::NotFoundError(absl::StrCat("no user with id ", user_id));
  return it->second;
}

absl::StatusOr<User> MemoryJobStore::FindUser(const std::string& name) {
  std::lock_guard lock(mutex_);
  for (const auto& [id, user] : users_) {
    if (user.name == name) return user;
  }
  return absl::NotFoundError(absl::StrCat("no user named '", name, "'"));
}

absl::StatusOr<std::vector<User>> MemoryJobStore::ListUsers() {
  std::lock_guard lock(mutex_);
  std::vector<User> users;
  for (const auto& [id, user] : users_) users.push_back(user);
  return users;
}

absl::StatusOr<TokenInfo> MemoryJobStore::AddToken(int64_t user_id, const std::string& token_sha256,
                                                   const std::string& label) {
  std::lock_guard lock(mutex_);
  if (!users_.count(user_id)) return absl::NotFoundError(absl::StrCat("no user with id ", user_id));
  for (const auto& [id, row] : tokens_) {
    if (row.sha256 == token_sha256) return absl::AlreadyExistsError("token already registered");
  }
  TokenRow row{{next_token_id_++, user_id, label, clock_(), false}, token_sha256};
  tokens_[row.info.id] = row;
  return row.info;
}

absl::StatusOr<User> MemoryJobStore::Authenticate(const std::string& token_sha256) {
  std::lock_guard lock(mutex_);
  for (const auto& [id, row] : tokens_) {
    if (row.sha256 == token_sha256 && !row.info.revoked) return users_.at(row.info.user_id);
  }
  return absl::UnauthenticatedError("unknown or revoked token; ask an admin for a new one");
}

absl::Status MemoryJobStore::RevokeToken(int64_t token_id) {
  std::lock_guard lock(mutex_);
  auto it = tokens_.find(token_id);
  if (it == tokens_.end()) return absl::NotFoundError(absl::StrCat("no token with id ", token_id));
  it->second.info.revoked = true;
  return absl::OkStatus();
}

absl::StatusOr<MemoryJobStore::JobRow*> MemoryJobStore::FindJobLocked(int64_t job_id) {
  auto it = jobs_.find(job_id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("job ", job_id, " not found"));
  return &it->second;
}

Job MemoryJobStore::WithAggregates(const JobRow& row) const {
  Job job = row.job;
  job.photo_count = static_cast<int>(row.photos.size());
  job.photos_complete = 0;
  job.photo_bytes = 0;
  for (const auto& [name, photo] : row.photos) {
    job.photos_complete += photo.complete() ? 1 : 0;
    job.photo_bytes += photo.size_bytes;
  }
  return job;
}

void MemoryJobStore::AppendEventLocked(JobRow& row, std::string_view kind,
                                       const std::string& payload_json) {
  Event event{row.job.id, ++row.job.last_event_seq, clock_(), std::string(kind), payload_json};
  if (kind == kEventProgress) row.job.progress_json = payload_json;
  row.events.push_back(std::move(event));
}

void MemoryJobStore::SetStateLocked(JobRow& row, JobState to, const std::string& reason) {
  Job& job = row.job;
  const JobState from = job.state;
  const int64_t now = clock_();
  job.state = to;
  job.updated_ms = now;
  if (to == JobState::kQueued) job.queued_ms = now;
  if (IsTerminal(to)) job.finished_ms = now;
  if (to == JobState::kFailed || to == JobState::kCancelled) job.failure_reason = reason;
  AppendEventLocked(row, kEventState, job_rules::StatePayload(from, to, job.attempt, reason));
}

absl::StatusOr<Job> MemoryJobStore::CreateJob(const NewJob& new_job) {
  std::lock_guard lock(mutex_);
  if (!users_.count(new_job.owner_id)) {
    return absl::NotFoundError(absl::StrCat("no user with id ", new_job.owner_id));
  }
  if (new_job.retry_cap < 1) return absl::InvalidArgumentError("retry_cap must be >= 1");
  const std::pair<int64_t, std::string> request{new_job.owner_id, new_job.request_id};
  if (!new_job.request_id.empty()) {
    auto known = requests_.find(request);
    if (known != requests_.end()) {
      if (auto it = jobs_.find(known->second); it != jobs_.end()) return WithAggregates(it->second);
    }
  }
  JobRow row;
  Job& job = row.job;
  job.id = next_job_id_++;
  job.owner_id = new_job.owner_id;
  job.name = new_job.name;
  job.state = JobState::kUploading;
  job.options_json = new_job.options_json;
  job.priority = new_job.priority;
  job.retry_cap = new_job.retry_cap;
  job.max_attempts = new_job.retry_cap;
  job.created_ms = job.updated_ms = clock_();
  AppendEventLocked(row, kEventState,
                    job_rules::StatePayload(std::nullopt, JobState::kUploading, 0, "created"));
  if (!new_job.request_id.empty()) requests_[request] = job.id;
  auto [it, inserted] = jobs_.emplace(job.id, std::move(row));
  return WithAggregates(it->second);
}

absl::StatusOr<Job> MemoryJobStore::GetJob(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  return WithAggregates(*row);
}

absl::StatusOr<JobPage> MemoryJobStore::ListJobs(const JobQuery& query) {
  if (query.limit < 1 || query.limit > 1000) {
    return absl::InvalidArgumentError("page size must be 1..1000");
  }
  std::lock_guard lock(mutex_);
  JobPage page;
  for (auto it = jobs_.rbegin(); it != jobs_.rend(); ++it) {
    const Job& job = it->second.job;
    if (query.before_id > 0 && job.id >= query.before_id) continue;
    if (query.owner_id && job.owner_id != *query.owner_id) continue;
    if (!query.states.empty() &&
        std::find(query.states.begin(), query.states.end(), job.state) == query.states.end()) {
      continue;
    }
    if (static_cast<int>(page.jobs.size()) == query.limit) {
      page.next_before_id = page.jobs.back().id;
      break;
    }
    page.jobs.push_back(WithAggregates(it->second));
  }
  return page;
}

absl::StatusOr<Job> MemoryJobStore::CommitJob(int64_t job_id, const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  std::vector<Photo> photos;
  for (const auto& [name, photo] : row->photos) photos.push_back(photo);
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckCommit(row->job, photos));
  SVBRDF_RETURN_IF_ERROR(
      job_rules::CheckActiveJobs(row->job, UsageLocked(row->job.owner_id).active_jobs, limits));
  SetStateLocked(*row, JobState::kQueued, "committed");
  return WithAggregates(*row);
}

absl::StatusOr<Job> MemoryJobStore::CancelJob(int64_t job_id, const std::string& reason) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckCancel(row->job));
  SetStateLocked(*row, JobState::kCancelled, reason);
  return WithAggregates(*row);
}

absl::StatusOr<Job> MemoryJobStore::RetryJob(int64_t job_id, const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckRetry(row->job));
  SVBRDF_RETURN_IF_ERROR(
      job_rules::CheckActiveJobs(row->job, UsageLocked(row->job.owner_id).active_jobs, limits));
  row->job.max_attempts = row->job.attempt + row->job.retry_cap;
  row->job.failure_reason.clear();
  row->job.finished_ms = 0;
  SetStateLocked(*row, JobState::kQueued, "retried by its owner");
  return WithAggregates(*row);
}

bool MemoryJobStore::BlobReferencedLocked(const std::string& sha256) const {
  for (const auto& [id, row] : jobs_) {
    for (const auto& [name, photo] : row.photos) {
      if (photo.sha256 == sha256) return true;
    }
    for (const auto& [name, artifact] : row.artifacts) {
      if (artifact.sha256 == sha256) return true;
    }
  }
  return false;
}

absl::StatusOr<std::vector<std::string>> MemoryJobStore::DeleteJob(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckDelete(row->job));
  std::set<std::string> hashes;
  for (const auto& [name, photo] : row->photos) hashes.insert(photo.sha256);
  for (const auto& [name, artifact] : row->artifacts) hashes.insert(artifact.sha256);
  jobs_.erase(job_id);
  std::vector<std::string> unreferenced;
  for (const std::string& sha : hashes) {
    if (!BlobReferencedLocked(sha)) unreferenced.push_back(sha);
  }
  return unreferenced;
}

absl::StatusOr<bool> MemoryJobStore::BlobReferenced(const std::string& sha256) {
  std::lock_guard lock(mutex_);
  return BlobReferencedLocked(sha256);
}

absl::StatusOr<QueueStats> MemoryJobStore::GetQueueStats() {
  std::lock_guard lock(mutex_);
  QueueStats stats;
  for (const auto& [id, row] : jobs_) {
    stats.queued += row.job.state == JobState::kQueued;
    stats.running += row.job.state == JobState::kRunning;
    ++stats.by_state[row.job.state];
  }
  return stats;
}

absl::StatusOr<UserUsage> MemoryJobStore::GetUserUsage(int64_t user_id) {
  std::lock_guard lock(mutex_);
  return UsageLocked(user_id);
}

UserUsage MemoryJobStore::UsageLocked(int64_t user_id) const {
  UserUsage usage;
  for (const auto& [id, row] : jobs_) {
    if (row.job.owner_id != user_id) continue;
    for (const auto& [name, photo] : row.photos) usage.photo_bytes += photo.size_bytes;
    usage.active_jobs += row.job.state == JobState::kQueued || row.job.state == JobState::kRunning;
  }
  return usage;
}

absl::StatusOr<Photo> MemoryJobStore::DeclarePhoto(int64_t job_id, const std::string& name,
                                                   int64_t size_bytes, const std::string& sha256,
                                                   const UserLimits& limits) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(row->job));
  auto it = row->photos.find(name);
  int64_t replaced_bytes = 0;
  if (it != row->photos.end()) {
    Photo& existing = it->second;
    if (existing.size_bytes == size_bytes && existing.sha256 == sha256) {
      if (!existing.complete() && OwnerHasBytesLocked(row->job.owner_id, sha256, size_bytes)) {
        existing.committed_bytes = size_bytes;
      }
      return existing;
    }
    if (existing.complete()) {
      return absl::AlreadyExistsError(absl::StrCat(
          "photo ", name, " of job ", job_id,
          " is already uploaded with other contents; give the new photo another name"));
    }
    replaced_bytes = existing.size_bytes;
  }
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckPhotoQuota(
      row->job, it == row->photos.end(), static_cast<int>(row->photos.size()),
      UsageLocked(row->job.owner_id).photo_bytes, replaced_bytes, size_bytes, limits));
  const bool stored = OwnerHasBytesLocked(row->job.owner_id, sha256, size_bytes);
  Photo photo{job_id, name, size_bytes, sha256, stored ? size_bytes : 0, ""};
  row->photos[name] = photo;
  row->job.updated_ms = clock_();
  return photo;
}

bool MemoryJobStore::OwnerHasBytesLocked(int64_t owner_id, const std::string& sha256,
                                         int64_t size_bytes) const {
  for (const auto& [id, row] : jobs_) {
    if (row.job.owner_id != owner_id) continue;
    for (const auto& [name, photo] : row.photos) {
      if (photo.sha256 == sha256 && photo.size_bytes == size_bytes && photo.complete()) return true;
    }
  }
  return false;
}

absl::StatusOr<Photo> MemoryJobStore::CompletePhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(row->job));
  SVBRDF_ASSIGN_OR_RETURN(Photo * photo, FindPhotoLocked(*row, name));
  photo->committed_bytes = photo->size_bytes;
  row->job.updated_ms = clock_();
  return *photo;
}

absl::StatusOr<Photo> MemoryJobStore::SetPhotoVerdict(int64_t job_id, const std::string& name,
                                                      const std::string& sha256,
                                                      const std::string& verdict_json) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  auto it = row->photos.find(name);
  if (it == row->photos.end() || it->second.sha256 != sha256) {
    return absl::NotFoundError(
        absl::StrCat("photo ", name, " of job ", job_id, " not found with these contents"));
  }
  it->second.verdict_json = verdict_json;
  AppendEventLocked(*row, kEventPhoto, job_rules::PhotoPayload(it->second, false));
  return it->second;
}

absl::StatusOr<Photo> MemoryJobStore::DeletePhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckUploading(row->job));
  SVBRDF_ASSIGN_OR_RETURN(Photo * found, FindPhotoLocked(*row, name));
  const Photo photo = *found;
  row->photos.erase(name);
  row->job.updated_ms = clock_();
  AppendEventLocked(*row, kEventPhoto, job_rules::PhotoPayload(photo, true));
  return photo;
}

absl::StatusOr<Photo> MemoryJobStore::GetPhoto(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_ASSIGN_OR_RETURN(Photo * photo, FindPhotoLocked(*row, name));
  return *photo;
}

absl::StatusOr<Photo*> MemoryJobStore::FindPhotoLocked(JobRow& row, const std::string& name) {
  auto it = row.photos.find(name);
  if (it == row.photos.end()) {
    return absl::NotFoundError(absl::StrCat("photo ", name, " of job ", row.job.id, " not found"));
  }
  return &it->second;
}

absl::StatusOr<std::vector<Photo>> MemoryJobStore::ListPhotos(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  std::vector<Photo> photos;
  for (const auto& [name, photo] : row->photos) photos.push_back(photo);
  return photos;
}

absl::StatusOr<Event> MemoryJobStore::AppendEvent(int64_t job_id, std::string_view kind,
                                                  const std::string& payload_json) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  AppendEventLocked(*row, kind, payload_json);
  return row->events.back();
}

absl::StatusOr<int64_t> MemoryJobStore::AppendEvents(int64_t job_id,
                                                     const std::vector<NewEvent>& events) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  for (const NewEvent& event : events) AppendEventLocked(*row, event.kind, event.payload_json);
  return row->job.last_event_seq;
}

absl::StatusOr<std::vector<Event>> MemoryJobStore::ListEvents(int64_t job_id, int64_t after_seq,
                                                              int limit) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  std::vector<Event> events;
  for (const Event& event : row->events) {
    if (event.seq <= after_seq) continue;
    if (static_cast<int>(events.size()) >= limit) break;
    events.push_back(event);
  }
  return events;
}

absl::StatusOr<std::optional<Job>> MemoryJobStore::AcquireLease(const std::string& worker_id,
                                                                int64_t lease_ms) {
  std::lock_guard lock(mutex_);
  std::map<int64_t, int> running_by_owner;
  for (const auto& [id, row] : jobs_) {
    if (row.job.state == JobState::kRunning) ++running_by_owner[row.job.owner_id];
  }
  JobRow* best = nullptr;
  using Key = std::tuple<int, int64_t, int, int64_t, int64_t>;
  Key best_key;
  for (auto& [id, row] : jobs_) {
    const Job& job = row.job;
    if (job.state != JobState::kQueued) continue;
    const int64_t last_lease =
        user_last_lease_.count(job.owner_id) ? user_last_lease_[job.owner_id] : 0;
    const Key key{running_by_owner[job.owner_id], last_lease, -job.priority, job.queued_ms, job.id};
    if (best == nullptr || key < best_key) {
      best = &row;
      best_key = key;
    }
  }
  if (best == nullptr) return std::optional<Job>();
  Job& job = best->job;
  job.attempt += 1;
  job.worker_id = worker_id;
  job.started_ms = clock_();
  job.lease_expiry_ms = job.started_ms + lease_ms;
  job.progress_json.clear();
  best->artifacts.clear();
  user_last_lease_[job.owner_id] = ++lease_counter_;
  SetStateLocked(*best, JobState::kRunning, absl::StrCat("leased by worker '", worker_id, "'"));
  return std::optional<Job>(WithAggregates(*best));
}

absl::StatusOr<Job> MemoryJobStore::RenewLease(int64_t job_id, int attempt, int64_t lease_ms) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(row->job, attempt, /*allow_cancelled=*/true));
  if (row->job.state == JobState::kRunning) {
    row->job.lease_expiry_ms = clock_() + lease_ms;
  }
  return WithAggregates(*row);
}

absl::StatusOr<Job> MemoryJobStore::CompleteJob(int64_t job_id, int attempt) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(row->job, attempt, /*allow_cancelled=*/false));
  SetStateLocked(*row, JobState::kSucceeded, "completed");
  return WithAggregates(*row);
}

absl::StatusOr<Job> MemoryJobStore::FailJob(int64_t job_id, int attempt, const std::string& reason,
                                            bool retryable) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  SVBRDF_RETURN_IF_ERROR(job_rules::CheckFence(row->job, attempt, /*allow_cancelled=*/false));
  const bool requeue = retryable && row->job.attempt < row->job.max_attempts;
  SetStateLocked(*row, requeue ? JobState::kQueued : JobState::kFailed, reason);
  return WithAggregates(*row);
}

absl::StatusOr<std::vector<Job>> MemoryJobStore::ExpireLeases() {
  std::lock_guard lock(mutex_);
  const int64_t now = clock_();
  std::vector<Job> changed;
  for (auto& [id, row] : jobs_) {
    if (row.job.state != JobState::kRunning || row.job.lease_expiry_ms >= now) continue;
    const std::string reason = job_rules::LeaseExpiredReason(row.job);
    const bool requeue = row.job.attempt < row.job.max_attempts;
    SetStateLocked(row, requeue ? JobState::kQueued : JobState::kFailed, reason);
    changed.push_back(WithAggregates(row));
  }
  return changed;
}

absl::StatusOr<std::vector<Job>> MemoryJobStore::ExpireOpenJobs(int64_t idle_before_ms,
                                                                const std::string& reason) {
  std::lock_guard lock(mutex_);
  std::vector<Job> changed;
  for (auto& [id, row] : jobs_) {
    if (row.job.state != JobState::kUploading || row.job.updated_ms >= idle_before_ms) continue;
    SetStateLocked(row, JobState::kCancelled, reason);
    changed.push_back(WithAggregates(row));
  }
  return changed;
}

absl::StatusOr<Artifact> MemoryJobStore::AddArtifact(const Artifact& artifact) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(artifact.job_id));
  SVBRDF_RETURN_IF_ERROR(
      job_rules::CheckFence(row->job, artifact.attempt, /*allow_cancelled=*/false));
  row->artifacts[artifact.name] = artifact;
  AppendEventLocked(*row, kEventArtifact, job_rules::ArtifactPayload(artifact));
  return artifact;
}

absl::StatusOr<std::vector<Artifact>> MemoryJobStore::ListArtifacts(int64_t job_id) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  std::vector<Artifact> artifacts;
  for (const auto& [name, artifact] : row->artifacts) artifacts.push_back(artifact);
  return artifacts;
}

absl::StatusOr<Artifact> MemoryJobStore::GetArtifact(int64_t job_id, const std::string& name) {
  std::lock_guard lock(mutex_);
  SVBRDF_ASSIGN_OR_RETURN(JobRow * row, FindJobLocked(job_id));
  auto it = row->artifacts.find(name);
  if (it == row->artifacts.end()) {
    return absl::NotFoundError(absl::StrCat("artifact ", name, " of job ", job_id, " not found"));
  }
  return it->second;
}

}  // namespace svbrdf::server
