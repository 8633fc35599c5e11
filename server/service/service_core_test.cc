// ServiceCore on the in-memory stores: ownership, auth, quotas, uploads, events, worker side.
#include "server/service/service_core.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_format.h"
#include "common/hash/sha256.h"
#include "server/blobs/memory_blob_store.h"
#include "server/jobs/memory_job_store.h"

namespace svbrdf::server {
namespace {

class ServiceCoreTest : public testing::Test {
 protected:
  void SetUp() override {
    limits_.min_chunk_bytes = 4;
    limits_.max_chunk_bytes = 1 << 20;
    limits_.max_photos_per_job = 3;
    limits_.max_photo_bytes = 1000;
    limits_.max_user_bytes = 2500;
    limits_.max_active_jobs_per_user = 1;
    core_ = std::make_unique<ServiceCore>(&jobs_, &blobs_, limits_);
    admin_ = jobs_.CreateUser("admin", Role::kAdmin).value();
    alice_ = jobs_.CreateUser("alice", Role::kUser).value();
    bob_ = jobs_.CreateUser("bob", Role::kUser).value();
    worker_ = jobs_.CreateUser("worker", Role::kWorker).value();
  }

  absl::StatusOr<Photo> Upload(const User& user, int64_t job_id, const std::string& name,
                               const std::string& data, std::string sha = "") {
    if (sha.empty()) sha = common::Sha256Hex(data);
    auto upload = core_->BeginPhotoUpload(user, job_id, name, data.size(), sha, 0);
    if (!upload.ok()) return upload.status();
    if (!upload->deduplicated) {
      absl::Status s = upload->writer->Append(data);
      if (!s.ok()) return s;
    }
    return core_->FinishPhotoUpload(*upload);
  }

