#include "common/progress/progress.h"

#include "absl/strings/str_cat.h"

namespace svbrdf::common {

void Progress::Report(const ProgressEvent& event) const {
  if (!sink_ || !*sink_) return;
  std::lock_guard<std::mutex> lock(*mutex_);
  (*sink_)(event);
}

absl::Status CancelToken::Check(const std::string& what) const {
  if (!IsCancelled()) return absl::OkStatus();
  return absl::CancelledError(absl::StrCat(what, " cancelled"));
}

}  // namespace svbrdf::common
