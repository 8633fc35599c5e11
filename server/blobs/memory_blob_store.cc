#include "server/blobs/memory_blob_store.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "common/status/status_macros.h"

namespace svbrdf::server {
namespace {

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

class MemoryBlobWriter : public BlobWriter {
 public:
  MemoryBlobWriter(MemoryBlobStore* store, std::string upload_id, int64_t size_bytes,
                   std::string sha256, int64_t committed)
      : store_(store),
        upload_id_(std::move(upload_id)),
        size_bytes_(size_bytes),
        sha256_(std::move(sha256)),
        committed_(committed) {}
  ~MemoryBlobWriter() override {
    std::lock_guard lock(store_->mutex_);
    store_->open_uploads_.erase(upload_id_);
  }

  int64_t committed_bytes() const override { return committed_; }

  absl::Status Append(std::string_view data) override {
    std::lock_guard lock(store_->mutex_);
    if (done_) return absl::FailedPreconditionError("upload already finished or discarded");
    if (committed_ + static_cast<int64_t>(data.size()) > size_bytes_) {
      store_->uploads_.erase(upload_id_);
      done_ = true;
      return absl::InvalidArgumentError(absl::StrCat("received more than the declared ",
                                                     size_bytes_,
                                                     " bytes; upload discarded, start again"));
    }
    store_->uploads_[upload_id_].append(data);
    store_->upload_modified_ms_[upload_id_] = NowMs();
    committed_ += static_cast<int64_t>(data.size());
    return absl::OkStatus();
  }

  absl::StatusOr<BlobInfo> Finish() override {
    std::lock_guard lock(store_->mutex_);
    if (done_) return absl::FailedPreconditionError("upload already finished or discarded");
    if (committed_ != size_bytes_) {
      return absl::FailedPreconditionError(absl::StrCat("upload ", upload_id_, " has ", committed_,
                                                        " of ", size_bytes_,
                                                        " bytes; send the rest first"));
    }
    done_ = true;
    std::string data = std::move(store_->uploads_[upload_id_]);
    store_->uploads_.erase(upload_id_);
    const std::string actual = common::Sha256Hex(data);
    if (actual != sha256_) {
      return absl::InvalidArgumentError(
          absl::StrCat("sha256 mismatch: declared ", sha256_, ", received bytes hash to ", actual,
                       "; nothing was stored, upload the file again from offset 0"));
    }
    store_->blobs_.emplace(sha256_, std::move(data));
    return BlobInfo{sha256_, size_bytes_};
  }

 private:
  MemoryBlobStore* store_;
  std::string upload_id_;
  int64_t size_bytes_;
  std::string sha256_;
  int64_t committed_;
  bool done_ = false;
};

absl::StatusOr<BlobInfo> MemoryBlobStore::Stat(const std::string& sha256) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  std::lock_guard lock(mutex_);
  auto it = blobs_.find(sha256);
  if (it == blobs_.end()) return absl::NotFoundError(absl::StrCat("blob ", sha256, " not found"));
  return BlobInfo{sha256, static_cast<int64_t>(it->second.size())};
}

absl::StatusOr<std::string> MemoryBlobStore::Read(const std::string& sha256, int64_t offset,
                                                  int64_t max_bytes) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  std::lock_guard lock(mutex_);
  auto it = blobs_.find(sha256);
  if (it == blobs_.end()) return absl::NotFoundError(absl::StrCat("blob ", sha256, " not found"));
  const int64_t size = static_cast<int64_t>(it->second.size());
  if (offset < 0 || offset > size) {
    return absl::OutOfRangeError(
        absl::StrCat("offset ", offset, " is beyond the blob's ", size, " bytes"));
  }
  return it->second.substr(static_cast<size_t>(offset), static_cast<size_t>(max_bytes));
}

absl::StatusOr<BlobInfo> MemoryBlobStore::Put(std::string_view data) {
  const std::string sha = common::Sha256Hex(data);
  std::lock_guard lock(mutex_);
  blobs_.emplace(sha, std::string(data));
  return BlobInfo{sha, static_cast<int64_t>(data.size())};
}

absl::Status MemoryBlobStore::Remove(const std::string& sha256) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  std::lock_guard lock(mutex_);
  blobs_.erase(sha256);
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<BlobWriter>> MemoryBlobStore::OpenUpload(
    const std::string& upload_id, int64_t size_bytes, const std::string& sha256, int64_t offset) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  if (size_bytes < 0) return absl::InvalidArgumentError("size must be >= 0");
  std::lock_guard lock(mutex_);
  if (open_uploads_.count(upload_id)) {
    return absl::AbortedError(
        absl::StrCat("upload ", upload_id, " is in progress on another stream; retry shortly"));
  }
  auto it = uploads_.find(upload_id);
  const int64_t committed = it == uploads_.end() ? 0 : static_cast<int64_t>(it->second.size());
  if (offset != 0 && offset != committed) {
    return absl::FailedPreconditionError(absl::StrCat("upload ", upload_id, " has ", committed,
                                                      " bytes committed; resume from offset ",
                                                      committed, " (or 0 to restart)"));
  }
  if (offset > size_bytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "upload ", upload_id, " has more bytes than the declared size; restart from offset 0"));
  }
  if (offset == 0) uploads_[upload_id].clear();
  upload_modified_ms_[upload_id] = NowMs();
  open_uploads_.insert(upload_id);
  return std::unique_ptr<BlobWriter>(
      new MemoryBlobWriter(this, upload_id, size_bytes, sha256, offset));
}

absl::StatusOr<int64_t> MemoryBlobStore::QueryUpload(const std::string& upload_id) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  std::lock_guard lock(mutex_);
  auto it = uploads_.find(upload_id);
  if (it == uploads_.end()) {
    return absl::NotFoundError(absl::StrCat("no unfinished upload ", upload_id));
  }
  return static_cast<int64_t>(it->second.size());
}

absl::Status MemoryBlobStore::RemoveUpload(const std::string& upload_id) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  std::lock_guard lock(mutex_);
  uploads_.erase(upload_id);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> MemoryBlobStore::ListBlobs() {
  std::lock_guard lock(mutex_);
  std::vector<std::string> hashes;
  for (const auto& [sha, data] : blobs_) hashes.push_back(sha);
  return hashes;
}

absl::StatusOr<std::vector<UploadInfo>> MemoryBlobStore::ListUploads() {
  std::lock_guard lock(mutex_);
  std::vector<UploadInfo> uploads;
  for (const auto& [id, data] : uploads_) {
    auto modified = upload_modified_ms_.find(id);
    uploads.push_back({id, static_cast<int64_t>(data.size()),
                       modified == upload_modified_ms_.end() ? 0 : modified->second,
                       open_uploads_.count(id) > 0});
  }
  return uploads;
}

}  // namespace svbrdf::server
