#include "server/blobs/blob_store.h"

#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"

namespace svbrdf::server {

absl::Status CheckUploadId(const std::string& upload_id) {
  if (upload_id.empty() || upload_id.size() > 200) {
    return absl::InvalidArgumentError("upload id must be 1-200 characters");
  }
  for (char c : upload_id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok || upload_id == "." || upload_id == "..") {
      return absl::InvalidArgumentError(
          absl::StrCat("upload id '", upload_id, "' may contain only [A-Za-z0-9._-]"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckSha256(const std::string& sha256) {
  if (!common::IsSha256Hex(sha256)) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", sha256, "' is not a SHA-256 (64 lowercase hex digits)"));
  }
  return absl::OkStatus();
}

}  // namespace svbrdf::server
