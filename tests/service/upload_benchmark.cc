// Upload throughput of svbrdf.v1.Reconstruction/UploadPhoto (real stores: SQLite + disk blob
// store with sha256 verification, fsync and rename) against a raw gRPC client stream of the same
// bytes into a sink that discards them, and of the HTTP layer's tus upload (one POST, one PATCH of
// the whole photo) against UploadPhoto, all on loopback; then the delay from a worker's heartbeat
// to its progress event at an SSE client. Prints MiB/s, the ratios (goal: >= 0.8 each,
// docs/BENCHMARKS.md) and the delays.
// Usage: upload_benchmark [MiB per upload, default 64] [repetitions, 3]
#include <grpcpp/grpcpp.h>
#include <httplib.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "server/api/grpc_server.h"
#include "server/blobs/disk_blob_store.h"
#include "server/http/http_server.h"
#include "server/jobs/sqlite_job_store.h"
#include "svbrdf/bench/bench_sink.grpc.pb.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"

namespace {

namespace fs = std::filesystem;
using svbrdf::bench::Chunk;
using svbrdf::bench::Received;
constexpr size_t kChunk = 1 << 20;

class SinkService final : public svbrdf::bench::Sink::Service {
  grpc::Status Upload(grpc::ServerContext*, grpc::ServerReader<Chunk>* reader,
                      Received* response) override {
    Chunk chunk;
    int64_t bytes = 0;
    while (reader->Read(&chunk)) bytes += static_cast<int64_t>(chunk.data().size());
    response->set_bytes(bytes);
    return grpc::Status::OK;
  }
};

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// One photo through tus: creation, then a single PATCH of all of it. False on any failure.
bool TusUpload(httplib::Client& client, const std::string& token, const std::string& job_id,
               const std::string& data, const std::string& sha) {
  httplib::Headers headers = {{"Authorization", "Bearer " + token}, {"Tus-Resumable", "1.0.0"}};
  httplib::Headers create = headers;
  create.emplace("Upload-Length", std::to_string(data.size()));
  create.emplace("Upload-Metadata", absl::StrCat("filename ", absl::Base64Escape("photo.jpg"),
                                                 ",sha256 ", absl::Base64Escape(sha)));
  auto created = client.Post(absl::StrCat("/v1/jobs/", job_id, "/uploads"), create, "", "");
  if (!created || created->status != 201) return false;
  headers.emplace("Upload-Offset", "0");
  auto patched = client.Patch(created->get_header_value("Location"), headers, data,
                              "application/offset+octet-stream");
  return patched && patched->status == 204 &&
         patched->get_header_value("Upload-Offset") == std::to_string(data.size());
}

// Milliseconds from each of `count` worker heartbeats (with progress) to its event arriving at an
// SSE client of the job, sorted.
std::vector<double> EventDelays(svbrdf::server::ServiceCore& core, int http_port,
                                const std::string& token, const svbrdf::server::User& owner,
                                const svbrdf::server::User& worker, int64_t job_id, int attempt,
                                int count) {
  using Clock = std::chrono::steady_clock;
  std::vector<Clock::time_point> sent(count + 1), seen(count + 1);
  int received = 0;
  std::thread reader([&] {
    httplib::Client client("127.0.0.1", http_port);
    client.set_read_timeout(std::chrono::seconds(30));
    const int64_t after = core.GetJob(owner, job_id).value().last_event_seq;
    std::string buffer;
    client.Get(absl::StrCat("/v1/jobs/", job_id, "/events"),
               {{"Authorization", "Bearer " + token},
                {"Accept", "text/event-stream"},
                {"Last-Event-ID", std::to_string(after)}},
               [&](const char* bytes, size_t size) {
                 buffer.append(bytes, size);
                 for (size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
                   if (buffer.rfind("id: ", 0) == 0 && received < count)
                     seen[++received] = Clock::now();
                   buffer.erase(0, end + 2);
                 }
                 return received < count;
               });
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the stream is open
  for (int i = 1; i <= count; ++i) {
    sent[i] = Clock::now();
    (void)core.Heartbeat(worker, job_id, attempt,
                         absl::StrCat(R"({"stage":"sfm","fraction":)", 1.0 * i / count, "}"), {});
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  reader.join();
  std::vector<double> delays;
  for (int i = 1; i <= received; ++i) {
    delays.push_back(std::chrono::duration<double, std::milli>(seen[i] - sent[i]).count());
  }
  std::sort(delays.begin(), delays.end());
  return delays;
}

}  // namespace

int main(int argc, char** argv) {
  const size_t mib = argc > 1 ? std::stoul(argv[1]) : 64;
  const int reps = argc > 2 ? std::stoi(argv[2]) : 3;
  std::string data(mib << 20, '\0');
  uint32_t x = 12345;
  for (char& c : data) {
    x = x * 1664525u + 1013904223u;
    c = static_cast<char>(x >> 24);
  }

  // Baseline: raw stream into the sink.
  SinkService sink;
  grpc::ServerBuilder builder;
  int sink_port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &sink_port);
  builder.RegisterService(&sink);
  builder.SetMaxReceiveMessageSize(2 << 20);
  auto sink_server = builder.BuildAndStart();
  auto sink_stub = svbrdf::bench::Sink::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string(sink_port), grpc::InsecureChannelCredentials()));
  double raw_best = 1e9;
  for (int r = 0; r < reps; ++r) {
    const auto start = std::chrono::steady_clock::now();
    grpc::ClientContext context;
    Received received;
    auto writer = sink_stub->Upload(&context, &received);
    for (size_t pos = 0; pos < data.size(); pos += kChunk) {
      Chunk chunk;
      chunk.set_data(data.data() + pos, std::min(kChunk, data.size() - pos));
      writer->Write(chunk);
    }
    writer->WritesDone();
    if (!writer->Finish().ok()) return 1;
    raw_best = std::min(raw_best, Seconds(start));
  }

