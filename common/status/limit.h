// RESOURCE_EXHAUSTED errors that name the limit they hit in a status payload, so that each
// transport maps it once (the HTTP layer: a photo over max_photo_bytes is 413, storage 507, a
// count 429) and no client parses message text for it.
#pragma once

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/cord.h"
#include "absl/strings/string_view.h"

namespace svbrdf::common {

inline constexpr char kLimitPayload[] = "svbrdf.dev/limit";

// The limits by name (ServiceLimits' fields, plus the disk).
inline constexpr char kLimitPhotoBytes[] = "max_photo_bytes";
inline constexpr char kLimitUserBytes[] = "max_user_bytes";
inline constexpr char kLimitPhotosPerJob[] = "max_photos_per_job";
inline constexpr char kLimitActiveJobs[] = "max_active_jobs_per_user";
inline constexpr char kLimitDisk[] = "disk";

// RESOURCE_EXHAUSTED with `message`, naming `limit`.
inline absl::Status LimitExceeded(absl::string_view limit, absl::string_view message) {
  absl::Status status = absl::ResourceExhaustedError(message);
  status.SetPayload(kLimitPayload, absl::Cord(limit));
  return status;
}

// The limit a status names; nullopt when it names none.
inline std::optional<std::string> LimitOf(const absl::Status& status) {
  const auto payload = status.GetPayload(kLimitPayload);  // absl::optional in Debian's absl
  if (!payload) return std::nullopt;
  return std::string(*payload);
}

}  // namespace svbrdf::common
