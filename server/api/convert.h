// Conversions between the svbrdf.v1 messages and the domain types of server/jobs and
// server/service. Only the gRPC layer includes this (it pulls in the generated headers).
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "server/jobs/job_store.h"
#include "server/service/service_core.h"
#include "svbrdf/v1/reconstruction.pb.h"

namespace svbrdf::server {

struct CaptureCoverage;  // server/coverage/coverage_summary.h

v1::JobState ToProto(JobState state);
// INVALID_ARGUMENT for JOB_STATE_UNSPECIFIED or an unknown value.
absl::StatusOr<JobState> FromProto(v1::JobState state);
v1::Role ToProto(Role role);
Role FromProto(v1::Role role);  // unspecified -> user

JobOptions FromProto(const v1::PipelineOptions& options);
v1::PipelineOptions OptionsToProto(const JobOptions& options);
// `owner` is the owner's user name.
v1::Job ToProto(const Job& job, const std::string& owner);
v1::Photo ToProto(const Photo& photo);
v1::PhotoVerdict ToProto(const PhotoVerdict& verdict);
v1::CaptureCoverage ToProto(const CaptureCoverage& coverage);
v1::Artifact ToProto(const Artifact& artifact);
v1::User ToProto(const User& user);
// Progress as stored in events ("progress" payload JSON) and back.
v1::Progress ProgressFromJson(const std::string& json);
std::string ProgressToJson(const v1::Progress& progress);
v1::JobEvent ToProto(const Event& event);

// The store query of a ListJobs request; INVALID_ARGUMENT naming a bad field.
absl::StatusOr<JobQuery> JobQueryFromProto(const v1::ListJobsRequest& request);
// ServerInfo's reply for `caller`.
v1::ServerInfoResponse ServerInfoToProto(const ServiceLimits& limits, const ServiceStats& stats,
                                         const User& caller, const std::string& version);

// "42" -> 42; INVALID_ARGUMENT otherwise (naming the field).
absl::StatusOr<int64_t> ParseId(const std::string& id, const char* field);

}  // namespace svbrdf::server
