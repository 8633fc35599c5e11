// The job store: users, bearer tokens (hashed), jobs with their state machine and leases,
// photos, events and artifacts. Job state lives only here (docs/DESIGN.md, "The service").
//
// Two implementations behave identically (one typed test suite checks both):
// - SqliteJobStore (sqlite_job_store.h): the real one, a file in the data directory;
// - MemoryJobStore (memory_job_store.h): for fast tests of the layers above.
//
// Every method is thread-safe and each write is one short transaction. Errors:
// NOT_FOUND (no such user/job/photo/artifact), FAILED_PRECONDITION (the job is in the wrong state
// for the call; the message says which state it is in and what to do), ALREADY_EXISTS,
// ABORTED (fencing: a worker's attempt number is not the job's current lease), UNAUTHENTICATED
// (unknown or revoked token), INVALID_ARGUMENT (malformed input), INTERNAL (the database itself).
// The store does not know about other users' visibility: callers check Job::owner_id.
//
// Times are milliseconds since the Unix epoch from the store's clock (injectable for tests).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace svbrdf::server {

// See proto/svbrdf/v1/reconstruction.proto for the allowed transitions.
enum class JobState { kUploading, kQueued, kRunning, kSucceeded, kFailed, kCancelled };
// "UPLOADING", "QUEUED", ... (the names stored in the database and shown to users).
const char* JobStateName(JobState state);
std::optional<JobState> JobStateFromName(std::string_view name);
// SUCCEEDED, FAILED or CANCELLED.
bool IsTerminal(JobState state);

enum class Role { kUser, kAdmin, kWorker };
const char* RoleName(Role role);  // "user", "admin", "worker"
std::optional<Role> RoleFromName(std::string_view name);

struct User {
  int64_t id = 0;
  std::string name;  // unique
  Role role = Role::kUser;
  int64_t created_ms = 0;
};

struct TokenInfo {
  int64_t id = 0;
  int64_t user_id = 0;
  std::string label;
  int64_t created_ms = 0;
  bool revoked = false;
};

struct NewJob {
  int64_t owner_id = 0;
  std::string name;
  std::string options_json = "{}";  // opaque to the store
  int priority = 0;                 // higher first, among one user's queued jobs
  int retry_cap = 3;                // leases a job may get per (re)queueing by its owner, >= 1
  // The client's id for this create (a retry of it); "" = none. A second CreateJob of the same
  // owner with the same request_id returns the first job instead of a new one.
  std::string request_id;
};

struct Job {
  int64_t id = 0;
  int64_t owner_id = 0;
  std::string name;
  JobState state = JobState::kUploading;
  std::string options_json;
  int priority = 0;
  // Leases granted so far (0 before the first); the fencing token of the current lease.
  int attempt = 0;
  int retry_cap = 0;
  // The highest attempt allowed: a lost lease with attempt == max_attempts FAILS the job.
  int max_attempts = 0;
  int64_t lease_expiry_ms = 0;  // meaningful while RUNNING
  std::string worker_id;        // holder of the current (or last) lease
  std::string failure_reason;   // FAILED / CANCELLED: why
  std::string progress_json;    // the latest "progress" event payload of this attempt, or ""
  int64_t last_event_seq = 0;
  int64_t created_ms = 0;
  int64_t updated_ms = 0;
  int64_t queued_ms = 0;
  int64_t started_ms = 0;
  int64_t finished_ms = 0;
  // Aggregates of the job's photos, filled in by every read.
  int photo_count = 0;
  int photos_complete = 0;
  int64_t photo_bytes = 0;
};

struct Photo {
  int64_t job_id = 0;
  std::string name;
  int64_t size_bytes = 0;
  std::string sha256;
  // size_bytes once the bytes are in the blob store; 0 before (the blob store knows the
  // committed offset of an upload in progress).
  int64_t committed_bytes = 0;
  // The check on arrival (ServiceCore's photo check) as JSON: {"accepted": true, "reason": "",
  // "warnings": [], "width": 0, "height": 0}; "" until checked. New contents clear it.
  std::string verdict_json;
  bool complete() const { return committed_bytes == size_bytes; }
};

