// In-memory JobStore for fast tests of the layers above (same behaviour as SqliteJobStore,
// checked by the same typed tests). Nothing survives the object.
#pragma once

#include <map>
#include <memory>
#include <mutex>

#include "server/jobs/job_store.h"

namespace svbrdf::server {

class MemoryJobStore : public JobStore {
 public:
  explicit MemoryJobStore(Clock clock = &JobStore::SystemClockMs);

  absl::StatusOr<User> CreateUser(const std::string& name, Role role) override;
  absl::StatusOr<User> GetUser(int64_t user_id) override;
  absl::StatusOr<User> FindUser(const std::string& name) override;
  absl::StatusOr<std::vector<User>> ListUsers() override;
  absl::StatusOr<TokenInfo> AddToken(int64_t user_id, const std::string& token_sha256,
                                     const std::string& label) override;
  absl::StatusOr<User> Authenticate(const std::string& token_sha256) override;
  absl::Status RevokeToken(int64_t token_id) override;

  absl::StatusOr<Job> CreateJob(const NewJob& new_job) override;
  absl::StatusOr<Job> GetJob(int64_t job_id) override;
  absl::StatusOr<JobPage> ListJobs(const JobQuery& query) override;
  absl::StatusOr<Job> CommitJob(int64_t job_id, const UserLimits& limits) override;
  absl::StatusOr<Job> CancelJob(int64_t job_id, const std::string& reason) override;
  absl::StatusOr<Job> RetryJob(int64_t job_id, const UserLimits& limits) override;
  absl::StatusOr<std::vector<std::string>> DeleteJob(int64_t job_id) override;
  absl::StatusOr<bool> BlobReferenced(const std::string& sha256) override;
  absl::StatusOr<QueueStats> GetQueueStats() override;
  absl::StatusOr<UserUsage> GetUserUsage(int64_t user_id) override;

  absl::StatusOr<Photo> DeclarePhoto(int64_t job_id, const std::string& name, int64_t size_bytes,
                                     const std::string& sha256, const UserLimits& limits) override;
  absl::StatusOr<Photo> CompletePhoto(int64_t job_id, const std::string& name) override;
  absl::StatusOr<Photo> SetPhotoVerdict(int64_t job_id, const std::string& name,
                                        const std::string& sha256,
                                        const std::string& verdict_json) override;
  absl::StatusOr<Photo> DeletePhoto(int64_t job_id, const std::string& name) override;
  absl::StatusOr<Photo> GetPhoto(int64_t job_id, const std::string& name) override;
  absl::StatusOr<std::vector<Photo>> ListPhotos(int64_t job_id) override;

  absl::StatusOr<Event> AppendEvent(int64_t job_id, std::string_view kind,
                                    const std::string& payload_json) override;
  absl::StatusOr<int64_t> AppendEvents(int64_t job_id,
                                       const std::vector<NewEvent>& events) override;
  absl::StatusOr<std::vector<Event>> ListEvents(int64_t job_id, int64_t after_seq,
                                                int limit) override;

  absl::StatusOr<std::optional<Job>> AcquireLease(const std::string& worker_id,
                                                  int64_t lease_ms) override;
  absl::StatusOr<Job> RenewLease(int64_t job_id, int attempt, int64_t lease_ms) override;
  absl::StatusOr<Job> CompleteJob(int64_t job_id, int attempt) override;
  absl::StatusOr<Job> FailJob(int64_t job_id, int attempt, const std::string& reason,
                              bool retryable) override;
  absl::StatusOr<std::vector<Job>> ExpireLeases() override;
  absl::StatusOr<std::vector<Job>> ExpireOpenJobs(int64_t idle_before_ms,
                                                  const std::string& reason) override;

  absl::StatusOr<Artifact> AddArtifact(const Artifact& artifact) override;
  absl::StatusOr<std::vector<Artifact>> ListArtifacts(int64_t job_id) override;
  absl::StatusOr<Artifact> GetArtifact(int64_t job_id, const std::string& name) override;

 private:
  struct TokenRow {
    TokenInfo info;
    std::string sha256;
  };
  struct JobRow {
    Job job;
    std::map<std::string, Photo> photos;
    std::vector<Event> events;
    std::map<std::string, Artifact> artifacts;
  };

  absl::StatusOr<JobRow*> FindJobLocked(int64_t job_id);
  absl::StatusOr<Photo*> FindPhotoLocked(JobRow& row, const std::string& name);
  Job WithAggregates(const JobRow& row) const;
  void AppendEventLocked(JobRow& row, std::string_view kind, const std::string& payload_json);
  void SetStateLocked(JobRow& row, JobState to, const std::string& reason);
  bool BlobReferencedLocked(const std::string& sha256) const;
  UserUsage UsageLocked(int64_t user_id) const;
  // True when a job of `owner_id` has a complete photo with this hash and size.
  bool OwnerHasBytesLocked(int64_t owner_id, const std::string& sha256, int64_t size_bytes) const;

  Clock clock_;
  std::mutex mutex_;
  int64_t next_user_id_ = 1, next_token_id_ = 1, next_job_id_ = 1, lease_counter_ = 0;
  std::map<int64_t, User> users_;
  std::map<int64_t, int64_t> user_last_lease_;  // user id -> lease_counter_ at its last lease
  std::map<int64_t, TokenRow> tokens_;
  std::map<int64_t, JobRow> jobs_;
  std::map<std::pair<int64_t, std::string>, int64_t> requests_;  // (owner, request_id) -> job
};

}  // namespace svbrdf::server
