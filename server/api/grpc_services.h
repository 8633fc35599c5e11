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

std::vector<std::unique_ptr<grpc::Service>> MakeGrpcServices(ServiceCore* core);
// The fully-qualified names of those services, e.g. "svbrdf.v1.Reconstruction".
std::vector<std::string> GrpcServiceNames();

}  // namespace svbrdf::server
