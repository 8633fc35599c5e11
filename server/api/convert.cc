#include "server/api/convert.h"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"
#include "server/coverage/coverage_summary.h"

namespace svbrdf::server {

v1::JobState ToProto(JobState state) {
  switch (state) {
    case JobState::kUploading:
      return v1::UPLOADING;
    case JobState::kQueued:
      return v1::QUEUED;
    case JobState::kRunning:
      return v1::RUNNING;
    case JobState::kSucceeded:
      return v1::SUCCEEDED;
    case JobState::kFailed:
      return v1::FAILED;
    case JobState::kCancelled:
      return v1::CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

absl::StatusOr<JobState> FromProto(v1::JobState state) {
  switch (state) {
    case v1::UPLOADING:
      return JobState::kUploading;
    case v1::QUEUED:
      return JobState::kQueued;
    case v1::RUNNING:
      return JobState::kRunning;
    case v1::SUCCEEDED:
      return JobState::kSucceeded;
    case v1::FAILED:
      return JobState::kFailed;
    case v1::CANCELLED:
      return JobState::kCancelled;
    default:
      return absl::InvalidArgumentError(absl::StrCat("job state ", static_cast<int>(state),
                                                     " is not a state; use UPLOADING..CANCELLED"));
  }
}

v1::Role ToProto(Role role) {
  switch (role) {
    case Role::kUser:
      return v1::USER;
    case Role::kAdmin:
      return v1::ADMIN;
    case Role::kWorker:
      return v1::WORKER;
  }
  return v1::USER;
}

Role FromProto(v1::Role role) {
  if (role == v1::ADMIN) return Role::kAdmin;
  if (role == v1::WORKER) return Role::kWorker;
  return Role::kUser;
}

JobOptions FromProto(const v1::PipelineOptions& options) {
  JobOptions out;
  out.preset = options.preset();
  out.basis_count = static_cast<int>(std::min<uint32_t>(options.basis_count(), 1000));
  out.max_iterations = static_cast<int>(std::min<uint32_t>(options.max_iterations(), 100000));
  out.test_fraction = options.test_fraction();
  out.overrides_json = options.overrides_json();
  out.flash_json = options.flash_json();
  return out;
}

v1::PipelineOptions OptionsToProto(const JobOptions& options) {
  v1::PipelineOptions out;
  out.set_preset(options.preset);
  out.set_basis_count(static_cast<uint32_t>(options.basis_count));
  out.set_max_iterations(static_cast<uint32_t>(options.max_iterations));
  out.set_test_fraction(options.test_fraction);
  out.set_overrides_json(options.overrides_json);
  out.set_flash_json(options.flash_json);
  return out;
}

v1::Job ToProto(const Job& job, const std::string& owner) {
  v1::Job out;
  out.set_job_id(absl::StrCat(job.id));
  out.set_name(job.name);
  out.set_state(ToProto(job.state));
  out.set_owner(owner);
  *out.mutable_options() = OptionsToProto(JobOptions::FromJson(job.options_json));
  out.set_priority(job.priority);
  out.set_attempt(static_cast<uint32_t>(job.attempt));
  out.set_max_attempts(static_cast<uint32_t>(job.max_attempts));
  out.set_photo_count(static_cast<uint32_t>(job.photo_count));
  out.set_photos_complete(static_cast<uint32_t>(job.photos_complete));
  out.set_photo_bytes(job.photo_bytes);
  out.set_failure_reason(job.failure_reason);
  out.set_create_time_unix_ms(job.created_ms);
  out.set_update_time_unix_ms(job.updated_ms);
  out.set_queue_time_unix_ms(job.queued_ms);
  out.set_start_time_unix_ms(job.started_ms);
  out.set_finish_time_unix_ms(job.finished_ms);
  out.set_last_event_seq(job.last_event_seq);
  if (!job.progress_json.empty()) *out.mutable_progress() = ProgressFromJson(job.progress_json);
  return out;
}

v1::Photo ToProto(const Photo& photo) {
  v1::Photo out;
  out.set_name(photo.name);
  out.set_size_bytes(photo.size_bytes);
  out.set_sha256(photo.sha256);
  out.set_committed_bytes(photo.committed_bytes);
  out.set_complete(photo.complete());
  if (!photo.verdict_json.empty())
    *out.mutable_verdict() = ToProto(PhotoVerdict::FromJson(photo.verdict_json));
  return out;
}

v1::PhotoVerdict ToProto(const PhotoVerdict& verdict) {
  v1::PhotoVerdict out;
  out.set_accepted(verdict.accepted);
  out.set_reason(verdict.reason);
  for (const std::string& warning : verdict.warnings) out.add_warnings(warning);
  out.set_width(static_cast<uint32_t>(std::max(0, verdict.width)));
  out.set_height(static_cast<uint32_t>(std::max(0, verdict.height)));
  return out;
}

v1::Artifact ToProto(const Artifact& artifact) {
  v1::Artifact out;
  out.set_name(artifact.name);
  out.set_media_type(artifact.media_type);
  out.set_size_bytes(artifact.size_bytes);
  out.set_sha256(artifact.sha256);
  return out;
}

v1::User ToProto(const User& user) {
  v1::User out;
  out.set_name(user.name);
  out.set_role(ToProto(user.role));
  out.set_create_time_unix_ms(user.created_ms);
  return out;
}

v1::Progress ProgressFromJson(const std::string& json) {
  v1::Progress out;
  const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_object()) return out;
  if (j.contains("stage") && j["stage"].is_string()) out.set_stage(j["stage"].get<std::string>());
  if (j.contains("fraction") && j["fraction"].is_number()) {
    out.set_fraction(j["fraction"].get<double>());
  }
  if (j.contains("stage_id") && j["stage_id"].is_number_integer() &&
      v1::Stage_IsValid(j["stage_id"].get<int>())) {
    out.set_stage_id(static_cast<v1::Stage>(j["stage_id"].get<int>()));
  }
  if (j.contains("job_fraction") && j["job_fraction"].is_number()) {
    out.set_job_fraction(j["job_fraction"].get<double>());
  }
  if (j.contains("message") && j["message"].is_string()) {
    out.set_message(j["message"].get<std::string>());
  }
  if (j.contains("metrics") && j["metrics"].is_object()) {
    for (const auto& [key, value] : j["metrics"].items()) {
      if (value.is_number()) (*out.mutable_metrics())[key] = value.get<double>();
    }
  }
  return out;
}

std::string ProgressToJson(const v1::Progress& progress) {
  nlohmann::json j;
  j["stage"] = progress.stage();
  j["fraction"] = progress.fraction();
  j["stage_id"] = static_cast<int>(progress.stage_id());
  j["job_fraction"] = progress.job_fraction();
  j["message"] = progress.message();
  j["metrics"] = nlohmann::json::object();
  for (const auto& [key, value] : progress.metrics()) j["metrics"][key] = value;
  return j.dump();
}

v1::CaptureCoverage ToProto(const CaptureCoverage& coverage) {
  v1::CaptureCoverage out;
  out.set_photos(coverage.photos);
  out.set_registered(coverage.registered);
  for (const std::string& name : coverage.unregistered) out.add_unregistered(name);
  for (const AzimuthGap& gap : coverage.gaps) {
    v1::AzimuthGap* g = out.add_gaps();
    g->set_from_deg(gap.from_deg);
    g->set_to_deg(gap.to_deg);
    g->set_after(gap.after);
    g->set_before(gap.before);
    g->set_side(gap.side);
  }
  out.set_elevation_min_deg(coverage.elevation_min_deg);
  out.set_elevation_max_deg(coverage.elevation_max_deg);
  out.set_theta_h_observations(coverage.theta_h_observations);
  out.set_theta_h_p5_deg(coverage.theta_h_p5_deg);
  out.set_theta_h_median_deg(coverage.theta_h_median_deg);
  out.set_theta_h_p95_deg(coverage.theta_h_p95_deg);
  out.set_highlight_fraction(coverage.highlight_fraction);
  for (const std::string& advice : coverage.advice) out.add_advice(advice);
  out.set_note(coverage.note);
  return out;
}

v1::JobEvent ToProto(const Event& event) {
  v1::JobEvent out;
  out.set_job_id(absl::StrCat(event.job_id));
  out.set_seq(event.seq);
  out.set_time_unix_ms(event.time_ms);
  const nlohmann::json j = nlohmann::json::parse(event.payload_json, nullptr, false);
  if (event.kind == kEventProgress) {
    *out.mutable_progress() = ProgressFromJson(event.payload_json);
  } else if (!j.is_object()) {
    out.set_log(event.payload_json);
  } else if (event.kind == kEventState) {
    v1::StateChange* change = out.mutable_state_change();
    const auto from = JobStateFromName(j.value("from", std::string()));
    const auto to = JobStateFromName(j.value("to", std::string()));
    change->set_from(from ? ToProto(*from) : v1::JOB_STATE_UNSPECIFIED);
    change->set_to(to ? ToProto(*to) : v1::JOB_STATE_UNSPECIFIED);
    change->set_attempt(j.value("attempt", 0u));
    change->set_reason(j.value("reason", std::string()));
  } else if (event.kind == kEventPhoto) {
    v1::Photo* photo = out.mutable_photo();
    photo->set_name(j.value("name", std::string()));
    if (j.contains("verdict") && j["verdict"].is_object()) {
      *photo->mutable_verdict() = ToProto(PhotoVerdict::FromJson(j["verdict"].dump()));
      photo->set_complete(true);
    }
  } else if (event.kind == kEventCoverage) {
    *out.mutable_coverage() = ToProto(CaptureCoverage::FromJson(event.payload_json));
  } else if (event.kind == kEventArtifact) {
    v1::Artifact* artifact = out.mutable_artifact();
    artifact->set_name(j.value("name", std::string()));
    artifact->set_media_type(j.value("media_type", std::string()));
    artifact->set_size_bytes(j.value("size_bytes", int64_t{0}));
    artifact->set_sha256(j.value("sha256", std::string()));
  } else {
    out.set_log(j.value("message", event.payload_json));
  }
  return out;
}

absl::StatusOr<JobQuery> JobQueryFromProto(const v1::ListJobsRequest& request) {
  JobQuery query;
  if (request.page_size() > 1000) return absl::InvalidArgumentError("page_size must be 0..1000");
  query.limit = request.page_size() == 0 ? 50 : static_cast<int>(request.page_size());
  if (!request.page_token().empty()) {
    SVBRDF_ASSIGN_OR_RETURN(query.before_id, ParseId(request.page_token(), "page_token"));
  }
  for (int state : request.states()) {
    SVBRDF_ASSIGN_OR_RETURN(JobState s, FromProto(static_cast<v1::JobState>(state)));
    query.states.push_back(s);
  }
  return query;
}

v1::ServerInfoResponse ServerInfoToProto(const ServiceLimits& limits, const ServiceStats& stats,
                                         const User& caller, const std::string& version) {
  v1::ServerInfoResponse response;
  response.set_version(version);
  v1::ServerLimits* out = response.mutable_limits();
  out->set_min_photos_per_job(static_cast<uint32_t>(limits.min_photos_per_job));
  out->set_max_photos_per_job(static_cast<uint32_t>(limits.max_photos_per_job));
  out->set_max_photo_bytes(limits.max_photo_bytes);
  out->set_max_user_bytes(limits.max_user_bytes);
  out->set_max_active_jobs_per_user(static_cast<uint32_t>(limits.max_active_jobs_per_user));
  out->set_min_chunk_bytes(limits.min_chunk_bytes);
  out->set_max_chunk_bytes(limits.max_chunk_bytes);
  response.set_queued_jobs(static_cast<uint32_t>(stats.queue.queued));
  response.set_running_jobs(static_cast<uint32_t>(stats.queue.running));
  response.set_workers(static_cast<uint32_t>(stats.workers));
  response.set_user(caller.name);
  response.set_admin(caller.role == Role::kAdmin);
  return response;
}

absl::StatusOr<int64_t> ParseId(const std::string& id, const char* field) {
  int64_t value = 0;
  if (id.empty() || !absl::SimpleAtoi(id, &value) || value <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " '", id, "' is not an id; take it from CreateJob or ListJobs"));
  }
  return value;
}

}  // namespace svbrdf::server
