// grpc::Status -> absl::Status for the gRPC clients of the service (the worker agent, the client
// library). The codes are the same numbers in both; the server's direction, with its logging, is
// server/api/grpc_status.h.
#pragma once

#include <grpcpp/support/status.h>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace svbrdf {

// OK stays OK; otherwise the same code, with `context` ("fetching photo a.jpg") before the
// server's message when given.
inline absl::Status FromGrpcStatus(const grpc::Status& status, absl::string_view context = {}) {
  if (status.ok()) return absl::OkStatus();
  const auto code = static_cast<absl::StatusCode>(status.error_code());
  if (context.empty()) return absl::Status(code, status.error_message());
  return absl::Status(code, absl::StrCat(context, ": ", status.error_message()));
}

}  // namespace svbrdf
