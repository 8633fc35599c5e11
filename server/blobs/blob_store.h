// Content-addressed blob store for photos and artifacts, whose bytes never go in the database
// (docs/DESIGN.md, "The service"). A blob is named by the SHA-256 of its bytes, so identical photos
// are stored once (deduplication); callers keep the references (photos/artifacts rows) and remove a
// blob only when the job store reports it unreferenced.
//
// Uploads are resumable: an upload has an id chosen by the caller (the API uses
// "<job id>-<sha256>") and a committed offset. A broken stream leaves the bytes received so far;
// the next OpenUpload with that offset continues. Finish() verifies size and hash and only then
// makes the blob visible (temp file + fsync + rename + fsync of the directory on disk).
//
// Implementations: DiskBlobStore (disk_blob_store.h) and MemoryBlobStore (for tests). Thread-safe.
// Errors: NOT_FOUND (no such blob/upload), INVALID_ARGUMENT (bad id, bytes beyond the declared
// size, hash mismatch: nothing is stored), FAILED_PRECONDITION (an offset other than 0 or the
// committed one; Finish before the last byte), ABORTED (the same upload is open elsewhere),
// RESOURCE_EXHAUSTED (disk full: the partial upload is rolled back to its last good offset).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace svbrdf::server {

struct BlobInfo {
  std::string sha256;
  int64_t size_bytes = 0;
};

// An unfinished upload, as ListUploads sees it.
struct UploadInfo {
  std::string upload_id;
  int64_t committed_bytes = 0;
  int64_t modified_ms = 0;  // its last write, ms since the Unix epoch
  bool open = false;        // a stream is writing it now
};

// One open upload. Not thread-safe (one stream writes it). Destroying it without Finish() keeps
// the committed bytes for a resume.
class BlobWriter {
 public:
  virtual ~BlobWriter() = default;
  // Bytes received so far (the offset the next Append writes at).
  virtual int64_t committed_bytes() const = 0;
  // Appends the next bytes. INVALID_ARGUMENT (and the upload is discarded) when they go past the
  // declared size.
  virtual absl::Status Append(std::string_view data) = 0;
  // After the last byte: verifies the hash and stores the blob (or finds it already stored).
  // INVALID_ARGUMENT on a mismatch: the upload is discarded, nothing is stored.
  virtual absl::StatusOr<BlobInfo> Finish() = 0;
};

class BlobStore {
 public:
  virtual ~BlobStore() = default;

  // NOT_FOUND when there is no blob with this hash.
  virtual absl::StatusOr<BlobInfo> Stat(const std::string& sha256) = 0;
  // Up to `max_bytes` bytes from `offset` (fewer at the end; empty at size_bytes).
  // OUT_OF_RANGE when offset > size.
  virtual absl::StatusOr<std::string> Read(const std::string& sha256, int64_t offset,
                                           int64_t max_bytes) = 0;
  // Stores `data` in one go (small blobs, tests); returns its hash and size.
  virtual absl::StatusOr<BlobInfo> Put(std::string_view data) = 0;
  // Removes a blob (OK when it did not exist).
  virtual absl::Status Remove(const std::string& sha256) = 0;

  // Opens upload `upload_id` ([A-Za-z0-9._-], 1-200 characters) of a blob of `size_bytes` with
  // hash `sha256`, writing from `offset`: 0 (a fresh start; discards earlier bytes) or the
  // committed offset of an earlier attempt.
  virtual absl::StatusOr<std::unique_ptr<BlobWriter>> OpenUpload(const std::string& upload_id,
                                                                 int64_t size_bytes,
                                                                 const std::string& sha256,
                                                                 int64_t offset) = 0;
  // Committed bytes of an unfinished upload; NOT_FOUND when there is none (never started,
  // finished or discarded).
  virtual absl::StatusOr<int64_t> QueryUpload(const std::string& upload_id) = 0;
  // Discards an unfinished upload (OK when there is none).
  virtual absl::Status RemoveUpload(const std::string& upload_id) = 0;

  // For garbage collection: every stored blob's hash, and every unfinished upload (including
  // the temporary files of interrupted Puts). Any order.
  virtual absl::StatusOr<std::vector<std::string>> ListBlobs() = 0;
  virtual absl::StatusOr<std::vector<UploadInfo>> ListUploads() = 0;
  // A file holding the blob's bytes that readers may open (not write), when the store keeps
  // blobs as files; nullopt otherwise (then Read them).
  virtual std::optional<std::string> LocalFile(const std::string& sha256) {
    (void)sha256;
    return std::nullopt;
  }
};

// Shared argument checks (blob_store.cc).
absl::Status CheckUploadId(const std::string& upload_id);
absl::Status CheckSha256(const std::string& sha256);

}  // namespace svbrdf::server
