#include "client/lib/client.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "common/status/status_macros.h"

namespace svbrdf::client {
namespace {

namespace fs = std::filesystem;

}  // namespace

absl::StatusOr<std::pair<std::string, int64_t>> HashFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  common::Sha256 hasher;
  std::vector<char> buffer(1 << 20);
  int64_t size = 0;
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const auto n = in.gcount();
    if (n <= 0) break;
    hasher.Update(buffer.data(), static_cast<size_t>(n));
    size += n;
  }
  if (in.bad()) return absl::DataLossError(absl::StrCat("error reading ", path));
  return std::make_pair(hasher.FinalHex(), size);
}

Client::Client(const std::string& address, const std::string& token, const std::string& tls_ca_pem)
    : token_(token) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(4 << 20);
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = tls_ca_pem;
    credentials = grpc::SslCredentials(ssl);
  }
  channel_ = grpc::CreateCustomChannel(address, credentials, args);
  stub_ = v1::Reconstruction::NewStub(channel_);
  admin_ = v1::Admin::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> Client::Context(int64_t timeout_s) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (!token_.empty()) context->AddMetadata("authorization", "Bearer " + token_);
  if (timeout_s > 0) {
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(timeout_s));
  }
  return context;
}

absl::StatusOr<v1::ServerInfoResponse> Client::ServerInfo() {
  v1::ServerInfoResponse response;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->ServerInfo(context.get(), {}, &response)));
  return response;
}

absl::StatusOr<v1::Job> Client::CreateJob(const std::string& name,
                                          const v1::PipelineOptions& options, int priority) {
  v1::CreateJobRequest request;
  request.set_name(name);
  *request.mutable_options() = options;
  request.set_priority(priority);
  v1::Job job;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->CreateJob(context.get(), request, &job)));
  return job;
}

absl::StatusOr<UploadResult> Client::UploadPhoto(
    const std::string& job_id, const std::string& path,
    const std::function<void(int64_t, int64_t)>& on_bytes, int64_t chunk_bytes) {
  SVBRDF_ASSIGN_OR_RETURN(auto hashed, HashFile(path));
  // ABORTED: the server still holds an earlier, broken stream of this photo; UNAVAILABLE: the
  // connection dropped. Both resume from the committed offset after a pause.
  absl::StatusOr<UploadResult> result;
  for (int attempt = 0; attempt < 6; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::milliseconds(200 << attempt));
    result = UploadPhotoOnce(job_id, path, hashed.first, hashed.second, on_bytes, chunk_bytes);
    if (result.ok() || (result.status().code() != absl::StatusCode::kAborted &&
                        result.status().code() != absl::StatusCode::kUnavailable)) {
      break;
    }
  }
  return result;
}

