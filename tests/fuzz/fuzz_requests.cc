// Every request message of the public and the worker API parsed from arbitrary bytes (as gRPC
// does before a handler runs), then through the checks and conversions of the gRPC layer
// (server/api/convert.h, common/names, the blob store's hash check, JobOptions). Byte 0 picks the
// message type.
#include <google/protobuf/message.h>

#include <iterator>

#include "common/names/names.h"
#include "server/api/convert.h"
#include "server/blobs/blob_store.h"
#include "svbrdf/v1/reconstruction.pb.h"
#include "svbrdf/v1/worker.pb.h"

namespace {

namespace v1 = svbrdf::v1;
using svbrdf::server::ParseId;

void Exercise(const v1::CreateJobRequest& r) {
  const svbrdf::server::JobOptions options = svbrdf::server::FromProto(r.options());
  if (options.Validate().ok()) {
    (void)svbrdf::server::JobOptions::FromJson(options.ToJson()).Validate();
  }
}

void Exercise(const v1::UploadPhotoRequest& r) {
  if (!r.has_header()) return;
  (void)ParseId(r.header().job_id(), "job_id");
  (void)svbrdf::common::CheckPhotoName(r.header().name());
  (void)svbrdf::server::CheckSha256(r.header().sha256());
}

void Exercise(const v1::ListJobsRequest& r) {
  (void)ParseId(r.page_token(), "page_token");
  for (int state : r.states()) (void)svbrdf::server::FromProto(static_cast<v1::JobState>(state));
}

void Exercise(const v1::HeartbeatRequest& r) {
  (void)ParseId(r.job_id(), "job_id");
  if (r.has_progress()) {
    (void)svbrdf::server::ProgressFromJson(svbrdf::server::ProgressToJson(r.progress()));
  }
}

void Exercise(const v1::UploadArtifactRequest& r) {
  if (!r.has_header()) return;
  (void)ParseId(r.header().job_id(), "job_id");
  (void)svbrdf::common::CheckArtifactName(r.header().artifact().name());
  (void)svbrdf::server::CheckSha256(r.header().artifact().sha256());
}

template <typename Request>
void ParseAndExercise(const uint8_t* data, size_t size) {
  Request request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  (void)request.SerializeAsString();
  if constexpr (requires { Exercise(request); }) Exercise(request);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using Parser = void (*)(const uint8_t*, size_t);
  static constexpr Parser kParsers[] = {
      &ParseAndExercise<v1::CreateJobRequest>,      &ParseAndExercise<v1::UploadPhotoRequest>,
      &ParseAndExercise<v1::QueryUploadRequest>,    &ParseAndExercise<v1::CommitJobRequest>,
      &ParseAndExercise<v1::GetJobRequest>,         &ParseAndExercise<v1::ListJobsRequest>,
      &ParseAndExercise<v1::WatchJobRequest>,       &ParseAndExercise<v1::CancelJobRequest>,
      &ParseAndExercise<v1::RetryJobRequest>,       &ParseAndExercise<v1::DeleteJobRequest>,
      &ParseAndExercise<v1::ListArtifactsRequest>,  &ParseAndExercise<v1::DownloadArtifactRequest>,
      &ParseAndExercise<v1::ServerInfoRequest>,     &ParseAndExercise<v1::CreateUserRequest>,
      &ParseAndExercise<v1::ListUsersRequest>,      &ParseAndExercise<v1::CreateTokenRequest>,
      &ParseAndExercise<v1::RevokeTokenRequest>,    &ParseAndExercise<v1::AcquireLeaseRequest>,
      &ParseAndExercise<v1::FetchPhotoRequest>,     &ParseAndExercise<v1::HeartbeatRequest>,
      &ParseAndExercise<v1::UploadArtifactRequest>, &ParseAndExercise<v1::CompleteJobRequest>,
      &ParseAndExercise<v1::FailJobRequest>,
  };
  if (size < 1) return 0;
  kParsers[data[0] % std::size(kParsers)](data + 1, size - 1);
  return 0;
}
