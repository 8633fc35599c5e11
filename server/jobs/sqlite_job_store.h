// JobStore on one SQLite file (docs/DESIGN.md, "The service"): schema versioned in a
// schema_migrations table and migrated on open, WAL journal, synchronous=FULL (a committed
// transaction survives a crash of the process or the machine), foreign keys on, every write in
// BEGIN IMMEDIATE ... COMMIT (so a second process waits instead of failing mid-transaction), and
// transactions kept short (no I/O other than the database inside them).
//
// One connection, serialised by a mutex: the server is the only writer and its queries are small.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "server/jobs/job_store.h"

struct sqlite3;

namespace svbrdf::server {

class SqliteJobStore : public JobStore {
 public:
  // Opens (creating if needed) the database at `path` and applies pending migrations.
  static absl::StatusOr<std::unique_ptr<SqliteJobStore>> Open(
      const std::string& path, Clock clock = &JobStore::SystemClockMs);
  ~SqliteJobStore() override;
  SqliteJobStore(const SqliteJobStore&) = delete;
  SqliteJobStore& operator=(const SqliteJobStore&) = delete;

  // The schema version after the migrations (for tests and ServerInfo).
  int schema_version() const { return schema_version_; }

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
  SqliteJobStore(sqlite3* db, Clock clock) : db_(db), clock_(std::move(clock)) {}
  absl::Status Migrate();
  absl::Status Exec(const char* sql);
  // Runs `body` inside BEGIN IMMEDIATE ... COMMIT (ROLLBACK when it fails). mutex_ held.
  template <typename Fn>
  auto WriteTxn(Fn&& body) -> decltype(body());
  absl::StatusOr<Job> LoadJobLocked(int64_t job_id);
  absl::Status SetStateLocked(const Job& job, JobState to, const std::string& reason);
  absl::StatusOr<Photo> PhotoLocked(int64_t job_id, const std::string& name);
  // The first column of every row of `sql`, whose one parameter is `value`.
  absl::StatusOr<std::vector<int64_t>> IdsLocked(const char* sql, int64_t value);
  absl::StatusOr<int64_t> AppendEventLocked(int64_t job_id, std::string_view kind,
                                            const std::string& payload_json);
  absl::StatusOr<UserUsage> UsageLocked(int64_t user_id);
  // True when a job of `owner_id` has a complete photo with this hash and size.
  absl::StatusOr<bool> OwnerHasBytesLocked(int64_t owner_id, const std::string& sha256,
                                           int64_t size_bytes);

  sqlite3* db_;
  Clock clock_;
  std::mutex mutex_;
  int schema_version_ = 0;
};

}  // namespace svbrdf::server
