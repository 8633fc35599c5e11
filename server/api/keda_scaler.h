// KEDA's external scaler (proto/keda/externalscaler.proto) over one ServiceCore: KEDA scales the
// svbrdf-worker Deployment on the jobs that want a worker (QUEUED + RUNNING), to zero when there
// are none. The caller is a worker or an admin: its token is the trigger's `token` metadata or
// the call's `authorization` header. KEDA sends only the trigger's metadata (a
// TriggerAuthentication gives it TLS material, not metadata), so the token sits in the
// ScaledObject: give KEDA a worker token of its own, revocable alone.
#pragma once

#include <memory>

#include "server/service/service_core.h"

namespace grpc {
class Service;
}

namespace svbrdf::server {

// The metric's name in GetMetricSpec and GetMetrics.
inline constexpr char kKedaMetricName[] = "svbrdf_jobs_wanting_a_worker";

// StreamIsActive looks at the queue every `poll_ms` and writes when activity changes.
std::unique_ptr<grpc::Service> MakeKedaScalerService(ServiceCore* core, int64_t poll_ms = 2000);

}  // namespace svbrdf::server
