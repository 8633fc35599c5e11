// The agent against an in-process fake WorkerService on loopback (real gRPC, stand-in pipeline):
// the protocol's paths one by one. The real pipeline and server are in tests/service.
#include "worker/agent/agent.h"

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "svbrdf/v1/worker.grpc.pb.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr char kToken[] = "svb_test_worker_token";

std::string Bytes(size_t n, int seed) {
  std::string s(n, '\0');
  uint32_t x = 2463534242u + seed;
  for (char& c : s) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    c = static_cast<char>(x & 0xff);
  }
  return s;
}

std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

struct ReceivedArtifact {
  v1::Artifact declared;
  std::string data;
  size_t max_chunk = 0;
};

// Hands out queued leases, serves photos, records every call.
class FakeWorkerService final : public v1::WorkerService::Service {
 public:
  // One job with `photos` (name -> bytes).
  void QueueJob(const std::string& job_id, uint32_t attempt,
                const std::map<std::string, std::string>& photos,
                const std::string& overrides_json = "", const std::string& flash_json = "") {
    std::lock_guard lock(mutex_);
    v1::Lease lease;
    lease.set_job_id(job_id);
    lease.set_attempt(attempt);
    lease.set_heartbeat_interval_ms(10'000);  // the agent's 200 ms cap applies in these tests
    lease.set_job_name("cup");
    lease.mutable_options()->set_overrides_json(overrides_json);
    lease.mutable_options()->set_flash_json(flash_json);
    for (const auto& [name, data] : photos) {
      v1::Photo* photo = lease.add_photos();
      photo->set_name(name);
      photo->set_size_bytes(static_cast<int64_t>(data.size()));
      photo->set_sha256(common::Sha256Hex(data));
      photo->set_complete(true);
      photos_[name] = data;
    }
    leases_.push_back(lease);
  }

  grpc::Status AcquireLease(grpc::ServerContext* context, const v1::AcquireLeaseRequest* request,
                            v1::AcquireLeaseResponse* response) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, std::chrono::milliseconds(std::min<uint32_t>(request->wait_ms(), 200)),
                 [&] { return !leases_.empty(); });
    if (leases_.empty()) return grpc::Status::OK;
    *response->mutable_lease() = leases_.front();
    leases_.pop_front();
    calls_.push_back("AcquireLease");
    return grpc::Status::OK;
  }

  grpc::Status FetchPhoto(grpc::ServerContext* context, const v1::FetchPhotoRequest* request,
                          grpc::ServerWriter<v1::FetchPhotoResponse>* writer) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    std::string data;
    bool break_now = false;
    {
      std::lock_guard lock(mutex_);
      calls_.push_back("FetchPhoto");
      fetch_offsets_.push_back(request->offset());
      auto it = photos_.find(request->name());
      if (it == photos_.end()) return {grpc::StatusCode::NOT_FOUND, "no such photo"};
      data = it->second;
      if (corrupt_photos_) data[data.size() / 2] ^= 1;
      break_now = break_next_fetch_;
      break_next_fetch_ = false;
    }
    for (size_t pos = request->offset(); pos < data.size(); pos += kChunk) {
      v1::FetchPhotoResponse message;
      message.set_offset(static_cast<int64_t>(pos));
      message.set_data(data.substr(pos, kChunk));
      if (!writer->Write(message)) return {grpc::StatusCode::CANCELLED, "gone"};
      if (break_now) return {grpc::StatusCode::UNAVAILABLE, "connection reset (test)"};
    }
    return grpc::Status::OK;
  }

  grpc::Status Heartbeat(grpc::ServerContext* context, const v1::HeartbeatRequest* request,
                         v1::HeartbeatResponse* response) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    std::lock_guard lock(mutex_);
    calls_.push_back("Heartbeat");
    heartbeats_.push_back(*request);
    for (const std::string& line : request->log_lines()) log_lines_.push_back(line);
    const bool trigger = !trigger_stage_.empty() && request->progress().stage() == trigger_stage_;
    if (trigger && abort_on_trigger_) return {grpc::StatusCode::ABORTED, "lease lost (test)"};
    response->set_cancel(trigger && cancel_on_trigger_);
    if (response->cancel()) cancel_sent_ = true;
    return grpc::Status::OK;
  }

  grpc::Status UploadArtifact(grpc::ServerContext* context,
                              grpc::ServerReader<v1::UploadArtifactRequest>* reader,
                              v1::UploadArtifactResponse* response) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    v1::UploadArtifactRequest message;
    if (!reader->Read(&message) || !message.has_header()) {
      return {grpc::StatusCode::INVALID_ARGUMENT, "header first"};
    }
    ReceivedArtifact received;
    received.declared = message.header().artifact();
    while (reader->Read(&message)) {
      received.max_chunk = std::max(received.max_chunk, message.chunk().size());
      received.data += message.chunk();
    }
    std::lock_guard lock(mutex_);
    calls_.push_back("UploadArtifact");
    if (common::Sha256Hex(received.data) != received.declared.sha256()) {
      return {grpc::StatusCode::INVALID_ARGUMENT, "sha256 mismatch"};
    }
    *response->mutable_artifact() = received.declared;
    artifacts_order_.push_back(received.declared.name());
    artifacts_[received.declared.name()] = std::move(received);
    return grpc::Status::OK;
  }

  grpc::Status CompleteJob(grpc::ServerContext* context, const v1::CompleteJobRequest* request,
                           v1::CompleteJobResponse*) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    std::lock_guard lock(mutex_);
    calls_.push_back("CompleteJob");
    completed_.push_back(*request);
    return grpc::Status::OK;
  }

  grpc::Status FailJob(grpc::ServerContext* context, const v1::FailJobRequest* request,
                       v1::FailJobResponse*) override {
    if (!Authorized(context)) return {grpc::StatusCode::UNAUTHENTICATED, "bad token"};
    std::lock_guard lock(mutex_);
    calls_.push_back("FailJob");
    failed_.push_back(*request);
    return grpc::Status::OK;
  }

  // Test knobs and records (read after the agent is done, or under the mutex).
  static constexpr size_t kChunk = 256 << 10;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<v1::Lease> leases_;
  std::map<std::string, std::string> photos_;
  bool corrupt_photos_ = false;
  bool break_next_fetch_ = false;
  std::string trigger_stage_;  // a heartbeat with this progress stage triggers:
  bool cancel_on_trigger_ = false;
  bool abort_on_trigger_ = false;
  bool cancel_sent_ = false;
  std::vector<std::string> calls_;
  std::vector<int64_t> fetch_offsets_;
  std::vector<v1::HeartbeatRequest> heartbeats_;
  std::vector<std::string> log_lines_;
  std::map<std::string, ReceivedArtifact> artifacts_;
  std::vector<std::string> artifacts_order_;
  std::vector<v1::CompleteJobRequest> completed_;
  std::vector<v1::FailJobRequest> failed_;

 private:
  static bool Authorized(grpc::ServerContext* context) {
    auto it = context->client_metadata().find("authorization");
    return it != context->client_metadata().end() &&
           std::string(it->second.data(), it->second.size()) == std::string("Bearer ") + kToken;
  }
};

