// What the HTTP layer's route files share: the caller from `Authorization`, replies in JSON and
// the one exit of every handler (Handle). Only server/http includes this (it pulls in
// cpp-httplib and the generated messages).
#pragma once

#include <httplib.h>

#include <atomic>
#include <cstdint>
#include <exception>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/message.h"
#include "server/http/http_server.h"
#include "server/service/service_core.h"

namespace svbrdf::server::http {

// Counters for /metrics that only this layer sees.
struct HttpCounters {
  std::atomic<int64_t> upload_bytes{0};  // photo bytes stored through tus PATCH
  std::atomic<int> active_streams{0};    // open event streams
  std::atomic<int64_t> requests{0};
  std::atomic<int64_t> errors{0};  // responses with status >= 400
};

// What every route file gets.
struct RouteContext {
  ServiceCore& core;
  const HttpServerOptions& options;
  HttpCounters& counters;
  const std::atomic<bool>& stopping;  // set by Shutdown: event streams end
};

absl::StatusOr<User> Caller(ServiceCore& core, const httplib::Request& request);
// The error's status and JSON body (http_status.h).
void ReplyError(httplib::Response& response, const absl::Status& status);
// `message` in protobuf's JSON mapping (lowerCamelCase names, fields at their defaults left out).
void ReplyJson(httplib::Response& response, const google::protobuf::Message& message,
               int status = 200);
// Parses a JSON body into `message` (an empty body leaves it at its defaults); INVALID_ARGUMENT
// naming what is wrong, unknown fields included.
absl::Status ParseJsonBody(const httplib::Request& request, google::protobuf::Message* message);
// The query parameters as a message, by its JSON names (`?pageSize=10&states=JOB_STATE_RUNNING`):
// each value is given as a JSON string, "true"/"false" as booleans; `repeated` names the fields
// that take a list. Unknown parameters are ignored.
absl::Status ParseQuery(const httplib::Request& request, const std::vector<std::string>& repeated,
                        google::protobuf::Message* message);

// Runs a handler body that returns absl::Status and replies with the error when it is not OK:
// the one exit of every route. Exceptions (from a library) become INTERNAL.
template <typename Body>
void Handle(httplib::Response& response, Body&& body) {
  absl::Status status;
  try {
    status = body();
  } catch (const std::exception& e) {
    status = absl::InternalError(absl::StrCat("unexpected exception: ", e.what()));
  }
  if (!status.ok()) ReplyError(response, status);
}

// Route files.
void AddJobRoutes(httplib::Server& server, const RouteContext& context);
void AddUploadRoutes(httplib::Server& server, const RouteContext& context);
void AddEventRoutes(httplib::Server& server, const RouteContext& context);

}  // namespace svbrdf::server::http
