// One suite for every JobStore implementation (typed tests), plus SQLite-only durability tests.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "server/jobs/memory_job_store.h"
#include "server/jobs/sqlite_job_store.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

// Limits that the tests below never reach, unless a test says otherwise.
const UserLimits kLimits{1000, int64_t{1} << 40, 1000};

// A manual clock shared by the store under test and the test.
struct FakeClock {
  std::shared_ptr<std::atomic<int64_t>> now = std::make_shared<std::atomic<int64_t>>(1'000'000);
  JobStore::Clock AsFunction() const {
    auto n = now;
    return [n] { return n->load(); };
  }
  void Advance(int64_t ms) { *now += ms; }
};

std::string TempDbPath() {
  static std::atomic<int> counter{0};
  const fs::path dir =
      fs::path(testing::TempDir()) /
      ("job_store_test_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return (dir / "jobs.db").string();
}

struct MemoryFactory {
  static std::unique_ptr<JobStore> Make(const FakeClock& clock) {
    return std::make_unique<MemoryJobStore>(clock.AsFunction());
  }
};

struct SqliteFactory {
  static std::unique_ptr<JobStore> Make(const FakeClock& clock) {
    auto store = SqliteJobStore::Open(TempDbPath(), clock.AsFunction());
    EXPECT_TRUE(store.ok()) << store.status();
    return std::move(store).value();
  }
};

template <typename Factory>
class JobStoreTest : public testing::Test {
 protected:
  void SetUp() override {
    store_ = Factory::Make(clock_);
    alice_ = store_->CreateUser("alice", Role::kUser).value();
    bob_ = store_->CreateUser("bob", Role::kUser).value();
  }

  // A job of `owner` with one complete photo (distinct hash per job unless given).
  Job UploadedJob(const User& owner, int priority = 0, int retry_cap = 3,
                  const std::string& sha = "") {
    NewJob spec;
    spec.owner_id = owner.id;
    spec.name = "job";
    spec.priority = priority;
    spec.retry_cap = retry_cap;
    Job job = store_->CreateJob(spec).value();
    const std::string hash = sha.empty() ? std::string(63, 'a') + char('0' + job.id % 10) : sha;
    EXPECT_TRUE(store_->DeclarePhoto(job.id, "IMG_0001.jpg", 100, hash, kLimits).ok());
    EXPECT_TRUE(store_->CompletePhoto(job.id, "IMG_0001.jpg").ok());
    return store_->GetJob(job.id).value();
  }
  Job QueuedJob(const User& owner, int priority = 0, int retry_cap = 3) {
    Job job = UploadedJob(owner, priority, retry_cap);
    clock_.Advance(1);
    return store_->CommitJob(job.id, kLimits).value();
  }
  Job Lease(const std::string& worker = "w1", int64_t lease_ms = 10'000) {
    auto lease = store_->AcquireLease(worker, lease_ms);
    EXPECT_TRUE(lease.ok()) << lease.status();
    EXPECT_TRUE(lease->has_value());
    return **lease;
  }

  FakeClock clock_;
  std::unique_ptr<JobStore> store_;
  User alice_, bob_;
};

using Factories = testing::Types<MemoryFactory, SqliteFactory>;
TYPED_TEST_SUITE(JobStoreTest, Factories);

TYPED_TEST(JobStoreTest, UsersAndTokens) {
  auto& store = *this->store_;
  EXPECT_EQ(store.CreateUser("alice", Role::kAdmin).status().code(),
            absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store.CreateUser("no spaces", Role::kUser).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store.FindUser("bob").value().id, this->bob_.id);
  EXPECT_EQ(store.FindUser("carol").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.ListUsers().value().size(), 2u);

  const TokenInfo token = store.AddToken(this->alice_.id, std::string(64, 'f'), "laptop").value();
  EXPECT_EQ(store.Authenticate(std::string(64, 'f')).value().name, "alice");
  EXPECT_EQ(store.Authenticate(std::string(64, 'e')).status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(store.AddToken(this->bob_.id, std::string(64, 'f'), "").status().code(),
            absl::StatusCode::kAlreadyExists);
  ASSERT_TRUE(store.RevokeToken(token.id).ok());
  EXPECT_EQ(store.Authenticate(std::string(64, 'f')).status().code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(store.RevokeToken(999).code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, CreateCommitAndPhotoRules) {
  auto& store = *this->store_;
  Job job =
      store.CreateJob(NewJob{this->alice_.id, "cup", R"({"preset":"fast"})", 5, 3, ""}).value();
  EXPECT_EQ(job.state, JobState::kUploading);
  EXPECT_EQ(job.name, "cup");
  EXPECT_EQ(job.options_json, R"({"preset":"fast"})");
  EXPECT_EQ(job.priority, 5);
  EXPECT_EQ(job.attempt, 0);
  EXPECT_EQ(job.last_event_seq, 1);
  EXPECT_EQ(store.GetJob(job.id + 100).status().code(), absl::StatusCode::kNotFound);

  // No photos yet.
  EXPECT_EQ(store.CommitJob(job.id, kLimits).status().code(),
            absl::StatusCode::kFailedPrecondition);
  const std::string sha_a(64, 'a'), sha_b(64, 'b');
  Photo photo = store.DeclarePhoto(job.id, "a.jpg", 10, sha_a, kLimits).value();
  EXPECT_FALSE(photo.complete());
  // Incomplete photo blocks the commit, with a message naming it.
  absl::Status commit = store.CommitJob(job.id, kLimits).status();
  EXPECT_EQ(commit.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(commit.message().find("a.jpg"), std::string::npos) << commit;
  // Same declaration again = resume; another one replaces the incomplete photo.
  EXPECT_EQ(store.DeclarePhoto(job.id, "a.jpg", 10, sha_a, kLimits).value().sha256, sha_a);
  EXPECT_EQ(store.DeclarePhoto(job.id, "a.jpg", 12, sha_b, kLimits).value().size_bytes, 12);
  EXPECT_TRUE(store.CompletePhoto(job.id, "a.jpg").value().complete());
  // A complete photo cannot be replaced by other contents.
  EXPECT_EQ(store.DeclarePhoto(job.id, "a.jpg", 10, sha_a, kLimits).status().code(),
            absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(store.CompletePhoto(job.id, "missing.jpg").status().code(),
            absl::StatusCode::kNotFound);
  ASSERT_TRUE(store.DeclarePhoto(job.id, "b.jpg", 20, sha_b, kLimits).ok());
  ASSERT_TRUE(store.CompletePhoto(job.id, "b.jpg").ok());

  job = store.GetJob(job.id).value();
  EXPECT_EQ(job.photo_count, 2);
  EXPECT_EQ(job.photos_complete, 2);
  EXPECT_EQ(job.photo_bytes, 32);
  const std::vector<Photo> photos = store.ListPhotos(job.id).value();
  ASSERT_EQ(photos.size(), 2u);
  EXPECT_EQ(photos[0].name, "a.jpg");
  EXPECT_EQ(photos[1].name, "b.jpg");

  job = store.CommitJob(job.id, kLimits).value();
  EXPECT_EQ(job.state, JobState::kQueued);
  EXPECT_GT(job.queued_ms, 0);
  // Wrong states are refused.
  EXPECT_EQ(store.CommitJob(job.id, kLimits).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.DeclarePhoto(job.id, "c.jpg", 1, sha_a, kLimits).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.RetryJob(job.id, kLimits).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.DeleteJob(job.id).status().code(), absl::StatusCode::kFailedPrecondition);
}

TYPED_TEST(JobStoreTest, VerdictsAndDeletedPhotosAreEvents) {
  auto& store = *this->store_;
  Job job = this->UploadedJob(this->alice_);
  const Photo photo = store.GetPhoto(job.id, "IMG_0001.jpg").value();
  EXPECT_EQ(photo.verdict_json, "");
  const std::string verdict = R"({"accepted":false,"reason":"black"})";
  // Only for the contents that were checked: a retake by now has other bytes.
  EXPECT_EQ(
      store.SetPhotoVerdict(job.id, "IMG_0001.jpg", std::string(64, 'f'), verdict).status().code(),
      absl::StatusCode::kNotFound);
  EXPECT_EQ(
      store.SetPhotoVerdict(job.id, "IMG_0001.jpg", photo.sha256, verdict).value().verdict_json,
      verdict);
  EXPECT_EQ(store.GetPhoto(job.id, "IMG_0001.jpg").value().verdict_json, verdict);
  std::vector<Event> events = store.ListEvents(job.id, 0, 100).value();
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().kind, kEventPhoto);
  EXPECT_NE(events.back().payload_json.find("black"), std::string::npos);

  // Deleted: gone, its bytes no longer the owner's, the name free for a retake.
  EXPECT_EQ(store.DeletePhoto(job.id, "IMG_0001.jpg").value().sha256, photo.sha256);
  EXPECT_EQ(store.GetPhoto(job.id, "IMG_0001.jpg").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.DeletePhoto(job.id, "IMG_0001.jpg").status().code(), absl::StatusCode::kNotFound);
  events = store.ListEvents(job.id, 0, 100).value();
  EXPECT_EQ(events.back().kind, kEventPhoto);
  EXPECT_NE(events.back().payload_json.find("deleted"), std::string::npos);
  EXPECT_EQ(store.GetUserUsage(this->alice_.id).value().photo_bytes, 0);
  EXPECT_TRUE(store.DeclarePhoto(job.id, "IMG_0001.jpg", 7, std::string(64, 'e'), kLimits).ok());
  // Only while the job is UPLOADING.
  ASSERT_TRUE(store.CompletePhoto(job.id, "IMG_0001.jpg").ok());
  ASSERT_TRUE(store.CommitJob(job.id, kLimits).ok());
  EXPECT_EQ(store.DeletePhoto(job.id, "IMG_0001.jpg").status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TYPED_TEST(JobStoreTest, ARequestIdMakesTheCreateIdempotentPerOwner) {
  auto& store = *this->store_;
  NewJob spec{this->alice_.id, "cup", "{}", 0, 3, "5f0c-retry"};
  const Job first = store.CreateJob(spec).value();
  EXPECT_EQ(store.CreateJob(spec).value().id, first.id);  // the retry after a lost reply
  spec.owner_id = this->bob_.id;                          // another owner's id space
  EXPECT_NE(store.CreateJob(spec).value().id, first.id);
  spec.owner_id = this->alice_.id;
  spec.request_id = "";
  const Job plain = store.CreateJob(spec).value();
  EXPECT_NE(store.CreateJob(spec).value().id, plain.id);
  // Gone with its job: the same id then makes a new one.
  ASSERT_TRUE(store.DeleteJob(first.id).ok());
  spec.request_id = "5f0c-retry";
  EXPECT_NE(store.CreateJob(spec).value().id, first.id);
}

TYPED_TEST(JobStoreTest, OpenJobsLeftAloneExpire) {
  auto& store = *this->store_;
  const Job idle = store.CreateJob(NewJob{this->alice_.id, "idle", "{}", 0, 3, ""}).value();
  const Job queued = this->QueuedJob(this->alice_);
  this->clock_.Advance(10'000);
  const Job busy = this->UploadedJob(this->bob_);  // touched just now
  const std::vector<Job> expired =
      store.ExpireOpenJobs(this->clock_.AsFunction()() - 5'000, "expired: test").value();
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0].id, idle.id);
  EXPECT_EQ(store.GetJob(idle.id).value().state, JobState::kCancelled);
  EXPECT_EQ(store.GetJob(queued.id).value().state, JobState::kQueued);
  EXPECT_EQ(store.GetJob(busy.id).value().state, JobState::kUploading);
  const std::vector<Event> events = store.ListEvents(idle.id, 0, 100).value();
  EXPECT_NE(events.back().payload_json.find("expired: test"), std::string::npos);
}

TYPED_TEST(JobStoreTest, TerminalStatesRefuseTransitions) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_);
  Job leased = this->Lease();
  ASSERT_EQ(leased.id, queued.id);
  EXPECT_EQ(store.CancelJob(leased.id, "x").value().state, JobState::kCancelled);
  EXPECT_EQ(store.CancelJob(leased.id, "x").status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.CommitJob(leased.id, kLimits).status().code(),
            absl::StatusCode::kFailedPrecondition);

  // Retry: back to QUEUED with a fresh budget; then it can succeed; SUCCEEDED refuses everything.
  Job retried = store.RetryJob(leased.id, kLimits).value();
  EXPECT_EQ(retried.state, JobState::kQueued);
  EXPECT_EQ(retried.max_attempts, 1 + 3);
  EXPECT_TRUE(retried.failure_reason.empty());
  leased = this->Lease();
  EXPECT_EQ(leased.attempt, 2);
  EXPECT_EQ(store.CompleteJob(leased.id, 2).value().state, JobState::kSucceeded);
  EXPECT_EQ(store.CancelJob(leased.id, "x").status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.RetryJob(leased.id, kLimits).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.CompleteJob(leased.id, 2).status().code(), absl::StatusCode::kAborted);
  EXPECT_TRUE(store.DeleteJob(leased.id).ok());
  EXPECT_EQ(store.GetJob(leased.id).status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, FairBetweenUsersThenPriorityThenAge) {
  auto& store = *this->store_;
  std::vector<int64_t> alice_jobs;
  for (int i = 0; i < 10; ++i) alice_jobs.push_back(this->QueuedJob(this->alice_).id);
  const int64_t bob_job = this->QueuedJob(this->bob_).id;

  // Alice's oldest first, then Bob (who has nothing running), not Alice's other nine.
  EXPECT_EQ(this->Lease("w1").id, alice_jobs[0]);
  EXPECT_EQ(this->Lease("w2").id, bob_job);
  EXPECT_EQ(this->Lease("w3").id, alice_jobs[1]);

  // One worker finishing jobs one at a time alternates between users.
  const int64_t bob_job2 = this->QueuedJob(this->bob_).id;
  const int64_t bob_job3 = this->QueuedJob(this->bob_).id;
  for (int64_t id : {alice_jobs[0], bob_job, alice_jobs[1]}) {
    const int attempt = store.GetJob(id).value().attempt;
    ASSERT_TRUE(store.CompleteJob(id, attempt).ok());
  }
  // Last leases: alice (3rd grant) after bob (2nd grant) -> bob first.
  Job next = this->Lease();
  EXPECT_EQ(next.id, bob_job2);
  ASSERT_TRUE(store.CompleteJob(next.id, next.attempt).ok());
  next = this->Lease();
  EXPECT_EQ(next.id, alice_jobs[2]);
  ASSERT_TRUE(store.CompleteJob(next.id, next.attempt).ok());
  next = this->Lease();
  EXPECT_EQ(next.id, bob_job3);
  ASSERT_TRUE(store.CompleteJob(next.id, next.attempt).ok());

  // Within one user: the higher priority first, then the older.
  const int64_t low = this->QueuedJob(this->bob_, /*priority=*/0).id;
  const int64_t high = this->QueuedJob(this->bob_, /*priority=*/10).id;
  const int64_t high2 = this->QueuedJob(this->bob_, /*priority=*/10).id;
  // Drain Alice's remaining jobs (each time she has fewer running than... she is fair game).
  std::vector<int64_t> bob_order;
  while (true) {
    auto lease = store.AcquireLease("w", 1000).value();
    if (!lease) break;
    if (lease->owner_id == this->bob_.id) bob_order.push_back(lease->id);
    ASSERT_TRUE(store.CompleteJob(lease->id, lease->attempt).ok());
  }
  EXPECT_EQ(bob_order, (std::vector<int64_t>{high, high2, low}));
}

TYPED_TEST(JobStoreTest, ExpiredLeaseRequeuesUpToTheRetryCapThenFails) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_, 0, /*retry_cap=*/2);
  Job leased = this->Lease("worker-a", 5000);
  EXPECT_EQ(leased.state, JobState::kRunning);
  EXPECT_EQ(leased.attempt, 1);
  EXPECT_EQ(leased.worker_id, "worker-a");
  EXPECT_EQ(leased.lease_expiry_ms, this->clock_.now->load() + 5000);

  // A heartbeat extends the lease; nothing expires before its time.
  this->clock_.Advance(4000);
  EXPECT_EQ(store.RenewLease(queued.id, 1, 5000).value().lease_expiry_ms,
            this->clock_.now->load() + 5000);
  this->clock_.Advance(4000);
  EXPECT_TRUE(store.ExpireLeases().value().empty());
  this->clock_.Advance(2000);
  std::vector<Job> expired = store.ExpireLeases().value();
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0].state, JobState::kQueued);
  EXPECT_EQ(expired[0].attempt, 1);

  leased = this->Lease("worker-b", 5000);
  EXPECT_EQ(leased.attempt, 2);
  this->clock_.Advance(6000);
  expired = store.ExpireLeases().value();
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0].state, JobState::kFailed);
  EXPECT_NE(expired[0].failure_reason.find("worker-b"), std::string::npos)
      << expired[0].failure_reason;
  EXPECT_NE(expired[0].failure_reason.find("retry cap"), std::string::npos)
      << expired[0].failure_reason;
  EXPECT_FALSE(store.AcquireLease("w", 1000).value().has_value());

  // The state events tell the whole story.
  std::vector<std::string> states;
  const std::vector<Event> events = store.ListEvents(queued.id, 0, 100).value();
  for (const Event& e : events) {
    if (e.kind == kEventState)
      states.push_back(nlohmann::json::parse(e.payload_json)["to"].get<std::string>());
  }
  EXPECT_EQ(states, (std::vector<std::string>{"UPLOADING", "QUEUED", "RUNNING", "QUEUED", "RUNNING",
                                              "FAILED"}));
}