  // The service, with its real stores in a temporary data directory.
  const fs::path dir = fs::temp_directory_path() / ("upload_benchmark_" + std::to_string(getpid()));
  fs::create_directories(dir);
  auto jobs = svbrdf::server::SqliteJobStore::Open((dir / "jobs.db").string()).value();
  auto blobs = svbrdf::server::DiskBlobStore::Open((dir / "blobs").string()).value();
  svbrdf::server::ServiceLimits limits;
  limits.max_photo_bytes = static_cast<int64_t>(data.size());
  svbrdf::server::ServiceCore core(jobs.get(), blobs.get(), limits);
  const auto user = jobs->CreateUser("bench", svbrdf::server::Role::kUser).value();
  const std::string token = core.IssueToken(user.id, "bench").value();
  auto server = svbrdf::server::GrpcServer::Start(&core, "127.0.0.1:0").value();
  auto stub = svbrdf::v1::Reconstruction::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string(server->port()), grpc::InsecureChannelCredentials()));
  double service_best = 1e9;
  for (int r = 0; r < reps; ++r) {
    // Different bytes each time (first byte), so that nothing is deduplicated.
    data[0] = static_cast<char>(r);
    const std::string sha = svbrdf::common::Sha256Hex(data);  // client side, not timed
    grpc::ClientContext create_context;
    create_context.AddMetadata("authorization", "Bearer " + token);
    svbrdf::v1::Job job;
    if (!stub->CreateJob(&create_context, {}, &job).ok()) return 1;
    const auto start = std::chrono::steady_clock::now();
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer " + token);
    svbrdf::v1::UploadPhotoResponse response;
    auto writer = stub->UploadPhoto(&context, &response);
    svbrdf::v1::UploadPhotoRequest header;
    header.mutable_header()->set_job_id(job.job_id());
    header.mutable_header()->set_name("photo.jpg");
    header.mutable_header()->set_size_bytes(static_cast<int64_t>(data.size()));
    header.mutable_header()->set_sha256(sha);
    writer->Write(header);
    for (size_t pos = 0; pos < data.size(); pos += kChunk) {
      svbrdf::v1::UploadPhotoRequest chunk;
      chunk.set_chunk(data.data() + pos, std::min(kChunk, data.size() - pos));
      writer->Write(chunk);
    }
    writer->WritesDone();
    const grpc::Status status = writer->Finish();
    if (!status.ok() || !response.photo().complete()) {
      std::fprintf(stderr, "upload failed: %s\n", status.error_message().c_str());
      return 1;
    }
    service_best = std::min(service_best, Seconds(start));
  }

  // The same bytes through the HTTP layer's tus upload.
  svbrdf::server::HttpServerOptions http_options;
  http_options.address = "127.0.0.1:0";
  auto http = svbrdf::server::HttpServer::Start(&core, http_options).value();
  httplib::Client client("127.0.0.1", http->port());
  client.set_read_timeout(std::chrono::seconds(120));
  client.set_write_timeout(std::chrono::seconds(120));
  double http_best = 1e9;
  for (int r = 0; r < reps; ++r) {
    data[0] = static_cast<char>(100 + r);
    const std::string sha = svbrdf::common::Sha256Hex(data);
    const svbrdf::server::Job job = core.CreateJob(user, "http", {}, 0).value();
    const auto start = std::chrono::steady_clock::now();
    if (!TusUpload(client, token, std::to_string(job.id), data, sha)) {
      std::fprintf(stderr, "tus upload failed\n");
      return 1;
    }
    http_best = std::min(http_best, Seconds(start));
  }

  // Event delay: a leased job's heartbeats seen by an SSE client.
  const auto worker = jobs->CreateUser("bench-worker", svbrdf::server::Role::kWorker).value();
  const svbrdf::server::Job last = core.ListJobs(user, {}, false).value().jobs.front();
  if (!core.CommitJob(user, last.id).ok()) return 1;
  const svbrdf::server::Job leased = core.AcquireLease(worker, "bench", 1000).value().value();
  const std::vector<double> delays =
      EventDelays(core, http->port(), token, user, worker, leased.id, leased.attempt, 200);
  http->Shutdown();
  server->Shutdown(std::chrono::milliseconds(100));
  sink_server->Shutdown();
  fs::remove_all(dir);

  const double mb = static_cast<double>(data.size()) / (1 << 20);
  std::printf("upload of %zu MiB in 1 MiB chunks on loopback (best of %d)\n", mib, reps);
  std::printf("  raw gRPC stream into a sink:      %8.1f MiB/s\n", mb / raw_best);
  std::printf("  UploadPhoto (sha256+disk+SQLite): %8.1f MiB/s\n", mb / service_best);
  std::printf("  tus POST + PATCH over HTTP:        %8.1f MiB/s\n", mb / http_best);
  std::printf("  ratio UploadPhoto / raw stream: %.2f (goal >= 0.8)\n", raw_best / service_best);
  std::printf("  ratio HTTP tus / UploadPhoto:   %.2f (goal >= 0.8)\n", service_best / http_best);
  if (delays.empty()) {
    std::fprintf(stderr, "no event reached the SSE client\n");
    return 1;
  }
  std::printf(
      "heartbeat -> SSE client, %zu progress events: median %.2f ms, p99 %.2f ms, max %.2f ms\n",
      delays.size(), delays[delays.size() / 2], delays[delays.size() * 99 / 100], delays.back());
  return 0;
}
