// Small helpers around absl::Status used across the project.
#pragma once

#include "absl/status/status.h"
#include "absl/status/statusor.h"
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

// Prefixes a status message with context ("materials.json: ..."), keeping its code.
inline absl::Status Annotate(const absl::Status& status, absl::string_view context) {
  if (status.ok()) return status;
  return absl::Status(status.code(), absl::StrCat(context, ": ", status.message()));
}

}  // namespace svbrdf::common