// Event kinds and their JSON payloads:
//   "state":    {"from": "QUEUED" or "", "to": "RUNNING", "attempt": 1, "reason": "..."}
//   "progress": {"stage": "sfm", "fraction": 0.5, "message": "...", "metrics": {"k": 1.0}}
//   "artifact": {"name": "model.glb", "media_type": "...", "size_bytes": 1, "sha256": "..."}
//   "log":      {"message": "..."}
//   "photo":    {"name": "IMG_1.jpg", "verdict": {...}} once checked, {"name": ..., "deleted":
//   true}
//   "coverage": the capture so far (server/coverage/coverage_summary.h, CaptureCoverage::ToJson)
// The store writes the "state" events itself, in the transaction of the change.
inline constexpr std::string_view kEventState = "state";
inline constexpr std::string_view kEventProgress = "progress";
inline constexpr std::string_view kEventArtifact = "artifact";
inline constexpr std::string_view kEventLog = "log";
inline constexpr std::string_view kEventPhoto = "photo";
inline constexpr std::string_view kEventCoverage = "coverage";

struct Event {
  int64_t job_id = 0;
  int64_t seq = 0;  // 1, 2, 3, ... per job
  int64_t time_ms = 0;
  std::string kind;
  std::string payload_json;
};

struct NewEvent {
  std::string kind;  // kEventLog, kEventProgress, ...
  std::string payload_json;
};

struct Artifact {
  int64_t job_id = 0;
  int attempt = 0;  // the attempt that uploaded it
  std::string name;
  std::string media_type;
  int64_t size_bytes = 0;
  std::string sha256;
};

struct JobQuery {
  std::optional<int64_t> owner_id;  // unset = every user's jobs
  std::vector<JobState> states;     // empty = every state
  int64_t before_id = 0;            // only jobs with id < before_id; 0 = from the newest
  int limit = 50;                   // 1..1000
};

struct JobPage {
  std::vector<Job> jobs;       // newest (highest id) first
  int64_t next_before_id = 0;  // 0 = this was the last page
};

struct QueueStats {
  int queued = 0;
  int running = 0;
  std::map<JobState, int> by_state;  // every job by its state (states without jobs left out)
};

// Per-user limits that the store checks inside the transaction of the write they guard, so that
// two concurrent calls cannot both pass. A breach is RESOURCE_EXHAUSTED naming the limit.
struct UserLimits {
  int max_photos_per_job = 500;
  int64_t max_user_bytes = 50ll << 30;  // declared photo bytes over all of the user's jobs
  int max_active_jobs = 20;             // QUEUED + RUNNING jobs of the user
};

struct UserUsage {
  int64_t photo_bytes = 0;  // declared photo bytes over the user's jobs
  int active_jobs = 0;      // QUEUED + RUNNING
};

class JobStore {
 public:
  using Clock = std::function<int64_t()>;  // ms since the Unix epoch
  static int64_t SystemClockMs();

  virtual ~JobStore() = default;

  // ---- Users and tokens. Tokens are stored only as the SHA-256 (hex) of the secret. ----
  // ALREADY_EXISTS when the name is taken; INVALID_ARGUMENT unless 1-64 of [A-Za-z0-9_.-].
  virtual absl::StatusOr<User> CreateUser(const std::string& name, Role role) = 0;
  virtual absl::StatusOr<User> GetUser(int64_t user_id) = 0;
  virtual absl::StatusOr<User> FindUser(const std::string& name) = 0;
  virtual absl::StatusOr<std::vector<User>> ListUsers() = 0;  // by id
  virtual absl::StatusOr<TokenInfo> AddToken(int64_t user_id, const std::string& token_sha256,
                                             const std::string& label) = 0;
  // The token's user, or UNAUTHENTICATED for an unknown or revoked token.
  virtual absl::StatusOr<User> Authenticate(const std::string& token_sha256) = 0;
  virtual absl::Status RevokeToken(int64_t token_id) = 0;

