// The HTTP layer end to end in one process: the real server (cpp-httplib) on a loopback port,
// in-memory stores, cpp-httplib's client and a raw socket for a connection cut mid-upload; the
// worker side driven through ServiceCore.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "server/blobs/memory_blob_store.h"
#include "server/http/http_server.h"
#include "server/jobs/memory_job_store.h"
#include "server/testing/random_bytes.h"

namespace svbrdf::server {
namespace {

using nlohmann::json;

class HttpApiTest : public testing::Test {
 protected:
  void SetUp() override { Start(ServiceLimits{}, {}); }
  void TearDown() override {
    if (server_) server_->Shutdown();
    if (core_) core_->Stop();
  }

  void Start(ServiceLimits limits, std::vector<std::string> cors, int threads = 64) {
    if (server_) server_->Shutdown();
    core_ = std::make_unique<ServiceCore>(&jobs_, &blobs_, limits);
    core_->Start(100);
    if (alice_.empty()) {
      alice_user_ = jobs_.CreateUser("alice", Role::kUser).value();
      const User bob = jobs_.CreateUser("bob", Role::kUser).value();
      worker_ = jobs_.CreateUser("worker", Role::kWorker).value();
      alice_ = core_->IssueToken(alice_user_.id, "test").value();
      bob_ = core_->IssueToken(bob.id, "test").value();
      worker_token_ = core_->IssueToken(worker_.id, "test").value();
    }
    HttpServerOptions options;
    options.address = "127.0.0.1:0";
    options.cors_origins = std::move(cors);
    options.event_keepalive_ms = 200;
    options.threads = threads;
    server_ = HttpServer::Start(core_.get(), options).value();
    client_ = std::make_unique<httplib::Client>("127.0.0.1", server_->port());
    client_->set_read_timeout(std::chrono::seconds(20));
  }

  static httplib::Headers Auth(const std::string& token) {
    return {{"Authorization", "Bearer " + token}};
  }
  static httplib::Headers Tus(const std::string& token) {
    httplib::Headers headers = Auth(token);
    headers.emplace("Tus-Resumable", "1.0.0");
    return headers;
  }

  // A job of `token`'s user; its id.
  std::string CreateJob(const std::string& token) {
    auto reply = client_->Post("/v1/jobs", Auth(token), R"({"name": "cup"})", "application/json");
    EXPECT_TRUE(reply && reply->status == 201) << (reply ? reply->body : "no reply");
    return json::parse(reply->body)["jobId"].get<std::string>();
  }

  // tus creation; the upload's URL (empty on failure, `status` says why).
  std::string CreateUpload(const std::string& token, const std::string& job,
                           const std::string& name, const std::string& data,
                           int* status = nullptr) {
    httplib::Headers headers = Tus(token);
    headers.emplace("Upload-Length", std::to_string(data.size()));
    headers.emplace("Upload-Metadata",
                    absl::StrCat("filename ", absl::Base64Escape(name), ",sha256 ",
                                 absl::Base64Escape(common::Sha256Hex(data))));
    auto reply = client_->Post(absl::StrCat("/v1/jobs/", job, "/uploads"), headers, "",
                               "application/offset+octet-stream");
    if (status) *status = reply ? reply->status : -1;
    if (!reply || reply->status != 201) return "";
    return reply->get_header_value("Location");
  }

  httplib::Result PatchBytes(const std::string& token, const std::string& url, int64_t offset,
                             const std::string& bytes, const std::string& checksum = "") {
    httplib::Headers headers = Tus(token);
    headers.emplace("Upload-Offset", std::to_string(offset));
    if (!checksum.empty()) headers.emplace("Upload-Checksum", checksum);
    return client_->Patch(url, headers, bytes, "application/offset+octet-stream");
  }

  int64_t HeadOffset(const std::string& token, const std::string& url) {
    auto reply = client_->Head(url, Tus(token));
    if (!reply || reply->status != 200) return -1;
    return std::stoll(reply->get_header_value("Upload-Offset"));
  }

