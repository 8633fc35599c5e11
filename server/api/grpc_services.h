// The gRPC services svbrdf.v1.Reconstruction, svbrdf.v1.Admin and svbrdf.v1.WorkerService over
// one ServiceCore (which must outlive them).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "server/service/service_core.h"

namespace grpc {
class Service;
}

namespace svbrdf::server {

// Upload streams silent for `upload_idle_timeout_ms` are cancelled (DEADLINE_EXCEEDED to the
// client, the bytes so far kept for a resume).
std::vector<std::unique_ptr<grpc::Service>> MakeGrpcServices(ServiceCore* core,
                                                             int64_t upload_idle_timeout_ms);
// The fully-qualified names of those services, e.g. "svbrdf.v1.Reconstruction".
std::vector<std::string> GrpcServiceNames();

}  // namespace svbrdf::server
