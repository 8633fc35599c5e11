// THE mapping from absl::Status to grpc::Status, the only one (docs/DESIGN.md, "API errors: one
// status mapping"). Every RPC handler returns through it.
#pragma once

#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace svbrdf::server {

// Same code (absl and gRPC share the canonical codes), same message. INTERNAL and UNKNOWN are
// logged, since they mean a bug or a broken disk rather than a bad request.
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace svbrdf::server