  // ---- Jobs ----
  // A new job in UPLOADING with a "state" event (from ""). Job ids are never handed out twice,
  // not even after the newest job is deleted.
  virtual absl::StatusOr<Job> CreateJob(const NewJob& new_job) = 0;
  virtual absl::StatusOr<Job> GetJob(int64_t job_id) = 0;
  virtual absl::StatusOr<JobPage> ListJobs(const JobQuery& query) = 0;
  // UPLOADING -> QUEUED; needs at least one photo, all complete, and the owner under
  // limits.max_active_jobs.
  virtual absl::StatusOr<Job> CommitJob(int64_t job_id, const UserLimits& limits) = 0;
  // UPLOADING, QUEUED or RUNNING -> CANCELLED at once. A RUNNING job's worker learns it on its
  // next heartbeat (RenewLease returns the job in CANCELLED).
  virtual absl::StatusOr<Job> CancelJob(int64_t job_id, const std::string& reason) = 0;
  // FAILED or CANCELLED -> QUEUED with a fresh retry budget (max_attempts = attempt + retry_cap);
  // the owner must be under limits.max_active_jobs.
  virtual absl::StatusOr<Job> RetryJob(int64_t job_id, const UserLimits& limits) = 0;
  // Removes a job that is UPLOADING or terminal, with its photos, events and artifacts. Returns
  // the sha256 of the blobs that no remaining photo or artifact references at that moment (the
  // caller may remove them from the blob store after checking BlobReferenced again under its own
  // lock, since an upload may take the same hash meanwhile).
  virtual absl::StatusOr<std::vector<std::string>> DeleteJob(int64_t job_id) = 0;
  // True when any photo (complete or not) or artifact refers to the blob.
  virtual absl::StatusOr<bool> BlobReferenced(const std::string& sha256) = 0;
  virtual absl::StatusOr<QueueStats> GetQueueStats() = 0;
  virtual absl::StatusOr<UserUsage> GetUserUsage(int64_t user_id) = 0;

  // ---- Photos (only while the job is UPLOADING) ----
  // Declares a photo. The same name with the same size and hash returns the existing photo (a
  // resumed upload); a different one replaces an incomplete photo, and is ALREADY_EXISTS for a
  // complete one. A new or replacing photo must keep the job under limits.max_photos_per_job and
  // the owner under limits.max_user_bytes.
  // Deduplication: when the job's OWNER already has a complete photo with the same hash and size
  // (so the owner's own bytes are verified and stored), the photo comes back complete at once.
  // Another user's photos never count: a declared hash grants no access to bytes.
  virtual absl::StatusOr<Photo> DeclarePhoto(int64_t job_id, const std::string& name,
                                             int64_t size_bytes, const std::string& sha256,
                                             const UserLimits& limits) = 0;
  // Marks the photo complete (its bytes are in the blob store).
  virtual absl::StatusOr<Photo> CompletePhoto(int64_t job_id, const std::string& name) = 0;
  // Records the check on arrival of the photo with these contents, and its "photo" event, in one
  // transaction. NOT_FOUND when the photo is gone or holds other contents by now (a retake).
  virtual absl::StatusOr<Photo> SetPhotoVerdict(int64_t job_id, const std::string& name,
                                                const std::string& sha256,
                                                const std::string& verdict_json) = 0;
  // Removes a photo of an UPLOADING job (complete or not) and writes its "photo" event; returns
  // it as it was. NOT_FOUND when there is none by that name.
  virtual absl::StatusOr<Photo> DeletePhoto(int64_t job_id, const std::string& name) = 0;
  virtual absl::StatusOr<Photo> GetPhoto(int64_t job_id, const std::string& name) = 0;
  virtual absl::StatusOr<std::vector<Photo>> ListPhotos(int64_t job_id) = 0;  // by name

  // ---- Events ----
  // Appends an event with the job's next sequence number. A "progress" event also becomes the
  // job's progress_json.
  virtual absl::StatusOr<Event> AppendEvent(int64_t job_id, std::string_view kind,
                                            const std::string& payload_json) = 0;
  // Appends several events in one transaction, in order; returns the last one's seq (the job's
  // last_event_seq when `events` is empty).
  virtual absl::StatusOr<int64_t> AppendEvents(int64_t job_id,
                                               const std::vector<NewEvent>& events) = 0;
  // Events with seq > after_seq, ascending, at most `limit`.
  virtual absl::StatusOr<std::vector<Event>> ListEvents(int64_t job_id, int64_t after_seq,
                                                        int limit) = 0;