  // A PATCH of `bytes` declared in full whose connection closes after `sent` of them.
  void PatchCutShort(const std::string& token, const std::string& url, int64_t offset,
                     const std::string& bytes, size_t sent) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<uint16_t>(server_->port()));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
    const std::string head = absl::StrCat(
        "PATCH ", url, " HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer ", token,
        "\r\nTus-Resumable: 1.0.0\r\nUpload-Offset: ", offset,
        "\r\nContent-Type: application/offset+octet-stream\r\nContent-Length: ", bytes.size(),
        "\r\n\r\n");
    const std::string request = head + bytes.substr(0, sent);
    ASSERT_EQ(::send(fd, request.data(), request.size(), 0), static_cast<ssize_t>(request.size()));
    ::close(fd);
  }

  // The job through the worker side: leased, `progress` heartbeats, an artifact, completed.
  void RunJob(int64_t job_id, int progress, const std::string& artifact_bytes) {
    const Job leased = core_->AcquireLease(worker_, "w", 2000).value().value();
    ASSERT_EQ(leased.id, job_id);
    for (int i = 0; i < progress; ++i) {
      ASSERT_TRUE(
          core_
              ->Heartbeat(worker_, job_id, leased.attempt,
                          absl::StrCat(R"({"stage":"sfm","fraction":)", (i + 1.0) / progress, "}"),
                          {})
              .ok());
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    Artifact artifact{job_id,
                      leased.attempt,
                      "model.glb",
                      "model/gltf-binary",
                      static_cast<int64_t>(artifact_bytes.size()),
                      common::Sha256Hex(artifact_bytes)};
    auto upload = core_->BeginArtifactUpload(worker_, artifact).value();
    ASSERT_TRUE(upload.writer->Append(artifact_bytes).ok());
    ASSERT_TRUE(core_->FinishArtifactUpload(upload).ok());
    ASSERT_TRUE(core_->CompleteJob(worker_, job_id, leased.attempt).ok());
  }

  // Uploads `data` whole through tus; true on success.
  bool UploadWhole(const std::string& token, const std::string& job, const std::string& name,
                   const std::string& data) {
    const std::string url = CreateUpload(token, job, name, data);
    if (url.empty()) return false;
    auto reply = PatchBytes(token, url, 0, data);
    return reply && reply->status == 204 &&
           reply->get_header_value("Upload-Offset") == std::to_string(data.size());
  }

  MemoryJobStore jobs_;
  MemoryBlobStore blobs_;
  std::unique_ptr<ServiceCore> core_;
  std::unique_ptr<HttpServer> server_;
  std::unique_ptr<httplib::Client> client_;
  User alice_user_, worker_;
  std::string alice_, bob_, worker_token_;
};

TEST_F(HttpApiTest, NoOrBadTokenIs401) {
  auto reply = client_->Get("/v1/jobs");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->status, 401);
  EXPECT_EQ(reply->get_header_value("WWW-Authenticate"), "Bearer");
  const json error = json::parse(reply->body)["error"];
  EXPECT_EQ(error["status"], "UNAUTHENTICATED");
  EXPECT_FALSE(error["message"].get<std::string>().empty());
  EXPECT_EQ(client_->Get("/v1/jobs", Auth("svb_nonsense"))->status, 401);
}

