// Integration tests with real processes on loopback: svbrdf-server started from its binary on a
// free port with a temporary data directory, driven by the client library, the `svbrdf` CLI and
// a fake worker speaking svbrdf.v1.WorkerService (the real worker agent comes later).
#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/lib/client.h"
#include "common/hash/sha256.h"
#include "server/testing/random_bytes.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"
#include "svbrdf/v1/worker.grpc.pb.h"

namespace svbrdf {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string ReadFirstLine(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

std::string Bytes(size_t n, int seed) { return server::test_support::RandomBytes(n, seed); }

std::string WriteFile(const fs::path& path, const std::string& data) {
  std::ofstream(path, std::ios::binary) << data;
  return path.string();
}

// One svbrdf-server process.
class ServerProcess {
 public:
  ServerProcess(std::string data_dir, std::vector<std::string> extra = {})
      : data_dir_(std::move(data_dir)), extra_(std::move(extra)) {}
  ~ServerProcess() { Kill(SIGKILL); }

  void Start() {
    const std::string port_file = data_dir_ + "/port";
    fs::create_directories(data_dir_);
    fs::remove(port_file);
    std::vector<std::string> args = {SVBRDF_SERVER_BIN,
                                     "--data-dir",
                                     data_dir_,
                                     "--grpc-listen",
                                     "127.0.0.1:0",
                                     "--http-listen",
                                     "127.0.0.1:0",
                                     "--port-file",
                                     port_file,
                                     "--log-level",
                                     "info",
                                     "--local-workers",
                                     "0"};
    args.insert(args.end(), extra_.begin(), extra_.end());
    pid_ = fork();
    if (pid_ == 0) {
      const int log =
          ::open((data_dir_ + "/server.log").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      dup2(log, 2);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    for (int i = 0; i < 200 && !fs::exists(port_file); ++i) std::this_thread::sleep_for(25ms);
    ASSERT_TRUE(fs::exists(port_file))
        << "svbrdf-server did not start; see " << data_dir_ << "/server.log";
    address_ = "127.0.0.1:" + ReadFirstLine(port_file);
  }
  // SIGTERM (graceful) or SIGKILL; returns the wait status.
  int Kill(int signal_number) {
    if (pid_ <= 0) return 0;
    ::kill(pid_, signal_number);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return status;
  }
  const std::string& address() const { return address_; }
  std::string admin_token() const { return ReadFirstLine(data_dir_ + "/admin.token"); }
  std::string worker_token() const { return ReadFirstLine(data_dir_ + "/worker.token"); }

 private:
  std::string data_dir_;
  std::vector<std::string> extra_;
  pid_t pid_ = -1;
  std::string address_;
};

std::unique_ptr<grpc::ClientContext> Ctx(const std::string& token) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->AddMetadata("authorization", "Bearer " + token);
  context->set_deadline(std::chrono::system_clock::now() + 30s);
  return context;
}

// The worker side of the protocol, as the worker agent will speak it.
class FakeWorker {
 public:
  FakeWorker(const std::string& address, std::string token) : token_(std::move(token)) {
    stub_ = v1::WorkerService::NewStub(
        grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  }
  std::optional<v1::Lease> Acquire(uint32_t wait_ms = 3000) {
    v1::AcquireLeaseRequest request;
    request.set_worker_id("fake-worker");
    request.set_wait_ms(wait_ms);
    v1::AcquireLeaseResponse response;
    auto context = Ctx(token_);
    const grpc::Status status = stub_->AcquireLease(context.get(), request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    if (!response.has_lease()) return std::nullopt;
    return response.lease();
  }
  grpc::Status Heartbeat(const v1::Lease& lease, double fraction, bool* cancel = nullptr) {
    v1::HeartbeatRequest request;
    request.set_job_id(lease.job_id());
    request.set_attempt(lease.attempt());
    request.mutable_progress()->set_stage("sfm");
    request.mutable_progress()->set_fraction(fraction);
    v1::HeartbeatResponse response;
    auto context = Ctx(token_);
    grpc::Status status = stub_->Heartbeat(context.get(), request, &response);
    if (cancel) *cancel = response.cancel();
    return status;
  }
  grpc::Status Artifact(const v1::Lease& lease, const std::string& name, const std::string& data) {
    v1::UploadArtifactResponse response;
    auto context = Ctx(token_);
    auto writer = stub_->UploadArtifact(context.get(), &response);
    v1::UploadArtifactRequest header;
    header.mutable_header()->set_job_id(lease.job_id());
    header.mutable_header()->set_attempt(lease.attempt());
    v1::Artifact* artifact = header.mutable_header()->mutable_artifact();
    artifact->set_name(name);
    artifact->set_media_type("application/octet-stream");
    artifact->set_size_bytes(static_cast<int64_t>(data.size()));
    artifact->set_sha256(common::Sha256Hex(data));
    writer->Write(header);
    for (size_t pos = 0; pos < data.size(); pos += 1 << 20) {
      v1::UploadArtifactRequest chunk;
      chunk.set_chunk(data.substr(pos, 1 << 20));
      if (!writer->Write(chunk)) break;
    }
    writer->WritesDone();
    return writer->Finish();
  }
  grpc::Status Complete(const v1::Lease& lease) {
    v1::CompleteJobRequest request;
    request.set_job_id(lease.job_id());
    request.set_attempt(lease.attempt());
    v1::CompleteJobResponse response;
    auto context = Ctx(token_);
    return stub_->CompleteJob(context.get(), request, &response);
  }

 private:
  std::string token_;
  std::unique_ptr<v1::WorkerService::Stub> stub_;
};

class ServiceIntegrationTest : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(testing::TempDir()) /
           ("svc_it_" + std::to_string(getpid()) + "_" +
            testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "photos");
    for (int i = 0; i < 3; ++i) {
      photos_.push_back(WriteFile(dir_ / "photos" / ("IMG_000" + std::to_string(i) + ".jpg"),
                                  Bytes(150'000 + 1000 * i, i)));
    }
  }
  void StartServer(std::vector<std::string> extra = {}) {
    server_ = std::make_unique<ServerProcess>((dir_ / "data").string(), std::move(extra));
    server_->Start();
  }
  // A new user with a token, made through the Admin API.
  std::string NewUser(const std::string& name, std::string* token_id = nullptr) {
    auto admin = v1::Admin::NewStub(
        grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
    v1::CreateUserRequest user;
    user.set_name(name);
    v1::User created;
    auto c1 = Ctx(server_->admin_token());
    EXPECT_TRUE(admin->CreateUser(c1.get(), user, &created).ok());
    v1::CreateTokenRequest token;
    token.set_user(name);
    v1::CreateTokenResponse issued;
    auto c2 = Ctx(server_->admin_token());
    EXPECT_TRUE(admin->CreateToken(c2.get(), token, &issued).ok());
    if (token_id) *token_id = issued.token_id();
    return issued.token();
  }
  std::string SubmitJob(client::Client& client) {
    auto job = client.CreateJob("cup", {});
    EXPECT_TRUE(job.ok()) << job.status();
    for (const std::string& photo : photos_) {
      auto uploaded = client.UploadPhoto(job->job_id(), photo);
      EXPECT_TRUE(uploaded.ok()) << uploaded.status();
    }
    auto committed = client.CommitJob(job->job_id());
    EXPECT_TRUE(committed.ok()) << committed.status();
    return job->job_id();
  }

  fs::path dir_;
  std::vector<std::string> photos_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(ServiceIntegrationTest, FirstStartWritesAnAdminTokenReadableOnlyByItsOwner) {
  StartServer();
  struct stat st;
  ASSERT_EQ(::stat((dir_ / "data" / "admin.token").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  client::Client admin(server_->address(), server_->admin_token());
  auto info = admin.ServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_TRUE(info->admin());
  EXPECT_EQ(info->user(), "admin");
  // A restart keeps the same admin token (no second bootstrap).
  const std::string token = server_->admin_token();
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(WIFEXITED(server_->Kill(SIGTERM)));  // graceful: exits by itself
  const double shutdown_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // An idle client connection answers the server's GOAWAY ping only when its backup poller runs
  // (every 5 s in gRPC 1.51), so a graceful stop with an idle client takes up to ~5 s.
  std::cerr << "graceful shutdown took " << shutdown_s << " s\n";
  EXPECT_LT(shutdown_s, 10);
  StartServer();
  EXPECT_EQ(server_->admin_token(), token);
  EXPECT_TRUE(client::Client(server_->address(), token).ServerInfo().ok());
}

TEST_F(ServiceIntegrationTest, UsersAreIsolatedAndARevokedTokenIsUnauthenticated) {
  StartServer();
  std::string bob_token_id;
  client::Client alice(server_->address(), NewUser("alice"));
  client::Client bob(server_->address(), NewUser("bob", &bob_token_id));
  const std::string job_id = SubmitJob(alice);
  EXPECT_EQ(alice.GetJob(job_id).value().job().state(), v1::QUEUED);

  EXPECT_EQ(bob.GetJob(job_id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(bob.Watch(job_id, 0, [](const v1::JobEvent&) { return true; }).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(bob.CancelJob(job_id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(bob.ListArtifacts(job_id).status().code(), absl::StatusCode::kNotFound);
  v1::Artifact artifact;
  artifact.set_name("model.glb");
  EXPECT_EQ(bob.DownloadArtifact(job_id, artifact, (dir_ / "x").string()).code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(bob.DeleteJob(job_id).code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(bob.ListJobs().value().empty());

  auto admin = v1::Admin::NewStub(
      grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  v1::RevokeTokenRequest revoke;
  revoke.set_token_id(bob_token_id);
  v1::RevokeTokenResponse revoked;
  auto context = Ctx(server_->admin_token());
  ASSERT_TRUE(admin->RevokeToken(context.get(), revoke, &revoked).ok());
  EXPECT_EQ(bob.ListJobs().status().code(), absl::StatusCode::kUnauthenticated);
  // Alice's job is untouched.
  EXPECT_EQ(alice.GetJob(job_id).value().job().state(), v1::QUEUED);
}

TEST_F(ServiceIntegrationTest, UploadCutAtHalfResumesAndSendsOnlyTheRest) {
  StartServer();
  const std::string token = NewUser("alice");
  client::Client alice(server_->address(), token);
  auto job = alice.CreateJob("cut", {});
  ASSERT_TRUE(job.ok());
  const std::string data = Bytes(1'000'000, 9);
  const std::string path = WriteFile(dir_ / "big.jpg", data);
  {
    // A client that dies after half: header + 512 KiB, then the stream is cancelled.
    auto stub = v1::Reconstruction::NewStub(
        grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
    v1::UploadPhotoResponse response;
    auto context = Ctx(token);
    auto stream = stub->UploadPhoto(context.get(), &response);
    v1::UploadPhotoRequest header;
    header.mutable_header()->set_job_id(job->job_id());
    header.mutable_header()->set_name("big.jpg");
    header.mutable_header()->set_size_bytes(static_cast<int64_t>(data.size()));
    header.mutable_header()->set_sha256(common::Sha256Hex(data));
    ASSERT_TRUE(stream->Write(header));
    v1::UploadPhotoRequest chunk;
    chunk.set_chunk(data.substr(0, 512 << 10));
    ASSERT_TRUE(stream->Write(chunk));
    std::this_thread::sleep_for(300ms);  // let the server commit the chunk
    context->TryCancel();
    stream->Finish();
  }
  auto resumed = alice.UploadPhoto(job->job_id(), path);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed);
  EXPECT_EQ(resumed->sent_bytes, static_cast<int64_t>(data.size()) - (512 << 10));
  EXPECT_TRUE(resumed->photo.complete());
}

TEST_F(ServiceIntegrationTest, ServerKill9MidJobLosesNothingAndTheJobCompletes) {
  StartServer();
  const std::string token = NewUser("alice");
  auto alice = std::make_unique<client::Client>(server_->address(), token);
  const std::string job_id = SubmitJob(*alice);
  auto worker = std::make_unique<FakeWorker>(server_->address(), server_->worker_token());
  const std::optional<v1::Lease> lease = worker->Acquire();
  ASSERT_TRUE(lease.has_value());
  ASSERT_EQ(lease->job_id(), job_id);
  ASSERT_EQ(lease->photos_size(), 3);
  ASSERT_TRUE(worker->Heartbeat(*lease, 0.3).ok());
  const v1::Job before = alice->GetJob(job_id).value().job();

  // kill -9 and restart on the same data directory.
  EXPECT_TRUE(WIFSIGNALED(server_->Kill(SIGKILL)));
  StartServer();
  alice = std::make_unique<client::Client>(server_->address(), token);  // the token persisted
  const v1::GetJobResponse after = alice->GetJob(job_id, /*include_photos=*/true).value();
  EXPECT_EQ(after.job().state(), v1::RUNNING);
  EXPECT_EQ(after.job().attempt(), 1u);
  EXPECT_EQ(after.job().last_event_seq(), before.last_event_seq());
  ASSERT_EQ(after.photos_size(), 3);
  for (const v1::Photo& photo : after.photos()) EXPECT_TRUE(photo.complete());

  // The lease survived: the same attempt finishes the job.
  worker = std::make_unique<FakeWorker>(server_->address(), server_->worker_token());
  ASSERT_TRUE(worker->Heartbeat(*lease, 0.6).ok());
  ASSERT_TRUE(worker->Artifact(*lease, "model.glb", Bytes(300'000, 42)).ok());
  ASSERT_TRUE(worker->Artifact(*lease, "report.json", R"({"ok":true})").ok());
  ASSERT_TRUE(worker->Complete(*lease).ok());
  v1::JobState final_state = v1::JOB_STATE_UNSPECIFIED;
  ASSERT_TRUE(alice
                  ->Watch(job_id, before.last_event_seq(),
                          [&](const v1::JobEvent& e) {
                            if (e.has_state_change()) final_state = e.state_change().to();
                            return true;
                          })
                  .ok());
  EXPECT_EQ(final_state, v1::SUCCEEDED);
  EXPECT_EQ(alice->DownloadAll(job_id, (dir_ / "result").string()).value(), 2);
  EXPECT_TRUE(fs::exists(dir_ / "result" / "report.json"));
}

TEST_F(ServiceIntegrationTest, LostWorkerLeaseRequeuesAndRunsAsAttempt2) {
  StartServer({"--lease-seconds", "1"});
  const std::string token = NewUser("alice");
  client::Client alice(server_->address(), token);
  const std::string job_id = SubmitJob(alice);
  FakeWorker worker(server_->address(), server_->worker_token());
  const std::optional<v1::Lease> first = worker.Acquire();
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->attempt(), 1u);
  // The worker goes silent; the lease expires and the job is queued again.
  std::optional<v1::Lease> second;
  for (int i = 0; i < 10 && !second; ++i) second = worker.Acquire(1000);
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(second->job_id(), job_id);
  EXPECT_EQ(second->attempt(), 2u);
  // The old attempt is fenced off.
  EXPECT_EQ(worker.Heartbeat(*first, 0.5).error_code(), grpc::StatusCode::ABORTED);
  EXPECT_EQ(worker.Artifact(*first, "model.glb", "x").error_code(), grpc::StatusCode::ABORTED);
  ASSERT_TRUE(worker.Heartbeat(*second, 0.9).ok());
  const std::string glb = Bytes(2'500'000, 7);
  ASSERT_TRUE(worker.Artifact(*second, "model.glb", glb).ok());
  ASSERT_TRUE(worker.Complete(*second).ok());

  // The owner's watch from 0 sees the whole story once, ending in SUCCEEDED.
  std::vector<v1::JobState> states;
  int64_t previous = 0;
  bool ordered = true;
  auto last = alice.Watch(job_id, 0, [&](const v1::JobEvent& event) {
    ordered = ordered && event.seq() == previous + 1;
    previous = event.seq();
    if (event.has_state_change()) states.push_back(event.state_change().to());
    return true;
  });
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(states, (std::vector<v1::JobState>{v1::UPLOADING, v1::QUEUED, v1::RUNNING, v1::QUEUED,
                                               v1::RUNNING, v1::SUCCEEDED}));
  const v1::Job job = alice.GetJob(job_id).value().job();
  EXPECT_EQ(job.attempt(), 2u);
  EXPECT_EQ(job.state(), v1::SUCCEEDED);
  // Download into a directory; the bytes match.
  auto count = alice.DownloadAll(job_id, (dir_ / "result").string());
  ASSERT_TRUE(count.ok()) << count.status();
  EXPECT_EQ(*count, 1);
  std::ifstream in(dir_ / "result" / "model.glb", std::ios::binary);
  const std::string got((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(got, glb);
}

TEST_F(ServiceIntegrationTest, TwentyClientsUploadAndWatchAtOnce) {
  StartServer();
  constexpr int kClients = 20;
  std::vector<std::string> tokens;
  for (int u = 0; u < 4; ++u) tokens.push_back(NewUser("user" + std::to_string(u)));
  std::atomic<int> errors{0}, succeeded{0}, done_jobs{0};
  std::vector<std::string> first_errors(kClients);

  // Two fake workers finish whatever is queued.
  std::vector<std::thread> workers;
  for (int w = 0; w < 2; ++w) {
    workers.emplace_back([&] {
      FakeWorker worker(server_->address(), server_->worker_token());
      while (done_jobs.load() < kClients) {
        std::optional<v1::Lease> lease = worker.Acquire(300);
        if (!lease) continue;
        if (!worker.Heartbeat(*lease, 0.5).ok() ||
            !worker.Artifact(*lease, "model.glb", Bytes(100'000, 1)).ok() ||
            !worker.Complete(*lease).ok()) {
          ++errors;
        }
        ++done_jobs;
      }
    });
  }
  std::vector<std::thread> clients;
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&, c] {
      client::Client client(server_->address(), tokens[c % tokens.size()]);
      auto fail = [&](const absl::Status& s) {
        ++errors;
        first_errors[c] = s.ToString();
      };
      auto job = client.CreateJob("load-" + std::to_string(c), {});
      if (!job.ok()) return fail(job.status());
      for (int p = 0; p < 3; ++p) {
        const std::string path =
            WriteFile(dir_ / absl::StrCat("c", c, "_", p, ".jpg"), Bytes(200'000, 1000 * c + p));
        auto uploaded = client.UploadPhoto(job->job_id(), path);
        if (!uploaded.ok()) return fail(uploaded.status());
      }
      auto committed = client.CommitJob(job->job_id());
      if (!committed.ok()) return fail(committed.status());
      v1::JobState final_state = v1::JOB_STATE_UNSPECIFIED;
      auto watched = client.Watch(job->job_id(), 0, [&](const v1::JobEvent& e) {
        if (e.has_state_change()) final_state = e.state_change().to();
        return true;
      });
      if (!watched.ok()) return fail(watched.status());
      if (final_state == v1::SUCCEEDED) ++succeeded;
    });
  }
  for (auto& t : clients) t.join();
  for (auto& t : workers) t.join();
  for (const std::string& e : first_errors) EXPECT_TRUE(e.empty()) << e;
  EXPECT_EQ(errors.load(), 0);
  EXPECT_EQ(succeeded.load(), kClients);
}

TEST_F(ServiceIntegrationTest, TlsWithASelfSignedCertificate) {
  const std::string cert = (dir_ / "cert.pem").string();
  const std::string key = (dir_ / "key.pem").string();
  const std::string command =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=IP:127.0.0.1 -keyout " +
      key + " -out " + cert + " 2>/dev/null";
  if (std::system(command.c_str()) != 0) GTEST_SKIP() << "openssl cannot make a certificate";
  StartServer({"--tls-cert", cert, "--tls-key", key});
  std::ifstream in(cert);
  const std::string pem((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  client::Client secure(server_->address(), server_->admin_token(), pem);
  auto info = secure.ServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_TRUE(info->admin());
  client::Client plaintext(server_->address(), server_->admin_token());
  EXPECT_EQ(plaintext.ServerInfo().status().code(), absl::StatusCode::kUnavailable);
}

// Runs the CLI; returns its exit code and stdout.
int RunCli(const std::vector<std::string>& args, std::string* out) {
  std::string command = SVBRDF_CLI_BIN;
  for (const std::string& a : args) command += " '" + a + "'";
  command += " 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buffer;
  out->clear();
  while (size_t n = fread(buffer.data(), 1, buffer.size(), pipe)) out->append(buffer.data(), n);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST_F(ServiceIntegrationTest, CliSubmitStatusAndExitCodes) {
  StartServer();
  const std::string alice = NewUser("alice");
  const std::string bob = NewUser("bob");
  std::string out;
  ASSERT_EQ(RunCli({"--server", server_->address(), "--token", alice, "submit", photos_[0],
                    photos_[1], "--name", "mug"},
                   &out),
            0);
  const std::string job_id = out.substr(0, out.find('\n'));
  ASSERT_FALSE(job_id.empty());
  EXPECT_EQ(
      RunCli({"--server", server_->address(), "--token", alice, "--json", "status", job_id}, &out),
      0);
  EXPECT_NE(out.find("\"state\": \"QUEUED\""), std::string::npos) << out;
  EXPECT_NE(out.find("\"photo_count\": 2"), std::string::npos) << out;
  // Exit codes: 10 + gRPC code.
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", bob, "status", job_id}, &out),
            10 + 5);  // NOT_FOUND
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", "nope", "jobs"}, &out),
            10 + 16);  // UNAUTHENTICATED
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", alice, "cancel", job_id}, &out), 0);
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", alice, "watch", job_id}, &out), 4);
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", alice, "rm", job_id}, &out), 0);
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", alice, "jobs"}, &out), 0);
  EXPECT_TRUE(out.empty()) << out;
  // Admin commands: a user and a token from the CLI work; non-admins are refused.
  const std::string admin = server_->admin_token();
  EXPECT_EQ(
      RunCli({"--server", server_->address(), "--token", admin, "user", "add", "carol"}, &out), 0);
  ASSERT_EQ(
      RunCli({"--server", server_->address(), "--token", admin, "token", "create", "carol"}, &out),
      0);
  const std::string carol = out.substr(0, out.find('\n'));
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", carol, "jobs"}, &out), 0);
  EXPECT_EQ(RunCli({"--server", server_->address(), "--token", carol, "user", "ls"}, &out),
            10 + 7);  // PERMISSION_DENIED
}

}  // namespace
}  // namespace svbrdf
