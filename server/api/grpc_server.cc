#include "server/api/grpc_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/impl/service_type.h>
#include <grpcpp/support/server_interceptor.h>

#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "server/api/grpc_services.h"
#include "server/api/keda_scaler.h"
#include "server/api/reflection_v1.h"

namespace svbrdf::server {

namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::InvalidArgumentError(absl::StrCat("cannot read the TLS ", what, " file ", path));
  }
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// gRPC answers a request that does not parse as its message with INTERNAL and an empty message
// (grpcpp's proto deserializer). That is the client's fault: say so, as INVALID_ARGUMENT. Our
// own handlers never send an INTERNAL without a message (ToGrpcStatus keeps the core's text).
class UnparsableRequestInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit UnparsableRequestInterceptor(std::string method) : method_(std::move(method)) {}

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    using Hook = grpc::experimental::InterceptionHookPoints;
    if (methods->QueryInterceptionHookPoint(Hook::PRE_SEND_STATUS)) {
      const grpc::Status status = methods->GetSendStatus();
      if (status.error_code() == grpc::StatusCode::INTERNAL && status.error_message().empty()) {
        methods->ModifySendStatus(grpc::Status(
            grpc::StatusCode::INVALID_ARGUMENT,
            absl::StrCat("the request to ", method_,
                         " is not a valid protobuf message of its type; build it with stubs "
                         "generated from proto/svbrdf/v1")));
      }
    }
    methods->Proceed();
  }

 private:
  std::string method_;
};

class UnparsableRequestInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    return new UnparsableRequestInterceptor(info->method() ? info->method() : "this method");
  }
};

}  // namespace

absl::StatusOr<std::unique_ptr<GrpcServer>> GrpcServer::Start(ServiceCore* core,
                                                              const GrpcServerOptions& options) {
  const std::string& address = options.address;
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options.tls_cert_file.empty() || !options.tls_key_file.empty()) {
    if (options.tls_cert_file.empty() || options.tls_key_file.empty()) {
      return absl::InvalidArgumentError("TLS needs both a certificate and a key file");
    }
    SVBRDF_ASSIGN_OR_RETURN(std::string cert, ReadPem(options.tls_cert_file, "certificate"));
    SVBRDF_ASSIGN_OR_RETURN(std::string key, ReadPem(options.tls_key_file, "key"));
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({key, cert});
    credentials = grpc::SslServerCredentials(ssl);
  }
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::unique_ptr<GrpcServer> server(new GrpcServer());
  server->core_ = core;
  if (options.upload_idle_timeout_ms < 100) {
    return absl::InvalidArgumentError("upload_idle_timeout_ms must be >= 100");
  }
  if (options.max_threads < 16) return absl::InvalidArgumentError("max_threads must be >= 16");
  server->services_ = MakeGrpcServices(core, options.upload_idle_timeout_ms);
  server->services_.push_back(MakeKedaScalerService(core));
  std::vector<std::string> names = GrpcServiceNames();
  names.push_back("externalscaler.ExternalScaler");
  std::vector<std::string> listed = names;
  for (const char* other : {"grpc.health.v1.Health", "grpc.reflection.v1.ServerReflection",
                            "grpc.reflection.v1alpha.ServerReflection"}) {
    listed.push_back(other);
  }
  server->services_.push_back(MakeReflectionV1Service(listed));
  grpc::ServerBuilder builder;
  builder.AddListeningPort(address, credentials, &server->port_);
  for (auto& service : server->services_) builder.RegisterService(service.get());
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
  interceptors.push_back(std::make_unique<UnparsableRequestInterceptorFactory>());
  builder.experimental().SetInterceptorCreators(std::move(interceptors));
  // A chunk is at most 1 MiB; leave room for the other fields.
  builder.SetMaxReceiveMessageSize(2 << 20);
  grpc::ResourceQuota quota("svbrdf-server");
  quota.SetMaxThreads(options.max_threads);
  builder.SetResourceQuota(quota);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Clients (the CLI, workers) may ping every 10 s to keep idle connections through NATs.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10'000);
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return absl::UnavailableError(absl::StrCat(
        "cannot listen on ", address, "; is another server running there? pick another port"));
  }
  // Health answers for "" (the whole server) and for each svbrdf service by name.
  auto* health = server->server_->GetHealthCheckService();
  for (const std::string& name : names) health->SetServingStatus(name, true);
  health->SetServingStatus(true);
  common::GetLogger("api")->info("gRPC listening on {} (port {})", address, server->port_);
  return server;
}

GrpcServer::~GrpcServer() { Shutdown(std::chrono::milliseconds(0)); }

void GrpcServer::Shutdown(std::chrono::milliseconds drain) {
  {
    std::lock_guard lock(mutex_);
    if (shut_down_) return;
    shut_down_ = true;
  }
  common::GetLogger("api")->info("shutting down: NOT_SERVING, draining for up to {} ms",
                                 drain.count());
  server_->GetHealthCheckService()->SetServingStatus(false);
  core_->Stop();
  server_->Shutdown(std::chrono::system_clock::now() + drain);
  server_->Wait();
}

void GrpcServer::Wait() { server_->Wait(); }

}  // namespace svbrdf::server
