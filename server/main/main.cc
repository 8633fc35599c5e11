// svbrdf-server: the reconstruction service (docs/DESIGN.md, "The service").
//   svbrdf-server --data-dir D [--grpc-listen 127.0.0.1:50051] [--http-listen 127.0.0.1:8080]
//                 [--local-workers N] [limits...]
// On first start it creates the users "admin" and "local-worker" and writes their tokens to
// D/admin.token and D/worker.token (mode 0600). SIGINT/SIGTERM shut it down gracefully.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "common/subprocess/subprocess.h"
#include "server/api/grpc_server.h"
#include "server/blobs/disk_blob_store.h"
#include "server/coverage/coverage_monitor.h"
#include "server/http/http_server.h"
#include "server/jobs/sqlite_job_store.h"
#include "server/photo_check/photo_check.h"
#include "server/service/service_core.h"
#include "server/workers/local_worker_pool.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

// SIGINT/SIGTERM -> one byte on a pipe the main thread waits on (works whichever thread the
// kernel delivers the signal to; gRPC's threads do not keep our signal mask).
int g_signal_pipe[2] = {-1, -1};
void OnSignal(int signal_number) {
  const char byte = static_cast<char>(signal_number);
  [[maybe_unused]] ssize_t n = ::write(g_signal_pipe[1], &byte, 1);
}

// Writes `content` to `path` readable only by its owner (0600), durably.
absl::Status WriteSecretFile(const std::string& path, const std::string& content) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0)
    return absl::InternalError(absl::StrCat("cannot write ", path, ": ", strerror(errno)));
  ::fchmod(fd, 0600);
  const std::string line = content + "\n";
  const bool ok = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size()) &&
                  ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) return absl::InternalError(absl::StrCat("cannot write ", path, ": ", strerror(errno)));
  return absl::OkStatus();
}

// First start: an admin and a worker identity for the local worker pool, tokens on disk.
absl::Status Bootstrap(JobStore& jobs, ServiceCore& core, const std::string& data_dir) {
  SVBRDF_ASSIGN_OR_RETURN(std::vector<User> users, jobs.ListUsers());
  if (!users.empty()) return absl::OkStatus();
  auto log = common::GetLogger("server");
  SVBRDF_ASSIGN_OR_RETURN(User admin, jobs.CreateUser("admin", Role::kAdmin));
  SVBRDF_ASSIGN_OR_RETURN(std::string admin_token, core.IssueToken(admin.id, "first start"));
  SVBRDF_RETURN_IF_ERROR(WriteSecretFile(data_dir + "/admin.token", admin_token));
  SVBRDF_ASSIGN_OR_RETURN(User worker, jobs.CreateUser("local-worker", Role::kWorker));
  SVBRDF_ASSIGN_OR_RETURN(std::string worker_token, core.IssueToken(worker.id, "local workers"));
  SVBRDF_RETURN_IF_ERROR(WriteSecretFile(data_dir + "/worker.token", worker_token));
  log->info(
      "first start: created users 'admin' and 'local-worker'; tokens in {}/admin.token and "
      "{}/worker.token (mode 0600)",
      data_dir, data_dir);
  return absl::OkStatus();
}

// Writes `port` to `path` (when given) atomically, for scripts that start the server on port 0.
void WritePortFile(const std::string& path, int port) {
  if (path.empty()) return;
  const std::string tmp = path + ".tmp";
  std::ofstream(tmp) << port << "\n";
  std::error_code ec;
  fs::rename(tmp, path, ec);
}

