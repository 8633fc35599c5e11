// svbrdf-worker: the reconstruction pipeline's worker process.
//
//   svbrdf-worker run --photos DIR --out DIR [--config FILE] [--cameras COLMAP_TEXT_DIR]
//                     [--mesh PLY] [--flash FLASH_JSON] [--stop-after ingest|sfm|mvs|svbrdf|export]
//                     [--<stage>.<option> V]
//
// `run` runs the pipeline standalone on a photo folder (worker/pipeline/pipeline.h describes
// OUT). Every stage option can be set in the JSON config file or on the command line (the
// command line wins); `svbrdf-worker run --help` lists them with their defaults.
//
// Progress goes to stderr, one line per event. SIGINT/SIGTERM cancel the run (COLMAP's processes
// are ended too) and the report says "cancelled".
//
//   svbrdf-worker serve --server HOST:PORT --token-file F [--worker-id ID] [--scratch-dir DIR]
//                       [--tls-ca PEM] [--config FILE] [--<stage>.<option> V]
//
// `serve` is the worker agent (worker/agent/agent.h): it pulls leases from svbrdf-server's
// WorkerService, runs each job's pipeline in-process and uploads the result. The config file and
// stage options set the worker's defaults; each job's preset and overrides_json apply on top.
// SIGTERM/SIGINT drain it (a running job is handed back for another attempt, an upload in
// progress finishes), then it exits 0; a second signal exits at once.
//
// Exit codes (run): 0 success; 1 the pipeline failed (the message says why; OUT/report.json is
// written); 2 bad usage (unknown flag, bad option value, unreadable config file).
// Exit codes (serve): 0 drained; 1 the server refused the token or the scratch dir is unusable;
// 2 bad usage.
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "common/logging/logging.h"
#include "common/progress/progress.h"
#include "worker/agent/agent.h"
#include "worker/pipeline/options.h"
#include "worker/pipeline/pipeline.h"

namespace {

using svbrdf::worker::OptionField;
using svbrdf::worker::PipelineOptions;

svbrdf::common::CancelToken* g_cancel = nullptr;

extern "C" void OnSignal(int) {
  if (g_cancel != nullptr) g_cancel->Cancel();  // an atomic store: async-signal-safe
}

// serve: SIGINT/SIGTERM -> one byte on a pipe that a thread waits on to call Agent::Drain()
// (Drain is not async-signal-safe).
int g_signal_pipe[2] = {-1, -1};
extern "C" void OnServeSignal(int signal_number) {
  static std::atomic<int> count{0};      // lock-free: async-signal-safe
  if (count.fetch_add(1) > 0) _exit(1);  // a second signal: stop now
  const char byte = static_cast<char>(signal_number);
  [[maybe_unused]] ssize_t n = ::write(g_signal_pipe[1], &byte, 1);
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
  absl::StatusOr<svbrdf::worker::Stage> stage = svbrdf::worker::PipelineStageFromName(stop_after);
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
    std::cerr << absl::StrFormat("[%-6s %3.0f%%] %s\n", svbrdf::common::StageName(e.stage),
                                 100 * e.fraction, e.message);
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

struct ServeArgs {
  std::string token_file;
  std::string token;
  std::string tls_ca;
  int lease_wait_s = 30;
};

int Serve(svbrdf::worker::AgentOptions& agent_options, const ServeArgs& args,
          const PipelineOptions& options, const std::string& log_level) {
  namespace fs = std::filesystem;
  svbrdf::common::SetLogLevel(log_level);
  agent_options.base_options = options;
  agent_options.token = args.token;
  if (agent_options.token.empty() && !args.token_file.empty()) {
    std::ifstream in(args.token_file);
    if (!in) {
      std::cerr << "svbrdf-worker serve: cannot read --token-file " << args.token_file << "\n";
      return 2;
    }
    std::getline(in, agent_options.token);
  }
  if (agent_options.token.empty() && std::getenv("SVBRDF_WORKER_TOKEN") != nullptr) {
    agent_options.token = std::getenv("SVBRDF_WORKER_TOKEN");
  }
  while (!agent_options.token.empty() && std::isspace(agent_options.token.back())) {
    agent_options.token.pop_back();
  }
  if (!args.tls_ca.empty()) {
    std::ifstream in(args.tls_ca);
    if (!in) {
      std::cerr << "svbrdf-worker serve: cannot read --tls-ca " << args.tls_ca << "\n";
      return 2;
    }
    agent_options.tls_ca_pem.assign(std::istreambuf_iterator<char>(in),
                                    std::istreambuf_iterator<char>());
  }
  if (agent_options.worker_id.empty()) {
    char host[256] = "worker";
    gethostname(host, sizeof(host) - 1);
    agent_options.worker_id = absl::StrFormat("%s/%d", host, getpid());
  }
  if (agent_options.scratch_dir.empty()) {
    const char* tmp = std::getenv("TMPDIR");
    std::string id = agent_options.worker_id;
    for (char& c : id) {
      if (c == '/') c = '_';
    }
    agent_options.scratch_dir = (fs::path(tmp != nullptr && *tmp != 0 ? tmp : "/tmp") /
                                 absl::StrFormat("svbrdf-worker.%s.%d", id, getpid()))
                                    .string();
  }
  agent_options.lease_wait_ms = std::clamp(args.lease_wait_s, 0, 60) * 1000;
  if (absl::Status valid = agent_options.Check(); !valid.ok()) {
    std::cerr << "svbrdf-worker serve: " << valid.message() << "\n";
    return 2;
  }

  if (::pipe2(g_signal_pipe, O_CLOEXEC) != 0) {
    std::cerr << "svbrdf-worker serve: pipe: " << strerror(errno) << "\n";
    return 1;
  }
  struct sigaction action {};
  action.sa_handler = OnServeSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  svbrdf::worker::Agent agent(agent_options);
  std::thread signals([&agent] {
    char byte = 0;
    while (::read(g_signal_pipe[0], &byte, 1) < 0 && errno == EINTR) {
    }
    if (byte != 0) {
      svbrdf::common::GetLogger("agent")->info("received {}; draining", strsignal(byte));
      agent.Drain();
    }
  });
  const absl::Status status = agent.Run();
  // Wake the signal thread if no signal came (closing the write end ends its read).
  ::close(g_signal_pipe[1]);
  signals.join();
  const bool keep_scratch = agent_options.keep_scratch;
  if (!keep_scratch) {
    std::error_code error;
    fs::remove_all(agent_options.scratch_dir, error);
  }
  if (!status.ok()) {
    std::cerr << "svbrdf-worker serve: " << status.message() << "\n";
    return 1;
  }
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
      "Runs the pipeline on a folder of photos: ingest -> sfm -> mvs -> svbrdf -> export "
      "(--stop-after ends it sooner; --cameras skips sfm, --mesh skips mvs). Writes OUT/sfm/ "
      "and OUT/mvs/ (work folders), OUT/init/ (cameras and initial mesh), OUT/result/ (the "
      "native model: mesh.ply, materials.json, sparse/, flash.json, split.json; then model.glb, "
      "obj/ and renders/ from export) and OUT/report.json (after every stage and on failure).");
  svbrdf::worker::PipelineInputs inputs;
  std::string stop_after = "export";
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
                  "flash.json calibration (position in the camera frame, intensity, beam falloff, "
                  "lens vignetting); without it "
                  "the flash starts at the lens with unit intensity. Its offset is then searched "
                  "from the photos (svbrdf.calibrate_flash), since SfM's free scale leaves it "
                  "unknown in the model's units");
  run->add_option("--stop-after", stop_after,
                  "last stage to run: ingest, sfm, mvs, svbrdf or export")
      ->capture_default_str();
  run->add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();
  std::vector<OptionField> fields = svbrdf::worker::ListOptions(&options);
  AddStageOptions(run, fields);

