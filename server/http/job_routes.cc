// Jobs, photos and artifacts over HTTP/JSON: the Reconstruction service's unary calls, one
// route each, bodies and replies in protobuf's JSON mapping (server/README.md, "HTTP API").
#include <httplib.h>

#include <algorithm>

#include "common/status/status_macros.h"
#include "server/api/convert.h"
#include "server/http/http_handlers.h"
#include "svbrdf/v1/reconstruction.pb.h"

#ifndef SVBRDF_VERSION
#define SVBRDF_VERSION "0.0.0"
#endif

namespace svbrdf::server::http {
namespace {

constexpr int64_t kDownloadChunk = 1 << 20;
constexpr char kJob[] = R"(/v1/jobs/([^/:]+))";

// Routes on one job: authenticates, parses the id from the path, calls `fn(caller, job_id)`.
template <typename Fn>
httplib::Server::Handler OnJob(ServiceCore& core, Fn fn) {
  return [&core, fn](const httplib::Request& request, httplib::Response& response) {
    Handle(response, [&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
      return fn(request, response, caller, job_id);
    });
  };
}

// POST /v1/jobs/{id}:commit and the like: the call's Job as the reply.
template <typename Call>
httplib::Server::Handler JobMethod(ServiceCore& core, Call call) {
  return OnJob(core,
               [&core, call](const httplib::Request&, httplib::Response& response,
                             const User& caller, int64_t job_id) -> absl::Status {
                 SVBRDF_ASSIGN_OR_RETURN(Job job, (core.*call)(caller, job_id));
                 ReplyJson(response, ToProto(job, core.UserName(job.owner_id)));
                 return absl::OkStatus();
               });
}

void AddJobCalls(httplib::Server& server, ServiceCore& core) {
  server.Post("/v1/jobs", [&core](const httplib::Request& request, httplib::Response& response) {
    Handle(response, [&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
      v1::CreateJobRequest create;
      SVBRDF_RETURN_IF_ERROR(ParseJsonBody(request, &create));
      SVBRDF_ASSIGN_OR_RETURN(Job job,
                              core.CreateJob(caller, create.name(), FromProto(create.options()),
                                             create.priority(), create.request_id()));
      response.set_header("Location", absl::StrCat("/v1/jobs/", job.id));
      ReplyJson(response, ToProto(job, caller.name), 201);
      return absl::OkStatus();
    });
  });
  server.Get("/v1/jobs", [&core](const httplib::Request& request, httplib::Response& response) {
    Handle(response, [&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
      v1::ListJobsRequest list;
      SVBRDF_RETURN_IF_ERROR(ParseQuery(request, {"states"}, &list));
      SVBRDF_ASSIGN_OR_RETURN(JobQuery query, JobQueryFromProto(list));
      SVBRDF_ASSIGN_OR_RETURN(JobPage page, core.ListJobs(caller, query, list.all_users()));
      v1::ListJobsResponse reply;
      for (const Job& job : page.jobs)
        *reply.add_jobs() = ToProto(job, core.UserName(job.owner_id));
      if (page.next_before_id != 0) reply.set_next_page_token(absl::StrCat(page.next_before_id));
      ReplyJson(response, reply);
      return absl::OkStatus();
    });
  });
  server.Get(kJob, OnJob(core,
                         [&core](const httplib::Request& request, httplib::Response& response,
                                 const User& caller, int64_t job_id) -> absl::Status {
                           v1::GetJobRequest get;
                           SVBRDF_RETURN_IF_ERROR(ParseQuery(request, {}, &get));
                           SVBRDF_ASSIGN_OR_RETURN(Job job, core.GetJob(caller, job_id));
                           v1::GetJobResponse reply;
                           *reply.mutable_job() = ToProto(job, core.UserName(job.owner_id));
                           if (get.include_photos()) {
                             SVBRDF_ASSIGN_OR_RETURN(std::vector<Photo> photos,
                                                     core.ListPhotos(caller, job_id));
                             for (const Photo& photo : photos) *reply.add_photos() = ToProto(photo);
                           }
                           ReplyJson(response, reply);
                           return absl::OkStatus();
                         }));
  server.Delete(kJob, OnJob(core,
                            [&core](const httplib::Request&, httplib::Response& response,
                                    const User& caller, int64_t job_id) -> absl::Status {
                              SVBRDF_RETURN_IF_ERROR(core.DeleteJob(caller, job_id));
                              ReplyJson(response, v1::DeleteJobResponse());
                              return absl::OkStatus();
                            }));
  // A retake: the photo goes, its name is free again.
  server.Delete(
      absl::StrCat(kJob, "/photos/(.+)"),
      OnJob(core,
            [&core](const httplib::Request& request, httplib::Response& response,
                    const User& caller, int64_t job_id) -> absl::Status {
              SVBRDF_RETURN_IF_ERROR(core.DeletePhoto(caller, job_id, request.matches[2].str()));
              ReplyJson(response, v1::DeletePhotoResponse());
              return absl::OkStatus();
            }));
  server.Post(absl::StrCat(kJob, ":commit"), JobMethod(core, &ServiceCore::CommitJob));
  server.Post(absl::StrCat(kJob, ":cancel"), JobMethod(core, &ServiceCore::CancelJob));
  server.Post(absl::StrCat(kJob, ":retry"), JobMethod(core, &ServiceCore::RetryJob));
}

void AddArtifactCalls(httplib::Server& server, ServiceCore& core) {
  server.Get(absl::StrCat(kJob, "/artifacts"),
             OnJob(core,
                   [&core](const httplib::Request&, httplib::Response& response, const User& caller,
                           int64_t job_id) -> absl::Status {
                     SVBRDF_ASSIGN_OR_RETURN(std::vector<Artifact> artifacts,
                                             core.ListArtifacts(caller, job_id));
                     v1::ListArtifactsResponse reply;
                     for (const Artifact& artifact : artifacts)
                       *reply.add_artifacts() = ToProto(artifact);
                     ReplyJson(response, reply);
                     return absl::OkStatus();
                   }));
  // The bytes, with Range (cpp-httplib answers 206 and asks the provider for the ranges only).
  server.Get(absl::StrCat(kJob, "/artifacts/(.+)"),
             OnJob(core,
                   [&core](const httplib::Request& request, httplib::Response& response,
                           const User& caller, int64_t job_id) -> absl::Status {
                     SVBRDF_ASSIGN_OR_RETURN(
                         Artifact artifact,
                         core.GetArtifact(caller, job_id, request.matches[2].str()));
                     response.set_header("Accept-Ranges", "bytes");
                     response.set_header("ETag", absl::StrCat("\"", artifact.sha256, "\""));
                     response.set_content_provider(
                         static_cast<size_t>(artifact.size_bytes), artifact.media_type,
                         [&core, sha256 = artifact.sha256](size_t offset, size_t length,
                                                           httplib::DataSink& sink) {
                           absl::StatusOr<std::string> data = core.ReadBlob(
                               sha256, static_cast<int64_t>(offset),
                               std::min<int64_t>(static_cast<int64_t>(length), kDownloadChunk));
                           if (!data.ok() || data->empty()) return false;
                           return sink.write(data->data(), data->size());
                         });
                     return absl::OkStatus();
                   }));
}

}  // namespace

void AddJobRoutes(httplib::Server& server, const RouteContext& context) {
  ServiceCore& core = context.core;
  server.Get("/v1/info", [&core](const httplib::Request& request, httplib::Response& response) {
    Handle(response, [&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
      SVBRDF_RETURN_IF_ERROR(core.CheckClient(caller));
      SVBRDF_ASSIGN_OR_RETURN(ServiceStats stats, core.Stats());
      ReplyJson(response, ServerInfoToProto(core.limits(), stats, caller, SVBRDF_VERSION));
      return absl::OkStatus();
    });
  });
  AddJobCalls(server, core);
  AddArtifactCalls(server, core);
}

}  // namespace svbrdf::server::http
