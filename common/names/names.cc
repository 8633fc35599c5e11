#include "common/names/names.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/logging/logging.h"

namespace svbrdf::common {
namespace {

bool HasControlCharacter(std::string_view text) {
  return std::any_of(text.begin(), text.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u < 0x20 || u == 0x7f;
  });
}

}  // namespace

absl::Status CheckPhotoName(std::string_view name) {
  if (name.empty() || name.size() > kMaxPhotoNameBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "photo name '", LogSafe(name.substr(0, 64)), name.size() > 64 ? "...'" : "'", " is ",
        name.size(), " bytes; it must be 1-", kMaxPhotoNameBytes, " bytes: rename the photo"));
  }
  if (name == "." || name == "..") {
    return absl::InvalidArgumentError("photo name may not be '.' or '..': rename the photo");
  }
  if (name.find_first_of("/\\") != std::string_view::npos || HasControlCharacter(name)) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo name '", LogSafe(name),
                     "' may not contain '/', '\\' or control characters: rename the photo"));
  }
  if (name.find_first_of(" \t\n\v\f\r") != std::string_view::npos) {
    return absl::InvalidArgumentError(absl::StrCat(
        "photo name '", LogSafe(name),
        "' contains whitespace, which COLMAP's model files cannot hold: rename the photo (e.g. "
        "spaces to _)"));
  }
  return absl::OkStatus();
}

absl::Status CheckArtifactName(std::string_view name) {
  if (name.empty() || name.size() > kMaxArtifactNameBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("artifact name must be 1-", kMaxArtifactNameBytes, " bytes"));
  }
  if (name.find('\\') != std::string_view::npos || HasControlCharacter(name)) {
    return absl::InvalidArgumentError(
        absl::StrCat("artifact name '", LogSafe(name), "' has a forbidden character"));
  }
  size_t start = 0;
  while (start <= name.size()) {
    const size_t end = std::min(name.find('/', start), name.size());
    const std::string_view part = name.substr(start, end - start);
    if (part.empty() || part == "." || part == "..") {
      return absl::InvalidArgumentError(absl::StrCat(
          "artifact name '", LogSafe(name), "' must be a relative path without '.' or '..'"));
    }
    start = end + 1;
  }
  return absl::OkStatus();
}

}  // namespace svbrdf::common
