// The gRPC server of svbrdf-server: the svbrdf.v1 services, grpc.health.v1 (SERVING while up)
// and server reflection, on one listening address. No generated headers here: svbrdf-server's
// main and tests include this without paying for them.
#pragma once

#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/service/service_core.h"

namespace grpc {
class Server;
class Service;
}  // namespace grpc

namespace svbrdf::server {

struct GrpcServerOptions {
  std::string address = "127.0.0.1:50051";  // port 0 picks a free port, see port()
  // TLS: PEM certificate chain and private key files; both empty = plaintext (loopback, or behind
  // a TLS-terminating proxy).
  std::string tls_cert_file;
  std::string tls_key_file;
  // An upload stream (photo or artifact) that sends nothing for this long is cancelled; what it
  // sent stays committed for a resume (the server's garbage collection removes partial uploads
  // that stay untouched for a day). Milliseconds, >= 100.
  int64_t upload_idle_timeout_ms = 60'000;
  // Cap on the threads that serve calls (each upload, long poll and unary call holds one while
  // it runs; watch streams hold none): beyond it new calls get RESOURCE_EXHAUSTED instead of the
  // process running out of memory. >= 16.
  int max_threads = 512;
  // HTTP/2 keepalive: the server pings a connection idle this long and drops it when no answer
  // comes within keepalive_timeout_ms (a client that vanished frees its streams). Milliseconds.
  int keepalive_time_ms = 60'000;
  int keepalive_timeout_ms = 20'000;
};

class GrpcServer {
 public:
  // `core` must outlive the server. INVALID_ARGUMENT for unreadable TLS files, UNAVAILABLE when
  // the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<GrpcServer>> Start(ServiceCore* core,
                                                           const GrpcServerOptions& options);
  // Plaintext on `address`.
  static absl::StatusOr<std::unique_ptr<GrpcServer>> Start(ServiceCore* core,
                                                           const std::string& address) {
    GrpcServerOptions options;
    options.address = address;
    return Start(core, options);
  }
  ~GrpcServer();

  int port() const { return port_; }

  // Graceful shutdown: health goes NOT_SERVING, the core stops (watch streams and long polls end
  // with UNAVAILABLE, telling clients to reconnect), in-flight RPCs get `drain` to finish, then
  // the rest are cancelled.
  void Shutdown(std::chrono::milliseconds drain);
  // Blocks until Shutdown() has completed.
  void Wait();

 private:
  GrpcServer() = default;
  ServiceCore* core_ = nullptr;
  std::vector<std::unique_ptr<grpc::Service>> services_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  std::mutex mutex_;
  bool shut_down_ = false;
};

}  // namespace svbrdf::server
