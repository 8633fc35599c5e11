// The HTTP server's lifecycle and what all routes share: auth, JSON, CORS, /healthz, /metrics.
// Routes live in job_routes.cc, upload_routes.cc (tus) and event_routes.cc (SSE).
#include "server/http/http_server.h"

#include <google/protobuf/util/json_util.h>
#include <httplib.h>

#include <csignal>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "server/http/http_handlers.h"
#include "server/http/http_status.h"

namespace svbrdf::server {
namespace http {

absl::StatusOr<User> Caller(ServiceCore& core, const httplib::Request& request) {
  return core.Authenticate(request.get_header_value("Authorization"));
}

void ReplyError(httplib::Response& response, const absl::Status& status) {
  response.status = HttpStatusFor(status);
  if (status.code() == absl::StatusCode::kUnauthenticated) {
    response.set_header("WWW-Authenticate", "Bearer");
  }
  response.set_content(ErrorBody(status), "application/json");
}

void ReplyJson(httplib::Response& response, const google::protobuf::Message& message, int status) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  response.status = status;
  response.set_content(json, "application/json");
}

absl::Status ParseJsonBody(const httplib::Request& request, google::protobuf::Message* message) {
  if (absl::StripAsciiWhitespace(request.body).empty()) return absl::OkStatus();
  const auto parsed = google::protobuf::util::JsonStringToMessage(request.body, message);
  if (!parsed.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("the body is not a ",
                                                   message->GetDescriptor()->name(), " in JSON (",
                                                   parsed.message().as_string(), ")"));
  }
  return absl::OkStatus();
}

absl::Status ParseQuery(const httplib::Request& request, const std::vector<std::string>& repeated,
                        google::protobuf::Message* message) {
  nlohmann::json object = nlohmann::json::object();
  for (const auto& [key, value] : request.params) {
    const nlohmann::json item = value == "true"    ? nlohmann::json(true)
                                : value == "false" ? nlohmann::json(false)
                                                   : nlohmann::json(value);
    if (std::find(repeated.begin(), repeated.end(), key) != repeated.end()) {
      object[key].push_back(item);
    } else {
      object[key] = item;
    }
  }
  // Unknown parameters are ignored (a browser's cache-buster, `?_=123`); known ones must parse.
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = true;
  const auto parsed = google::protobuf::util::JsonStringToMessage(object.dump(), message, options);
  if (!parsed.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad query parameters (", parsed.message().as_string(), ")"));
  }
  return absl::OkStatus();
}

}  // namespace http

namespace {

// The headers a browser page on another origin may send and read (tus and SSE need theirs).
constexpr char kCorsAllowHeaders[] =
    "Authorization, Content-Type, Last-Event-ID, Tus-Resumable, Upload-Length, Upload-Offset, "
    "Upload-Metadata, Upload-Checksum, X-Requested-With";
constexpr char kCorsExposeHeaders[] =
    "Location, Upload-Offset, Upload-Length, Upload-Metadata, Tus-Resumable, Tus-Version, "
    "Tus-Extension, Tus-Max-Size, Tus-Checksum-Algorithm, WWW-Authenticate";

// "host:port" or "[v6]:port".
absl::StatusOr<std::pair<std::string, int>> SplitAddress(const std::string& address) {
  const size_t colon = address.rfind(':');
  int port = -1;
  if (colon == std::string::npos || !absl::SimpleAtoi(address.substr(colon + 1), &port) ||
      port < 0 || port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(
        "HTTP address '", address, "' is not host:port (e.g. 127.0.0.1:8080, 0.0.0.0:0)"));
  }
  std::string host = address.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  return std::make_pair(host, port);
}

}  // namespace

absl::Status HttpServerOptions::Validate() const {
  if (threads < 4) return absl::InvalidArgumentError("HTTP threads must be >= 4");
  if (read_timeout_ms < 100)
    return absl::InvalidArgumentError("HTTP read timeout must be >= 100 ms");
  if (event_keepalive_ms < 100) {
    return absl::InvalidArgumentError("HTTP event keepalive must be >= 100 ms");
  }
  for (const std::string& origin : cors_origins) {
    if (origin.find("://") == std::string::npos || origin.back() == '/') {
      return absl::InvalidArgumentError(
          absl::StrCat("CORS origin '", origin, "' must be scheme://host[:port] without a path"));
    }
  }
  return SplitAddress(address).status();
}

