// The service's business logic on domain types, shared by the gRPC layer (server/api) and a
// later HTTP/JSON layer: authentication, ownership (another user's job is NOT_FOUND), quotas
// (RESOURCE_EXHAUSTED naming the limit), photo uploads into the blob store, event waiting for
// WatchJob, and the worker side (leases with long poll, heartbeats, artifacts). No gRPC here.
//
// Thread-safe. The stores must outlive the core. Errors follow job_store.h / blob_store.h, plus
// UNAUTHENTICATED (no or bad token) and PERMISSION_DENIED (an admin or worker call without the
// role).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/blobs/blob_store.h"
#include "server/jobs/job_store.h"

namespace svbrdf::server {

struct ServiceLimits {
  int min_photos_per_job = 1;
  int max_photos_per_job = 500;
  int64_t max_photo_bytes = 200ll << 20;  // 200 MiB: a camera RAW fits
  int64_t max_user_bytes = 50ll << 30;    // 50 GiB of photos per user
  int max_active_jobs_per_user = 20;      // QUEUED + RUNNING
  int64_t min_chunk_bytes = 64 << 10;     // 64 KiB (except the chunk that ends a photo)
  int64_t max_chunk_bytes = 1 << 20;      // 1 MiB
  int64_t lease_ms = 30'000;              // a worker's lease without heartbeat
  int retry_cap = 3;                      // leases per (re)queueing before FAILED
  int64_t max_lease_wait_ms = 60'000;     // AcquireLease long-poll cap
  // A partial photo upload untouched this long is removed (the photo must be sent again).
  int64_t stale_upload_ms = 24ll * 3600 * 1000;  // 1 day
  int64_t gc_period_ms = 3600 * 1000;            // how often blobs and uploads are collected
  // An UPLOADING job that nothing touched (no photo, no commit) this long is CANCELLED, with a
  // state event that says why (a capture abandoned half way); 0 = never.
  int64_t open_job_expiry_ms = 7ll * 24 * 3600 * 1000;  // 7 days
  // Checks the values; names the bad field.
  absl::Status Validate() const;
};

// The pipeline options of a job, as the API accepts them (stored as JSON in the job).
struct JobOptions {
  std::string preset;          // "", "default", "fast", "quality"
  int basis_count = 0;         // 0 = automatic, else 1..8
  int max_iterations = 0;      // 0 = preset, else 1..100
  double test_fraction = 0;    // 0 = preset, else (0, 0.5) as the pipeline takes it
  std::string overrides_json;  // "" or a JSON object (<= 64 KiB)
  std::string flash_json;      // "" or flash.json's contents (<= 64 KiB)
  absl::Status Validate() const;
  std::string ToJson() const;
  static JobOptions FromJson(const std::string& json);  // lenient: unknown/bad fields ignored
};

// A photo upload in progress: the gRPC layer feeds chunks, then calls FinishPhotoUpload.
struct PhotoUpload {
  Photo photo;  // as declared; complete when deduplicated
  // The owner's own verified bytes with this hash and size are stored already (or this very
  // photo is complete): send nothing more. Never set on the strength of another user's photo.
  bool deduplicated = false;
  std::unique_ptr<BlobWriter> writer;  // null when deduplicated
};

// What the check of a photo on arrival found (the pipeline's ingest checks in svbrdf-server).
struct PhotoVerdict {
  bool accepted = true;
  std::string reason;  // why not, for the photographer
  std::vector<std::string> warnings;
  int width = 0, height = 0;                              // upright, when it decoded
  std::string ToJson() const;                             // as Photo::verdict_json holds it
  static PhotoVerdict FromJson(const std::string& json);  // lenient: "" is accepted, no details
};

// Checks one photo: `path` is a file with its bytes, named as the photo is (its extension picks
// the reader). Runs on the uploading call's thread once the photo is complete.
using PhotoChecker = std::function<PhotoVerdict(const std::string& path)>;

// A folder of its own under TMPDIR holding the photo's bytes under its name (the name's
// extension picks an image reader): a link to the blob's file, or, from a store without files, a
// copy. Returns the file's path ("" on failure); the caller removes its parent folder.
std::string StagePhotoFile(BlobStore& blobs, const Photo& photo);

struct ArtifactUpload {
  Artifact artifact;
  std::unique_ptr<BlobWriter> writer;  // always open: an artifact's bytes are always sent
};

// What one garbage collection removed.
struct GarbageStats {
  int blobs_removed = 0;    // blobs no photo or artifact refers to (a crash between steps)
  int uploads_removed = 0;  // partial uploads of deleted, committed or stale jobs
};

// Time workers spent in one pipeline stage, over the stages finished since the server started
// (a stage ends when the next one's progress arrives or the attempt ends).
struct StageTime {
  double seconds = 0;
  int64_t runs = 0;
};

struct ServiceStats {
  QueueStats queue;
  int workers = 0;                          // distinct worker ids seen in the last minute
  std::map<std::string, StageTime> stages;  // by stage name ("sfm", "svbrdf", ...)
};

class ServiceCore {
 public:
  ServiceCore(JobStore* jobs, BlobStore* blobs, ServiceLimits limits,
              JobStore::Clock clock = &JobStore::SystemClockMs);
  ~ServiceCore();

