// svbrdf: command-line client of svbrdf-server.
//   svbrdf [--server H:P] [--token T | SVBRDF_TOKEN | --token-file F] [--json] COMMAND ...
//   submit PHOTOS... [--name N] [--preset P] [--overrides JSON | --overrides-file F] [--flash F]
//          [--wait]
//          [--download DIR]   jobs   status ID   watch ID
//   logs ID   cancel ID   retry ID   rm ID   download ID DIR   info
//   user add NAME [--role user|admin|worker]   user ls   token create USER [--label L]
//   token revoke TOKEN_ID                                       (admin commands)
// Exit codes: 0 success; 2 usage; 3 the job FAILED; 4 the job was CANCELLED; 10 + the gRPC code
// for an RPC error (e.g. 15 NOT_FOUND, 26 UNAUTHENTICATED, 18 RESOURCE_EXHAUSTED).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "client/lib/client.h"

namespace svbrdf::client {
namespace {

constexpr int kExitUsage = 2;
constexpr int kExitJobFailed = 3;
constexpr int kExitJobCancelled = 4;

int ExitFor(const absl::Status& status) {
  std::cerr << "svbrdf: " << status.message() << "\n";
  return 10 + static_cast<int>(status.code());
}

std::string StateName(v1::JobState state) {
  std::string name = v1::JobState_Name(state);
  return name;
}

nlohmann::json JobJson(const v1::Job& job) {
  nlohmann::json j;
  j["job_id"] = job.job_id();
  j["name"] = job.name();
  j["state"] = StateName(job.state());
  j["owner"] = job.owner();
  j["attempt"] = job.attempt();
  j["photo_count"] = job.photo_count();
  j["photos_complete"] = job.photos_complete();
  j["photo_bytes"] = job.photo_bytes();
  j["failure_reason"] = job.failure_reason();
  j["create_time_unix_ms"] = job.create_time_unix_ms();
  j["last_event_seq"] = job.last_event_seq();
  if (job.has_progress()) {
    j["progress"] = {{"stage", job.progress().stage()},
                     {"fraction", job.progress().fraction()},
                     {"job_fraction", job.progress().job_fraction()},
                     {"message", job.progress().message()}};
  }
  return j;
}

std::string EventLine(const v1::JobEvent& event) {
  std::string line = "[" + std::to_string(event.seq()) + "] ";
  if (event.has_state_change()) {
    line += StateName(event.state_change().from()) + " -> " + StateName(event.state_change().to());
    if (!event.state_change().reason().empty()) line += " (" + event.state_change().reason() + ")";
  } else if (event.has_progress()) {
    char fraction[32];
    // The job's completion first (forward only), then the stage's.
    std::snprintf(fraction, sizeof(fraction), "%3.0f%% %s %5.1f%%",
                  100 * event.progress().job_fraction(), event.progress().stage().c_str(),
                  100 * event.progress().fraction());
    line += std::string(fraction) + " " + event.progress().message();
  } else if (event.has_artifact()) {
    line += "artifact " + event.artifact().name() + " (" +
            std::to_string(event.artifact().size_bytes()) + " bytes)";
  } else {
    line += event.log();
  }
  return line;
}

nlohmann::json EventJson(const v1::JobEvent& event) {
  nlohmann::json j;
  j["seq"] = event.seq();
  j["time_unix_ms"] = event.time_unix_ms();
  if (event.has_state_change()) {
    j["state_change"] = {{"from", StateName(event.state_change().from())},
                         {"to", StateName(event.state_change().to())},
                         {"attempt", event.state_change().attempt()},
                         {"reason", event.state_change().reason()}};
  } else if (event.has_progress()) {
    j["progress"] = {{"stage", event.progress().stage()},
                     {"fraction", event.progress().fraction()},
                     {"job_fraction", event.progress().job_fraction()},
                     {"message", event.progress().message()}};
  } else if (event.has_artifact()) {
    j["artifact"] = {{"name", event.artifact().name()},
                     {"size_bytes", event.artifact().size_bytes()}};
  } else {
    j["log"] = event.log();
  }
  return j;
}

// Watches to the end; returns the exit code for the job's final state.
int WatchToEnd(Client& client, const std::string& job_id, bool json, bool quiet) {
  v1::JobState final_state = v1::JOB_STATE_UNSPECIFIED;
  absl::StatusOr<int64_t> last = client.Watch(job_id, 0, [&](const v1::JobEvent& event) {
    if (event.has_state_change()) final_state = event.state_change().to();
    if (!quiet) {
      if (json) {
        std::cout << EventJson(event).dump() << "\n" << std::flush;
      } else {
        std::cout << EventLine(event) << "\n" << std::flush;
      }
    }
    return true;
  });
  if (!last.ok()) return ExitFor(last.status());
  if (final_state == v1::FAILED) return kExitJobFailed;
  if (final_state == v1::CANCELLED) return kExitJobCancelled;
  return 0;
}

int Run(int argc, char** argv) {
  CLI::App app{"svbrdf: client of the flash-photo SVBRDF reconstruction service"};
  app.require_subcommand(1);
  std::string server = "127.0.0.1:50051";
  std::string token;
  std::string token_file;
  bool json = false;
  std::string tls_ca;
  app.add_option("--tls-ca", tls_ca,
                 "PEM root certificates: connect with TLS (e.g. the server's "
                 "self-signed --tls-cert)");
  app.add_option("--server", server, "host:port of svbrdf-server")->capture_default_str();
  app.add_option("--token", token, "bearer token (default: $SVBRDF_TOKEN)");
  app.add_option("--token-file", token_file, "file holding the token, e.g. DATA_DIR/admin.token");
  app.add_flag("--json", json, "machine-readable output (one JSON document or line per item)");

  auto* submit = app.add_subcommand("submit", "create a job, upload photos, commit it");
  std::vector<std::string> photos;
  std::string name;
  bool wait = false;
  std::string download_dir;
  std::string preset;
  submit->add_option("photos", photos, "photo files")->required()->check(CLI::ExistingFile);
  submit->add_option("--name", name, "job name");
  submit->add_option("--preset", preset, "pipeline preset: default, fast, quality");
  std::string overrides;
  std::string overrides_file;
  submit->add_option("--overrides", overrides,
                     "stage options as a JSON object, as svbrdf-worker run --config reads "
                     "them, e.g. '{\"mvs\": {\"max_image_size_px\": 200}}'; also "
                     "{\"pipeline\": {\"stop_after\": \"mvs\"}}");
  submit->add_option("--overrides-file", overrides_file, "--overrides from a JSON file")
      ->check(CLI::ExistingFile);
  std::string flash_file;
  submit
      ->add_option("--flash", flash_file,
                   "flash.json: the flash's calibration (position_in_cam_m, intensity, "
                   "falloff_exponent), for albedo in absolute units")
      ->check(CLI::ExistingFile);
  submit->add_flag("--wait", wait, "watch the job until it ends");
  submit->add_option("--download", download_dir, "with --wait: download the result here");

  auto* jobs = app.add_subcommand("jobs", "list your jobs");
  std::string job_id;
  auto* status = app.add_subcommand("status", "show a job");
  status->add_option("job_id", job_id)->required();
  auto* watch = app.add_subcommand("watch", "stream a job's events until it ends");
  watch->add_option("job_id", job_id)->required();
  auto* cancel = app.add_subcommand("cancel", "cancel a job");
  cancel->add_option("job_id", job_id)->required();
  auto* retry = app.add_subcommand("retry", "queue a FAILED or CANCELLED job again");
  retry->add_option("job_id", job_id)->required();
  auto* rm = app.add_subcommand("rm", "delete a job and its files");
  rm->add_option("job_id", job_id)->required();
  auto* download = app.add_subcommand("download", "download a job's artifacts");
  download->add_option("job_id", job_id)->required();
  download->add_option("dir", download_dir)->required();
  auto* info = app.add_subcommand("info", "server version, limits, queue");
  auto* logs = app.add_subcommand("logs", "a job's log lines and state changes, until it ends");
  logs->add_option("job_id", job_id)->required();
  auto* user = app.add_subcommand("user", "manage users (admin)");
  user->require_subcommand(1);
  std::string user_name;
  std::string role_name = "user";
  auto* user_add = user->add_subcommand("add", "create a user");
  user_add->add_option("name", user_name)->required();
  user_add->add_option("--role", role_name)
      ->check(CLI::IsMember({"user", "admin", "worker"}))
      ->capture_default_str();
  auto* user_ls = user->add_subcommand("ls", "list users");
  auto* token_cmd = app.add_subcommand("token", "manage tokens (admin)");
  token_cmd->require_subcommand(1);
  std::string label;
  std::string token_id;
  auto* token_create = token_cmd->add_subcommand("create", "issue a token (printed once)");
  token_create->add_option("user", user_name)->required();
  token_create->add_option("--label", label, "a note, e.g. whose laptop");
  auto* token_revoke = token_cmd->add_subcommand("revoke", "revoke a token by its id");
  token_revoke->add_option("token_id", token_id)->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }
  if (token.empty() && std::getenv("SVBRDF_TOKEN")) token = std::getenv("SVBRDF_TOKEN");
  if (token.empty() && !token_file.empty()) {
    std::ifstream in(token_file);
    std::getline(in, token);
  }
  if (token.empty()) {
    std::cerr << "svbrdf: no token; pass --token, set SVBRDF_TOKEN or use --token-file "
                 "(the server writes DATA_DIR/admin.token on first start)\n";
    return kExitUsage;
  }
  if (!download_dir.empty() && *submit && !wait) {
    std::cerr << "svbrdf: --download needs --wait\n";
    return kExitUsage;
  }
  std::string tls_ca_pem;
  if (!tls_ca.empty()) {
    std::ifstream in(tls_ca);
    if (!in) {
      std::cerr << "svbrdf: cannot read --tls-ca " << tls_ca << "\n";
      return kExitUsage;
    }
    tls_ca_pem.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  Client client(server, token, tls_ca_pem);
  const bool tty = !json && isatty(STDERR_FILENO);

  if (*submit) {
    v1::PipelineOptions options;
    options.set_preset(preset);
    if (!overrides_file.empty()) {
      std::ifstream in(overrides_file);
      overrides.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    options.set_overrides_json(overrides);
    if (!flash_file.empty()) {
      std::ifstream in(flash_file);
      options.set_flash_json(
          std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()));
    }
    auto job = client.CreateJob(name, options);
    if (!job.ok()) return ExitFor(job.status());
    const std::string id = job->job_id();
    if (!json) std::cerr << "job " << id << ": uploading " << photos.size() << " photos\n";
    for (size_t i = 0; i < photos.size(); ++i) {
      auto uploaded = client.UploadPhoto(id, photos[i], [&](int64_t sent, int64_t total) {
        if (tty) {
          std::cerr << "\r[" << i + 1 << "/" << photos.size() << "] " << photos[i] << " "
                    << (total ? 100 * sent / total : 100) << "%   " << std::flush;
        }
      });
      if (!uploaded.ok()) {
        if (tty) std::cerr << "\n";
        std::cerr << "svbrdf: job " << id << ": " << photos[i] << ": ";
        return ExitFor(uploaded.status());
      }
      if (!tty && !json) {
        std::cerr << "[" << i + 1 << "/" << photos.size() << "] " << photos[i]
                  << (uploaded->deduplicated ? " (already on the server)" : "") << "\n";
      }
    }
    if (tty) std::cerr << "\n";
    auto committed = client.CommitJob(id);
    if (!committed.ok()) return ExitFor(committed.status());
    if (json) {
      std::cout << JobJson(*committed).dump() << "\n";
    } else {
      std::cout << id << "\n";
    }
    if (!wait) return 0;
    const int code = WatchToEnd(client, id, json, /*quiet=*/json);
    if (code != 0 || download_dir.empty()) return code;
    auto count = client.DownloadAll(id, download_dir);
    if (!count.ok()) return ExitFor(count.status());
    if (!json) std::cerr << "downloaded " << *count << " artifacts to " << download_dir << "\n";
    return 0;
  }
  if (*jobs) {
    auto list = client.ListJobs();
    if (!list.ok()) return ExitFor(list.status());
    if (json) {
      nlohmann::json out = nlohmann::json::array();
      for (const v1::Job& job : *list) out.push_back(JobJson(job));
      std::cout << out.dump(2) << "\n";
    } else {
      for (const v1::Job& job : *list) {
        std::cout << job.job_id() << "\t" << StateName(job.state()) << "\t" << job.photo_count()
                  << " photos\t" << job.name() << "\n";
      }
    }
    return 0;
  }
  if (*status) {
    auto got = client.GetJob(job_id);
    if (!got.ok()) return ExitFor(got.status());
    if (json) {
      std::cout << JobJson(got->job()).dump(2) << "\n";
    } else {
      const v1::Job& job = got->job();
      std::cout << "job " << job.job_id() << " '" << job.name() << "': " << StateName(job.state())
                << ", attempt " << job.attempt() << ", " << job.photo_count() << " photos\n";
      if (job.has_progress()) {
        std::cout << "progress: " << 100 * job.progress().job_fraction() << "% of the job; "
                  << job.progress().stage() << " " << 100 * job.progress().fraction() << "% "
                  << job.progress().message() << "\n";
      }
      if (!job.failure_reason().empty()) std::cout << "reason: " << job.failure_reason() << "\n";
    }
    return 0;
  }
  if (*watch) return WatchToEnd(client, job_id, json, false);
  if (*logs) {
    absl::StatusOr<int64_t> last = client.Watch(job_id, 0, [&](const v1::JobEvent& event) {
      if (event.has_progress() || event.has_artifact()) return true;
      std::cout << (json ? EventJson(event).dump() : EventLine(event)) << "\n" << std::flush;
      return true;
    });
    if (!last.ok()) return ExitFor(last.status());
    return 0;
  }
  if (*user_add) {
    const v1::Role role = role_name == "admin"    ? v1::ADMIN
                          : role_name == "worker" ? v1::WORKER
                                                  : v1::USER;
    auto created = client.CreateUser(user_name, role);
    if (!created.ok()) return ExitFor(created.status());
    std::cout << created->name() << "\n";
    return 0;
  }
  if (*user_ls) {
    auto users = client.ListUsers();
    if (!users.ok()) return ExitFor(users.status());
    for (const v1::User& u : *users) {
      std::cout << u.name() << "\t" << v1::Role_Name(u.role()) << "\n";
    }
    return 0;
  }
  if (*token_create) {
    auto issued = client.CreateToken(user_name, label);
    if (!issued.ok()) return ExitFor(issued.status());
    if (json) {
      std::cout
          << nlohmann::json{{"token", issued->token()}, {"token_id", issued->token_id()}}.dump()
          << "\n";
    } else {
      std::cerr << "token id " << issued->token_id() << " (the token is shown only once)\n";
      std::cout << issued->token() << "\n";
    }
    return 0;
  }
  if (*token_revoke) {
    absl::Status revoked = client.RevokeToken(token_id);
    if (!revoked.ok()) return ExitFor(revoked);
    return 0;
  }
  if (*cancel || *retry) {
    auto job = *cancel ? client.CancelJob(job_id) : client.RetryJob(job_id);
    if (!job.ok()) return ExitFor(job.status());
    std::cout << (json ? JobJson(*job).dump() : job->job_id() + " " + StateName(job->state()))
              << "\n";
    return 0;
  }
  if (*rm) {
    absl::Status deleted = client.DeleteJob(job_id);
    if (!deleted.ok()) return ExitFor(deleted);
    return 0;
  }
  if (*download) {
    auto count = client.DownloadAll(job_id, download_dir);
    if (!count.ok()) return ExitFor(count.status());
    if (!json) std::cerr << "downloaded " << *count << " artifacts to " << download_dir << "\n";
    return 0;
  }
  if (*info) {
    auto got = client.ServerInfo();
    if (!got.ok()) return ExitFor(got.status());
    if (json) {
      nlohmann::json j;
      j["version"] = got->version();
      j["user"] = got->user();
      j["admin"] = got->admin();
      j["queued_jobs"] = got->queued_jobs();
      j["running_jobs"] = got->running_jobs();
      j["workers"] = got->workers();
      j["max_photo_bytes"] = got->limits().max_photo_bytes();
      j["max_photos_per_job"] = got->limits().max_photos_per_job();
      std::cout << j.dump(2) << "\n";
    } else {
      std::cout << "svbrdf-server " << got->version() << "; you are " << got->user()
                << (got->admin() ? " (admin)" : "") << "; queued " << got->queued_jobs()
                << ", running " << got->running_jobs() << ", workers " << got->workers() << "\n";
    }
    return 0;
  }
  return kExitUsage;
}

}  // namespace
}  // namespace svbrdf::client

int main(int argc, char** argv) { return svbrdf::client::Run(argc, argv); }
