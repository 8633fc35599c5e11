// Upload throughput of svbrdf.v1.Reconstruction/UploadPhoto (real stores: SQLite + disk blob
// store with sha256 verification, fsync and rename) against a raw gRPC client stream of the same
// bytes into a sink that discards them, both on loopback. Prints MiB/s and the ratio (goal:
// >= 0.8, docs/BENCHMARKS.md).
// Usage: upload_benchmark [MiB per upload, default 64] [repetitions, 3]
#include <grpcpp/grpcpp.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "common/hash/sha256.h"
#include "server/api/grpc_server.h"
#include "server/blobs/disk_blob_store.h"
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
  server->Shutdown(std::chrono::milliseconds(100));
  sink_server->Shutdown();
  fs::remove_all(dir);

  const double mb = static_cast<double>(data.size()) / (1 << 20);
  std::printf("upload of %zu MiB in 1 MiB chunks on loopback (best of %d)\n", mib, reps);
  std::printf("  raw gRPC stream into a sink:      %8.1f MiB/s\n", mb / raw_best);
  std::printf("  UploadPhoto (sha256+disk+SQLite): %8.1f MiB/s\n", mb / service_best);
  std::printf("  ratio: %.2f (goal >= 0.8)\n", raw_best / service_best);
  return 0;
}
