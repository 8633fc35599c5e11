// The HTTP/JSON layer of svbrdf-server, for browsers and capture apps, over the same
// ServiceCore as gRPC (server/README.md, "HTTP API"): the same tokens (`Authorization: Bearer`),
// the same ownership rules, errors mapped once (http_status.h), bodies in protobuf's JSON
// mapping of the svbrdf.v1 messages. Photo uploads speak tus 1.0 (creation, checksum with
// sha256), job events are Server-Sent Events resumable with Last-Event-ID, artifact downloads
// take Range. cpp-httplib serves it; this header includes none of it.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/service/service_core.h"

namespace svbrdf::server {

struct HttpServerOptions {
  std::string address = "127.0.0.1:8080";  // host:port; port 0 picks a free port, see port()
  // Origins allowed to call from a browser page on another origin (CORS), e.g.
  // "https://app.example.com"; empty: no CORS headers, so browsers allow same-origin pages only.
  std::vector<std::string> cors_origins;
  // Connections served at once: each holds a thread while a request runs, and an event stream
  // holds one for as long as it is open; at most half of them serve event streams (beyond
  // that a new stream gets 503 with Retry-After). >= 4.
  int threads = 64;
  // A request body (a tus PATCH) that sends nothing for this long is dropped; what arrived is
  // kept for the resume. Milliseconds, >= 100.
  int64_t read_timeout_ms = 60'000;
  // An event stream with nothing to say sends a comment this often, so that proxies keep it and
  // a vanished client is noticed. Milliseconds, >= 100.
  int64_t event_keepalive_ms = 15'000;
  // The web app's built files (web/build.mjs output), served at / (index.html), no token needed;
  // "" = none. API routes are never shadowed: no file of the app lies under /v1.
  std::string web_dir;
  absl::Status Validate() const;
};

class HttpServer {
 public:
  // `core` must outlive the server. INVALID_ARGUMENT for bad options, UNAVAILABLE when the
  // address cannot be bound.
  static absl::StatusOr<std::unique_ptr<HttpServer>> Start(ServiceCore* core,
                                                           const HttpServerOptions& options);
  ~HttpServer();  // Shutdown()
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  int port() const;
  // Stops accepting, ends the event streams (their clients reconnect with Last-Event-ID) and
  // waits for requests in flight.
  void Shutdown();

  class Impl;

 private:
  explicit HttpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace svbrdf::server
