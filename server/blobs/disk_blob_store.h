// BlobStore in a directory:
//   <root>/sha256/<first 2 hex digits>/<sha256>   finished blobs (read-only once renamed in)
//   <root>/uploads/<upload id>.part                unfinished uploads (their size = committed)
// A blob appears only by rename() of a complete, verified, fsync'ed file, followed by an fsync
// of its directory, so a crash never leaves a truncated blob under a hash name.
#pragma once

#include <mutex>
#include <set>
#include <string>

#include "server/blobs/blob_store.h"

namespace svbrdf::server {

class DiskBlobStore : public BlobStore {
 public:
  // Creates the directories under `root` if needed. The store must outlive its writers.
  static absl::StatusOr<std::unique_ptr<DiskBlobStore>> Open(const std::string& root);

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
  std::optional<std::string> LocalFile(const std::string& sha256) override;

  // Where the blob with this hash lives (whether or not it exists).
  std::string BlobPath(const std::string& sha256) const;
  std::string UploadPath(const std::string& upload_id) const;

 private:
  friend class DiskBlobWriter;
  explicit DiskBlobStore(std::string root) : root_(std::move(root)) {}
  absl::Status Acquire(const std::string& upload_id);
  void Release(const std::string& upload_id);

  std::string root_;
  std::mutex mutex_;
  std::set<std::string> open_uploads_;
  int64_t put_counter_ = 0;
};

}  // namespace svbrdf::server