absl::StatusOr<UploadResult> Client::UploadPhotoOnce(
    const std::string& job_id, const std::string& path, const std::string& sha256, int64_t size,
    const std::function<void(int64_t, int64_t)>& on_bytes, int64_t chunk_bytes) {
  const std::string name = fs::path(path).filename().string();
  UploadResult result;

  // Where did an earlier attempt get to?
  int64_t offset = 0;
  {
    v1::QueryUploadRequest query;
    query.set_job_id(job_id);
    query.set_name(name);
    v1::QueryUploadResponse queried;
    auto context = Context();
    const grpc::Status status = stub_->QueryUpload(context.get(), query, &queried);
    if (status.ok() && queried.photo().sha256() == sha256 && queried.photo().size_bytes() == size) {
      if (queried.photo().complete()) {
        result.photo = queried.photo();
        result.deduplicated = true;
        if (on_bytes) on_bytes(size, size);
        return result;
      }
      offset = queried.photo().committed_bytes();
      result.resumed = offset > 0;
    } else if (!status.ok() && status.error_code() != grpc::StatusCode::NOT_FOUND) {
      return FromGrpcStatus(status);
    }
  }

  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  in.seekg(offset);
  v1::UploadPhotoResponse response;
  auto context = Context(/*timeout_s=*/0);
  auto stream = stub_->UploadPhoto(context.get(), &response);
  v1::UploadPhotoRequest message;
  v1::PhotoHeader* header = message.mutable_header();
  header->set_job_id(job_id);
  header->set_name(name);
  header->set_size_bytes(size);
  header->set_sha256(sha256);
  header->set_write_offset(offset);
  bool open = stream->Write(message);
  std::string buffer(static_cast<size_t>(chunk_bytes), '\0');
  int64_t sent = offset;
  while (open && sent < size) {
    in.read(buffer.data(),
            static_cast<std::streamsize>(std::min<int64_t>(chunk_bytes, size - sent)));
    const auto n = in.gcount();
    if (n <= 0) return absl::DataLossError(absl::StrCat(path, " changed while uploading"));
    v1::UploadPhotoRequest chunk;
    chunk.set_chunk(buffer.data(), static_cast<size_t>(n));
    open = stream->Write(chunk);  // false: the server answered early (dedup) or failed
    if (open) {
      sent += n;
      result.sent_bytes += n;
      if (on_bytes) on_bytes(sent, size);
    }
  }
  stream->WritesDone();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stream->Finish()));
  result.photo = response.photo();
  result.deduplicated = result.deduplicated || response.deduplicated();
  if (!result.photo.complete()) {
    return absl::UnavailableError(absl::StrCat("photo ", name, ": upload incomplete (",
                                               result.photo.committed_bytes(), " of ", size,
                                               " bytes); run the command again to resume"));
  }
  return result;
}

absl::StatusOr<v1::Job> Client::CommitJob(const std::string& job_id) {
  v1::CommitJobRequest request;
  request.set_job_id(job_id);
  v1::Job job;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->CommitJob(context.get(), request, &job)));
  return job;
}

absl::StatusOr<v1::GetJobResponse> Client::GetJob(const std::string& job_id, bool include_photos) {
  v1::GetJobRequest request;
  request.set_job_id(job_id);
  request.set_include_photos(include_photos);
  v1::GetJobResponse response;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->GetJob(context.get(), request, &response)));
  return response;
}

absl::StatusOr<std::vector<v1::Job>> Client::ListJobs(const std::vector<v1::JobState>& states) {
  std::vector<v1::Job> jobs;
  std::string token;
  do {
    v1::ListJobsRequest request;
    request.set_page_size(200);
    request.set_page_token(token);
    for (v1::JobState s : states) request.add_states(s);
    v1::ListJobsResponse response;
    auto context = Context();
    SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->ListJobs(context.get(), request, &response)));
    for (const v1::Job& job : response.jobs()) jobs.push_back(job);
    token = response.next_page_token();
  } while (!token.empty());
  return jobs;
}

absl::StatusOr<v1::Job> Client::CancelJob(const std::string& job_id) {
  v1::CancelJobRequest request;
  request.set_job_id(job_id);
  v1::Job job;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->CancelJob(context.get(), request, &job)));
  return job;
}

absl::StatusOr<v1::Job> Client::RetryJob(const std::string& job_id) {
  v1::RetryJobRequest request;
  request.set_job_id(job_id);
  v1::Job job;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->RetryJob(context.get(), request, &job)));
  return job;
}

absl::Status Client::DeleteJob(const std::string& job_id) {
  v1::DeleteJobRequest request;
  request.set_job_id(job_id);
  v1::DeleteJobResponse response;
  auto context = Context();
  return FromGrpcStatus(stub_->DeleteJob(context.get(), request, &response));
}

absl::StatusOr<int64_t> Client::Watch(const std::string& job_id, int64_t after_seq,
                                      const std::function<bool(const v1::JobEvent&)>& on_event,
                                      int max_reconnects) {
  int64_t last = after_seq;
  int failures = 0;
  while (true) {
    v1::WatchJobRequest request;
    request.set_job_id(job_id);
    request.set_after_seq(last);
    request.set_until_terminal(true);
    auto context = Context(/*timeout_s=*/0);
    auto reader = stub_->WatchJob(context.get(), request);
    v1::JobEvent event;
    bool stop = false;
    while (reader->Read(&event)) {
      if (event.seq() <= last) continue;  // never twice
      last = event.seq();
      failures = 0;
      if (!on_event(event)) {
        stop = true;
        context->TryCancel();
        break;
      }
    }
    const grpc::Status status = reader->Finish();
    if (stop || status.ok()) return last;
    const bool transient = status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                           status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    if (!transient || ++failures > max_reconnects) return FromGrpcStatus(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(5000, 250 << failures)));
  }
}

