// Job events over HTTP: GET /v1/jobs/{id}/events lists them as JSON (?afterSeq=, at most 200), or,
// for `Accept: text/event-stream` (EventSource), streams them as Server-Sent Events: `id:` is the
// event's seq, so a reconnect's Last-Event-ID resumes after the last event received, and each
// `data:` is one JobEvent in JSON. The stream ends once the job is terminal and every event has
// been sent; a reconnect then gets 204, which tells EventSource to stop.
#include <google/protobuf/util/json_util.h>
#include <httplib.h>

#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "common/status/status_macros.h"
#include "server/api/convert.h"
#include "server/http/http_handlers.h"
#include "svbrdf/v1/reconstruction.pb.h"

namespace svbrdf::server::http {
namespace {

constexpr int kBatch = 200;

// One open stream: its position and the wake from the core's notifier.
struct EventStream {
  EventStream(const RouteContext& context, User caller, int64_t job_id, int64_t after)
      : context(context), caller(std::move(caller)), job_id(job_id), after(after) {}
  const RouteContext& context;
  User caller;
  int64_t job_id = 0;
  int64_t after = 0;  // the last seq sent
  std::mutex mutex;
  std::condition_variable woken;
  bool wake = false;
};

std::string Frame(const v1::JobEvent& event) {
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(event, &json);
  return absl::StrCat("id: ", event.seq(), "\ndata: ", json, "\n\n");
}

// One turn of the stream: sends the next batch of events, or ends it, or waits for the job's
// next write (at most the keepalive interval, then sends a comment). False drops the connection.
bool Pump(const std::shared_ptr<EventStream>& stream, httplib::DataSink& sink) {
  ServiceCore& core = stream->context.core;
  absl::StatusOr<std::vector<Event>> events =
      core.ListEvents(stream->caller, stream->job_id, stream->after, kBatch);
  if (!events.ok()) return false;  // the job was deleted: the client's reconnect gets 404
  if (!events->empty()) {
    for (const Event& event : *events) {
      const std::string frame = Frame(ToProto(event));
      if (!sink.write(frame.data(), frame.size())) return false;
      stream->after = event.seq;
    }
    return true;
  }
  absl::StatusOr<bool> finished =
      core.EventsFinished(stream->caller, stream->job_id, stream->after);
  if (!finished.ok()) return false;
  if (*finished || stream->context.stopping || core.stopping()) {
    sink.done();
    return true;
  }
  {
    std::lock_guard lock(stream->mutex);
    stream->wake = false;
  }
  std::weak_ptr<EventStream> weak = stream;
  const uint64_t subscription = core.SubscribeEvents(stream->job_id, stream->after, [weak] {
    if (auto s = weak.lock()) {
      std::lock_guard lock(s->mutex);
      s->wake = true;
      s->woken.notify_all();
    }
  });
  bool woken = false;
  {
    std::unique_lock lock(stream->mutex);
    // Wakes at least every 250 ms to see Shutdown.
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::milliseconds(stream->context.options.event_keepalive_ms);
    while (!stream->wake && !stream->context.stopping &&
           std::chrono::steady_clock::now() < deadline) {
      stream->woken.wait_for(lock, std::chrono::milliseconds(250));
    }
    woken = stream->wake;
  }
  core.Unsubscribe(subscription);
  if (!woken && !stream->context.stopping) {
    static constexpr char kKeepalive[] = ": keepalive\n\n";
    return sink.write(kKeepalive, sizeof(kKeepalive) - 1);
  }
  return true;
}

void ListOrStream(const RouteContext& context, const httplib::Request& request,
                  httplib::Response& response) {
  ServiceCore& core = context.core;
  Handle(response, [&]() -> absl::Status {
    SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
    SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
    v1::WatchJobRequest query;
    SVBRDF_RETURN_IF_ERROR(ParseQuery(request, {}, &query));
    int64_t after = std::max<int64_t>(0, query.after_seq());
    if (request.has_header("Last-Event-ID") &&
        !absl::SimpleAtoi(request.get_header_value("Last-Event-ID"), &after)) {
      return absl::InvalidArgumentError("Last-Event-ID must be the seq of an event");
    }
    // Ownership, and the events so far (also what a JSON list returns).
    SVBRDF_ASSIGN_OR_RETURN(std::vector<Event> events,
                            core.ListEvents(caller, job_id, after, kBatch));
    if (!absl::StrContains(request.get_header_value("Accept"), "text/event-stream")) {
      // {"events": [JobEvent, ...]}: no message holds a list of events, so joined here.
      std::string body = "{\"events\":[";
      for (size_t i = 0; i < events.size(); ++i) {
        std::string json;
        (void)google::protobuf::util::MessageToJsonString(ToProto(events[i]), &json);
        absl::StrAppend(&body, i ? "," : "", json);
      }
      response.set_content(body + "]}", "application/json");
      return absl::OkStatus();
    }
    SVBRDF_ASSIGN_OR_RETURN(bool finished, core.EventsFinished(caller, job_id, after));
    if (finished) {
      response.status = 204;
      return absl::OkStatus();
    }
    // Each stream holds a connection thread: past half of them, new streams wait (503), so that
    // idle watchers cannot starve uploads and calls.
    if (context.counters.active_streams >= context.options.threads / 2) {
      response.set_header("Retry-After", "5");
      return absl::UnavailableError(
          absl::StrCat("too many open event streams (", context.options.threads / 2,
                       "); retry in a few seconds, or poll GET /v1/jobs/ID/events?afterSeq=N"));
    }
    auto stream = std::make_shared<EventStream>(context, caller, job_id, after);
    response.set_header("Cache-Control", "no-cache");
    response.set_header("X-Accel-Buffering", "no");  // nginx: do not hold the stream back
    ++context.counters.active_streams;
    response.set_chunked_content_provider(
        "text/event-stream",
        [stream](size_t, httplib::DataSink& sink) { return Pump(stream, sink); },
        [&counters = context.counters](bool) { --counters.active_streams; });
    return absl::OkStatus();
  });
}

}  // namespace

void AddEventRoutes(httplib::Server& server, const RouteContext& context) {
  server.Get(R"(/v1/jobs/([^/:]+)/events)",
             [&context](const httplib::Request& request, httplib::Response& response) {
               ListOrStream(context, request, response);
             });
}

}  // namespace svbrdf::server::http