class HttpServer::Impl {
 public:
  Impl(ServiceCore* core, const HttpServerOptions& options)
      : core_(*core), options_(options), context_{core_, options_, counters_, stopping_} {}
  ~Impl() { Shutdown(); }

  absl::Status Listen() {
    SVBRDF_ASSIGN_OR_RETURN(auto address, SplitAddress(options_.address));
    const int threads = options_.threads;
    server_.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
    server_.set_read_timeout(std::chrono::milliseconds(options_.read_timeout_ms));
    server_.set_payload_max_length(static_cast<size_t>(core_.limits().max_photo_bytes) + (1 << 20));
    server_.set_pre_routing_handler(
        [this](const httplib::Request& request, httplib::Response& response) {
          return PreRoute(request, response);
        });
    server_.set_logger([this](const httplib::Request&, const httplib::Response& response) {
      ++counters_.requests;
      if (response.status >= 400) ++counters_.errors;
    });
    server_.set_exception_handler(
        [](const httplib::Request&, httplib::Response& response, std::exception_ptr) {
          http::ReplyError(response, absl::InternalError("unexpected exception in a handler"));
        });
    if (!options_.web_dir.empty() && !server_.set_mount_point("/", options_.web_dir)) {
      return absl::NotFoundError(absl::StrCat(
          "--web-dir ", options_.web_dir, " is not a folder (build the web app: cmake --build)"));
    }
    AddServiceRoutes();
    http::AddJobRoutes(server_, context_);
    http::AddUploadRoutes(server_, context_);
    http::AddEventRoutes(server_, context_);
    server_.set_error_handler([](const httplib::Request& request, httplib::Response& response) {
      if (response.status == 404 && response.body.empty()) {
        http::ReplyError(response, absl::NotFoundError(absl::StrCat(
                                       "no route for ", request.method, " ", request.path,
                                       "; the API is under /v1 (server/README.md)")));
      }
    });
    port_ = address.second == 0
                ? server_.bind_to_any_port(address.first)
                : (server_.bind_to_port(address.first, address.second) ? address.second : -1);
    if (port_ <= 0) {
      return absl::UnavailableError(absl::StrCat("cannot listen for HTTP on ", options_.address,
                                                 " (in use, or not an address of this host)"));
    }
    thread_ = std::thread([this] {
      server_.listen_after_bind();
      listen_ended_ = true;
    });
    // cpp-httplib's stop() does nothing before the accept loop runs: wait for it, so that a
    // Shutdown right after Start cannot leave the loop running.
    while (!server_.is_running() && !listen_ended_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (listen_ended_) return absl::UnavailableError("the HTTP accept loop ended at once");
    return absl::OkStatus();
  }

  void Shutdown() {
    if (stopping_.exchange(true)) return;
    server_.stop();
    if (thread_.joinable()) thread_.join();
  }

  int port() const { return port_; }

 private:
  // CORS for the origins named in the options: the headers on every reply, preflights answered
  // here.
  httplib::Server::HandlerResponse PreRoute(const httplib::Request& request,
                                            httplib::Response& response) {
    const std::string origin = request.get_header_value("Origin");
    const bool allowed =
        !origin.empty() && std::find(options_.cors_origins.begin(), options_.cors_origins.end(),
                                     origin) != options_.cors_origins.end();
    if (allowed) {
      response.set_header("Access-Control-Allow-Origin", origin);
      response.set_header("Vary", "Origin");
      response.set_header("Access-Control-Expose-Headers", kCorsExposeHeaders);
    }
    if (request.method == "OPTIONS" && request.has_header("Access-Control-Request-Method")) {
      response.status = allowed ? 204 : 403;
      if (allowed) {
        response.set_header("Access-Control-Allow-Methods",
                            "GET, HEAD, POST, PATCH, DELETE, OPTIONS");
        response.set_header("Access-Control-Allow-Headers", kCorsAllowHeaders);
        response.set_header("Access-Control-Max-Age", "600");
      }
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  }

  void AddServiceRoutes() {
    server_.Get("/healthz", [this](const httplib::Request&, httplib::Response& response) {
      const bool up = !core_.stopping() && core_.Stats().ok();
      response.status = up ? 200 : 503;
      response.set_content(up ? "ok\n" : "unavailable\n", "text/plain");
    });
    server_.Get("/metrics", [this](const httplib::Request&, httplib::Response& response) {
      http::Handle(response, [&]() -> absl::Status {
        SVBRDF_ASSIGN_OR_RETURN(ServiceStats stats, core_.Stats());
        response.set_content(Metrics(stats), "text/plain; version=0.0.4");
        return absl::OkStatus();
      });
    });
  }

  // Prometheus' text format.
  std::string Metrics(const ServiceStats& stats) const {
    std::string out;
    const auto metric = [&out](const char* name, const char* type, const char* help,
                               const std::string& samples) {
      absl::StrAppend(&out, "# HELP ", name, " ", help, "\n# TYPE ", name, " ", type, "\n",
                      samples);
    };
    std::string by_state;
    for (JobState state : {JobState::kUploading, JobState::kQueued, JobState::kRunning,
                           JobState::kSucceeded, JobState::kFailed, JobState::kCancelled}) {
      const auto it = stats.queue.by_state.find(state);
      absl::StrAppend(&by_state, "svbrdf_jobs{state=\"", absl::AsciiStrToLower(JobStateName(state)),
                      "\"} ", it == stats.queue.by_state.end() ? 0 : it->second, "\n");
    }
    metric("svbrdf_jobs", "gauge", "Jobs by state.", by_state);
    std::string stage_seconds, stage_runs;
    for (const auto& [stage, time] : stats.stages) {
      absl::StrAppend(&stage_seconds, "svbrdf_stage_seconds_total{stage=\"", stage, "\"} ",
                      time.seconds, "\n");
      absl::StrAppend(&stage_runs, "svbrdf_stage_runs_total{stage=\"", stage, "\"} ", time.runs,
                      "\n");
    }
    metric("svbrdf_stage_seconds_total", "counter",
           "Wall-clock seconds workers spent in each pipeline stage (finished stages).",
           stage_seconds);
    metric("svbrdf_stage_runs_total", "counter", "Pipeline stages finished, by stage.", stage_runs);
    metric("svbrdf_queue_length", "gauge", "Jobs waiting for a worker.",
           absl::StrCat("svbrdf_queue_length ", stats.queue.queued, "\n"));
    metric("svbrdf_workers", "gauge", "Workers seen in the last minute.",
           absl::StrCat("svbrdf_workers ", stats.workers, "\n"));
    metric("svbrdf_http_upload_bytes_total", "counter", "Photo bytes stored through tus uploads.",
           absl::StrCat("svbrdf_http_upload_bytes_total ", counters_.upload_bytes.load(), "\n"));
    metric("svbrdf_http_active_streams", "gauge", "Open event streams (SSE).",
           absl::StrCat("svbrdf_http_active_streams ", counters_.active_streams.load(), "\n"));
    metric("svbrdf_http_requests_total", "counter", "HTTP requests answered.",
           absl::StrCat("svbrdf_http_requests_total ", counters_.requests.load(), "\n"));
    metric("svbrdf_http_errors_total", "counter", "HTTP requests answered with a 4xx or 5xx.",
           absl::StrCat("svbrdf_http_errors_total ", counters_.errors.load(), "\n"));
    return out;
  }

  ServiceCore& core_;
  const HttpServerOptions options_;
  http::HttpCounters counters_;
  std::atomic<bool> stopping_{false};
  http::RouteContext context_;
  httplib::Server server_;
  std::thread thread_;
  std::atomic<bool> listen_ended_{false};
  int port_ = -1;
};

absl::StatusOr<std::unique_ptr<HttpServer>> HttpServer::Start(ServiceCore* core,
                                                              const HttpServerOptions& options) {
  SVBRDF_RETURN_IF_ERROR(options.Validate());
  // cpp-httplib writes to sockets without MSG_NOSIGNAL: a client that hangs up mid-reply would
  // otherwise kill the process with SIGPIPE.
  ::signal(SIGPIPE, SIG_IGN);
  auto impl = std::make_unique<Impl>(core, options);
  SVBRDF_RETURN_IF_ERROR(impl->Listen());
  common::GetLogger("http")->info(
      "serving HTTP on port {}{}", impl->port(),
      options.cors_origins.empty()
          ? std::string()
          : absl::StrCat(" (CORS for ", absl::StrJoin(options.cors_origins, ", "), ")"));
  return std::unique_ptr<HttpServer>(new HttpServer(std::move(impl)));
}

HttpServer::HttpServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HttpServer::~HttpServer() { Shutdown(); }
int HttpServer::port() const { return impl_->port(); }
void HttpServer::Shutdown() { impl_->Shutdown(); }

}  // namespace svbrdf::server