class AgentTest : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(testing::TempDir()) /
           ("agent_test_" +
            std::string(testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    StartServer(0);
    photos_ = {{"IMG_0001.jpg", Bytes(600'000, 1)}, {"IMG_0002.jpg", Bytes(1000, 2)}};
  }
  void TearDown() override {
    if (server_) server_->Shutdown(std::chrono::system_clock::now() + 1s);
  }
  void StartServer(int port) {
    service_ = std::make_unique<FakeWorkerService>();
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:" + std::to_string(port), grpc::InsecureServerCredentials(),
                             &port_);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_TRUE(server_ != nullptr);
  }
  AgentOptions Options(PipelineRunner runner) {
    AgentOptions options;
    options.server = "127.0.0.1:" + std::to_string(port_);
    options.token = kToken;
    options.worker_id = "test-worker";
    options.scratch_dir = (dir_ / "scratch").string();
    options.lease_wait_ms = 1000;
    options.max_heartbeat_interval_ms = 200;
    options.initial_backoff_s = 0.1;
    options.max_backoff_s = 0.5;
    options.finish_retry_s = 5;
    options.max_jobs = 1;
    options.run_pipeline = std::move(runner);
    return options;
  }
  // Runs the agent to its end (max_jobs) with a time limit.
  absl::Status RunAgent(Agent& agent, std::chrono::seconds limit = 30s) {
    absl::Status status = absl::DeadlineExceededError("agent still running");
    std::atomic<bool> done{false};
    std::thread thread([&] {
      status = agent.Run();
      done = true;
    });
    const auto end = std::chrono::steady_clock::now() + limit;
    while (!done && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(20ms);
    if (!done) agent.Drain();
    thread.join();
    return status;
  }
  std::vector<std::string> CallsAfter(const std::string& call) {
    std::lock_guard lock(service_->mutex_);
    auto it = std::find(service_->calls_.begin(), service_->calls_.end(), call);
    if (it == service_->calls_.end()) return {};
    return std::vector<std::string>(it + 1, service_->calls_.end());
  }

  fs::path dir_;
  std::map<std::string, std::string> photos_;
  std::unique_ptr<FakeWorkerService> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

// A stand-in pipeline that checks its photos, reports progress and writes a small result.
absl::Status WriteResult(const PipelineInputs& inputs, const common::Progress& progress,
                         const std::map<std::string, std::string>& photos, std::string* error) {
  for (const auto& [name, data] : photos) {
    if (ReadAll(fs::path(inputs.photos_dir) / name) != data) *error += name + " differs; ";
  }
  common::GetLogger("pipeline")->info("stage sfm starting (test)");
  progress.Report(common::Stage::kSfm, 0.5, "[15/30] registered");
  std::this_thread::sleep_for(500ms);  // a couple of heartbeats
  const fs::path out(inputs.out_dir);
  fs::create_directories(out / "init");
  fs::create_directories(out / "sfm");
  std::ofstream(out / "init" / "mesh.ply", std::ios::binary) << Bytes(2'500'000, 7);
  std::ofstream(out / "sfm" / "database.db") << "work, not a result";
  std::ofstream(out / "report.json") << R"({"status": "ok", "warnings": ["photo 3 is dark"]})";
  return absl::OkStatus();
}

// The job's stages are the proto's, name for name: "fetch" is STAGE_FETCH and so on.
TEST(StageTest, TheProtosStagesAreTheJobsStages) {
  const google::protobuf::EnumDescriptor* stages = v1::Stage_descriptor();
  ASSERT_EQ(static_cast<size_t>(stages->value_count()), std::size(common::kAllStages) + 1);
  for (const common::Stage stage : common::kAllStages) {
    const google::protobuf::EnumValueDescriptor* value =
        stages->FindValueByNumber(static_cast<int>(stage));
    ASSERT_NE(value, nullptr) << common::StageName(stage);
    EXPECT_EQ(absl::AsciiStrToLower(value->name()),
              absl::StrCat("stage_", common::StageName(stage)));
  }
  // JobFraction: forward through the stages, 0 at the start and 1 at the end.
  EXPECT_DOUBLE_EQ(common::JobFraction(common::Stage::kFetch, 0), 0);
  EXPECT_DOUBLE_EQ(common::JobFraction(common::Stage::kUpload, 1), 1);
  double last = 0;
  for (const common::Stage stage : common::kAllStages) {
    for (double f : {0.0, 0.5, 1.0}) {
      EXPECT_GE(common::JobFraction(stage, f), last);
      last = common::JobFraction(stage, f);
    }
  }
}

TEST_F(AgentTest, RunsAJobAndUploadsTheResult) {
  service_->QueueJob("7", 2, photos_);
  service_->break_next_fetch_ = true;  // the first photo's stream breaks after one chunk
  std::string photo_errors;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs& inputs,
                          const common::Progress& progress, const common::CancelToken&) {
    return WriteResult(inputs, progress, photos_, &photo_errors);
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_EQ(photo_errors, "");
  EXPECT_EQ(agent.stats().completed, 1);

  std::lock_guard lock(service_->mutex_);
  // The broken stream resumed from where it stopped.
  ASSERT_GE(service_->fetch_offsets_.size(), 3u);
  EXPECT_EQ(service_->fetch_offsets_[1], static_cast<int64_t>(FakeWorkerService::kChunk));
  // Every result file but the work folder, report.json last, verified, chunks <= 1 MiB.
  EXPECT_EQ(service_->artifacts_order_, (std::vector<std::string>{"init/mesh.ply", "report.json"}));
  const ReceivedArtifact& mesh = service_->artifacts_["init/mesh.ply"];
  EXPECT_EQ(mesh.data, Bytes(2'500'000, 7));
  EXPECT_EQ(mesh.declared.size_bytes(), 2'500'000);
  EXPECT_EQ(mesh.declared.media_type(), "application/x-ply");
  EXPECT_LE(mesh.max_chunk, 1u << 20);
  EXPECT_EQ(service_->artifacts_["report.json"].declared.media_type(), "application/json");
  ASSERT_EQ(service_->completed_.size(), 1u);
  EXPECT_EQ(service_->completed_[0].job_id(), "7");
  EXPECT_EQ(service_->completed_[0].attempt(), 2u);
  EXPECT_TRUE(service_->failed_.empty());
  // Heartbeats carried the attempt, the pipeline's progress and its log lines.
  // The job's fraction only moves forward: the fake pipeline's sfm report at 0.5 lies past the
  // fetch (and upload's shares come after it).
  bool saw_sfm = false;
  double job_fraction = 0;
  for (const v1::HeartbeatRequest& h : service_->heartbeats_) {
    EXPECT_EQ(h.attempt(), 2u);
    if (!h.has_progress()) continue;
    const bool sfm = h.progress().stage() == "sfm" && h.progress().fraction() == 0.5;
    if (sfm) {
      EXPECT_EQ(h.progress().stage_id(), v1::STAGE_SFM);
    }
    saw_sfm = saw_sfm || sfm;
    EXPECT_GE(h.progress().job_fraction(), job_fraction);
    job_fraction = h.progress().job_fraction();
  }
  EXPECT_TRUE(saw_sfm);
  EXPECT_GT(job_fraction, common::JobFraction(common::Stage::kSfm, 0.5) - 1e-12);
  auto has_line = [&](const std::string& text) {
    for (const std::string& line : service_->log_lines_) {
      if (line.find(text) != std::string::npos) return true;
    }
    return false;
  };
  EXPECT_TRUE(has_line("pipeline: stage sfm starting (test)"));
  EXPECT_TRUE(has_line("warning: photo 3 is dark"));
  EXPECT_TRUE(has_line("uploaded 2 artifacts"));
  // The scratch folder is gone.
  EXPECT_FALSE(fs::exists(dir_ / "scratch" / "7-2"));
}

TEST_F(AgentTest, TheJobsFlashCalibrationReachesThePipelineAsFlashJson) {
  const std::string flash = R"({"position_in_cam_m": [0.01, 0, 0], "intensity": [2, 2, 2]})";
  service_->QueueJob("9", 1, photos_, "", flash);
  std::string seen;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs& inputs,
                          const common::Progress& progress, const common::CancelToken&) {
    if (!inputs.flash_path.empty()) {
      std::ifstream in(inputs.flash_path);
      seen.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    std::string photo_errors;
    return WriteResult(inputs, progress, photos_, &photo_errors);
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_EQ(seen, flash);
  EXPECT_EQ(agent.stats().completed, 1);
}

TEST_F(AgentTest, BadInputFailsWithoutRetryAndStillUploadsTheReport) {
  service_->QueueJob("8", 1, photos_);
  Agent agent(Options([](const PipelineOptions&, const PipelineInputs& inputs,
                         const common::Progress&, const common::CancelToken&) {
    std::ofstream(fs::path(inputs.out_dir) / "report.json") << R"({"status": "failed"})";
    return absl::FailedPreconditionError("ingest: only 2 photos; take at least 8");
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  std::lock_guard lock(service_->mutex_);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_FALSE(service_->failed_[0].retryable());
  EXPECT_EQ(service_->failed_[0].reason(), "ingest: only 2 photos; take at least 8");
  EXPECT_EQ(service_->artifacts_order_, std::vector<std::string>{"report.json"});
  EXPECT_TRUE(service_->completed_.empty());
}

TEST_F(AgentTest, MachineFaultIsRetryable) {
  service_->QueueJob("9", 1, photos_);
  Agent agent(Options([](const PipelineOptions&, const PipelineInputs&, const common::Progress&,
                         const common::CancelToken&) {
    return common::MarkRetryable(
        absl::ResourceExhaustedError("mvs: writing depth maps: No space left on device"));
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  std::lock_guard lock(service_->mutex_);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_TRUE(service_->failed_[0].retryable());
}

TEST_F(AgentTest, AnUnmarkedPipelineFailureRunsOnceAndShowsNoWorkerPaths) {
  service_->QueueJob("12", 1, photos_);
  std::string out_dir;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs& inputs,
                          const common::Progress&, const common::CancelToken&) {
    out_dir = inputs.out_dir;
    // An INTERNAL from a solver that cannot run is no machine fault: another attempt would
    // fail the same way.
    return absl::InternalError(absl::StrCat("svbrdf: SimplexQp: singular face system; see ",
                                            inputs.out_dir, "/svbrdf/fit.log"));
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  std::lock_guard lock(service_->mutex_);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_FALSE(service_->failed_[0].retryable());
  const std::string& reason = service_->failed_[0].reason();
  EXPECT_EQ(reason.find((dir_ / "scratch").string()), std::string::npos) << reason;
  EXPECT_NE(reason.find("out/svbrdf/fit.log"), std::string::npos) << reason;
  EXPECT_FALSE(out_dir.empty());
}

TEST_F(AgentTest, BadOverridesFailTheJobWithoutRunningThePipeline) {
  service_->QueueJob("10", 1, photos_, R"({"sfm": {"bogus": 1}})");
  bool ran = false;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs&, const common::Progress&,
                          const common::CancelToken&) {
    ran = true;
    return absl::OkStatus();
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_FALSE(ran);
  std::lock_guard lock(service_->mutex_);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_FALSE(service_->failed_[0].retryable());
  EXPECT_NE(service_->failed_[0].reason().find("sfm.bogus"), std::string::npos);
}

TEST_F(AgentTest, StopAfterFromTheOverridesReachesThePipeline) {
  service_->QueueJob("11", 1, photos_, R"({"pipeline": {"stop_after": "sfm"}})");
  Stage seen = Stage::kSvbrdf;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs& inputs,
                          const common::Progress&, const common::CancelToken&) {
    seen = inputs.stop_after;
    std::ofstream(fs::path(inputs.out_dir) / "report.json") << "{}";
    return absl::OkStatus();
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_EQ(seen, Stage::kSfm);
  EXPECT_EQ(agent.stats().completed, 1);
}

// A pipeline that runs until it is cancelled (at most 20 s) and says how long that took.
struct WaitingPipeline {
  std::atomic<bool> started{false};
  std::atomic<bool> saw_cancel{false};
  absl::Status operator()(const PipelineOptions&, const PipelineInputs&,
                          const common::Progress& progress, const common::CancelToken& cancel) {
    started = true;
    progress.Report(common::Stage::kSfm, 0.1, "matching");
    for (int i = 0; i < 2000 && !cancel.IsCancelled(); ++i) std::this_thread::sleep_for(10ms);
    saw_cancel = cancel.IsCancelled();
    return cancel.Check("sfm");
  }
};

TEST_F(AgentTest, CancelOnAHeartbeatStopsThePipelineAndCallsNothingMore) {
  service_->QueueJob("12", 1, photos_);
  service_->trigger_stage_ = "sfm";
  service_->cancel_on_trigger_ = true;
  WaitingPipeline pipeline;
  Agent agent(Options(std::ref(pipeline)));
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
  EXPECT_TRUE(pipeline.saw_cancel);
  EXPECT_EQ(agent.stats().dropped, 1);
  std::this_thread::sleep_for(500ms);  // no heartbeat thread left behind either
  std::lock_guard lock(service_->mutex_);
  EXPECT_TRUE(service_->cancel_sent_);
  EXPECT_EQ(service_->calls_.back(), "Heartbeat");  // the one answered with cancel
  EXPECT_TRUE(service_->artifacts_order_.empty());
  EXPECT_TRUE(service_->completed_.empty());
  EXPECT_TRUE(service_->failed_.empty());
}

TEST_F(AgentTest, AbortedHeartbeatDropsTheJob) {
  service_->QueueJob("13", 1, photos_);
  service_->trigger_stage_ = "sfm";
  service_->abort_on_trigger_ = true;
  WaitingPipeline pipeline;
  Agent agent(Options(std::ref(pipeline)));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_TRUE(pipeline.saw_cancel);
  std::this_thread::sleep_for(500ms);
  std::lock_guard lock(service_->mutex_);
  EXPECT_EQ(service_->calls_.back(), "Heartbeat");
  EXPECT_TRUE(service_->artifacts_order_.empty());
  EXPECT_TRUE(service_->completed_.empty());
  EXPECT_TRUE(service_->failed_.empty());
}

TEST_F(AgentTest, CorruptPhotoIsFetchedTwiceThenFailsRetryable) {
  service_->QueueJob("14", 1, photos_);
  service_->corrupt_photos_ = true;
  bool ran = false;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs&, const common::Progress&,
                          const common::CancelToken&) {
    ran = true;
    return absl::OkStatus();
  }));
  ASSERT_TRUE(RunAgent(agent).ok());
  EXPECT_FALSE(ran);
  std::lock_guard lock(service_->mutex_);
  EXPECT_EQ(std::count(service_->calls_.begin(), service_->calls_.end(), "FetchPhoto"), 2);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_TRUE(service_->failed_[0].retryable());
  EXPECT_NE(service_->failed_[0].reason().find("sha256"), std::string::npos);
}

TEST_F(AgentTest, DrainHandsTheRunningJobBackAndReturns) {
  service_->QueueJob("15", 1, photos_);
  WaitingPipeline pipeline;
  AgentOptions options = Options(std::ref(pipeline));
  options.max_jobs = 0;  // only Drain() ends it
  Agent agent(options);
  absl::Status status;
  std::thread thread([&] { status = agent.Run(); });
  for (int i = 0; i < 500 && !pipeline.started; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(pipeline.started);
  const auto t0 = std::chrono::steady_clock::now();
  agent.Drain();
  thread.join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  EXPECT_TRUE(status.ok()) << status;
  EXPECT_TRUE(pipeline.saw_cancel);
  EXPECT_EQ(agent.stats().returned, 1);
  std::lock_guard lock(service_->mutex_);
  ASSERT_EQ(service_->failed_.size(), 1u);
  EXPECT_TRUE(service_->failed_[0].retryable());
  EXPECT_NE(service_->failed_[0].reason().find("drain"), std::string::npos);
}

TEST_F(AgentTest, DrainEndsAnIdleLongPollAtOnce) {
  AgentOptions options = Options(nullptr);
  options.max_jobs = 0;
  options.lease_wait_ms = 60'000;
  Agent agent(options);
  std::thread thread([&] { EXPECT_TRUE(agent.Run().ok()); });
  std::this_thread::sleep_for(300ms);
  const auto t0 = std::chrono::steady_clock::now();
  agent.Drain();
  thread.join();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);
}

TEST_F(AgentTest, ReconnectsWhenTheServerComesBack) {
  const int port = port_;
  server_->Shutdown(std::chrono::system_clock::now());
  server_.reset();
  std::string photo_errors;
  Agent agent(Options([&](const PipelineOptions&, const PipelineInputs& inputs,
                          const common::Progress& progress, const common::CancelToken&) {
    return WriteResult(inputs, progress, photos_, &photo_errors);
  }));
  absl::Status status;
  std::thread thread([&] { status = agent.Run(); });
  std::this_thread::sleep_for(1500ms);  // several refused connections
  StartServer(port);
  ASSERT_EQ(port_, port);
  service_->QueueJob("16", 1, photos_);
  for (int i = 0; i < 1000 && agent.stats().completed == 0; ++i) std::this_thread::sleep_for(20ms);
  agent.Drain();  // (a no-op when the job ended Run already)
  thread.join();
  EXPECT_TRUE(status.ok()) << status;
  EXPECT_EQ(agent.stats().completed, 1);
}

TEST_F(AgentTest, ARefusedTokenEndsRun) {
  AgentOptions options = Options(nullptr);
  options.token = "svb_wrong";
  Agent agent(options);
  EXPECT_EQ(RunAgent(agent).code(), absl::StatusCode::kUnauthenticated);
}

}  // namespace
}  // namespace svbrdf::worker