TYPED_TEST(JobStoreTest, StaleAttemptIsFenced) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_);
  this->Lease("old", 1000);
  this->clock_.Advance(2000);
  ASSERT_EQ(store.ExpireLeases().value().size(), 1u);
  // Re-queued: the old attempt may not heartbeat, upload, complete or fail.
  EXPECT_EQ(store.RenewLease(queued.id, 1, 1000).status().code(), absl::StatusCode::kAborted);
  const Job leased = this->Lease("new", 1000);
  ASSERT_EQ(leased.attempt, 2);
  Artifact artifact{queued.id, 1, "model.glb", "model/gltf-binary", 10, std::string(64, 'c')};
  EXPECT_EQ(store.RenewLease(queued.id, 1, 1000).status().code(), absl::StatusCode::kAborted);
  EXPECT_EQ(store.AddArtifact(artifact).status().code(), absl::StatusCode::kAborted);
  EXPECT_EQ(store.CompleteJob(queued.id, 1).status().code(), absl::StatusCode::kAborted);
  EXPECT_EQ(store.FailJob(queued.id, 1, "x", false).status().code(), absl::StatusCode::kAborted);
  // The current attempt may.
  artifact.attempt = 2;
  ASSERT_TRUE(store.AddArtifact(artifact).ok());
  EXPECT_EQ(store.ListArtifacts(queued.id).value().size(), 1u);
  EXPECT_EQ(store.GetArtifact(queued.id, "model.glb").value().size_bytes, 10);
  EXPECT_EQ(store.GetArtifact(queued.id, "x.glb").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.CompleteJob(queued.id, 2).value().state, JobState::kSucceeded);
}