  // ---- Leases (the worker side) ----
  // Picks a QUEUED job and makes it RUNNING with attempt + 1, for `lease_ms`. Fair between
  // users: the owner with the fewest RUNNING jobs first, ties to the owner who got a lease
  // longest ago; then the higher priority; then the earliest queued; then the lowest id.
  // Artifacts of earlier attempts are dropped. nullopt when nothing is queued.
  virtual absl::StatusOr<std::optional<Job>> AcquireLease(const std::string& worker_id,
                                                          int64_t lease_ms) = 0;
  // Heartbeat: extends the lease of (job_id, attempt) to now + lease_ms. Returns the job; when it
  // was cancelled meanwhile it comes back in CANCELLED (the worker must stop). ABORTED when
  // `attempt` is not the job's current lease or the job is no longer RUNNING/CANCELLED.
  virtual absl::StatusOr<Job> RenewLease(int64_t job_id, int attempt, int64_t lease_ms) = 0;
  // RUNNING -> SUCCEEDED (fenced like RenewLease).
  virtual absl::StatusOr<Job> CompleteJob(int64_t job_id, int attempt) = 0;
  // RUNNING -> QUEUED when `retryable` and attempt < max_attempts, else FAILED (fenced).
  virtual absl::StatusOr<Job> FailJob(int64_t job_id, int attempt, const std::string& reason,
                                      bool retryable) = 0;
  // Every RUNNING job whose lease expired before now: re-queued while attempt < max_attempts,
  // else FAILED with the reason. Returns the changed jobs.
  virtual absl::StatusOr<std::vector<Job>> ExpireLeases() = 0;
  // Every UPLOADING job untouched (no photo declared or completed, no commit) since before
  // `idle_before_ms`: CANCELLED with `reason`, in the transaction that finds it (a job committed
  // meanwhile is left alone). Returns the changed jobs.
  virtual absl::StatusOr<std::vector<Job>> ExpireOpenJobs(int64_t idle_before_ms,
                                                          const std::string& reason) = 0;

  // ---- Artifacts ----
  // Records an artifact of the RUNNING (job_id, attempt) (fenced); replaces one of the same name.
  // Also appends an "artifact" event.
  virtual absl::StatusOr<Artifact> AddArtifact(const Artifact& artifact) = 0;
  virtual absl::StatusOr<std::vector<Artifact>> ListArtifacts(int64_t job_id) = 0;  // by name
  virtual absl::StatusOr<Artifact> GetArtifact(int64_t job_id, const std::string& name) = 0;
};

// ---- Rules shared by the implementations (job_store.cc), so that both say the same. ----
namespace job_rules {
absl::Status CheckUserName(const std::string& name);
absl::Status CheckCommit(const Job& job, const std::vector<Photo>& photos);
absl::Status CheckCancel(const Job& job);
absl::Status CheckRetry(const Job& job);
absl::Status CheckDelete(const Job& job);
absl::Status CheckUploading(const Job& job);  // photos may be declared
// RESOURCE_EXHAUSTED when a user with `active_jobs` QUEUED + RUNNING jobs may not queue another.
absl::Status CheckActiveJobs(const Job& job, int active_jobs, const UserLimits& limits);
// RESOURCE_EXHAUSTED when declaring a photo of `size_bytes` (replacing one of `replaced_bytes`, 0
// for a new name) breaks a limit; `photo_count` is the job's count before, `user_bytes` the
// owner's declared bytes before.
absl::Status CheckPhotoQuota(const Job& job, bool new_name, int photo_count, int64_t user_bytes,
                             int64_t replaced_bytes, int64_t size_bytes, const UserLimits& limits);
// Fencing: `attempt` must be the job's current lease and the job RUNNING (or CANCELLED, when
// `allow_cancelled`, for the heartbeat that tells the worker to stop).
absl::Status CheckFence(const Job& job, int attempt, bool allow_cancelled);
std::string StatePayload(std::optional<JobState> from, JobState to, int attempt,
                         const std::string& reason);
std::string ArtifactPayload(const Artifact& artifact);
// The "photo" event of a verdict (photo.verdict_json) or of a deletion.
std::string PhotoPayload(const Photo& photo, bool deleted);
std::string LeaseExpiredReason(const Job& job);
}  // namespace job_rules

}  // namespace svbrdf::server
