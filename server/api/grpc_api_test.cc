// The gRPC layer end to end in one process: real server on a loopback port, in-memory stores,
// a fake worker driving a job through WorkerService.
#include <google/protobuf/descriptor.pb.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <future>
#include <iostream>
#include <set>
#include <thread>

#include "common/hash/sha256.h"
#include "grpc/reflection/v1/reflection.grpc.pb.h"
#include "server/api/grpc_server.h"
#include "server/blobs/memory_blob_store.h"
#include "server/jobs/memory_job_store.h"
#include "server/testing/random_bytes.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"
#include "svbrdf/v1/worker.grpc.pb.h"

namespace svbrdf::server {
namespace {

std::string Bytes(size_t n, int seed) { return server::test_support::RandomBytes(n, seed); }

class GrpcApiTest : public testing::Test {
 protected:
  void SetUp() override {
    core_ = std::make_unique<ServiceCore>(&jobs_, &blobs_, ServiceLimits{});
    core_->Start(100);
    const User alice = jobs_.CreateUser("alice", Role::kUser).value();
    const User bob = jobs_.CreateUser("bob", Role::kUser).value();
    const User worker = jobs_.CreateUser("worker", Role::kWorker).value();
    alice_token_ = core_->IssueToken(alice.id, "test").value();
    bob_token_ = core_->IssueToken(bob.id, "test").value();
    worker_token_ = core_->IssueToken(worker.id, "test").value();
    server_ = GrpcServer::Start(core_.get(), "127.0.0.1:0").value();
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()),
                                   grpc::InsecureChannelCredentials());
    api_ = v1::Reconstruction::NewStub(channel_);
    workers_ = v1::WorkerService::NewStub(channel_);
  }
  void TearDown() override { server_->Shutdown(std::chrono::milliseconds(500)); }

  std::unique_ptr<grpc::ClientContext> Ctx(const std::string& token) {
    auto context = std::make_unique<grpc::ClientContext>();
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    return context;
  }

  v1::Job CreateJob(const std::string& token) {
    v1::CreateJobRequest request;
    request.set_name("cup");
    v1::Job job;
    auto context = Ctx(token);
    EXPECT_TRUE(api_->CreateJob(context.get(), request, &job).ok());
    return job;
  }

  // Sends `data[offset, end)` in 64 KiB chunks after the header; returns the final status.
  grpc::Status Upload(const std::string& token, const std::string& job_id, const std::string& name,
                      const std::string& data, const std::string& sha, int64_t offset, size_t end,
                      v1::UploadPhotoResponse* response) {
    auto context = Ctx(token);
    auto stream = api_->UploadPhoto(context.get(), response);
    v1::UploadPhotoRequest header;
    header.mutable_header()->set_job_id(job_id);
    header.mutable_header()->set_name(name);
    header.mutable_header()->set_size_bytes(static_cast<int64_t>(data.size()));
    header.mutable_header()->set_sha256(sha);
    header.mutable_header()->set_write_offset(offset);
    stream->Write(header);
    for (size_t pos = static_cast<size_t>(offset); pos < end; pos += 65536) {
      v1::UploadPhotoRequest chunk;
      chunk.set_chunk(data.substr(pos, std::min<size_t>(65536, end - pos)));
      if (!stream->Write(chunk)) break;
    }
    stream->WritesDone();
    grpc::Status status = stream->Finish();
    if (!status.ok()) std::cerr << "upload " << name << ": " << status.error_message() << "\n";
    return status;
  }

  grpc::Status UploadAll(const std::string& token, const std::string& job_id,
                         const std::string& name, const std::string& data) {
    v1::UploadPhotoResponse response;
    return Upload(token, job_id, name, data, common::Sha256Hex(data), 0, data.size(), &response);
  }