TYPED_TEST(JobStoreTest, CancelReachesTheWorkerThroughTheHeartbeat) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_);
  const Job leased = this->Lease();
  EXPECT_EQ(store.CancelJob(queued.id, "cancelled by alice").value().failure_reason,
            "cancelled by alice");
  EXPECT_EQ(store.RenewLease(queued.id, leased.attempt, 1000).value().state, JobState::kCancelled);
  EXPECT_EQ(store.CompleteJob(queued.id, leased.attempt).status().code(),
            absl::StatusCode::kAborted);
}

TYPED_TEST(JobStoreTest, FailJobRetryableRequeuesElseFails) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_, 0, /*retry_cap=*/2);
  Job leased = this->Lease();
  EXPECT_EQ(store.FailJob(queued.id, 1, "out of memory", true).value().state, JobState::kQueued);
  leased = this->Lease();
  Job failed = store.FailJob(queued.id, 2, "sfm: 3 of 40 photos registered", false).value();
  EXPECT_EQ(failed.state, JobState::kFailed);
  EXPECT_EQ(failed.failure_reason, "sfm: 3 of 40 photos registered");
  EXPECT_GT(failed.finished_ms, 0);
}

TYPED_TEST(JobStoreTest, NewAttemptDropsOldArtifacts) {
  auto& store = *this->store_;
  const Job queued = this->QueuedJob(this->alice_);
  this->Lease("w", 1000);
  ASSERT_TRUE(
      store.AddArtifact({queued.id, 1, "a.txt", "text/plain", 1, std::string(64, 'd')}).ok());
  this->clock_.Advance(2000);
  ASSERT_EQ(store.ExpireLeases().value().size(), 1u);
  this->Lease("w", 1000);
  EXPECT_TRUE(store.ListArtifacts(queued.id).value().empty());
}

