#include "server/api/keda_scaler.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <string>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"
#include "keda/externalscaler.grpc.pb.h"
#include "server/api/grpc_status.h"

namespace svbrdf::server {
namespace {

namespace ks = ::externalscaler;

class KedaScalerService final : public ks::ExternalScaler::Service {
 public:
  KedaScalerService(ServiceCore* core, int64_t poll_ms) : core_(*core), poll_ms_(poll_ms) {}

  grpc::Status IsActive(grpc::ServerContext* context, const ks::ScaledObjectRef* request,
                        ks::IsActiveResponse* response) override {
    return ToGrpcStatus([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(const User caller, Caller(*context, *request));
      SVBRDF_ASSIGN_OR_RETURN(const int64_t wanting, core_.JobsWantingAWorker(caller));
      response->set_result(wanting > 0);
      return absl::OkStatus();
    }());
  }

  grpc::Status StreamIsActive(grpc::ServerContext* context, const ks::ScaledObjectRef* request,
                              grpc::ServerWriter<ks::IsActiveResponse>* writer) override {
    return ToGrpcStatus([&]() -> absl::Status {
      // One synchronous thread per stream (KEDA opens one per ScaledObject), polling; the token
      // is checked on every poll, so a revoked one ends the stream.
      int written = -1;  // none yet
      while (!context->IsCancelled() && !core_.stopping()) {
        SVBRDF_ASSIGN_OR_RETURN(const User caller, Caller(*context, *request));
        SVBRDF_ASSIGN_OR_RETURN(const int64_t wanting, core_.JobsWantingAWorker(caller));
        const int active = wanting > 0;
        if (active != written) {
          ks::IsActiveResponse response;
          response.set_result(active != 0);
          if (!writer->Write(response)) return absl::OkStatus();  // the client went away
          written = active;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms_));
      }
      return core_.stopping() ? absl::UnavailableError("the server is shutting down")
                              : absl::OkStatus();
    }());
  }

  grpc::Status GetMetricSpec(grpc::ServerContext* context, const ks::ScaledObjectRef* request,
                             ks::GetMetricSpecResponse* response) override {
    return ToGrpcStatus([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(const User caller, Caller(*context, *request));
      SVBRDF_RETURN_IF_ERROR(core_.JobsWantingAWorker(caller).status());  // workers and admins
      SVBRDF_ASSIGN_OR_RETURN(const int64_t per_worker, JobsPerWorker(*request));
      ks::MetricSpec* spec = response->add_metricspecs();
      spec->set_metricname(kKedaMetricName);
      spec->set_targetsize(per_worker);
      spec->set_targetsizefloat(static_cast<double>(per_worker));
      return absl::OkStatus();
    }());
  }

  grpc::Status GetMetrics(grpc::ServerContext* context, const ks::GetMetricsRequest* request,
                          ks::GetMetricsResponse* response) override {
    return ToGrpcStatus([&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(const User caller, Caller(*context, request->scaledobjectref()));
      if (!request->metricname().empty() && request->metricname() != kKedaMetricName) {
        return absl::NotFoundError(absl::StrCat("unknown metric \"", request->metricname(),
                                                "\"; this scaler serves ", kKedaMetricName));
      }
      SVBRDF_ASSIGN_OR_RETURN(const int64_t wanting, core_.JobsWantingAWorker(caller));
      ks::MetricValue* value = response->add_metricvalues();
      value->set_metricname(kKedaMetricName);
      value->set_metricvalue(wanting);
      value->set_metricvaluefloat(static_cast<double>(wanting));
      return absl::OkStatus();
    }());
  }

 private:
  // The caller from the trigger's `token` metadata or else the call's header. The queue's
  // length is no user's data, but it is no anonymous caller's either: ServiceCore lets only
  // workers and admins have it.
  absl::StatusOr<User> Caller(const grpc::ServerContext& context,
                              const ks::ScaledObjectRef& ref) const {
    std::string authorization;
    const auto token = ref.scalermetadata().find("token");
    if (token != ref.scalermetadata().end()) {
      authorization = absl::StrCat("Bearer ", token->second);
    } else {
      const auto& metadata = context.client_metadata();
      const auto header = metadata.find("authorization");
      if (header != metadata.end())
        authorization.assign(header->second.data(), header->second.size());
    }
    return core_.Authenticate(authorization);
  }

  // The trigger's `jobsPerWorker` (default 1): the metric's target per replica.
  static absl::StatusOr<int64_t> JobsPerWorker(const ks::ScaledObjectRef& ref) {
    const auto it = ref.scalermetadata().find("jobsPerWorker");
    if (it == ref.scalermetadata().end()) return 1;
    int64_t value = 0;
    if (!absl::SimpleAtoi(it->second, &value) || value < 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          "the trigger's jobsPerWorker must be a whole number >= 1, got \"", it->second, "\""));
    }
    return value;
  }

  ServiceCore& core_;
  const int64_t poll_ms_;
};

}  // namespace

std::unique_ptr<grpc::Service> MakeKedaScalerService(ServiceCore* core, int64_t poll_ms) {
  return std::make_unique<KedaScalerService>(core, poll_ms);
}

}  // namespace svbrdf::server
