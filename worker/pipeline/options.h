// Options of the whole pipeline: one struct per stage, a JSON config file that mirrors them, and
// a flat list of every field (key "stage.field", help, default) from which svbrdf-worker builds
// its command-line options and --help.
//
// Config file (`--config FILE`), every key optional, unknown keys are an error:
//   {"ingest": {"min_photos": 8, ...}, "sfm": {"num_threads": 2, ...}, "mvs": {...}}
#pragma once

#include <cstdint>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "absl/status/status.h"
#include "worker/export/export.h"
#include "worker/ingest/ingest.h"
#include "worker/mvs/mvs.h"
#include "worker/sfm/sfm.h"
#include "worker/svbrdf/svbrdf_options.h"

namespace svbrdf::worker {

struct PipelineOptions {
  IngestOptions ingest;
  SfmOptions sfm;
  MvsOptions mvs;
  SvbrdfOptions svbrdf;
  ExportOptions exported;  // not in config files yet (defaults)

  // Every stage's Check(): OK or InvalidArgument naming the field ("sfm.num_threads ...").
  absl::Status Check() const;
};

// One option field, pointing into a PipelineOptions.
struct OptionField {
  std::string key;   // "ingest.min_photos"
  std::string help;  // one line
  std::variant<int*, double*, bool*, std::string*, uint64_t*> field;

  std::string DefaultText() const;  // the current value as text ("8", "0.5", "true", "colmap")
};

// Every field of `options` (whose lifetime must cover the result's), stage by stage, from the
// stages' VisitFields(f) members.
std::vector<OptionField> ListOptions(PipelineOptions* options);

// Applies the JSON config file at `path` to `options` (fields it does not name keep their
// values). Errors name the file and the key: NotFound, InvalidArgument for syntax, unknown keys
// and wrong types.
absl::Status ApplyConfigFile(const std::string& path, PipelineOptions* options);
// The same from JSON text; `source` names it in errors.
absl::Status ApplyConfigJson(const std::string& text, const std::string& source,
                             PipelineOptions* options);

// The options as a JSON config (what ApplyConfigJson reads), e.g. for the report.
std::string OptionsToJson(const PipelineOptions& options);

namespace internal {

// Visitor adding the fields a stage's VisitFields(f) reports to `out` under "prefix.".
struct FieldCollector {
  std::string prefix;
  std::vector<OptionField>* out;
  template <typename T>
  void operator()(const char* name, T& field, const char* help) {
    if constexpr (std::is_same_v<T, int> || std::is_same_v<T, double> || std::is_same_v<T, bool> ||
                  std::is_same_v<T, std::string> || std::is_same_v<T, uint64_t>) {
      out->push_back({prefix + "." + name, help, &field});
    } else {
      static_assert(!sizeof(T*), "add this option type to OptionField");
    }
  }
};

template <typename Stage>
void CollectFields(const std::string& prefix, Stage& stage, std::vector<OptionField>* out) {
  FieldCollector collector{prefix, out};
  if constexpr (requires { stage.VisitFields(collector); }) stage.VisitFields(collector);
}

}  // namespace internal
}  // namespace svbrdf::worker