absl::StatusOr<std::vector<v1::Artifact>> Client::ListArtifacts(const std::string& job_id) {
  v1::ListArtifactsRequest request;
  request.set_job_id(job_id);
  v1::ListArtifactsResponse response;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(stub_->ListArtifacts(context.get(), request, &response)));
  return std::vector<v1::Artifact>(response.artifacts().begin(), response.artifacts().end());
}

absl::Status Client::DownloadArtifact(const std::string& job_id, const v1::Artifact& artifact,
                                      const std::string& path) {
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  const std::string part = path + ".part";
  int64_t offset = fs::exists(part, ec) ? static_cast<int64_t>(fs::file_size(part, ec)) : 0;
  if (offset > artifact.size_bytes()) offset = 0;
  for (int round = 0; round < 2; ++round) {
    {
      std::ofstream out(
          part, offset > 0 ? std::ios::binary | std::ios::app : std::ios::binary | std::ios::trunc);
      if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write ", part));
      v1::DownloadArtifactRequest request;
      request.set_job_id(job_id);
      request.set_name(artifact.name());
      request.set_offset(offset);
      auto context = Context(/*timeout_s=*/0);
      auto reader = stub_->DownloadArtifact(context.get(), request);
      v1::DownloadArtifactResponse message;
      while (reader->Read(&message)) out.write(message.data().data(), message.data().size());
      SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(reader->Finish()));
    }
    SVBRDF_ASSIGN_OR_RETURN(auto hashed, HashFile(part));
    if (hashed.first == artifact.sha256() && hashed.second == artifact.size_bytes()) {
      fs::rename(part, path, ec);
      if (ec) return absl::InternalError(absl::StrCat("rename to ", path, ": ", ec.message()));
      return absl::OkStatus();
    }
    offset = 0;  // a stale partial file: start over once
  }
  return absl::DataLossError(absl::StrCat("artifact ", artifact.name(),
                                          ": downloaded bytes do not match its sha256; retry"));
}

absl::StatusOr<int> Client::DownloadAll(const std::string& job_id, const std::string& dir) {
  SVBRDF_ASSIGN_OR_RETURN(std::vector<v1::Artifact> artifacts, ListArtifacts(job_id));
  for (const v1::Artifact& artifact : artifacts) {
    SVBRDF_RETURN_IF_ERROR(
        DownloadArtifact(job_id, artifact, (fs::path(dir) / artifact.name()).string()));
  }
  return static_cast<int>(artifacts.size());
}

absl::StatusOr<v1::User> Client::CreateUser(const std::string& name, v1::Role role) {
  v1::CreateUserRequest request;
  request.set_name(name);
  request.set_role(role);
  v1::User user;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(admin_->CreateUser(context.get(), request, &user)));
  return user;
}

absl::StatusOr<std::vector<v1::User>> Client::ListUsers() {
  v1::ListUsersResponse response;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(admin_->ListUsers(context.get(), {}, &response)));
  return std::vector<v1::User>(response.users().begin(), response.users().end());
}

absl::StatusOr<v1::CreateTokenResponse> Client::CreateToken(const std::string& user,
                                                            const std::string& label) {
  v1::CreateTokenRequest request;
  request.set_user(user);
  request.set_label(label);
  v1::CreateTokenResponse response;
  auto context = Context();
  SVBRDF_RETURN_IF_ERROR(FromGrpcStatus(admin_->CreateToken(context.get(), request, &response)));
  return response;
}

absl::Status Client::RevokeToken(const std::string& token_id) {
  v1::RevokeTokenRequest request;
  request.set_token_id(token_id);
  v1::RevokeTokenResponse response;
  auto context = Context();
  return FromGrpcStatus(admin_->RevokeToken(context.get(), request, &response));
}

}  // namespace svbrdf::client