  ServiceLimits limits_;
  MemoryJobStore jobs_;
  MemoryBlobStore blobs_;
  std::unique_ptr<ServiceCore> core_;
  User admin_, alice_, bob_, worker_;
};

TEST_F(ServiceCoreTest, PhotosAreCheckedOnArrivalAndARetakeReplacesOne) {
  std::vector<std::string> checked;  // what the checker saw: the photo's bytes under its name
  core_->SetPhotoChecker([&](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    checked.push_back(std::filesystem::path(path).filename().string() + "=" + bytes);
    PhotoVerdict verdict;
    verdict.accepted = bytes != "dark";
    verdict.reason = verdict.accepted ? "" : "black: did the flash fire?";
    verdict.width = 4;
    return verdict;
  });
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  const Photo good = Upload(alice_, job.id, "a.jpg", "sharp").value();
  EXPECT_EQ(PhotoVerdict::FromJson(good.verdict_json).width, 4);
  EXPECT_TRUE(PhotoVerdict::FromJson(good.verdict_json).accepted);
  const Photo dark = Upload(alice_, job.id, "b.jpg", "dark").value();
  EXPECT_FALSE(PhotoVerdict::FromJson(dark.verdict_json).accepted);
  EXPECT_EQ(checked, (std::vector<std::string>{"a.jpg=sharp", "b.jpg=dark"}));
  // The verdict is an event, and stays with the photo.
  const std::vector<Event> events = core_->ListEvents(alice_, job.id, 0, 100).value();
  EXPECT_EQ(events.back().kind, kEventPhoto);
  EXPECT_NE(events.back().payload_json.find("did the flash fire"), std::string::npos);
  EXPECT_EQ(core_->ListPhotos(alice_, job.id).value()[1].verdict_json, dark.verdict_json);

  // Another user cannot delete it; the owner can, and the retake under the same name is checked.
  EXPECT_EQ(core_->DeletePhoto(bob_, job.id, "b.jpg").code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(core_->DeletePhoto(alice_, job.id, "b.jpg").ok());
  EXPECT_FALSE(blobs_.Stat(common::Sha256Hex("dark")).ok());  // nothing else used its bytes
  const Photo retake = Upload(alice_, job.id, "b.jpg", "lit").value();
  EXPECT_TRUE(PhotoVerdict::FromJson(retake.verdict_json).accepted);
  EXPECT_EQ(core_->ListPhotos(alice_, job.id).value().size(), 2u);
  // A half-uploaded photo can go too (its partial upload with it).
  auto partial = core_->BeginPhotoUpload(alice_, job.id, "c.jpg", 10, std::string(64, 'c'), 0);
  ASSERT_TRUE(partial.ok());
  partial->writer.reset();
  ASSERT_TRUE(core_->DeletePhoto(alice_, job.id, "c.jpg").ok());
  EXPECT_EQ(core_->QueryUpload(alice_, job.id, "c.jpg").status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(ServiceCoreTest, AnOpenJobLeftAloneExpiresWithAReason) {
  limits_.open_job_expiry_ms = 1000;
  core_ = std::make_unique<ServiceCore>(&jobs_, &blobs_, limits_);
  const Job job = core_->CreateJob(alice_, "abandoned", {}, 0, "req-1").value();
  EXPECT_EQ(core_->CreateJob(alice_, "abandoned", {}, 0, "req-1").value().id, job.id);
  EXPECT_EQ(core_->CreateJob(alice_, "x", {}, 0, "has space").status().code(),
            absl::StatusCode::kInvalidArgument);
  core_->Start(50);
  JobState state = JobState::kUploading;
  for (int i = 0; i < 100 && state == JobState::kUploading; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = core_->GetJob(alice_, job.id).value().state;
  }
  core_->Stop();
  EXPECT_EQ(state, JobState::kCancelled);
  const std::vector<Event> events = core_->ListEvents(alice_, job.id, 0, 100).value();
  EXPECT_NE(events.back().payload_json.find("expired: no photo and no commit for 1 s"),
            std::string::npos)
      << events.back().payload_json;
}

TEST_F(ServiceCoreTest, BearerTokens) {
  const std::string token = core_->IssueToken(alice_.id, "t").value();
  EXPECT_EQ(core_->Authenticate("Bearer " + token).value().name, "alice");
  EXPECT_EQ(core_->Authenticate("").status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(core_->Authenticate(token).status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(core_->Authenticate("Bearer nope").status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(core_->CreateToken(alice_, "bob", "").status().code(),
            absl::StatusCode::kPermissionDenied);
  auto [bob_token, info] = core_->CreateToken(admin_, "bob", "laptop").value();
  EXPECT_EQ(core_->Authenticate("Bearer " + bob_token).value().name, "bob");
  ASSERT_TRUE(core_->RevokeToken(admin_, info.id).ok());
  EXPECT_EQ(core_->Authenticate("Bearer " + bob_token).status().code(),
            absl::StatusCode::kUnauthenticated);
}

TEST_F(ServiceCoreTest, AnotherUsersJobIsNotFound) {
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  EXPECT_EQ(core_->GetJob(bob_, job.id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(core_->CancelJob(bob_, job.id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(core_->DeleteJob(bob_, job.id).code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(core_->ListEvents(bob_, job.id, 0, 10).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(core_->ListArtifacts(bob_, job.id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(Upload(bob_, job.id, "a.jpg", "data").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(core_->ListJobs(bob_, JobQuery{}, false).value().jobs.empty());
  EXPECT_EQ(core_->ListJobs(bob_, JobQuery{}, true).status().code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_TRUE(core_->GetJob(admin_, job.id).ok());
  EXPECT_EQ(core_->ListJobs(alice_, JobQuery{}, false).value().jobs.size(), 1u);
}

TEST_F(ServiceCoreTest, UploadVerifyDedupAndQuotas) {
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  EXPECT_EQ(
      Upload(alice_, job.id, "bad.jpg", "abcdefgh", common::Sha256Hex("other")).status().code(),
      absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(core_->QueryUpload(alice_, job.id, "bad.jpg").value().committed_bytes, 0);
  EXPECT_TRUE(Upload(alice_, job.id, "a.jpg", std::string(900, 'a')).value().complete());
  // The same bytes in another job (or name) are not transferred again.
  const Job job2 = core_->CreateJob(alice_, "cup2", {}, 0).value();
  auto dedup = core_->BeginPhotoUpload(alice_, job2.id, "a.jpg", 900,
                                       common::Sha256Hex(std::string(900, 'a')), 0);
  ASSERT_TRUE(dedup.ok());
  EXPECT_TRUE(dedup->deduplicated);
  EXPECT_TRUE(dedup->photo.complete());
  // Limits name themselves.
  auto too_big = Upload(alice_, job.id, "big.jpg", std::string(1001, 'b'));
  EXPECT_EQ(too_big.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(too_big.status().message().find("max_photo_bytes"), std::string::npos);
  // 900 (job) + 900 (job2) + "bad.jpg" 8 declared; 900 more exceeds 2500.
  auto over_user = Upload(alice_, job.id, "c.jpg", std::string(900, 'c'));
  EXPECT_EQ(over_user.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(over_user.status().message().find("max_user_bytes"), std::string::npos);
  EXPECT_EQ(Upload(alice_, job.id, "", "x").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Upload(alice_, job.id, "../x.jpg", "x").status().code(),
            absl::StatusCode::kInvalidArgument);
  // bad.jpg is incomplete: the commit says so. Replace it with good bytes, then commit.
  EXPECT_EQ(core_->CommitJob(alice_, job.id).status().code(),
            absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(Upload(alice_, job.id, "bad.jpg", "abcdefgh").ok());
  ASSERT_TRUE(core_->CommitJob(alice_, job.id).ok());
  // Only one active job per user in this configuration.
  ASSERT_TRUE(core_->FinishPhotoUpload(*dedup).ok());
  auto second = core_->CommitJob(alice_, job2.id);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(second.status().message().find("max_active_jobs_per_user"), std::string::npos);
}

TEST_F(ServiceCoreTest, AnotherUsersHashClaimsNothing) {
  const std::string photo(700, 'p');
  const std::string sha = common::Sha256Hex(photo);
  const Job alices = core_->CreateJob(alice_, "cup", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, alices.id, "IMG_0001.jpg", photo).value().complete());

  // Bob copies the header of Alice's photo and sends no bytes.
  const Job bobs = core_->CreateJob(bob_, "mine", {}, 0).value();
  auto claim = core_->BeginPhotoUpload(bob_, bobs.id, "IMG_0001.jpg", 700, sha, 0);
  ASSERT_TRUE(claim.ok()) << claim.status();
  EXPECT_FALSE(claim->deduplicated);
  EXPECT_FALSE(claim->photo.complete());
  EXPECT_EQ(claim->photo.committed_bytes, 0);
  ASSERT_NE(claim->writer, nullptr);
  EXPECT_EQ(claim->writer->committed_bytes(), 0);
  claim->writer.reset();  // the stream closes
  EXPECT_EQ(core_->CommitJob(bob_, bobs.id).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(core_->QueryUpload(bob_, bobs.id, "IMG_0001.jpg").value().committed_bytes, 0);
  // The declared size counts against Bob's quota: a claimed hash is no way around it.
  EXPECT_EQ(jobs_.GetUserUsage(bob_.id).value().photo_bytes, 700);
  ASSERT_TRUE(
      core_->BeginPhotoUpload(bob_, bobs.id, "big1.jpg", 1000, common::Sha256Hex("1"), 0).ok());
  EXPECT_EQ(core_->BeginPhotoUpload(bob_, bobs.id, "big2.jpg", 1000, common::Sha256Hex("2"), 0)
                .status()
                .code(),
            absl::StatusCode::kResourceExhausted);  // 700 + 1000 + 1000 > 2500
  // With the real bytes Bob's upload completes like any other.
  EXPECT_TRUE(Upload(bob_, bobs.id, "IMG_0001.jpg", photo).value().complete());
}

TEST_F(ServiceCoreTest, AWorkerTokenIsNoUser) {
  for (const absl::Status& status :
       {core_->CreateJob(worker_, "x", {}, 0).status(),
        core_->ListJobs(worker_, JobQuery{}, false).status(), core_->CheckClient(worker_)}) {
    EXPECT_EQ(status.code(), absl::StatusCode::kPermissionDenied) << status;
    EXPECT_NE(status.message().find("WorkerService"), std::string::npos) << status;
  }
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  EXPECT_EQ(core_->GetJob(worker_, job.id).status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_TRUE(core_->CheckClient(alice_).ok());
  EXPECT_TRUE(core_->CheckClient(admin_).ok());
}

TEST_F(ServiceCoreTest, AnArtifactNeedsItsBytesNotJustAHash) {
  const Job bobs = core_->CreateJob(bob_, "secret", {}, 0).value();
  const std::string secret(500, 's');
  ASSERT_TRUE(Upload(bob_, bobs.id, "s.jpg", secret).ok());
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, job.id, "a.jpg", "photo-bytes").ok());
  ASSERT_TRUE(core_->CommitJob(alice_, job.id).ok());
  const Job leased = core_->AcquireLease(worker_, "w", 0).value().value();
  // A worker names Bob's photo as Alice's result and sends nothing.
  Artifact claim{leased.id, leased.attempt,           "renders/x.png", "image/png",
                 500,       common::Sha256Hex(secret)};
  auto upload = core_->BeginArtifactUpload(worker_, claim).value();
  ASSERT_NE(upload.writer, nullptr);
  EXPECT_FALSE(core_->FinishArtifactUpload(upload).ok());
  EXPECT_EQ(core_->GetArtifact(alice_, job.id, "renders/x.png").status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(ServiceCoreTest, DeleteKeepsBlobsThatAnotherPhotoStillUses) {
  const std::string photo(300, 'k');
  const Job first = core_->CreateJob(alice_, "a", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, first.id, "a.jpg", photo).ok());
  const Job second = core_->CreateJob(alice_, "b", {}, 0).value();
  // Declared, not yet uploaded: the blob is still wanted.
  auto pending = core_->BeginPhotoUpload(bob_, core_->CreateJob(bob_, "c", {}, 0).value().id,
                                         "b.jpg", 300, common::Sha256Hex(photo), 0);
  ASSERT_TRUE(pending.ok());
  ASSERT_TRUE(core_->DeleteJob(alice_, first.id).ok());
  EXPECT_TRUE(blobs_.Stat(common::Sha256Hex(photo)).ok());
  (void)second;
}

TEST_F(ServiceCoreTest, GarbageCollectionTakesOnlyWhatCanNeverBeUsed) {
  // A blob left by a crash between storing and registering it, and one a photo uses.
  const std::string orphan = blobs_.Put("left behind").value().sha256;
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, job.id, "a.jpg", "photo-bytes").ok());
  const std::string used = common::Sha256Hex("photo-bytes");
  // Partial uploads: one of a job still UPLOADING (kept for its resume), one of a committed
  // job (can never finish), one of a deleted job.
  const std::string data(100, 'q');
  const Job pending = core_->CreateJob(alice_, "pending", {}, 0).value();
  auto keep = core_->BeginPhotoUpload(alice_, pending.id, "p.jpg", 100, common::Sha256Hex(data), 0);
  ASSERT_TRUE(keep.ok());
  ASSERT_TRUE(keep->writer->Append(data.substr(0, 10)).ok());
  keep->writer.reset();
  auto dead = core_->BeginPhotoUpload(alice_, job.id, "late.jpg", 100, common::Sha256Hex(data), 0);
  ASSERT_TRUE(dead.ok());
  ASSERT_TRUE(dead->writer->Append(data.substr(0, 10)).ok());
  dead->writer.reset();
  const Job gone = core_->CreateJob(bob_, "gone", {}, 0).value();
  auto gone_upload =
      core_->BeginPhotoUpload(bob_, gone.id, "g.jpg", 100, common::Sha256Hex(data), 0);
  ASSERT_TRUE(gone_upload.ok());
  ASSERT_TRUE(gone_upload->writer->Append(data.substr(0, 10)).ok());
  gone_upload->writer.reset();
  // late.jpg is incomplete: commit is refused while it is declared, so cancel the job instead.
  ASSERT_TRUE(core_->CancelJob(alice_, job.id).ok());
  ASSERT_TRUE(core_->DeleteJob(bob_, gone.id).ok());
  // DeleteJob took its own partial already; put one back as a crash would have left it.
  {
    auto writer = blobs_.OpenUpload(
        "j" + std::to_string(gone.id) + "-0123456789abcdef-" + common::Sha256Hex(data), 100,
        common::Sha256Hex(data), 0);
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE((*writer)->Append("x").ok());
  }

  const GarbageStats stats = core_->CollectGarbage().value();
  EXPECT_EQ(stats.blobs_removed, 1);
  EXPECT_EQ(stats.uploads_removed, 2);
  EXPECT_EQ(blobs_.Stat(orphan).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(blobs_.Stat(used).ok());
  EXPECT_EQ(core_->QueryUpload(alice_, pending.id, "p.jpg").value().committed_bytes, 10);
  // A second run finds nothing more.
  const GarbageStats again = core_->CollectGarbage().value();
  EXPECT_EQ(again.blobs_removed + again.uploads_removed, 0);
}

TEST_F(ServiceCoreTest, NamesTheApiAcceptsAreNamesTheWorkerCanStore) {
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  const std::string longest(200, 'n');
  EXPECT_TRUE(Upload(alice_, job.id, longest, "a").ok());
  EXPECT_EQ(Upload(alice_, job.id, std::string(201, 'n'), "b").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Upload(alice_, job.id, std::string(255, 'n'), "c").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(ServiceCoreTest, AnEventWakesOnlyItsOwnJobsSubscribers) {
  const Job a = core_->CreateJob(alice_, "a", {}, 0).value();
  const Job b = core_->CreateJob(alice_, "b", {}, 0).value();
  std::atomic<int> woke_a{0}, woke_b{0};
  core_->SubscribeEvents(a.id, a.last_event_seq, [&] { ++woke_a; });
  const uint64_t sub_b = core_->SubscribeEvents(b.id, b.last_event_seq, [&] { ++woke_b; });
  ASSERT_TRUE(Upload(alice_, a.id, "x.jpg", "bytes").ok());  // a write to job a only
  for (int i = 0; i < 200 && woke_a.load() == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(woke_a.load(), 1);
  EXPECT_EQ(woke_b.load(), 0);
  // One wake per subscription; an unsubscribed one never runs.
  ASSERT_TRUE(Upload(alice_, a.id, "y.jpg", "more").ok());
  core_->Unsubscribe(sub_b);
  ASSERT_TRUE(core_->CancelJob(alice_, b.id).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(woke_a.load(), 1);
  EXPECT_EQ(woke_b.load(), 0);
  // A subscription behind the job's events wakes at once; Stop() wakes the rest.
  std::atomic<int> behind{0}, stopped{0};
  core_->SubscribeEvents(a.id, 0, [&] { ++behind; });
  core_->SubscribeEvents(b.id, 1000, [&] { ++stopped; });
  core_->Stop();
  for (int i = 0; i < 200 && (behind.load() == 0 || stopped.load() == 0); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(behind.load(), 1);
  EXPECT_EQ(stopped.load(), 1);
}

TEST_F(ServiceCoreTest, ChunkLimits) {
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  auto upload =
      core_->BeginPhotoUpload(alice_, job.id, "a.jpg", 10, common::Sha256Hex("0123456789"), 0)
          .value();
  EXPECT_EQ(core_->CheckChunk(upload, 2).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(core_->CheckChunk(upload, 4).ok());
  ASSERT_TRUE(upload.writer->Append("01234567").ok());
  EXPECT_TRUE(core_->CheckChunk(upload, 2).ok());  // the last chunk may be short
}

TEST_F(ServiceCoreTest, WorkerLifecycleWithEventsAndArtifacts) {
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, job.id, "a.jpg", "photo-bytes").ok());
  EXPECT_EQ(core_->AcquireLease(alice_, "w", 0).status().code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_FALSE(core_->AcquireLease(worker_, "w", 0).value().has_value());

  // A long poll wakes up when the job is committed.
  std::optional<Job> leased;
  std::thread poller([&] { leased = core_->AcquireLease(worker_, "w", 5000).value(); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(core_->CommitJob(alice_, job.id).ok());
  poller.join();
  ASSERT_TRUE(leased.has_value());
  EXPECT_EQ(leased->attempt, 1);
  EXPECT_EQ(core_->Stats().value().workers, 1);
  EXPECT_EQ(core_->LeasedPhotos(worker_, job.id, 1).value().size(), 1u);

  const int64_t seq = core_->GetJob(alice_, job.id).value().last_event_seq;
  EXPECT_TRUE(core_->ListEvents(alice_, job.id, seq, 10).value().empty());
  ASSERT_TRUE(
      core_->Heartbeat(worker_, job.id, 1, R"({"stage":"sfm","fraction":0.5})", {"hello"}).ok());
  EXPECT_EQ(core_->GetJob(alice_, job.id).value().last_event_seq, seq + 2);
  const std::vector<Event> events = core_->ListEvents(alice_, job.id, seq, 10).value();
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].kind, "log");
  EXPECT_EQ(events[1].kind, "progress");

  const std::string glb = "glTF-bytes";
  Artifact artifact{job.id,
                    1,
                    "model.glb",
                    "model/gltf-binary",
                    static_cast<int64_t>(glb.size()),
                    common::Sha256Hex(glb)};
  auto upload = core_->BeginArtifactUpload(worker_, artifact).value();
  ASSERT_TRUE(upload.writer->Append(glb).ok());
  ASSERT_TRUE(core_->FinishArtifactUpload(upload).ok());
  artifact.name = "../escape";
  EXPECT_EQ(core_->BeginArtifactUpload(worker_, artifact).status().code(),
            absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(core_->CompleteJob(worker_, job.id, 1).ok());
  EXPECT_EQ(core_->GetJob(alice_, job.id).value().state, JobState::kSucceeded);
  const Artifact got = core_->GetArtifact(alice_, job.id, "model.glb").value();
  EXPECT_EQ(core_->ReadBlob(got.sha256, 0, 100).value(), glb);
  // Delete frees the blobs nobody else references.
  ASSERT_TRUE(core_->DeleteJob(alice_, job.id).ok());
  EXPECT_EQ(blobs_.Stat(got.sha256).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(ServiceCoreTest, StageSecondsAddUpFromTheWorkersProgress) {
  // A clock the test moves; the store keeps its own (leases are not at stake here).
  std::atomic<int64_t> now_ms{1'000'000};
  core_ = std::make_unique<ServiceCore>(&jobs_, &blobs_, limits_, [&] { return now_ms.load(); });
  const Job job = core_->CreateJob(alice_, "cup", {}, 0).value();
  ASSERT_TRUE(Upload(alice_, job.id, "a.jpg", "photo-bytes").ok());
  ASSERT_TRUE(core_->CommitJob(alice_, job.id).ok());
  ASSERT_TRUE(core_->AcquireLease(worker_, "w", 0).value().has_value());
  auto beat = [&](const char* stage, double fraction) {
    ASSERT_TRUE(core_
                    ->Heartbeat(worker_, job.id, 1,
                                absl::StrFormat(R"({"stage":"%s","fraction":%g})", stage, fraction),
                                {})
                    .ok());
  };
  beat("ingest", 0);
  now_ms += 2000;
  beat("sfm", 0);
  now_ms += 5000;
  beat("sfm", 0.5);  // the same stage goes on
  now_ms += 5000;
  beat("mvs", 0);
  now_ms += 1500;
  ASSERT_TRUE(core_->CompleteJob(worker_, job.id, 1).ok());
  const std::map<std::string, StageTime> stages = core_->Stats().value().stages;
  ASSERT_EQ(stages.size(), 3u);
  EXPECT_DOUBLE_EQ(stages.at("ingest").seconds, 2);
  EXPECT_DOUBLE_EQ(stages.at("sfm").seconds, 10);
  EXPECT_DOUBLE_EQ(stages.at("mvs").seconds, 1.5);
  EXPECT_EQ(stages.at("sfm").runs, 1);
}

TEST_F(ServiceCoreTest, OptionsValidation) {
  JobOptions options;
  options.preset = "turbo";
  EXPECT_EQ(core_->CreateJob(alice_, "x", options, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
  options.preset = "fast";
  options.overrides_json = "[1]";
  EXPECT_EQ(core_->CreateJob(alice_, "x", options, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
  options.overrides_json = R"({"sfm":{"sequential_overlap":5}})";
  options.basis_count = 3;
  const Job job = core_->CreateJob(alice_, "x", options, 0).value();
  const JobOptions back = JobOptions::FromJson(job.options_json);
  EXPECT_EQ(back.preset, "fast");
  EXPECT_EQ(back.basis_count, 3);
  EXPECT_EQ(back.overrides_json, R"({"sfm":{"sequential_overlap":5}})");
  EXPECT_EQ(core_->CreateJob(alice_, "x", {}, 101).status().code(),
            absl::StatusCode::kInvalidArgument);
  // What the pipeline would refuse at its first lease is refused here, naming the field.
  for (double fraction : {0.5, -0.1, 0.7}) {
    JobOptions bad;
    bad.test_fraction = fraction;
    const absl::Status status = core_->CreateJob(alice_, "x", bad, 0).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << fraction;
    EXPECT_NE(status.message().find("test_fraction"), std::string::npos) << status;
  }
  JobOptions fine;
  fine.test_fraction = 0.25;
  EXPECT_TRUE(core_->CreateJob(alice_, "x", fine, 0).ok());
  // Overrides are checked key by key and value by value as the worker would, and the worker
  // machine's own settings are refused: no job is created for any of these.
  const int64_t jobs_before =
      static_cast<int64_t>(core_->ListJobs(alice_, JobQuery{}, false).value().jobs.size());
  for (const auto& [overrides, named] : std::vector<std::pair<std::string, std::string>>{
           {R"({"sfm": {"matcher": "sequential"}})", "sfm.matcher"},
           {R"({"svbrdf": {"num_bases": 20}})", "num_bases"},
           {R"({"mvs": {"poisson_depth": "deep"}})", "mvs.poisson_depth"},
           {R"({"sfm": {"colmap_binary": "/bin/sh"}})", "sfm.colmap_binary"},
           {R"({"pipeline": {"stop_after": "upload"}})", "stop_after"},
           {R"({"no_stage": {}})", "no_stage"}}) {
    JobOptions bad;
    bad.overrides_json = overrides;
    const absl::Status status = core_->CreateJob(alice_, "x", bad, 0).status();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << overrides;
    EXPECT_NE(status.message().find(named), std::string::npos) << overrides << ": " << status;
  }
  EXPECT_EQ(static_cast<int64_t>(core_->ListJobs(alice_, JobQuery{}, false).value().jobs.size()),
            jobs_before);
  JobOptions preset;
  preset.preset = "turbo";
  EXPECT_NE(core_->CreateJob(alice_, "x", preset, 0).status().message().find("turbo"),
            std::string::npos);
}

}  // namespace
}  // namespace svbrdf::server
