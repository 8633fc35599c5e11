// svbrdf-worker: the reconstruction pipeline's worker process.
//
//   svbrdf-worker run --photos DIR --out DIR [--config FILE] [--cameras COLMAP_TEXT_DIR]
//                     [--mesh PLY] [--flash FLASH_JSON] [--stop-after ingest|sfm|mvs|svbrdf] [--<stage>.<option> V]
//
// `run` runs the pipeline standalone on a photo folder (worker/pipeline/pipeline.h describes
// OUT). Every stage option can be set in the JSON config file or on the command line (the
// command line wins); `svbrdf-worker run --help` lists them with their defaults.
//
// Progress goes to stderr, one line per event. SIGINT/SIGTERM cancel the run (COLMAP's processes
// are ended too) and the report says "cancelled".
//
// Exit codes: 0 success; 1 the pipeline failed (the message says why; OUT/report.json is
// written); 2 bad usage (unknown flag, bad option value, unreadable config file).
#include <signal.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "common/logging/logging.h"
#include "common/progress/progress.h"
#include "worker/pipeline/options.h"
#include "worker/pipeline/pipeline.h"

namespace {

using svbrdf::worker::OptionField;
using svbrdf::worker::PipelineOptions;

svbrdf::common::CancelToken* g_cancel = nullptr;

extern "C" void OnSignal(int) {
  if (g_cancel != nullptr) g_cancel->Cancel();  // an atomic store: async-signal-safe
}

// The value of --config in argv, if any: the config file is applied before the command line is
// parsed into the same struct, so that command-line options override it.
std::string FindConfigArg(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--config" && i + 1 < argc) return argv[i + 1];
    if (arg.rfind("--config=", 0) == 0) return arg.substr(9);
  }
  return "";
}

// Adds --<key> for every option field, with its help and current value as the default.
void AddStageOptions(CLI::App* app, std::vector<OptionField>& fields) {
  for (OptionField& f : fields) {
    const std::string flag = "--" + f.key;
    const std::string group = "Options of stage " + f.key.substr(0, f.key.find('.'));
    std::visit(
        [&](auto* value) {
          CLI::Option* option = app->add_option(flag, *value, f.help);
          option->default_str(f.DefaultText());
          option->group(group);
        },
        f.field);
  }
}

int Run(CLI::App& app, PipelineOptions& options, svbrdf::worker::PipelineInputs& inputs,
        const std::string& stop_after, const std::string& log_level) {
  svbrdf::common::SetLogLevel(log_level);
  absl::StatusOr<svbrdf::worker::Stage> stage = svbrdf::worker::StageFromName(stop_after);
  if (!stage.ok()) {
    std::cerr << "svbrdf-worker: --stop-after: " << stage.status().message() << "\n";
    return 2;
  }
  inputs.stop_after = *stage;
  if (absl::Status valid = options.Check(); !valid.ok()) {
    std::cerr << "svbrdf-worker: " << valid.message() << "\n" << app.get_subcommand("run")->help();
    return 2;
  }

  svbrdf::common::CancelToken cancel;
  g_cancel = &cancel;
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  svbrdf::common::Progress progress([](const svbrdf::common::ProgressEvent& e) {
    std::cerr << absl::StrFormat("[%-6s %3.0f%%] %s\n", e.stage, 100 * e.fraction, e.message);
  });
  svbrdf::worker::Report report;
  absl::Status status = svbrdf::worker::RunPipeline(options, inputs, progress, cancel, &report);
  g_cancel = nullptr;
  if (!status.ok()) {
    std::cerr << "svbrdf-worker: " << status.message() << "\n"
              << "report: " << inputs.out_dir << "/report.json\n";
    return 1;
  }
  std::cerr << "svbrdf-worker: done; report: " << inputs.out_dir << "/report.json\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  PipelineOptions options;
  const std::string config_path = FindConfigArg(argc, argv);
  if (!config_path.empty()) {
    if (absl::Status applied = svbrdf::worker::ApplyConfigFile(config_path, &options);
        !applied.ok()) {
      std::cerr << "svbrdf-worker: --config: " << applied.message() << "\n";
      return 2;
    }
  }

  CLI::App app{"svbrdf-worker: the flash-photo SVBRDF reconstruction pipeline's worker."};
  app.require_subcommand(1);
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();

  // `svbrdf-worker run`: the pipeline on one photo folder, no server.
  CLI::App* run = app.add_subcommand(
      "run",
      "Runs the pipeline on a folder of photos: ingest -> sfm -> mvs; writes OUT/sfm/, "
      "OUT/init/ (cameras and initial mesh) and OUT/report.json.");
  svbrdf::worker::PipelineInputs inputs;
  std::string stop_after = "svbrdf";
  std::string config_unused;
  run->add_option("--photos", inputs.photos_dir, "folder of photos (JPEG, PNG, TIFF, EXR, RAW)")
      ->required();
  run->add_option("--out", inputs.out_dir, "output folder (created)")->required();
  run->add_option("--config", config_unused,
                  "JSON file of stage options, e.g. {\"ingest\": {\"min_photos\": 8}}; the "
                  "command line overrides it");
  run->add_option("--cameras", inputs.cameras_dir,
                  "COLMAP text model of known cameras: skips SfM (image names = photo names)");
  run->add_option("--mesh", inputs.mesh_path, "PLY mesh to use as the initial geometry: skips mvs");
  run->add_option("--flash", inputs.flash_path,
                  "flash.json calibration (position in the camera frame, intensity); without it "
                  "the flash is at the lens with unit intensity");
  run->add_option("--stop-after", stop_after, "last stage to run: ingest, sfm, mvs or svbrdf")
      ->capture_default_str();
  run->add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();
  std::vector<OptionField> fields = svbrdf::worker::ListOptions(&options);
  AddStageOptions(run, fields);

  // `svbrdf-worker serve` (pull leases from svbrdf-server and run them) is added here by the
  // worker agent (worker/agent, the service issue): app.add_subcommand("serve", ...), with its
  // own options, calling the agent's run loop; the same PipelineOptions and config apply.

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help prints and exits 0; any other parse error prints CLI11's message and exits 2.
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (*run) return Run(app, options, inputs, stop_after, log_level);
  return 2;
}