// The command line, with the defaults --help shows.
struct ServerFlags {
  std::string data_dir;
  std::string listen = "127.0.0.1:50051";
  int local_workers = 1;
  std::string port_file;
  std::string worker_bin;
  GrpcServerOptions grpc_options;
  HttpServerOptions http_options;
  std::string http_port_file;
  bool no_photo_check = false;
  std::string web_dir;
  bool no_coverage = false;
  std::string coverage_dir;
  std::string colmap_binary = "colmap";
  std::string log_level = "info";
  double drain_s = 10;
  ServiceLimits limits;
  double max_photo_mb = static_cast<double>(limits.max_photo_bytes) / (1 << 20);
  double max_user_gb = static_cast<double>(limits.max_user_bytes) / (1ll << 30);
  double lease_s = static_cast<double>(limits.lease_ms) / 1000;
  double upload_idle_s = static_cast<double>(grpc_options.upload_idle_timeout_ms) / 1000;
  double open_job_expiry_h = static_cast<double>(limits.open_job_expiry_ms) / 3'600'000;
};

void AddFlags(CLI::App& app, ServerFlags& f) {
  app.add_option("--data-dir", f.data_dir, "directory for jobs.db, blobs/ and the tokens")
      ->required();
  app.add_option("--grpc-listen", f.listen, "host:port to serve gRPC on (port 0 = any free port)")
      ->capture_default_str();
  app.add_option("--http-listen", f.http_options.address,
                 "host:port to serve HTTP/JSON, tus uploads and SSE on (port 0 = any free port; "
                 "'off' = none)")
      ->capture_default_str();
  app.add_option("--http-cors-origin", f.http_options.cors_origins,
                 "an origin (scheme://host[:port]) whose pages may call the HTTP API; repeatable");
  app.add_option("--http-port-file", f.http_port_file, "write the chosen HTTP port here");
  app.add_option(
      "--web-dir", f.web_dir,
      "the web app to serve at / (default: ../web-app beside svbrdf-server, where the build "
      "puts it; 'off' = none)");
  app.add_flag("--no-photo-check", f.no_photo_check,
               "do not check photos on arrival (decode, size, EXIF, exposure; the verdict goes to "
               "the uploader at once); the pipeline checks them when the job runs anyway");
  app.add_flag("--no-coverage", f.no_coverage,
               "do not summarise what an open job's photos cover while they arrive (a quick SfM "
               "run with COLMAP on small copies, one at a time, one thread; 'coverage' events)");
  app.add_option("--coverage-dir", f.coverage_dir,
                 "scratch space of the coverage runs (default: DATA_DIR/coverage)");
  app.add_option("--colmap", f.colmap_binary, "COLMAP executable of the coverage runs")
      ->capture_default_str();
  app.add_option("--local-workers", f.local_workers, "svbrdf-worker processes to run on this host")
      ->capture_default_str();
  app.add_option("--tls-cert", f.grpc_options.tls_cert_file, "PEM certificate chain: serve TLS");
  app.add_option("--tls-key", f.grpc_options.tls_key_file, "PEM private key of --tls-cert");
  app.add_option("--upload-idle-seconds", f.upload_idle_s,
                 "an upload stream silent this long is stopped (its bytes kept for a resume)")
      ->capture_default_str();
  app.add_option("--max-threads", f.grpc_options.max_threads,
                 "threads serving calls; beyond them calls get RESOURCE_EXHAUSTED")
      ->capture_default_str();
  app.add_option("--worker-bin", f.worker_bin,
                 "svbrdf-worker for --local-workers (default: next to svbrdf-server)");
  app.add_option("--port-file", f.port_file, "write the chosen port here once listening");
  app.add_option("--log-level", f.log_level, "trace, debug, info, warn, error")
      ->capture_default_str();
  app.add_option("--drain-seconds", f.drain_s, "graceful shutdown: time for RPCs in flight")
      ->capture_default_str();
  app.add_option("--max-photos-per-job", f.limits.max_photos_per_job)->capture_default_str();
  app.add_option("--min-photos-per-job", f.limits.min_photos_per_job)->capture_default_str();
  app.add_option("--max-photo-mb", f.max_photo_mb, "largest photo, MiB")->capture_default_str();
  app.add_option("--max-user-gb", f.max_user_gb, "photo bytes per user, GiB")
      ->capture_default_str();
  app.add_option("--max-active-jobs-per-user", f.limits.max_active_jobs_per_user)
      ->capture_default_str();
  app.add_option("--lease-seconds", f.lease_s, "a worker's lease without heartbeat")
      ->capture_default_str();
  app.add_option("--open-job-expiry-hours", f.open_job_expiry_h,
                 "an UPLOADING job untouched this long is CANCELLED (0 = never)")
      ->capture_default_str();
  app.add_option("--retry-cap", f.limits.retry_cap, "leases per job before it FAILS")
      ->capture_default_str();
}

