// The names a job's files may have, checked alike by the server (at upload) and the worker
// (before a name becomes a path in its scratch dir), so that a name one side accepts works on the
// other.
#pragma once

#include <cstddef>
#include <string_view>

#include "absl/status/status.h"

namespace svbrdf::common {

// Longest photo name in bytes. The worker keeps a photo as NAME and derives longer names from it
// (NAME.part while fetching, heldout_STEM.png among the renders): 200 leaves 55 bytes under the
// 255-byte file-name limit of Linux file systems.
inline constexpr size_t kMaxPhotoNameBytes = 200;
// Longest artifact name (a relative path) in bytes.
inline constexpr size_t kMaxArtifactNameBytes = 255;

// A photo name is a plain file name: 1-200 bytes, no '/', '\\', whitespace (COLMAP's model files
// cannot hold it) or control characters, not "." or "..". InvalidArgument saying what to rename
// otherwise.
absl::Status CheckPhotoName(std::string_view name);

// An artifact name is a relative '/'-separated path of 1-255 bytes whose parts are not empty,
// "." or "..", without '\\' or control characters. InvalidArgument otherwise.
absl::Status CheckArtifactName(std::string_view name);

}  // namespace svbrdf::common