TEST_F(HttpApiTest, JobsRoundTripInProtobufJson) {
  const std::string id = CreateJob(alice_);
  auto reply = client_->Get(absl::StrCat("/v1/jobs/", id, "?includePhotos=true"), Auth(alice_));
  ASSERT_EQ(reply->status, 200) << reply->body;
  const json got = json::parse(reply->body);
  EXPECT_EQ(got["job"]["jobId"], id);
  EXPECT_EQ(got["job"]["name"], "cup");
  EXPECT_EQ(got["job"]["state"], "UPLOADING");
  reply = client_->Get("/v1/jobs?pageSize=10&states=UPLOADING", Auth(alice_));
  ASSERT_EQ(reply->status, 200) << reply->body;
  EXPECT_EQ(json::parse(reply->body)["jobs"].size(), 1u);
  // Bad input is 400 naming what is wrong, never a crash or a 500.
  reply = client_->Post("/v1/jobs", Auth(alice_), "{\"name\": ", "application/json");
  EXPECT_EQ(reply->status, 400);
  EXPECT_NE(json::parse(reply->body)["error"]["message"].get<std::string>().find("JSON"),
            std::string::npos);
  EXPECT_EQ(client_->Get("/v1/jobs?pageSize=many", Auth(alice_))->status, 400);
  EXPECT_EQ(client_->Get("/v1/jobs?pageSize=5&_=1766400000", Auth(alice_))->status, 200);
  // A flash calibration is checked at create, naming the field.
  reply = client_->Post("/v1/jobs", Auth(alice_),
                        R"({"options": {"flashJson": "{\"falloff_exponent\": -2}"}})",
                        "application/json");
  EXPECT_EQ(reply->status, 400);
  EXPECT_NE(reply->body.find("flash_json"), std::string::npos) << reply->body;
  reply = client_->Post("/v1/jobs", Auth(alice_),
                        R"({"options": {"flashJson": "{\"intensity\": [2, 2, 2]}"}})",
                        "application/json");
  ASSERT_EQ(reply->status, 201) << reply->body;
  EXPECT_NE(json::parse(reply->body)["options"]["flashJson"].get<std::string>().find("intensity"),
            std::string::npos);
  EXPECT_EQ(client_->Get("/v1/jobs/abc", Auth(alice_))->status, 400);
  EXPECT_EQ(client_->Get("/v2/nothing", Auth(alice_))->status, 404);
  // Committing a job without photos is the wrong state: 400 with the reason.
  reply = client_->Post(absl::StrCat("/v1/jobs/", id, ":commit"), Auth(alice_), "", "");
  EXPECT_EQ(reply->status, 400) << reply->body;
  // A create retried with its requestId returns the first job.
  const std::string body = R"({"name": "cup", "requestId": "7d1e9c2a-retry"})";
  auto first = client_->Post("/v1/jobs", Auth(alice_), body, "application/json");
  auto again = client_->Post("/v1/jobs", Auth(alice_), body, "application/json");
  ASSERT_EQ(first->status, 201);
  EXPECT_EQ(json::parse(first->body)["jobId"], json::parse(again->body)["jobId"]);
  EXPECT_EQ(client_->Delete(absl::StrCat("/v1/jobs/", id), Auth(alice_))->status, 200);
  EXPECT_EQ(client_->Get(absl::StrCat("/v1/jobs/", id), Auth(alice_))->status, 404);
}

TEST_F(HttpApiTest, AnotherUsersJobIs404OnEveryRoute) {
  const std::string id = CreateJob(alice_);
  const std::string photo = test_support::RandomBytes(5000, 1);
  const std::string url = CreateUpload(alice_, id, "a.jpg", photo);
  ASSERT_FALSE(url.empty());
  const std::string job = absl::StrCat("/v1/jobs/", id);
  EXPECT_EQ(client_->Get(job, Auth(bob_))->status, 404);
  EXPECT_EQ(client_->Get(job + "/events", Auth(bob_))->status, 404);
  EXPECT_EQ(client_->Get(job + "/artifacts", Auth(bob_))->status, 404);
  EXPECT_EQ(client_->Get(job + "/artifacts/model.glb", Auth(bob_))->status, 404);
  EXPECT_EQ(client_->Post(job + ":commit", Auth(bob_), "", "")->status, 404);
  EXPECT_EQ(client_->Delete(job, Auth(bob_))->status, 404);
  EXPECT_EQ(client_->Head(url, Tus(bob_))->status, 404);
  auto patched = PatchBytes(bob_, url, 0, photo);
  ASSERT_TRUE(patched);
  EXPECT_EQ(patched->status, 404);
  int status = 0;
  EXPECT_TRUE(CreateUpload(bob_, id, "b.jpg", photo, &status).empty());
  EXPECT_EQ(status, 404);
  // Alice's bytes are untouched by all that.
  EXPECT_EQ(HeadOffset(alice_, url), 0);
  // A worker token is no user.
  EXPECT_EQ(client_->Post("/v1/jobs", Auth(worker_token_), "{}", "application/json")->status, 403);
  EXPECT_EQ(client_->Get("/v1/jobs", Auth(worker_token_))->status, 403);
}

