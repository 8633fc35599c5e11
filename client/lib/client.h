// Client library for svbrdf.v1.Reconstruction: resumable photo uploads (sha256 declared first,
// QueryUpload before sending), watching with reconnection from the last sequence number, and
// resumable, verified artifact downloads. Used by the `svbrdf` CLI and the service tests.
//
// Errors come back as absl::Status with the server's gRPC code and message.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "proto/grpc_status.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"

namespace svbrdf::client {

struct UploadResult {
  v1::Photo photo;
  int64_t sent_bytes = 0;  // bytes sent by this call (less than the size when resumed)
  bool resumed = false;
  bool deduplicated = false;
};

class Client {
 public:
  // `address` is host:port; `token` the bearer token. With `tls_ca_pem` (PEM root certificates,
  // e.g. the server's self-signed certificate) the channel uses TLS, else plaintext.
  Client(const std::string& address, const std::string& token, const std::string& tls_ca_pem = "");

  absl::StatusOr<v1::ServerInfoResponse> ServerInfo();
  absl::StatusOr<v1::Job> CreateJob(const std::string& name, const v1::PipelineOptions& options,
                                    int priority = 0);
  // Uploads the file at `path` under its file name, resuming a broken earlier upload from the
  // server's committed offset. `on_bytes(sent_so_far, total)` after each chunk.
  absl::StatusOr<UploadResult> UploadPhoto(
      const std::string& job_id, const std::string& path,
      const std::function<void(int64_t, int64_t)>& on_bytes = nullptr,
      int64_t chunk_bytes = 1 << 20);
  absl::StatusOr<v1::Job> CommitJob(const std::string& job_id);
  absl::StatusOr<v1::GetJobResponse> GetJob(const std::string& job_id, bool include_photos = false);
  // Every page of the caller's jobs (in `states`, or all), newest first.
  absl::StatusOr<std::vector<v1::Job>> ListJobs(const std::vector<v1::JobState>& states = {});
  absl::StatusOr<v1::Job> CancelJob(const std::string& job_id);
  absl::StatusOr<v1::Job> RetryJob(const std::string& job_id);
  absl::Status DeleteJob(const std::string& job_id);
  // Streams events after `after_seq` to `on_event` until the job is terminal (or `on_event`
  // returns false). Reconnects (up to `max_reconnects` times, with backoff) when the stream breaks,
  // from the last sequence number seen, so no event is missed or repeated. Returns the last seq.
  absl::StatusOr<int64_t> Watch(const std::string& job_id, int64_t after_seq,
                                const std::function<bool(const v1::JobEvent&)>& on_event,
                                int max_reconnects = 10);
  absl::StatusOr<std::vector<v1::Artifact>> ListArtifacts(const std::string& job_id);
  // Downloads one artifact to `path` (parent directories created), resuming a partial file at
  // `path` + ".part", verifying size and sha256 before renaming into place.
  absl::Status DownloadArtifact(const std::string& job_id, const v1::Artifact& artifact,
                                const std::string& path);
  // Every artifact into `dir` (names are relative paths). Returns how many.
  absl::StatusOr<int> DownloadAll(const std::string& job_id, const std::string& dir);

  // ---- Admin (the caller needs the admin role) ----
  absl::StatusOr<v1::User> CreateUser(const std::string& name, v1::Role role);
  absl::StatusOr<std::vector<v1::User>> ListUsers();
  absl::StatusOr<v1::CreateTokenResponse> CreateToken(const std::string& user,
                                                      const std::string& label);
  absl::Status RevokeToken(const std::string& token_id);

 private:
  std::unique_ptr<grpc::ClientContext> Context(int64_t timeout_s = 60) const;
  absl::StatusOr<UploadResult> UploadPhotoOnce(
      const std::string& job_id, const std::string& path, const std::string& sha256, int64_t size,
      const std::function<void(int64_t, int64_t)>& on_bytes, int64_t chunk_bytes);

  std::string token_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
  std::unique_ptr<v1::Admin::Stub> admin_;
};

// SHA-256 of a file's contents (hex) and its size.
absl::StatusOr<std::pair<std::string, int64_t>> HashFile(const std::string& path);

}  // namespace svbrdf::client
