#include "server/http/http_status.h"

#include <nlohmann/json.hpp>
#include <optional>

#include "absl/status/status.h"
#include "common/logging/logging.h"
#include "common/status/limit.h"

namespace svbrdf::server {

int HttpStatusFor(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kOk:
      return 200;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
    case absl::StatusCode::kFailedPrecondition:
      return 400;
    case absl::StatusCode::kUnauthenticated:
      return 401;
    case absl::StatusCode::kPermissionDenied:
      return 403;
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kAborted:
      return 409;
    case absl::StatusCode::kResourceExhausted: {
      const std::optional<std::string> limit = common::LimitOf(status);
      if (limit == common::kLimitPhotoBytes) return 413;
      if (limit == common::kLimitUserBytes || limit == common::kLimitDisk) return 507;
      return 429;
    }
    case absl::StatusCode::kCancelled:
      return 499;
    case absl::StatusCode::kUnimplemented:
      return 501;
    case absl::StatusCode::kUnavailable:
      return 503;
    case absl::StatusCode::kDeadlineExceeded:
      return 504;
    default:
      return 500;
  }
}

std::string ErrorBody(const absl::Status& status) {
  if (status.code() == absl::StatusCode::kInternal || status.code() == absl::StatusCode::kUnknown) {
    common::GetLogger("http")->error("internal error returned to a client: {}", status.ToString());
  }
  nlohmann::json error = {{"code", HttpStatusFor(status)},
                          {"status", absl::StatusCodeToString(status.code())},
                          {"message", std::string(status.message())}};
  if (std::optional<std::string> limit = common::LimitOf(status)) error["limit"] = *limit;
  return nlohmann::json{{"error", error}}.dump();
}

}  // namespace svbrdf::server
