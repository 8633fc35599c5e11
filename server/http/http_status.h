// THE mapping from absl::Status to an HTTP status and error body for the HTTP/JSON layer, the
// only one (as grpc_status.h is for gRPC). The body follows Google's JSON error shape:
//   {"error": {"code": 404, "status": "NOT_FOUND", "message": "...", "limit": "max_user_bytes"}}
// with "limit" only on RESOURCE_EXHAUSTED errors that name one (common/status/limit.h).
#pragma once

#include <string>

#include "absl/status/status.h"

namespace svbrdf::server {

// As Google's HTTP mapping of the canonical codes: OK 200; INVALID_ARGUMENT, OUT_OF_RANGE,
// FAILED_PRECONDITION 400; UNAUTHENTICATED 401; PERMISSION_DENIED 403; NOT_FOUND 404;
// ALREADY_EXISTS, ABORTED 409; CANCELLED 499; UNIMPLEMENTED 501; UNAVAILABLE 503;
// DEADLINE_EXCEEDED 504; others 500. RESOURCE_EXHAUSTED by the limit it names: 413 for
// max_photo_bytes, 507 for max_user_bytes and the disk, else 429.
int HttpStatusFor(const absl::Status& status);

// The JSON error body above. INTERNAL and UNKNOWN are logged, since they mean a bug or a broken
// disk rather than a bad request.
std::string ErrorBody(const absl::Status& status);

}  // namespace svbrdf::server