  // `svbrdf-worker serve`: the worker agent, pulling leases from svbrdf-server.
  CLI::App* serve = app.add_subcommand(
      "serve",
      "Worker agent: pulls jobs from svbrdf-server (WorkerService), fetches their photos into a "
      "scratch dir, runs the pipeline (as run does) with each job's preset and "
      "overrides_json on top of this worker's options, uploads the result (OUT/ without the "
      "sfm/ and mvs/ work folders; report.json always) and completes or fails the job. "
      "Heartbeats carry progress and log lines; a cancelled job's COLMAP processes are ended. "
      "SIGTERM drains: a running job is handed back (FailJob, retryable), an upload finishes, "
      "exit 0.");
  svbrdf::worker::AgentOptions agent_options;
  ServeArgs serve_args;
  serve->add_option("--server", agent_options.server, "host:port of svbrdf-server")->required();
  serve->add_option("--token-file", serve_args.token_file,
                    "file whose first line is a worker token (svbrdf-server writes "
                    "DATA_DIR/worker.token); or --token, or $SVBRDF_WORKER_TOKEN");
  serve->add_option("--token", serve_args.token, "the worker token itself");
  serve->add_option("--worker-id", agent_options.worker_id,
                    "name shown in the server's logs (1-128 characters; default HOST/PID)");
  serve->add_option("--scratch-dir", agent_options.scratch_dir,
                    "where jobs' photos and outputs live while they run (default "
                    "$TMPDIR/svbrdf-worker.ID.PID, removed on exit)");
  serve->add_option("--tls-ca", serve_args.tls_ca,
                    "PEM root certificates: connect with TLS (the server's --tls-cert)");
  serve
      ->add_option("--lease-wait-seconds", serve_args.lease_wait_s,
                   "AcquireLease long poll, 0-60 s")
      ->capture_default_str();
  serve
      ->add_option("--heartbeat-max-ms", agent_options.max_heartbeat_interval_ms,
                   "heartbeat at least this often (ms); bounds how fast a cancel arrives")
      ->capture_default_str();
  serve
      ->add_option("--max-backoff-seconds", agent_options.max_backoff_s,
                   "longest pause between reconnect attempts when the server is unreachable")
      ->capture_default_str();
  serve->add_flag("--keep-scratch", agent_options.keep_scratch,
                  "keep each job's scratch folder (debugging)");
  serve->add_option("--max-jobs", agent_options.max_jobs, "exit after this many jobs (0 = never)")
      ->capture_default_str();
  std::string serve_config_unused;
  serve->add_option("--config", serve_config_unused,
                    "JSON file of stage options (as for run): this worker's defaults; each job's "
                    "overrides_json applies on top");
  serve->add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();
  std::vector<OptionField> serve_fields = svbrdf::worker::ListOptions(&options);
  AddStageOptions(serve, serve_fields);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help prints and exits 0; any other parse error prints CLI11's message and exits 2.
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (*run) return Run(app, options, inputs, stop_after, log_level);
  if (*serve) return Serve(agent_options, serve_args, options, log_level);
  return 2;
}