TEST_F(HttpApiTest, LimitsMapTo413And429And507) {
  ServiceLimits limits;
  limits.max_photo_bytes = 100'000;
  limits.max_user_bytes = 150'000;
  limits.max_active_jobs_per_user = 1;
  Start(limits, {});
  const std::string id = CreateJob(alice_);
  int status = 0;
  EXPECT_TRUE(CreateUpload(alice_, id, "big.jpg", std::string(100'001, 'b'), &status).empty());
  EXPECT_EQ(status, 413);
  ASSERT_TRUE(UploadWhole(alice_, id, "a.jpg", test_support::RandomBytes(90'000, 2)));
  EXPECT_TRUE(
      CreateUpload(alice_, id, "b.jpg", test_support::RandomBytes(90'000, 3), &status).empty());
  EXPECT_EQ(status, 507);  // max_user_bytes
  auto reply = client_->Post(absl::StrCat("/v1/jobs/", id, ":commit"), Auth(alice_), "", "");
  ASSERT_EQ(reply->status, 200) << reply->body;
  const std::string second = CreateJob(alice_);
  ASSERT_TRUE(UploadWhole(alice_, second, "c.jpg", test_support::RandomBytes(10'000, 4)));
  reply = client_->Post(absl::StrCat("/v1/jobs/", second, ":commit"), Auth(alice_), "", "");
  EXPECT_EQ(reply->status, 429) << reply->body;
  EXPECT_EQ(json::parse(reply->body)["error"]["limit"], "max_active_jobs_per_user");
}

TEST_F(HttpApiTest, AnUploadCutMidFileResumesToTheRightBytes) {
  const std::string id = CreateJob(alice_);
  const std::string photo = test_support::RandomBytes(3'000'000, 5);
  const std::string url = CreateUpload(alice_, id, "IMG_1.jpg", photo);
  ASSERT_FALSE(url.empty());
  // OPTIONS says what the server speaks.
  auto options = client_->Options(absl::StrCat("/v1/jobs/", id, "/uploads"));
  EXPECT_EQ(options->get_header_value("Tus-Version"), "1.0.0");
  EXPECT_EQ(options->get_header_value("Tus-Checksum-Algorithm"), "sha256");

  PatchCutShort(alice_, url, 0, photo, 1'234'567);
  int64_t offset = -1;
  for (int i = 0; i < 100 && offset != 1'234'567; ++i) {  // the server sees the cut at once
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    offset = HeadOffset(alice_, url);
  }
  EXPECT_EQ(offset, 1'234'567);
  // A PATCH at another offset is a conflict that says where to go on.
  auto reply = PatchBytes(alice_, url, 0, photo);
  ASSERT_TRUE(reply) << "the 409 must reach a client that is still sending";
  EXPECT_EQ(reply->status, 409);
  EXPECT_EQ(reply->get_header_value("Upload-Offset"), "1234567");
  // A chunk whose checksum does not match keeps nothing.
  const std::string chunk = photo.substr(offset, 500'000);
  reply =
      PatchBytes(alice_, url, offset, chunk, "sha256 " + absl::Base64Escape(std::string(32, 'x')));
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->status, 460);
  EXPECT_EQ(HeadOffset(alice_, url), offset);
  const common::Sha256::Digest digest = [&] {
    common::Sha256 hasher;
    hasher.Update(chunk);
    return hasher.Final();
  }();
  reply = PatchBytes(alice_, url, offset, chunk,
                     "sha256 " + absl::Base64Escape(std::string(digest.begin(), digest.end())));
  ASSERT_EQ(reply->status, 204) << reply->body;
  offset += static_cast<int64_t>(chunk.size());
  reply = PatchBytes(alice_, url, offset, photo.substr(offset));
  ASSERT_EQ(reply->status, 204) << reply->body;
  EXPECT_EQ(reply->get_header_value("Upload-Offset"), std::to_string(photo.size()));

  const std::vector<Photo> photos = core_->ListPhotos(alice_user_, std::stoll(id)).value();
  ASSERT_EQ(photos.size(), 1u);
  EXPECT_TRUE(photos[0].complete());
  EXPECT_EQ(photos[0].sha256, common::Sha256Hex(photo));
  EXPECT_EQ(core_->ReadBlob(photos[0].sha256, 0, 4'000'000).value(), photo);
  auto metrics = client_->Get("/metrics");
  EXPECT_NE(metrics->body.find(absl::StrCat("svbrdf_http_upload_bytes_total ", photo.size())),
            std::string::npos)
      << metrics->body;
}

TEST_F(HttpApiTest, EventStreamResumesWithLastEventIdLosingAndRepeatingNothing) {
  const std::string id = CreateJob(alice_);
  ASSERT_TRUE(UploadWhole(alice_, id, "a.jpg", test_support::RandomBytes(2000, 6)));
  ASSERT_EQ(client_->Post(absl::StrCat("/v1/jobs/", id, ":commit"), Auth(alice_), "", "")->status,
            200);
  const std::string artifact = test_support::RandomBytes(10'000, 7);
  std::thread worker([&] { RunJob(std::stoll(id), 30, artifact); });

  // Reads the stream after `last`, hanging up after `max_events` (0: until it ends).
  std::vector<int64_t> seqs;
  const auto read = [&](int64_t last, size_t max_events) {
    httplib::Headers headers = Auth(alice_);
    headers.emplace("Accept", "text/event-stream");
    if (last > 0) headers.emplace("Last-Event-ID", std::to_string(last));
    std::string buffer;
    size_t got = 0;
    auto reply = client_->Get(absl::StrCat("/v1/jobs/", id, "/events"), headers,
                              [&](const char* data, size_t size) {
                                buffer.append(data, size);
                                size_t end;
                                while ((end = buffer.find("\n\n")) != std::string::npos) {
                                  const std::string frame = buffer.substr(0, end);
                                  buffer.erase(0, end + 2);
                                  if (frame.rfind("id: ", 0) != 0) continue;  // keepalive
                                  seqs.push_back(std::stoll(frame.substr(4)));
                                  ++got;
                                }
                                return max_events == 0 || got < max_events;
                              });
    return reply ? reply->status : -1;
  };
  read(0, 5);
  ASSERT_EQ(seqs.size(), 5u);
  read(seqs.back(), 7);
  ASSERT_EQ(seqs.size(), 12u);
  EXPECT_EQ(read(seqs.back(), 0), 200);
  worker.join();
  // 1, 2, ..., last: none lost, none repeated, and the job's last event is the last one read.
  const Job job = core_->GetJob(alice_user_, std::stoll(id)).value();
  ASSERT_EQ(static_cast<int64_t>(seqs.size()), job.last_event_seq);
  for (size_t i = 0; i < seqs.size(); ++i) EXPECT_EQ(seqs[i], static_cast<int64_t>(i + 1));
  EXPECT_EQ(job.state, JobState::kSucceeded);
  // Done and read: a reconnect is told to stop (204), and the JSON list holds the same events.
  EXPECT_EQ(read(seqs.back(), 0), 204);
  auto list = client_->Get(absl::StrCat("/v1/jobs/", id, "/events?afterSeq=10"), Auth(alice_));
  ASSERT_EQ(list->status, 200);
  EXPECT_EQ(static_cast<int64_t>(json::parse(list->body)["events"].size()),
            job.last_event_seq - 10);

  // The artifact, whole and by Range.
  auto whole = client_->Get(absl::StrCat("/v1/jobs/", id, "/artifacts/model.glb"), Auth(alice_));
  ASSERT_EQ(whole->status, 200);
  EXPECT_EQ(whole->body, artifact);
  httplib::Headers range = Auth(alice_);
  range.emplace("Range", "bytes=1000-1999");
  auto part = client_->Get(absl::StrCat("/v1/jobs/", id, "/artifacts/model.glb"), range);
  ASSERT_EQ(part->status, 206);
  EXPECT_EQ(part->body, artifact.substr(1000, 1000));
  EXPECT_EQ(
      client_->Get(absl::StrCat("/v1/jobs/", id, "/artifacts/none.png"), Auth(alice_))->status,
      404);
}

TEST_F(HttpApiTest, EventStreamsTakeAtMostHalfTheThreads) {
  Start(ServiceLimits{}, {}, 4);
  const std::string id = CreateJob(alice_);
  httplib::Headers headers = Auth(alice_);
  headers.emplace("Accept", "text/event-stream");
  std::atomic<bool> stop{false};
  std::vector<std::thread> watchers;
  for (int i = 0; i < 2; ++i) {
    watchers.emplace_back([&] {
      httplib::Client client("127.0.0.1", server_->port());
      client.Get(absl::StrCat("/v1/jobs/", id, "/events"), headers,
                 [&](const char*, size_t) { return !stop.load(); });
    });
  }
  std::string metrics;
  for (int i = 0; i < 100 && metrics.find("svbrdf_http_active_streams 2") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    metrics = client_->Get("/metrics")->body;
  }
  EXPECT_NE(metrics.find("svbrdf_http_active_streams 2"), std::string::npos) << metrics;
  // A third stream waits its turn; plain calls still get through.
  auto third = client_->Get(absl::StrCat("/v1/jobs/", id, "/events"), headers);
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 503);
  EXPECT_EQ(third->get_header_value("Retry-After"), "5");
  EXPECT_EQ(client_->Get(absl::StrCat("/v1/jobs/", id), Auth(alice_))->status, 200);
  stop = true;  // the watchers hang up at their next keepalive (200 ms)
  for (std::thread& t : watchers) t.join();
}

TEST_F(HttpApiTest, CorsOnlyForTheNamedOrigins) {
  httplib::Headers from = Auth(alice_);
  from.emplace("Origin", "https://app.example.com");
  auto reply = client_->Get("/v1/jobs", from);
  EXPECT_FALSE(reply->has_header("Access-Control-Allow-Origin"));
  Start(ServiceLimits{}, {"https://app.example.com"});
  reply = client_->Get("/v1/jobs", from);
  EXPECT_EQ(reply->get_header_value("Access-Control-Allow-Origin"), "https://app.example.com");
  httplib::Headers preflight = {{"Origin", "https://app.example.com"},
                                {"Access-Control-Request-Method", "PATCH"}};
  reply = client_->Options("/v1/jobs/1/uploads/00", preflight);
  EXPECT_EQ(reply->status, 204);
  EXPECT_NE(reply->get_header_value("Access-Control-Allow-Headers").find("Upload-Offset"),
            std::string::npos);
  preflight = {{"Origin", "https://evil.example.com"}, {"Access-Control-Request-Method", "GET"}};
  EXPECT_EQ(client_->Options("/v1/jobs", preflight)->status, 403);
}

TEST_F(HttpApiTest, HealthAndMetrics) {
  auto health = client_->Get("/healthz");
  EXPECT_EQ(health->status, 200);
  CreateJob(alice_);
  auto metrics = client_->Get("/metrics");
  ASSERT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->body.find("svbrdf_jobs{state=\"queued\"} 0"), std::string::npos);
  EXPECT_NE(metrics->body.find("svbrdf_jobs{state=\"uploading\"} 1"), std::string::npos)
      << metrics->body;
  EXPECT_NE(metrics->body.find("svbrdf_jobs{state=\"cancelled\"} 0"), std::string::npos);
  EXPECT_NE(metrics->body.find("# TYPE svbrdf_http_requests_total counter"), std::string::npos);
  // Per-stage samples appear once a stage has finished (ServiceCore's test adds them up).
  EXPECT_NE(metrics->body.find("# TYPE svbrdf_stage_seconds_total counter"), std::string::npos);
}

}  // namespace
}  // namespace svbrdf::server