  const ServiceLimits& limits() const { return limits_; }

  // Starts the maintenance thread (expires leases every `period_ms`, collects garbage every
  // limits().gc_period_ms, the first time at once). Stop() ends it and wakes
  // every waiter (event subscriptions, AcquireLease) so that streams can end.
  void Start(int64_t period_ms = 1000);
  void Stop();
  bool stopping() const;

  // Photos are checked on arrival by `checker` (none: not checked). Set before serving.
  void SetPhotoChecker(PhotoChecker checker) { checker_ = std::move(checker); }
  // Called with the job's id after a photo's verdict is recorded or a photo is deleted, and after
  // a job is committed, cancelled, deleted or expires, on that call's thread (so it must be
  // quick: the coverage monitor marks the job, and stops its run when the job closed). Set
  // before serving.
  void SetJobChangedListener(std::function<void(int64_t job_id)> listener) {
    job_changed_ = std::move(listener);
  }

  // ---- Users and tokens ----
  // `authorization` is the metadata value "Bearer <token>".
  absl::StatusOr<User> Authenticate(const std::string& authorization);
  // Creates a token for `user_name` and returns the secret (only its hash is stored).
  absl::StatusOr<std::pair<std::string, TokenInfo>> CreateToken(const User& caller,
                                                                const std::string& user_name,
                                                                const std::string& label);
  // As CreateToken without the admin check, for the server's own start-up (admin, local workers).
  absl::StatusOr<std::string> IssueToken(int64_t user_id, const std::string& label);
  absl::StatusOr<User> CreateUser(const User& caller, const std::string& name, Role role);
  absl::StatusOr<std::vector<User>> ListUsers(const User& caller);
  absl::Status RevokeToken(const User& caller, int64_t token_id);
  // PERMISSION_DENIED for a worker token: a worker may only call the worker side. Every client
  // call below checks it; the API layer checks it for calls that need no job.
  absl::Status CheckClient(const User& caller) const;

  // ---- Jobs (caller must own the job, or be admin) ----
  // `request_id` ("" = none; at most 64 printable ASCII characters): a retry of a create with the
  // same id returns the job it made.
  absl::StatusOr<Job> CreateJob(const User& caller, const std::string& name,
                                const JobOptions& options, int priority,
                                const std::string& request_id = "");
  absl::StatusOr<Job> GetJob(const User& caller, int64_t job_id);
  absl::StatusOr<std::vector<Photo>> ListPhotos(const User& caller, int64_t job_id);
  absl::StatusOr<JobPage> ListJobs(const User& caller, JobQuery query, bool all_users);
  absl::StatusOr<Job> CommitJob(const User& caller, int64_t job_id);
  absl::StatusOr<Job> CancelJob(const User& caller, int64_t job_id);
  absl::StatusOr<Job> RetryJob(const User& caller, int64_t job_id);
  absl::Status DeleteJob(const User& caller, int64_t job_id);
  absl::StatusOr<ServiceStats> Stats();
  // Jobs that want a worker now (QUEUED + RUNNING), what autoscaling scales the workers on
  // (server/api/keda_scaler.h). For workers and admins only.
  absl::StatusOr<int64_t> JobsWantingAWorker(const User& caller);
  // Removes blobs that nothing refers to and partial uploads that can never finish: those of
  // jobs that are gone or past UPLOADING, of superseded worker attempts, and those untouched for
  // limits().stale_upload_ms. Runs at Start() and every limits().gc_period_ms; safe alongside
  // uploads (blobs are checked and removed under the same lock that registers them).
  absl::StatusOr<GarbageStats> CollectGarbage();
  // The user's name for display (e.g. a job's owner); "" when unknown.
  std::string UserName(int64_t user_id);

  // ---- Photo uploads ----
  absl::StatusOr<PhotoUpload> BeginPhotoUpload(const User& caller, int64_t job_id,
                                               const std::string& name, int64_t size_bytes,
                                               const std::string& sha256, int64_t write_offset);
  // Checks one chunk's size against the limits (the last chunk of a photo may be shorter).
  absl::Status CheckChunk(const PhotoUpload& upload, size_t chunk_bytes) const;
  // After the last byte: verifies and stores the bytes, marks the photo complete.
  absl::StatusOr<Photo> FinishPhotoUpload(PhotoUpload& upload);
  // Removes a photo of an UPLOADING job, complete or partly uploaded (a retake); its bytes stop
  // counting against the owner's quota and are removed when nothing else refers to them.
  absl::Status DeletePhoto(const User& caller, int64_t job_id, const std::string& name);
  // The photo with committed_bytes from the blob store for an unfinished upload.
  absl::StatusOr<Photo> QueryUpload(const User& caller, int64_t job_id, const std::string& name);

