// grpc.reflection.v1.ServerReflection over the process's generated descriptor pool. Debian's
// gRPC 1.51 serves only v1alpha; current tools (grpcurl, Postman, grpc_cli) ask for v1 first.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace grpc {
class Service;
}

namespace svbrdf::server {

// `service_names` is what list_services answers (fully-qualified, e.g. "svbrdf.v1.Admin").
std::unique_ptr<grpc::Service> MakeReflectionV1Service(std::vector<std::string> service_names);

}  // namespace svbrdf::server
