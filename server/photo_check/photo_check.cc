#include "server/photo_check/photo_check.h"

namespace svbrdf::server {

PhotoChecker MakeIngestPhotoChecker(const worker::IngestOptions& options) {
  return [options](const std::string& path) {
    const worker::PhotoCheck check = worker::CheckPhoto(options, path);
    PhotoVerdict verdict;
    verdict.accepted = !check.rejected.has_value();
    verdict.reason = check.rejected.value_or("");
    verdict.warnings = check.warnings;
    verdict.width = check.width;
    verdict.height = check.height;
    return verdict;
  };
}

}  // namespace svbrdf::server
