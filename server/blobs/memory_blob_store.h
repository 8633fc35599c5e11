// In-memory BlobStore for tests; same behaviour as DiskBlobStore (same typed tests).
#pragma once

#include <map>
#include <mutex>
#include <set>
#include <string>

#include "server/blobs/blob_store.h"

namespace svbrdf::server {

class MemoryBlobStore : public BlobStore {
 public:
  absl::StatusOr<BlobInfo> Stat(const std::string& sha256) override;
  absl::StatusOr<std::string> Read(const std::string& sha256, int64_t offset,
                                   int64_t max_bytes) override;
  absl::StatusOr<BlobInfo> Put(std::string_view data) override;
  absl::Status Remove(const std::string& sha256) override;
  absl::StatusOr<std::unique_ptr<BlobWriter>> OpenUpload(const std::string& upload_id,
                                                         int64_t size_bytes,
                                                         const std::string& sha256,
                                                         int64_t offset) override;
  absl::StatusOr<int64_t> QueryUpload(const std::string& upload_id) override;
  absl::Status RemoveUpload(const std::string& upload_id) override;
  absl::StatusOr<std::vector<std::string>> ListBlobs() override;
  absl::StatusOr<std::vector<UploadInfo>> ListUploads() override;

 private:
  friend class MemoryBlobWriter;
  std::mutex mutex_;
  std::map<std::string, std::string> blobs_;           // sha256 -> bytes
  std::map<std::string, std::string> uploads_;         // upload id -> committed bytes
  std::map<std::string, int64_t> upload_modified_ms_;  // upload id -> its last write
  std::set<std::string> open_uploads_;
};

}  // namespace svbrdf::server