  // ---- Events ----
  absl::StatusOr<std::vector<Event>> ListEvents(const User& caller, int64_t job_id,
                                                int64_t after_seq, int limit);
  // True when the job is terminal and has no event after `after_seq`: a stream of its events
  // that has sent up to after_seq is complete (WatchJob until_terminal, SSE).
  absl::StatusOr<bool> EventsFinished(const User& caller, int64_t job_id, int64_t after_seq);
  // Calls `wake` once, on the core's notifier thread, when job `job_id` may have an event after
  // `after_seq` (at once when it has one already, or when the job is gone), or when the core
  // stops. Only that job's writes wake it. `wake` must be quick (it may start reading events)
  // and must not call back into Unsubscribe. Does not check ownership (call ListEvents first).
  // Returns the id for Unsubscribe.
  uint64_t SubscribeEvents(int64_t job_id, int64_t after_seq, std::function<void()> wake);
  // Drops a subscription whose wake has not run (a no-op afterwards).
  void Unsubscribe(uint64_t subscription);
  // Records an event the server itself produces (the capture coverage) and wakes the job's
  // subscribers.
  absl::Status AddJobEvent(int64_t job_id, std::string_view kind, const std::string& payload_json);

  // ---- Artifacts ----
  absl::StatusOr<std::vector<Artifact>> ListArtifacts(const User& caller, int64_t job_id);
  absl::StatusOr<Artifact> GetArtifact(const User& caller, int64_t job_id, const std::string& name);
  absl::StatusOr<std::string> ReadBlob(const std::string& sha256, int64_t offset,
                                       int64_t max_bytes);

  // ---- Worker side (caller has the worker or admin role) ----
  // Waits up to `wait_ms` for a queued job; nullopt when none came.
  absl::StatusOr<std::optional<Job>> AcquireLease(const User& caller, const std::string& worker_id,
                                                  int64_t wait_ms);
  absl::StatusOr<std::vector<Photo>> LeasedPhotos(const User& caller, int64_t job_id, int attempt);
  // Renews the lease; records progress (when it changed) and log lines as events. Returns the job
  // (state CANCELLED = stop).
  absl::StatusOr<Job> Heartbeat(const User& caller, int64_t job_id, int attempt,
                                const std::string& progress_json,
                                const std::vector<std::string>& log_lines);
  absl::StatusOr<ArtifactUpload> BeginArtifactUpload(const User& caller, const Artifact& artifact);
  absl::StatusOr<Artifact> FinishArtifactUpload(ArtifactUpload& upload);
  absl::Status CompleteJob(const User& caller, int64_t job_id, int attempt);
  absl::Status FailJob(const User& caller, int64_t job_id, int attempt, const std::string& reason,
                       bool retryable);

 private:
  absl::StatusOr<Job> OwnedJob(const User& caller, int64_t job_id);
  // Runs checker_ on a complete photo and records the verdict (and its event); the photo as
  // stored. Without a checker, the photo as it is.
  absl::StatusOr<Photo> CheckOnArrival(const Photo& photo);
  absl::Status CheckWorker(const User& caller) const;
  // Removes the blob when no photo or artifact refers to it any more; true when removed.
  bool RemoveIfUnreferenced(const std::string& sha256);
  // True when a partial upload can never be finished (see CollectGarbage).
  bool UploadIsDead(const UploadInfo& upload, int64_t now_ms);
  absl::Status CheckAdmin(const User& caller) const;
  // After a write to job `job_id`: wakes its event subscribers and every lease waiter.
  void NotifyJob(int64_t job_id);
  void MaintenanceLoop(int64_t period_ms);
  // CANCELs the UPLOADING jobs untouched for limits_.open_job_expiry_ms.
  void ExpireOpenJobs();
  void NotifierLoop();
  // Ends the running stage of job `job_id` (its time goes to stage_times_) and starts `stage`
  // ("" = none: the attempt ended).
  void TrackStage(int64_t job_id, const std::string& stage);

  JobStore* jobs_;
  BlobStore* blobs_;
  ServiceLimits limits_;
  JobStore::Clock clock_;
  PhotoChecker checker_;
  std::function<void(int64_t)> job_changed_;

  // Held while a blob becomes visible and is registered, and while one is checked and removed.
  std::mutex blob_mutex_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  uint64_t generation_ = 0;  // bumped by every write that may interest a lease waiter
  bool stopping_ = false;
  // Event subscriptions by job, and the wakes due, which notifier_ runs outside mutex_.
  uint64_t next_subscription_ = 1;
  std::map<int64_t, std::map<uint64_t, std::function<void()>>> subscribers_;
  std::map<uint64_t, int64_t> subscription_jobs_;
  std::vector<std::function<void()>> due_wakes_;
  std::condition_variable wakes_due_;
  bool notifier_exit_ = false;
  std::thread notifier_;
  std::map<std::string, int64_t> workers_seen_ms_;
  struct RunningStage {
    std::string stage;
    int64_t since_ms = 0;
  };
  std::map<int64_t, RunningStage> running_stages_;  // by job
  std::map<std::string, StageTime> stage_times_;
  std::thread maintenance_;
};

}  // namespace svbrdf::server
