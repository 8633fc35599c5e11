#include "common/progress/progress.h"

#include <algorithm>
#include <iterator>

#include "absl/strings/str_cat.h"

namespace svbrdf::common {

void Progress::Report(const ProgressEvent& event) const {
  if (!sink_ || !*sink_) return;
  std::lock_guard<std::mutex> lock(*mutex_);
  (*sink_)(event);
}

std::string StageName(Stage stage) {
  switch (stage) {
    case Stage::kFetch:
      return "fetch";
    case Stage::kIngest:
      return "ingest";
    case Stage::kSfm:
      return "sfm";
    case Stage::kMvs:
      return "mvs";
    case Stage::kSvbrdf:
      return "svbrdf";
    case Stage::kExport:
      return "export";
    case Stage::kUpload:
      return "upload";
  }
  return "?";
}

std::optional<Stage> StageFromName(std::string_view name) {
  for (Stage stage : kAllStages) {
    if (StageName(stage) == name) return stage;
  }
  return std::nullopt;
}

double JobFraction(Stage stage, double fraction) {
  // Percent of the job per stage, in kAllStages' order.
  constexpr double kShares[] = {1, 1, 45, 12, 38, 2, 1};
  static_assert(std::size(kShares) == std::size(kAllStages));
  double before = 0, total = 0;
  for (size_t i = 0; i < std::size(kAllStages); ++i) {
    if (kAllStages[i] < stage) before += kShares[i];
    total += kShares[i];
  }
  const double share = kShares[static_cast<int>(stage) - static_cast<int>(Stage::kFetch)];
  return (before + share * std::clamp(fraction, 0.0, 1.0)) / total;
}

Progress ProgressPart(const Progress& whole, Stage stage, double begin, double end,
                      std::string prefix) {
  auto last = std::make_shared<double>(begin);  // guarded by the part's own mutex
  return Progress(
      [whole, stage, begin, end, prefix = std::move(prefix), last](const ProgressEvent& event) {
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
