#include "common/progress/progress.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {

void Progress::Report(const ProgressEvent& event) const {
  if (!sink_ || !*sink_) return;
  std::lock_guard<std::mutex> lock(*mutex_);
  (*sink_)(event);
}

Progress ProgressPart(const Progress& whole, std::string stage, double begin, double end,
                      std::string prefix) {
  auto last = std::make_shared<double>(begin);  // guarded by the part's own mutex
  return Progress([whole, stage = std::move(stage), begin, end, prefix = std::move(prefix),
                   last](const ProgressEvent& event) {
    ProgressEvent mapped = event;
    mapped.stage = stage;
    *last = std::max(*last, begin + std::clamp(event.fraction, 0.0, 1.0) * (end - begin));
    mapped.fraction = *last;
    if (!prefix.empty()) mapped.message = prefix + event.message;
    whole.Report(mapped);
  });
}

absl::Status CancelToken::Check(const std::string& what) const {
  if (!IsCancelled()) return absl::OkStatus();
  return absl::CancelledError(absl::StrCat(what, " cancelled"));
}

}  // namespace svbrdf::common
