// Small helpers around absl::Status used across the project.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

// Returns from the current function if `expr` (an absl::Status) is not OK.
#define SVBRDF_RETURN_IF_ERROR(expr)                 \
  do {                                               \
    ::absl::Status svbrdf_status_ = (expr);          \
    if (!svbrdf_status_.ok()) return svbrdf_status_; \
  } while (0)

#define SVBRDF_CONCAT_INNER_(a, b) a##b
#define SVBRDF_CONCAT_(a, b) SVBRDF_CONCAT_INNER_(a, b)

// `lhs = value of expr`, or returns expr's status from the current function.
#define SVBRDF_ASSIGN_OR_RETURN(lhs, expr) \
  SVBRDF_ASSIGN_OR_RETURN_IMPL_(SVBRDF_CONCAT_(svbrdf_statusor_, __LINE__), lhs, expr)
#define SVBRDF_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                                  \
  if (!tmp.ok()) return tmp.status();                 \
  lhs = std::move(tmp).value()

namespace svbrdf::common {

// Prefixes a status message with context ("materials.json: ..."), keeping its code and payloads
// (e.g. the retryable mark).
inline absl::Status Annotate(const absl::Status& status, absl::string_view context) {
  if (status.ok()) return status;
  absl::Status annotated(status.code(), absl::StrCat(context, ": ", status.message()));
  status.ForEachPayload([&](absl::string_view url, const absl::Cord& payload) {
    annotated.SetPayload(url, payload);
  });
  return annotated;
}

// Whether a failure may pass on another attempt is said where it happens, never guessed from the
// code: a machine fault (a helper process killed by the system, no process slots, a full disk)
// is marked retryable; an unmarked error is final (bad input or options, a solver that cannot
// run), so a bad job fails once instead of once per attempt.
inline constexpr absl::string_view kRetryablePayloadUrl = "type.svbrdf.dev/retryable";
inline absl::Status MarkRetryable(absl::Status status) {
  if (!status.ok()) status.SetPayload(kRetryablePayloadUrl, absl::Cord("1"));
  return status;
}
inline bool IsRetryable(const absl::Status& status) {
  return !status.ok() && status.GetPayload(kRetryablePayloadUrl).has_value();
}

}  // namespace svbrdf::common