  grpc::StatusCode GetJobCode(const std::string& token, const std::string& job_id) {
    v1::GetJobRequest request;
    request.set_job_id(job_id);
    v1::GetJobResponse response;
    auto context = Ctx(token);
    return api_->GetJob(context.get(), request, &response).error_code();
  }

  std::vector<v1::JobEvent> Watch(const std::string& token, const std::string& job_id,
                                  int64_t after_seq, grpc::Status* status) {
    v1::WatchJobRequest request;
    request.set_job_id(job_id);
    request.set_after_seq(after_seq);
    request.set_until_terminal(true);
    auto context = Ctx(token);
    auto reader = api_->WatchJob(context.get(), request);
    std::vector<v1::JobEvent> events;
    v1::JobEvent event;
    while (reader->Read(&event)) events.push_back(event);
    *status = reader->Finish();
    return events;
  }

  MemoryJobStore jobs_;
  MemoryBlobStore blobs_;
  std::unique_ptr<ServiceCore> core_;
  std::unique_ptr<GrpcServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Reconstruction::Stub> api_;
  std::unique_ptr<v1::WorkerService::Stub> workers_;
  std::string alice_token_, bob_token_, worker_token_;
};

TEST_F(GrpcApiTest, AuthenticationIsRequired) {
  v1::ServerInfoRequest request;
  v1::ServerInfoResponse response;
  auto none = Ctx("");
  EXPECT_EQ(api_->ServerInfo(none.get(), request, &response).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  auto bad = Ctx("svb_wrong");
  EXPECT_EQ(api_->ServerInfo(bad.get(), request, &response).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  auto good = Ctx(alice_token_);
  ASSERT_TRUE(api_->ServerInfo(good.get(), request, &response).ok());
  EXPECT_EQ(response.user(), "alice");
  EXPECT_FALSE(response.admin());
  EXPECT_EQ(response.limits().max_chunk_bytes(), 1 << 20);
  EXPECT_FALSE(response.version().empty());
  // A user may not act as a worker.
  v1::AcquireLeaseRequest lease_request;
  lease_request.set_worker_id("w");
  v1::AcquireLeaseResponse lease;
  auto as_alice = Ctx(alice_token_);
  EXPECT_EQ(workers_->AcquireLease(as_alice.get(), lease_request, &lease).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(GrpcApiTest, HealthAndReflectionAreOn) {
  grpc::GenericStub generic(channel_);
  grpc::ByteBuffer request;  // HealthCheckRequest{service: ""} serialises to nothing
  grpc::Slice empty("", 0);
  request = grpc::ByteBuffer(&empty, 1);
  grpc::ByteBuffer response;
  grpc::ClientContext context;
  std::promise<grpc::Status> done;
  generic.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request,
                    &response, [&](grpc::Status s) { done.set_value(s); });
  ASSERT_TRUE(done.get_future().get().ok());
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));  // status: SERVING
}

// Calls `method` with raw request bytes through a generic stub.
grpc::Status RawCall(const std::shared_ptr<grpc::Channel>& channel, const std::string& method,
                     const std::string& token, const std::string& bytes, std::string* reply) {
  grpc::GenericStub generic(channel);
  grpc::Slice slice(bytes);
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  grpc::ClientContext context;
  if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  std::promise<grpc::Status> done;
  generic.UnaryCall(&context, method, grpc::StubOptions(), &request, &response,
                    [&](grpc::Status s) { done.set_value(s); });
  grpc::Status status = done.get_future().get();
  if (status.ok() && reply != nullptr) {
    std::vector<grpc::Slice> slices;
    (void)response.Dump(&slices);
    reply->clear();
    for (const auto& s : slices) reply->append(reinterpret_cast<const char*>(s.begin()), s.size());
  }
  return status;
}

TEST_F(GrpcApiTest, HealthAnswersForEachServiceByName) {
  for (const std::string service :
       {"svbrdf.v1.Reconstruction", "svbrdf.v1.WorkerService", "svbrdf.v1.Admin"}) {
    std::string request = "\x0a";
    request.push_back(static_cast<char>(service.size()));
    request += service;  // HealthCheckRequest{service}
    std::string reply;
    const grpc::Status status =
        RawCall(channel_, "/grpc.health.v1.Health/Check", "", request, &reply);
    ASSERT_TRUE(status.ok()) << service << ": " << status.error_message();
    EXPECT_EQ(reply, std::string("\x08\x01", 2)) << service;  // SERVING
  }
  EXPECT_EQ(
      RawCall(channel_, "/grpc.health.v1.Health/Check", "", std::string("\x0a\x03xyz", 5), nullptr)
          .error_code(),
      grpc::StatusCode::NOT_FOUND);
}

TEST_F(GrpcApiTest, ReflectionV1ListsServicesAndServesTheirFiles) {
  namespace refl = ::grpc::reflection::v1;
  auto stub = refl::ServerReflection::NewStub(channel_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = stub->ServerReflectionInfo(&context);
  refl::ServerReflectionRequest list;
  list.set_list_services("");
  ASSERT_TRUE(stream->Write(list));
  refl::ServerReflectionResponse listed;
  ASSERT_TRUE(stream->Read(&listed));
  std::set<std::string> names;
  for (const auto& service : listed.list_services_response().service()) {
    names.insert(service.name());
  }
  for (const char* name : {"svbrdf.v1.Reconstruction", "svbrdf.v1.WorkerService", "svbrdf.v1.Admin",
                           "grpc.reflection.v1.ServerReflection"}) {
    EXPECT_TRUE(names.count(name)) << name;
  }
  refl::ServerReflectionRequest by_symbol;
  by_symbol.set_file_containing_symbol("svbrdf.v1.Reconstruction.UploadPhoto");
  ASSERT_TRUE(stream->Write(by_symbol));
  refl::ServerReflectionResponse files;
  ASSERT_TRUE(stream->Read(&files));
  ASSERT_GE(files.file_descriptor_response().file_descriptor_proto_size(), 1);
  google::protobuf::FileDescriptorProto file;
  ASSERT_TRUE(file.ParseFromString(files.file_descriptor_response().file_descriptor_proto(0)));
  EXPECT_EQ(file.name(), "svbrdf/v1/reconstruction.proto");
  EXPECT_EQ(file.package(), "svbrdf.v1");
  refl::ServerReflectionRequest unknown;
  unknown.set_file_by_filename("no/such.proto");
  ASSERT_TRUE(stream->Write(unknown));
  refl::ServerReflectionResponse error;
  ASSERT_TRUE(stream->Read(&error));
  EXPECT_EQ(error.error_response().error_code(), static_cast<int>(grpc::StatusCode::NOT_FOUND));
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(GrpcApiTest, GarbageRequestBytesAreInvalidArgument) {
  const grpc::Status status = RawCall(channel_, "/svbrdf.v1.Reconstruction/GetJob", alice_token_,
                                      std::string("\xff\xff\xff\xff\xff", 5), nullptr);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find("GetJob"), std::string::npos) << status.error_message();
}

TEST_F(GrpcApiTest, AWorkerTokenCannotCallTheUserApi) {
  v1::CreateJobRequest create;
  v1::Job job;
  auto c1 = Ctx(worker_token_);
  EXPECT_EQ(api_->CreateJob(c1.get(), create, &job).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  v1::ListJobsRequest list;
  v1::ListJobsResponse jobs;
  auto c2 = Ctx(worker_token_);
  EXPECT_EQ(api_->ListJobs(c2.get(), list, &jobs).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  v1::ServerInfoRequest info;
  v1::ServerInfoResponse info_response;
  auto c3 = Ctx(worker_token_);
  EXPECT_EQ(api_->ServerInfo(c3.get(), info, &info_response).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(GrpcApiTest, AHeaderCopiedFromAnotherUsersPhotoGetsNoBytes) {
  const v1::Job alices = CreateJob(alice_token_);
  const std::string photo = Bytes(150'000, 7);
  const std::string sha = common::Sha256Hex(photo);
  ASSERT_TRUE(UploadAll(alice_token_, alices.job_id(), "IMG_0001.jpg", photo).ok());

  // Bob's stream carries only the header of Alice's photo.
  const v1::Job bobs = CreateJob(bob_token_);
  v1::UploadPhotoResponse response;
  ASSERT_TRUE(Upload(bob_token_, bobs.job_id(), "IMG_0001.jpg", photo, sha, 0, 0, &response).ok());
  EXPECT_FALSE(response.deduplicated());
  EXPECT_FALSE(response.photo().complete());
  EXPECT_EQ(response.photo().committed_bytes(), 0);
  v1::CommitJobRequest commit;
  commit.set_job_id(bobs.job_id());
  v1::Job committed;
  auto context = Ctx(bob_token_);
  EXPECT_EQ(api_->CommitJob(context.get(), commit, &committed).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  // Alice's own second copy is deduplicated: her bytes are stored.
  const v1::Job alices2 = CreateJob(alice_token_);
  ASSERT_TRUE(
      Upload(alice_token_, alices2.job_id(), "again.jpg", photo, sha, 0, 0, &response).ok());
  EXPECT_TRUE(response.deduplicated());
  EXPECT_TRUE(response.photo().complete());
}

TEST_F(GrpcApiTest, AStalledUploadIsStoppedAndKeepsWhatArrived) {
  GrpcServerOptions options;
  options.address = "127.0.0.1:0";
  options.upload_idle_timeout_ms = 300;
  auto server = GrpcServer::Start(core_.get(), options).value();
  auto channel = grpc::CreateChannel("127.0.0.1:" + std::to_string(server->port()),
                                     grpc::InsecureChannelCredentials());
  auto api = v1::Reconstruction::NewStub(channel);
  const v1::Job job = CreateJob(alice_token_);
  const std::string photo = Bytes(200'000, 9);
  auto context = Ctx(alice_token_);
  v1::UploadPhotoResponse response;
  auto stream = api->UploadPhoto(context.get(), &response);
  v1::UploadPhotoRequest header;
  header.mutable_header()->set_job_id(job.job_id());
  header.mutable_header()->set_name("slow.jpg");
  header.mutable_header()->set_size_bytes(static_cast<int64_t>(photo.size()));
  header.mutable_header()->set_sha256(common::Sha256Hex(photo));
  ASSERT_TRUE(stream->Write(header));
  v1::UploadPhotoRequest chunk;
  chunk.set_chunk(photo.substr(0, 65536));
  ASSERT_TRUE(stream->Write(chunk));
  // Then silence, with the stream open: the server gives up on it.
  const auto start = std::chrono::steady_clock::now();
  const grpc::Status status = stream->Finish();
  const double waited_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_FALSE(status.ok());
  EXPECT_LT(waited_s, 5.0);
  v1::QueryUploadRequest query;
  query.set_job_id(job.job_id());
  query.set_name("slow.jpg");
  v1::QueryUploadResponse queried;
  auto query_context = Ctx(alice_token_);
  ASSERT_TRUE(api->QueryUpload(query_context.get(), query, &queried).ok());
  EXPECT_EQ(queried.photo().committed_bytes(), 65536);  // kept for the resume
  server->Shutdown(std::chrono::milliseconds(200));
}

TEST_F(GrpcApiTest, UploadCommitAndIsolation) {
  const v1::Job job = CreateJob(alice_token_);
  EXPECT_EQ(job.state(), v1::UPLOADING);
  EXPECT_EQ(job.owner(), "alice");
  const std::string photo = Bytes(200'000, 1);
  ASSERT_TRUE(UploadAll(alice_token_, job.job_id(), "IMG_0001.jpg", photo).ok());
  // Bob sees nothing of it.
  EXPECT_EQ(GetJobCode(bob_token_, job.job_id()), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(UploadAll(bob_token_, job.job_id(), "x.jpg", photo).error_code(),
            grpc::StatusCode::NOT_FOUND);
  grpc::Status watch_status;
  Watch(bob_token_, job.job_id(), 0, &watch_status);
  EXPECT_EQ(watch_status.error_code(), grpc::StatusCode::NOT_FOUND);
  {
    v1::CancelJobRequest request;
    request.set_job_id(job.job_id());
    v1::Job response;
    auto context = Ctx(bob_token_);
    EXPECT_EQ(api_->CancelJob(context.get(), request, &response).error_code(),
              grpc::StatusCode::NOT_FOUND);
    v1::DeleteJobRequest del;
    del.set_job_id(job.job_id());
    v1::DeleteJobResponse deleted;
    auto context2 = Ctx(bob_token_);
    EXPECT_EQ(api_->DeleteJob(context2.get(), del, &deleted).error_code(),
              grpc::StatusCode::NOT_FOUND);
  }
  {
    v1::CommitJobRequest request;
    request.set_job_id(job.job_id());
    v1::Job committed;
    auto context = Ctx(alice_token_);
    ASSERT_TRUE(api_->CommitJob(context.get(), request, &committed).ok());
    EXPECT_EQ(committed.state(), v1::QUEUED);
    EXPECT_EQ(committed.photo_count(), 1u);
    // Committing twice is the wrong state.
    auto context2 = Ctx(alice_token_);
    EXPECT_EQ(api_->CommitJob(context2.get(), request, &committed).error_code(),
              grpc::StatusCode::FAILED_PRECONDITION);
  }
  {
    v1::ListJobsRequest request;
    request.add_states(v1::QUEUED);
    v1::ListJobsResponse response;
    auto context = Ctx(alice_token_);
    ASSERT_TRUE(api_->ListJobs(context.get(), request, &response).ok());
    ASSERT_EQ(response.jobs_size(), 1);
    EXPECT_EQ(response.jobs(0).job_id(), job.job_id());
    auto context2 = Ctx(bob_token_);
    ASSERT_TRUE(api_->ListJobs(context2.get(), request, &response).ok());
    EXPECT_EQ(response.jobs_size(), 0);
  }
  EXPECT_EQ(GetJobCode(alice_token_, "not-an-id"), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(GrpcApiTest, WrongHashIsInvalidArgumentAndNothingIsStored) {
  const v1::Job job = CreateJob(alice_token_);
  const std::string photo = Bytes(150'000, 2);
  const std::string wrong = common::Sha256Hex("not the photo");
  v1::UploadPhotoResponse response;
  const grpc::Status status =
      Upload(alice_token_, job.job_id(), "a.jpg", photo, wrong, 0, photo.size(), &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("sha256 mismatch"), std::string::npos);
  EXPECT_EQ(blobs_.Stat(wrong).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(blobs_.Stat(common::Sha256Hex(photo)).status().code(), absl::StatusCode::kNotFound);
  // Chunks under 64 KiB (other than the last) are refused.
  auto context = Ctx(alice_token_);
  auto stream = api_->UploadPhoto(context.get(), &response);
  v1::UploadPhotoRequest header;
  header.mutable_header()->set_job_id(job.job_id());
  header.mutable_header()->set_name("b.jpg");
  header.mutable_header()->set_size_bytes(static_cast<int64_t>(photo.size()));
  header.mutable_header()->set_sha256(common::Sha256Hex(photo));
  stream->Write(header);
  v1::UploadPhotoRequest small;
  small.set_chunk(photo.substr(0, 1000));
  stream->Write(small);
  stream->WritesDone();
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(GrpcApiTest, BrokenUploadResumesFromQueryUploadOffset) {
  const v1::Job job = CreateJob(alice_token_);
  const std::string photo = Bytes(300'000, 3);
  const std::string sha = common::Sha256Hex(photo);
  v1::UploadPhotoResponse response;
  // Only the first half arrives.
  ASSERT_TRUE(
      Upload(alice_token_, job.job_id(), "a.jpg", photo, sha, 0, 2 * 65536, &response).ok());
  EXPECT_FALSE(response.photo().complete());
  v1::QueryUploadRequest query;
  query.set_job_id(job.job_id());
  query.set_name("a.jpg");
  v1::QueryUploadResponse queried;
  auto context = Ctx(alice_token_);
  ASSERT_TRUE(api_->QueryUpload(context.get(), query, &queried).ok());
  EXPECT_EQ(queried.photo().committed_bytes(), 2 * 65536);
  // A wrong offset is refused; the right one completes the photo with only the rest sent.
  EXPECT_EQ(Upload(alice_token_, job.job_id(), "a.jpg", photo, sha, 1000, photo.size(), &response)
                .error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);
  ASSERT_TRUE(
      Upload(alice_token_, job.job_id(), "a.jpg", photo, sha, 2 * 65536, photo.size(), &response)
          .ok());
  EXPECT_TRUE(response.photo().complete());
  EXPECT_EQ(blobs_.Read(sha, 0, 1 << 20).value(), photo);
  // The same bytes again are deduplicated.
  ASSERT_TRUE(
      Upload(alice_token_, job.job_id(), "copy.jpg", photo, sha, 0, photo.size(), &response).ok());
  EXPECT_TRUE(response.deduplicated());
}

TEST_F(GrpcApiTest, FakeWorkerRunsTheJobAndWatchersSeeEveryEventOnce) {
  const v1::Job job = CreateJob(alice_token_);
  const std::string photo = Bytes(100'000, 4);
  ASSERT_TRUE(UploadAll(alice_token_, job.job_id(), "a.jpg", photo).ok());
  v1::CommitJobRequest commit;
  commit.set_job_id(job.job_id());
  v1::Job committed;
  auto commit_context = Ctx(alice_token_);
  ASSERT_TRUE(api_->CommitJob(commit_context.get(), commit, &committed).ok());

  // A watcher from the start, running while the worker works.
  std::vector<v1::JobEvent> watched;
  grpc::Status watch_status;
  std::thread watcher([&] { watched = Watch(alice_token_, job.job_id(), 0, &watch_status); });

  v1::AcquireLeaseRequest lease_request;
  lease_request.set_worker_id("fake-worker");
  lease_request.set_wait_ms(2000);
  v1::AcquireLeaseResponse lease;
  auto c1 = Ctx(worker_token_);
  ASSERT_TRUE(workers_->AcquireLease(c1.get(), lease_request, &lease).ok());
  ASSERT_TRUE(lease.has_lease());
  EXPECT_EQ(lease.lease().job_id(), job.job_id());
  EXPECT_EQ(lease.lease().attempt(), 1u);
  ASSERT_EQ(lease.lease().photos_size(), 1);

  v1::FetchPhotoRequest fetch;
  fetch.set_job_id(job.job_id());
  fetch.set_attempt(1);
  fetch.set_name("a.jpg");
  auto c2 = Ctx(worker_token_);
  auto reader = workers_->FetchPhoto(c2.get(), fetch);
  std::string fetched;
  v1::FetchPhotoResponse piece;
  while (reader->Read(&piece)) fetched += piece.data();
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(fetched, photo);

  for (double fraction : {0.25, 0.5, 1.0}) {
    v1::HeartbeatRequest beat;
    beat.set_job_id(job.job_id());
    beat.set_attempt(1);
    beat.mutable_progress()->set_stage("sfm");
    beat.mutable_progress()->set_fraction(fraction);
    (*beat.mutable_progress()->mutable_metrics())["registered_images"] = 1;
    v1::HeartbeatResponse reply;
    auto c = Ctx(worker_token_);
    ASSERT_TRUE(workers_->Heartbeat(c.get(), beat, &reply).ok());
    EXPECT_FALSE(reply.cancel());
  }
  // A stale attempt is fenced off.
  v1::HeartbeatRequest stale;
  stale.set_job_id(job.job_id());
  stale.set_attempt(7);
  v1::HeartbeatResponse stale_reply;
  auto c3 = Ctx(worker_token_);
  EXPECT_EQ(workers_->Heartbeat(c3.get(), stale, &stale_reply).error_code(),
            grpc::StatusCode::ABORTED);

  const std::string glb = Bytes(1'500'000, 5);  // two download chunks
  {
    v1::UploadArtifactResponse uploaded;
    auto c = Ctx(worker_token_);
    auto writer = workers_->UploadArtifact(c.get(), &uploaded);
    v1::UploadArtifactRequest header;
    header.mutable_header()->set_job_id(job.job_id());
    header.mutable_header()->set_attempt(1);
    header.mutable_header()->mutable_artifact()->set_name("model.glb");
    header.mutable_header()->mutable_artifact()->set_media_type("model/gltf-binary");
    header.mutable_header()->mutable_artifact()->set_size_bytes(glb.size());
    header.mutable_header()->mutable_artifact()->set_sha256(common::Sha256Hex(glb));
    writer->Write(header);
    for (size_t pos = 0; pos < glb.size(); pos += 1 << 20) {
      v1::UploadArtifactRequest chunk;
      chunk.set_chunk(glb.substr(pos, 1 << 20));
      writer->Write(chunk);
    }
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
  }
  v1::CompleteJobRequest complete;
  complete.set_job_id(job.job_id());
  complete.set_attempt(1);
  v1::CompleteJobResponse completed;
  auto c4 = Ctx(worker_token_);
  ASSERT_TRUE(workers_->CompleteJob(c4.get(), complete, &completed).ok());

  watcher.join();
  ASSERT_TRUE(watch_status.ok()) << watch_status.error_message();
  // created, queued, running, 3 progress, artifact, succeeded; seq 1..8 exactly once.
  ASSERT_EQ(watched.size(), 8u);
  for (size_t i = 0; i < watched.size(); ++i) EXPECT_EQ(watched[i].seq(), int64_t(i + 1));
  EXPECT_EQ(watched[0].state_change().to(), v1::UPLOADING);
  EXPECT_EQ(watched[3].progress().stage(), "sfm");
  EXPECT_EQ(watched[6].artifact().name(), "model.glb");
  EXPECT_EQ(watched.back().state_change().to(), v1::SUCCEEDED);
  // Reconnecting after seq 5 gets exactly 6, 7, 8.
  const std::vector<v1::JobEvent> rest = Watch(alice_token_, job.job_id(), 5, &watch_status);
  ASSERT_EQ(rest.size(), 3u);
  EXPECT_EQ(rest[0].seq(), 6);

  // Download from an offset.
  v1::DownloadArtifactRequest download;
  download.set_job_id(job.job_id());
  download.set_name("model.glb");
  download.set_offset(1000);
  auto c5 = Ctx(alice_token_);
  auto dl = api_->DownloadArtifact(c5.get(), download);
  std::string got;
  v1::DownloadArtifactResponse part;
  bool first = true;
  while (dl->Read(&part)) {
    if (first) {
      EXPECT_EQ(part.artifact().sha256(), common::Sha256Hex(glb));
    }
    first = false;
    EXPECT_EQ(part.offset(), 1000 + static_cast<int64_t>(got.size()));
    got += part.data();
  }
  ASSERT_TRUE(dl->Finish().ok());
  EXPECT_EQ(got, glb.substr(1000));
  auto c6 = Ctx(bob_token_);
  auto denied = api_->DownloadArtifact(c6.get(), download);
  while (denied->Read(&part)) {
  }
  EXPECT_EQ(denied->Finish().error_code(), grpc::StatusCode::NOT_FOUND);

  v1::GetJobRequest get;
  get.set_job_id(job.job_id());
  v1::GetJobResponse final_job;
  auto c7 = Ctx(alice_token_);
  ASSERT_TRUE(api_->GetJob(c7.get(), get, &final_job).ok());
  EXPECT_EQ(final_job.job().state(), v1::SUCCEEDED);
  EXPECT_EQ(final_job.job().attempt(), 1u);
  EXPECT_DOUBLE_EQ(final_job.job().progress().fraction(), 1.0);
}

TEST_F(GrpcApiTest, CancelReachesTheWorkerOnItsNextHeartbeat) {
  const v1::Job job = CreateJob(alice_token_);
  ASSERT_TRUE(UploadAll(alice_token_, job.job_id(), "a.jpg", Bytes(70'000, 8)).ok());
  v1::CommitJobRequest commit;
  commit.set_job_id(job.job_id());
  v1::Job committed;
  auto c0 = Ctx(alice_token_);
  ASSERT_TRUE(api_->CommitJob(c0.get(), commit, &committed).ok());
  v1::AcquireLeaseRequest lease_request;
  lease_request.set_worker_id("w");
  v1::AcquireLeaseResponse lease;
  auto c1 = Ctx(worker_token_);
  ASSERT_TRUE(workers_->AcquireLease(c1.get(), lease_request, &lease).ok());
  ASSERT_TRUE(lease.has_lease());

  v1::CancelJobRequest cancel;
  cancel.set_job_id(job.job_id());
  v1::Job cancelled;
  auto c2 = Ctx(alice_token_);
  ASSERT_TRUE(api_->CancelJob(c2.get(), cancel, &cancelled).ok());
  EXPECT_EQ(cancelled.state(), v1::CANCELLED);
  EXPECT_EQ(cancelled.failure_reason(), "cancelled by alice");

  v1::HeartbeatRequest beat;
  beat.set_job_id(job.job_id());
  beat.set_attempt(lease.lease().attempt());
  v1::HeartbeatResponse reply;
  auto c3 = Ctx(worker_token_);
  ASSERT_TRUE(workers_->Heartbeat(c3.get(), beat, &reply).ok());
  EXPECT_TRUE(reply.cancel());
  v1::CompleteJobRequest complete;
  complete.set_job_id(job.job_id());
  complete.set_attempt(lease.lease().attempt());
  v1::CompleteJobResponse completed;
  auto c4 = Ctx(worker_token_);
  EXPECT_EQ(workers_->CompleteJob(c4.get(), complete, &completed).error_code(),
            grpc::StatusCode::ABORTED);
  // Retry queues it again with attempt 2 next.
  v1::RetryJobRequest retry;
  retry.set_job_id(job.job_id());
  v1::Job retried;
  auto c5 = Ctx(alice_token_);
  ASSERT_TRUE(api_->RetryJob(c5.get(), retry, &retried).ok());
  EXPECT_EQ(retried.state(), v1::QUEUED);
  auto c6 = Ctx(worker_token_);
  ASSERT_TRUE(workers_->AcquireLease(c6.get(), lease_request, &lease).ok());
  EXPECT_EQ(lease.lease().attempt(), 2u);
}

TEST_F(GrpcApiTest, ShutdownEndsWatchersWithUnavailable) {
  const v1::Job job = CreateJob(alice_token_);
  grpc::Status status;
  std::thread watcher([&] { Watch(alice_token_, job.job_id(), 0, &status); });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  server_->Shutdown(std::chrono::milliseconds(2000));
  watcher.join();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_NE(status.error_message().find("after_seq=1"), std::string::npos)
      << status.error_message();
}

}  // namespace
}  // namespace svbrdf::server
