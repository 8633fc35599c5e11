// svbrdf-server: the reconstruction service (docs/DESIGN.md, "The service").
//   svbrdf-server --data-dir D [--grpc-listen 127.0.0.1:50051] [--local-workers N] [limits...]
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
#include "server/api/grpc_server.h"
#include "server/blobs/disk_blob_store.h"
#include "server/jobs/sqlite_job_store.h"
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

int Run(int argc, char** argv) {
  CLI::App app{"svbrdf-server: reconstruction service (gRPC svbrdf.v1)"};
  std::string data_dir;
  std::string listen = "127.0.0.1:50051";
  int local_workers = 1;
  std::string port_file;
  std::string worker_bin;
  GrpcServerOptions grpc_options;
  std::string log_level = "info";
  double drain_s = 10;
  ServiceLimits limits;
  double max_photo_mb = static_cast<double>(limits.max_photo_bytes) / (1 << 20);
  double max_user_gb = static_cast<double>(limits.max_user_bytes) / (1ll << 30);
  double lease_s = static_cast<double>(limits.lease_ms) / 1000;
  app.add_option("--data-dir", data_dir, "directory for jobs.db, blobs/ and the tokens")
      ->required();
  app.add_option("--grpc-listen", listen, "host:port to serve gRPC on (port 0 = any free port)")
      ->capture_default_str();
  app.add_option("--local-workers", local_workers, "svbrdf-worker processes to run on this host")
      ->capture_default_str();
  app.add_option("--tls-cert", grpc_options.tls_cert_file, "PEM certificate chain: serve TLS");
  app.add_option("--tls-key", grpc_options.tls_key_file, "PEM private key of --tls-cert");
  double upload_idle_s = static_cast<double>(grpc_options.upload_idle_timeout_ms) / 1000;
  app.add_option("--upload-idle-seconds", upload_idle_s,
                 "an upload stream silent this long is stopped (its bytes kept for a resume)")
      ->capture_default_str();
  app.add_option("--max-threads", grpc_options.max_threads,
                 "threads serving calls; beyond them calls get RESOURCE_EXHAUSTED")
      ->capture_default_str();
  app.add_option("--worker-bin", worker_bin,
                 "svbrdf-worker for --local-workers (default: next to svbrdf-server)");
  app.add_option("--port-file", port_file, "write the chosen port here once listening");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->capture_default_str();
  app.add_option("--drain-seconds", drain_s, "graceful shutdown: time for RPCs in flight")
      ->capture_default_str();
  app.add_option("--max-photos-per-job", limits.max_photos_per_job)->capture_default_str();
  app.add_option("--min-photos-per-job", limits.min_photos_per_job)->capture_default_str();
  app.add_option("--max-photo-mb", max_photo_mb, "largest photo, MiB")->capture_default_str();
  app.add_option("--max-user-gb", max_user_gb, "photo bytes per user, GiB")->capture_default_str();
  app.add_option("--max-active-jobs-per-user", limits.max_active_jobs_per_user)
      ->capture_default_str();
  app.add_option("--lease-seconds", lease_s, "a worker's lease without heartbeat")
      ->capture_default_str();
  app.add_option("--retry-cap", limits.retry_cap, "leases per job before it FAILS")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  common::SetLogLevel(log_level);
  auto log = common::GetLogger("server");
  limits.max_photo_bytes = static_cast<int64_t>(max_photo_mb * (1 << 20));
  limits.max_user_bytes = static_cast<int64_t>(max_user_gb * (1ll << 30));
  limits.lease_ms = static_cast<int64_t>(lease_s * 1000);
  grpc_options.upload_idle_timeout_ms = static_cast<int64_t>(upload_idle_s * 1000);
  if (absl::Status valid = limits.Validate(); !valid.ok()) {
    std::cerr << "svbrdf-server: " << valid.message() << "\n";
    return 2;
  }

  std::error_code ec;
  fs::create_directories(data_dir, ec);
  if (ec) {
    std::cerr << "svbrdf-server: cannot create --data-dir " << data_dir << ": " << ec.message()
              << "\n";
    return 1;
  }
  data_dir = fs::absolute(data_dir).string();

  if (::pipe2(g_signal_pipe, O_CLOEXEC) != 0) {
    std::cerr << "svbrdf-server: pipe: " << strerror(errno) << "\n";
    return 1;
  }
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  ::sigaction(SIGINT, &action, nullptr);
  ::sigaction(SIGTERM, &action, nullptr);

  auto jobs = SqliteJobStore::Open(data_dir + "/jobs.db");
  if (!jobs.ok()) {
    std::cerr << "svbrdf-server: " << jobs.status().message() << "\n";
    return 1;
  }
  auto blobs = DiskBlobStore::Open(data_dir + "/blobs");
  if (!blobs.ok()) {
    std::cerr << "svbrdf-server: " << blobs.status().message() << "\n";
    return 1;
  }
  ServiceCore core(jobs->get(), blobs->get(), limits);
  if (absl::Status boot = Bootstrap(**jobs, core, data_dir); !boot.ok()) {
    std::cerr << "svbrdf-server: " << boot.message() << "\n";
    return 1;
  }
  core.Start();
  grpc_options.address = listen;
  auto server = GrpcServer::Start(&core, grpc_options);
  if (!server.ok()) {
    std::cerr << "svbrdf-server: " << server.status().message() << "\n";
    return 1;
  }
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << (*server)->port() << "\n";
    fs::rename(tmp, port_file, ec);
  }
  // Local workers: `svbrdf-worker serve --server 127.0.0.1:PORT --token-file D/worker.token
  // --worker-id local-I`, supervised (restarted with backoff), stopped before the server.
  std::unique_ptr<LocalWorkerPool> pool;
  if (local_workers > 0) {
    if (worker_bin.empty()) {
      worker_bin =
          (fs::read_symlink("/proc/self/exe", ec).parent_path() / "svbrdf-worker").string();
    }
    if (!fs::exists(worker_bin)) {
      log->warn(
          "--local-workers {}: {} not found; jobs wait for workers that connect with {}/"
          "worker.token",
          local_workers, worker_bin, data_dir);
    } else {
      LocalWorkerPoolOptions pool_options;
      pool_options.count = local_workers;
      pool_options.argv = {worker_bin,     "serve",
                           "--server",     absl::StrCat("127.0.0.1:", (*server)->port()),
                           "--token-file", data_dir + "/worker.token",
                           "--worker-id",  "local-{index}"};
      pool = std::make_unique<LocalWorkerPool>(pool_options);
      pool->Start();
      log->info("started {} local workers ({})", local_workers, worker_bin);
    }
  }
  log->info("svbrdf-server {} serving on port {} with data in {}", SVBRDF_VERSION,
            (*server)->port(), data_dir);

  char signal_byte = 0;
  while (::read(g_signal_pipe[0], &signal_byte, 1) < 0 && errno == EINTR) {
  }
  log->info("received {}; shutting down", strsignal(signal_byte));
  if (pool) pool->Stop();  // workers drain while the server still answers them
  (*server)->Shutdown(std::chrono::milliseconds(static_cast<int64_t>(drain_s * 1000)));
  log->info("stopped");
  return 0;
}

}  // namespace
}  // namespace svbrdf::server

int main(int argc, char** argv) { return svbrdf::server::Run(argc, argv); }