// The coverage monitor, wired to the core's photo changes; null with --no-coverage, without the
// check on arrival (it feeds on verdicts) or when COLMAP is not on PATH (a warning says so).
std::unique_ptr<CoverageMonitor> StartCoverage(const ServerFlags& f, JobStore& jobs,
                                               BlobStore& blobs, ServiceCore& core) {
  if (f.no_coverage || f.no_photo_check) return nullptr;
  if (!common::CanExecute(f.colmap_binary)) {
    common::GetLogger("server")->warn(
        "{} not found on PATH: no coverage feedback while shooting (install COLMAP, or "
        "--no-coverage)",
        f.colmap_binary);
    return nullptr;
  }
  CoverageMonitorOptions options;
  options.workspace_root = f.coverage_dir.empty() ? f.data_dir + "/coverage" : f.coverage_dir;
  options.colmap_binary = f.colmap_binary;
  auto monitor = std::make_unique<CoverageMonitor>(&jobs, &blobs, &core, options);
  core.SetJobChangedListener([m = monitor.get()](int64_t job_id) { m->JobChanged(job_id); });
  monitor->Start();
  return monitor;
}

// Local workers: `svbrdf-worker serve --server 127.0.0.1:PORT --token-file D/worker.token
// --worker-id local-I`, supervised (restarted with backoff), stopped before the server. Null
// when none are asked for or the binary is missing (jobs then wait for remote workers).
std::unique_ptr<LocalWorkerPool> StartLocalWorkers(ServerFlags& f, int grpc_port) {
  if (f.local_workers <= 0) return nullptr;
  std::error_code ec;
  if (f.worker_bin.empty()) {
    f.worker_bin =
        (fs::read_symlink("/proc/self/exe", ec).parent_path() / "svbrdf-worker").string();
  }
  auto log = common::GetLogger("server");
  if (!fs::exists(f.worker_bin)) {
    log->warn(
        "--local-workers {}: {} not found; jobs wait for workers that connect with {}/"
        "worker.token",
        f.local_workers, f.worker_bin, f.data_dir);
    return nullptr;
  }
  LocalWorkerPoolOptions pool_options;
  pool_options.count = f.local_workers;
  pool_options.argv = {f.worker_bin,   "serve",
                       "--server",     absl::StrCat("127.0.0.1:", grpc_port),
                       "--token-file", f.data_dir + "/worker.token",
                       "--worker-id",  "local-{index}"};
  auto pool = std::make_unique<LocalWorkerPool>(pool_options);
  pool->Start();
  log->info("started {} local workers ({})", f.local_workers, f.worker_bin);
  return pool;
}