TYPED_TEST(JobStoreTest, EventsHaveIncreasingSequenceNumbers) {
  auto& store = *this->store_;
  const Job job = this->UploadedJob(this->alice_);
  for (int i = 0; i < 5; ++i) {
    const Event e = store.AppendEvent(job.id, kEventLog, R"({"message":"line"})").value();
    EXPECT_EQ(e.seq, 2 + i);
    EXPECT_EQ(e.kind, "log");
  }
  const std::string progress = R"({"stage":"sfm","fraction":0.5,"message":"","metrics":{}})";
  ASSERT_TRUE(store.AppendEvent(job.id, kEventProgress, progress).ok());
  EXPECT_EQ(store.GetJob(job.id).value().progress_json, progress);
  EXPECT_EQ(store.GetJob(job.id).value().last_event_seq, 7);

  const std::vector<Event> all = store.ListEvents(job.id, 0, 100).value();
  ASSERT_EQ(all.size(), 7u);
  for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i].seq, static_cast<int64_t>(i + 1));
  const std::vector<Event> tail = store.ListEvents(job.id, 4, 2).value();
  ASSERT_EQ(tail.size(), 2u);
  EXPECT_EQ(tail[0].seq, 5);
  EXPECT_EQ(tail[1].seq, 6);
  EXPECT_EQ(store.AppendEvent(job.id + 50, kEventLog, "{}").status().code(),
            absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, ListJobsPagesAndFilters) {
  auto& store = *this->store_;
  std::vector<int64_t> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(this->QueuedJob(this->alice_).id);
  const int64_t uploading = this->UploadedJob(this->alice_).id;
  this->QueuedJob(this->bob_);

  JobQuery query;
  query.owner_id = this->alice_.id;
  query.limit = 4;
  JobPage page = store.ListJobs(query).value();
  ASSERT_EQ(page.jobs.size(), 4u);
  EXPECT_EQ(page.jobs[0].id, uploading);  // newest first
  ASSERT_NE(page.next_before_id, 0);
  query.before_id = page.next_before_id;
  JobPage page2 = store.ListJobs(query).value();
  ASSERT_EQ(page2.jobs.size(), 2u);
  EXPECT_EQ(page2.next_before_id, 0);
  EXPECT_EQ(page2.jobs.back().id, ids[0]);

  JobQuery by_state;
  by_state.owner_id = this->alice_.id;
  by_state.states = {JobState::kUploading};
  page = store.ListJobs(by_state).value();
  ASSERT_EQ(page.jobs.size(), 1u);
  EXPECT_EQ(page.jobs[0].id, uploading);

  JobQuery everyone;
  everyone.states = {JobState::kQueued};
  EXPECT_EQ(store.ListJobs(everyone).value().jobs.size(), 6u);
  everyone.limit = 0;
  EXPECT_EQ(store.ListJobs(everyone).status().code(), absl::StatusCode::kInvalidArgument);

  EXPECT_EQ(store.GetQueueStats().value().queued, 6);
  EXPECT_EQ(store.GetQueueStats().value().by_state.at(JobState::kQueued), 6);
  const UserUsage usage = store.GetUserUsage(this->alice_.id).value();
  EXPECT_EQ(usage.active_jobs, 5);
  EXPECT_EQ(usage.photo_bytes, 600);
}