int Run(int argc, char** argv) {
  CLI::App app{
      "svbrdf-server: reconstruction service (gRPC svbrdf.v1, and HTTP/JSON for browsers)"};
  ServerFlags f;
  AddFlags(app, f);
  CLI11_PARSE(app, argc, argv);
  common::SetLogLevel(f.log_level);
  auto log = common::GetLogger("server");
  f.limits.max_photo_bytes = static_cast<int64_t>(f.max_photo_mb * (1 << 20));
  f.limits.max_user_bytes = static_cast<int64_t>(f.max_user_gb * (1ll << 30));
  f.limits.lease_ms = static_cast<int64_t>(f.lease_s * 1000);
  f.limits.open_job_expiry_ms = static_cast<int64_t>(f.open_job_expiry_h * 3'600'000);
  f.grpc_options.upload_idle_timeout_ms = static_cast<int64_t>(f.upload_idle_s * 1000);
  if (absl::Status valid = f.limits.Validate(); !valid.ok()) {
    std::cerr << "svbrdf-server: " << valid.message() << "\n";
    return 2;
  }

  std::error_code ec;
  fs::create_directories(f.data_dir, ec);
  if (ec) {
    std::cerr << "svbrdf-server: cannot create --data-dir " << f.data_dir << ": " << ec.message()
              << "\n";
    return 1;
  }
  f.data_dir = fs::absolute(f.data_dir).string();

  if (::pipe2(g_signal_pipe, O_CLOEXEC) != 0) {
    std::cerr << "svbrdf-server: pipe: " << strerror(errno) << "\n";
    return 1;
  }
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  ::sigaction(SIGINT, &action, nullptr);
  ::sigaction(SIGTERM, &action, nullptr);

  auto jobs = SqliteJobStore::Open(f.data_dir + "/jobs.db");
  if (!jobs.ok()) {
    std::cerr << "svbrdf-server: " << jobs.status().message() << "\n";
    return 1;
  }
  auto blobs = DiskBlobStore::Open(f.data_dir + "/blobs");
  if (!blobs.ok()) {
    std::cerr << "svbrdf-server: " << blobs.status().message() << "\n";
    return 1;
  }
  ServiceCore core(jobs->get(), blobs->get(), f.limits);
  if (!f.no_photo_check) core.SetPhotoChecker(MakeIngestPhotoChecker());
  if (absl::Status boot = Bootstrap(**jobs, core, f.data_dir); !boot.ok()) {
    std::cerr << "svbrdf-server: " << boot.message() << "\n";
    return 1;
  }
  core.Start();
  std::unique_ptr<CoverageMonitor> coverage = StartCoverage(f, **jobs, **blobs, core);
  f.grpc_options.address = f.listen;
  auto server = GrpcServer::Start(&core, f.grpc_options);
  if (!server.ok()) {
    std::cerr << "svbrdf-server: " << server.status().message() << "\n";
    return 1;
  }
  std::unique_ptr<HttpServer> http;
  if (f.web_dir != "off") {
    std::error_code ec;
    const fs::path beside = fs::read_symlink("/proc/self/exe", ec).parent_path() / ".." / "web-app";
    f.http_options.web_dir = !f.web_dir.empty() ? f.web_dir
                             : fs::exists(beside / "index.html", ec)
                                 ? beside.lexically_normal().string()
                                 : "";
  }
  if (f.http_options.address != "off") {
    auto started = HttpServer::Start(&core, f.http_options);
    if (!started.ok()) {
      std::cerr << "svbrdf-server: --http-listen: " << started.status().message() << "\n";
      return 1;
    }
    http = *std::move(started);
  }
  WritePortFile(f.port_file, (*server)->port());
  if (http) WritePortFile(f.http_port_file, http->port());
  std::unique_ptr<LocalWorkerPool> pool = StartLocalWorkers(f, (*server)->port());
  log->info("svbrdf-server {} serving gRPC on port {}{} with data in {}", SVBRDF_VERSION,
            (*server)->port(), http ? absl::StrCat(" and HTTP on port ", http->port()) : "",
            f.data_dir);

  char signal_byte = 0;
  while (::read(g_signal_pipe[0], &signal_byte, 1) < 0 && errno == EINTR) {
  }
  log->info("received {}; shutting down", strsignal(signal_byte));
  if (pool) pool->Stop();  // workers drain while the server still answers them
  if (coverage) coverage->Stop();
  if (http) http->Shutdown();  // event streams end; browsers reconnect with Last-Event-ID
  (*server)->Shutdown(std::chrono::milliseconds(static_cast<int64_t>(f.drain_s * 1000)));
  log->info("stopped");
  return 0;
}

}  // namespace
}  // namespace svbrdf::server

int main(int argc, char** argv) { return svbrdf::server::Run(argc, argv); }