TYPED_TEST(JobStoreTest, DeleteReportsBlobsNoLongerReferenced) {
  auto& store = *this->store_;
  const std::string shared(64, '7');
  const Job a = this->UploadedJob(this->alice_, 0, 3, shared);
  const Job b = this->UploadedJob(this->bob_, 0, 3, shared);
  EXPECT_TRUE(store.DeleteJob(a.id).value().empty());  // b still uses it
  EXPECT_EQ(store.DeleteJob(b.id).value(), std::vector<std::string>{shared});
  EXPECT_EQ(store.DeleteJob(b.id).status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, AppendEventsWritesABatchInOrder) {
  auto& store = *this->store_;
  const Job job = store.CreateJob(NewJob{this->alice_.id, "a", "{}", 0, 3, ""}).value();
  EXPECT_EQ(store.AppendEvents(job.id, {}).value(), job.last_event_seq);
  const int64_t last =
      store
          .AppendEvents(job.id, {{std::string(kEventLog), R"({"message":"one"})"},
                                 {std::string(kEventLog), R"({"message":"two"})"},
                                 {std::string(kEventProgress), R"({"stage":"sfm"})"}})
          .value();
  EXPECT_EQ(last, job.last_event_seq + 3);
  const std::vector<Event> events = store.ListEvents(job.id, job.last_event_seq, 10).value();
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[1].payload_json, R"({"message":"two"})");
  EXPECT_EQ(events[2].seq, last);
  EXPECT_EQ(store.GetJob(job.id).value().progress_json, R"({"stage":"sfm"})");
  EXPECT_EQ(store.AppendEvents(job.id + 100, {}).status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, JobIdsAreNeverHandedOutTwice) {
  auto& store = *this->store_;
  const Job first = store.CreateJob(NewJob{this->alice_.id, "a", "{}", 0, 3, ""}).value();
  const Job newest = store.CreateJob(NewJob{this->alice_.id, "b", "{}", 0, 3, ""}).value();
  ASSERT_TRUE(store.DeleteJob(newest.id).ok());
  const Job next = store.CreateJob(NewJob{this->bob_.id, "c", "{}", 0, 3, ""}).value();
  EXPECT_GT(next.id, newest.id);
  EXPECT_GT(newest.id, first.id);
  EXPECT_EQ(store.GetJob(newest.id).status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(JobStoreTest, DeduplicatesOnlyTheOwnersOwnCompleteBytes) {
  auto& store = *this->store_;
  const std::string sha(64, 'c');
  const Job alice_job = this->UploadedJob(this->alice_, 0, 3, sha);  // IMG_0001.jpg, 100 bytes

  // Bob declares Alice's hash and size: nothing is complete, the bytes must come.
  const Job bob_job = store.CreateJob(NewJob{this->bob_.id, "b", "{}", 0, 3, ""}).value();
  const Photo bobs = store.DeclarePhoto(bob_job.id, "x.jpg", 100, sha, kLimits).value();
  EXPECT_FALSE(bobs.complete());
  EXPECT_EQ(bobs.committed_bytes, 0);
  // Declaring it again does not complete it either.
  EXPECT_FALSE(store.DeclarePhoto(bob_job.id, "x.jpg", 100, sha, kLimits).value().complete());

  // Alice's second job takes her own stored bytes at once, but only with the same size.
  const Job alice2 = store.CreateJob(NewJob{this->alice_.id, "a2", "{}", 0, 3, ""}).value();
  EXPECT_TRUE(store.DeclarePhoto(alice2.id, "copy.jpg", 100, sha, kLimits).value().complete());
  EXPECT_FALSE(store.DeclarePhoto(alice2.id, "other.jpg", 99, sha, kLimits).value().complete());
  // An incomplete photo of Alice's does not count as her bytes.
  const std::string pending(64, 'd');
  ASSERT_FALSE(store.DeclarePhoto(alice2.id, "p1.jpg", 10, pending, kLimits).value().complete());
  EXPECT_FALSE(store.DeclarePhoto(alice2.id, "p2.jpg", 10, pending, kLimits).value().complete());
  (void)alice_job;
}

TYPED_TEST(JobStoreTest, QuotasAreCheckedInTheWrite) {
  auto& store = *this->store_;
  const UserLimits tight{2, 250, 1};
  const Job job = store.CreateJob(NewJob{this->alice_.id, "a", "{}", 0, 3, ""}).value();
  ASSERT_TRUE(store.DeclarePhoto(job.id, "1.jpg", 100, std::string(64, '1'), tight).ok());
  ASSERT_TRUE(store.DeclarePhoto(job.id, "2.jpg", 100, std::string(64, '2'), tight).ok());
  const absl::Status third =
      store.DeclarePhoto(job.id, "3.jpg", 10, std::string(64, '3'), tight).status();
  EXPECT_EQ(third.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(third.message().find("max_photos_per_job"), std::string::npos) << third;
  // Replacing an incomplete photo counts its new size instead of the old one.
  EXPECT_TRUE(store.DeclarePhoto(job.id, "2.jpg", 150, std::string(64, '4'), tight).ok());
  const absl::Status bytes =
      store.DeclarePhoto(job.id, "2.jpg", 151, std::string(64, '5'), tight).status();
  EXPECT_EQ(bytes.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(bytes.message().find("max_user_bytes"), std::string::npos) << bytes;

  ASSERT_TRUE(store.CompletePhoto(job.id, "1.jpg").ok());
  ASSERT_TRUE(store.CompletePhoto(job.id, "2.jpg").ok());
  ASSERT_TRUE(store.CommitJob(job.id, tight).ok());
  const Job second = this->UploadedJob(this->alice_);
  const absl::Status active = store.CommitJob(second.id, tight).status();
  EXPECT_EQ(active.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(active.message().find("max_active_jobs_per_user"), std::string::npos) << active;
  EXPECT_EQ(store.GetJob(second.id).value().state, JobState::kUploading);
  // Another user is not held back by Alice's jobs.
  const Job bobs = this->UploadedJob(this->bob_);
  EXPECT_TRUE(store.CommitJob(bobs.id, tight).ok());
  // RetryJob is held to the same limit.
  ASSERT_TRUE(store.CancelJob(second.id, "x").ok());
  EXPECT_EQ(store.RetryJob(second.id, tight).status().code(), absl::StatusCode::kResourceExhausted);
}

TYPED_TEST(JobStoreTest, BlobReferencedSeesPendingPhotosAndArtifacts) {
  auto& store = *this->store_;
  const std::string pending(64, 'e'), result(64, 'f');
  EXPECT_FALSE(store.BlobReferenced(pending).value());
  const Job job = store.CreateJob(NewJob{this->alice_.id, "a", "{}", 0, 3, ""}).value();
  ASSERT_TRUE(store.DeclarePhoto(job.id, "p.jpg", 10, pending, kLimits).ok());
  EXPECT_TRUE(store.BlobReferenced(pending).value());
  this->QueuedJob(this->bob_);
  const Job leased = this->Lease();
  ASSERT_TRUE(
      store.AddArtifact({leased.id, leased.attempt, "r.json", "application/json", 1, result}).ok());
  EXPECT_TRUE(store.BlobReferenced(result).value());
}

// ---- SQLite only ----

TEST(SqliteJobStoreTest, DatabaseIsOwnerOnly) {
  const std::string path = TempDbPath();
  auto store = SqliteJobStore::Open(path).value();
  ASSERT_TRUE(store->CreateUser("alice", Role::kUser).ok());
  for (const std::string& file : {path, path + "-wal"}) {
    struct stat st {};
    ASSERT_EQ(::stat(file.c_str(), &st), 0) << file;
    EXPECT_EQ(st.st_mode & 0777, 0600u) << file;
  }
}

TEST(SqliteJobStoreTest, IdsStayUniqueAcrossRestartsAfterDeletingTheNewest) {
  FakeClock clock;
  const std::string path = TempDbPath();
  int64_t deleted = 0;
  {
    auto store = SqliteJobStore::Open(path, clock.AsFunction()).value();
    const User alice = store->CreateUser("alice", Role::kUser).value();
    ASSERT_TRUE(store->CreateJob(NewJob{alice.id, "a", "{}", 0, 3, ""}).ok());
    deleted = store->CreateJob(NewJob{alice.id, "b", "{}", 0, 3, ""}).value().id;
    ASSERT_TRUE(store->DeleteJob(deleted).ok());
  }
  auto store = SqliteJobStore::Open(path, clock.AsFunction()).value();
  const User bob = store->CreateUser("bob", Role::kUser).value();
  EXPECT_GT(store->CreateJob(NewJob{bob.id, "c", "{}", 0, 3, ""}).value().id, deleted);
}

TEST(SqliteJobStoreTest, ReopenLosesNothing) {
  FakeClock clock;
  const std::string path = TempDbPath();
  int64_t job_id = 0;
  {
    auto store = SqliteJobStore::Open(path, clock.AsFunction()).value();
    EXPECT_EQ(store->schema_version(), 4);
    const User alice = store->CreateUser("alice", Role::kAdmin).value();
    ASSERT_TRUE(store->AddToken(alice.id, std::string(64, '1'), "t").ok());
    const Job job = store->CreateJob(NewJob{alice.id, "cup", "{}", 0, 3, ""}).value();
    job_id = job.id;
    ASSERT_TRUE(store->DeclarePhoto(job.id, "a.jpg", 5, std::string(64, '2'), kLimits).ok());
    ASSERT_TRUE(store->CompletePhoto(job.id, "a.jpg").ok());
    ASSERT_TRUE(store->CommitJob(job.id, kLimits).ok());
    ASSERT_TRUE(store->AcquireLease("w1", 60'000).value().has_value());
    ASSERT_TRUE(store->AppendEvent(job.id, kEventLog, R"({"message":"hi"})").ok());
    ASSERT_TRUE(
        store->AddArtifact({job.id, 1, "report.json", "application/json", 3, std::string(64, '3')})
            .ok());
  }
  auto store = SqliteJobStore::Open(path, clock.AsFunction()).value();
  EXPECT_EQ(store->schema_version(), 4);
  EXPECT_EQ(store->Authenticate(std::string(64, '1')).value().role, Role::kAdmin);
  const Job job = store->GetJob(job_id).value();
  EXPECT_EQ(job.state, JobState::kRunning);
  EXPECT_EQ(job.attempt, 1);
  EXPECT_EQ(job.worker_id, "w1");
  EXPECT_EQ(job.photos_complete, 1);
  EXPECT_EQ(job.last_event_seq, 5);  // created, queued, running, log, artifact
  EXPECT_EQ(store->ListEvents(job_id, 0, 100).value().size(),
            static_cast<size_t>(job.last_event_seq));
  EXPECT_EQ(store->ListArtifacts(job_id).value().size(), 1u);
  // The lease keeps running after a restart: the worker's heartbeat still works.
  EXPECT_TRUE(store->RenewLease(job_id, 1, 60'000).ok());
  EXPECT_TRUE(store->CompleteJob(job_id, 1).ok());
}

TEST(SqliteJobStoreTest, UpgradeFromSchema1ContinuesAfterTheExistingIds) {
  const std::string path = TempDbPath();
  {
    auto store = SqliteJobStore::Open(path).value();
    const User alice = store->CreateUser("alice", Role::kUser).value();
    for (int i = 0; i < 3; ++i)
      ASSERT_TRUE(store->CreateJob(NewJob{alice.id, "a", "{}", 0, 3, ""}).ok());
  }
  {
    // Back to what a schema-1 server left: no job_id counter.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "DELETE FROM counters WHERE name = 'job_id'; "
                           "ALTER TABLE photos DROP COLUMN verdict_json; "
                           "DROP INDEX jobs_by_request; ALTER TABLE jobs DROP COLUMN request_id; "
                           "DELETE FROM schema_migrations WHERE version >= 2;",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  auto store = SqliteJobStore::Open(path).value();
  EXPECT_EQ(store->schema_version(), 4);
  const User alice = store->FindUser("alice").value();
  EXPECT_EQ(store->CreateJob(NewJob{alice.id, "d", "{}", 0, 3, ""}).value().id, 4);
}

TEST(SqliteJobStoreTest, UpgradeFromSchema2KeepsThePhotosAndAddsVerdicts) {
  const std::string path = TempDbPath();
  int64_t job_id = 0;
  const std::string sha(64, '4');
  {
    auto store = SqliteJobStore::Open(path).value();
    const User alice = store->CreateUser("alice", Role::kUser).value();
    job_id = store->CreateJob(NewJob{alice.id, "a", "{}", 0, 3, ""}).value().id;
    ASSERT_TRUE(store->DeclarePhoto(job_id, "a.jpg", 5, sha, kLimits).ok());
    ASSERT_TRUE(store->CompletePhoto(job_id, "a.jpg").ok());
  }
  {
    // Back to what a schema-2 server left: photos without verdicts.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "ALTER TABLE photos DROP COLUMN verdict_json; "
                           "DROP INDEX jobs_by_request; ALTER TABLE jobs DROP COLUMN request_id; "
                           "DELETE FROM schema_migrations WHERE version >= 3;",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  auto store = SqliteJobStore::Open(path).value();
  EXPECT_EQ(store->schema_version(), 4);
  const Photo photo = store->GetPhoto(job_id, "a.jpg").value();
  EXPECT_TRUE(photo.complete());
  EXPECT_EQ(photo.verdict_json, "");
  EXPECT_EQ(
      store->SetPhotoVerdict(job_id, "a.jpg", sha, R"({"accepted":true})").value().verdict_json,
      R"({"accepted":true})");
}

TEST(SqliteJobStoreTest, OpenFailsClearlyOnAnUnwritablePath) {
  auto store = SqliteJobStore::Open("/nonexistent-dir/x/jobs.db");
  EXPECT_FALSE(store.ok());
}

}  // namespace
}  // namespace svbrdf::server
