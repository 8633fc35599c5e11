// Load on one svbrdf-server over loopback: W watchers (WatchJob until terminal) on J running jobs
// whose fake worker heartbeats progress and a log line every 100 ms, U clients uploading photos
// (create, 3 photos of 256 KiB - 1 MiB, delete) and 2 probes timing unary calls (GetJob,
// ListJobs). Reports errors, unary latency percentiles, events delivered, and the server's
// thread count and resident memory (sampled from /proc/PID/status). Exit 1 when any call failed
// or a watcher saw a gap, a repeat or no end; the latencies are figures, not pass/fail.
//
// Usage: load_benchmark --server ADDR --token-file F --worker-token-file F --server-pid PID
//          [--watchers 200] [--uploaders 50] [--jobs 10] [--seconds 20]
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/hash/sha256.h"
#include "svbrdf/v1/reconstruction.grpc.pb.h"
#include "svbrdf/v1/worker.grpc.pb.h"

namespace {

namespace v1 = svbrdf::v1;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string server, token, worker_token;
  int server_pid = 0, watchers = 200, uploaders = 50, jobs = 10;
  double seconds = 20;
};

std::string ReadToken(const std::string& path) {
  std::ifstream in(path);
  std::string token;
  in >> token;
  return token;
}

bool ParseArgs(int argc, char** argv, Args* args) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--server")
      args->server = value;
    else if (key == "--token-file")
      args->token = ReadToken(value);
    else if (key == "--worker-token-file")
      args->worker_token = ReadToken(value);
    else if (key == "--server-pid")
      args->server_pid = std::stoi(value);
    else if (key == "--watchers")
      args->watchers = std::stoi(value);
    else if (key == "--uploaders")
      args->uploaders = std::stoi(value);
    else if (key == "--jobs")
      args->jobs = std::stoi(value);
    else if (key == "--seconds")
      args->seconds = std::stod(value);
    else
      return false;
  }
  return !args->server.empty() && !args->token.empty() && !args->worker_token.empty();
}

// Counts failures by what failed, for the report.
class Errors {
 public:
  void Add(const std::string& what, const grpc::Status& status) {
    std::lock_guard lock(mutex_);
    if (counts_[what]++ < 3) {
      std::fprintf(stderr, "error: %s: %d %s\n", what.c_str(), status.error_code(),
                   status.error_message().c_str());
    }
  }
  int Total() {
    std::lock_guard lock(mutex_);
    int total = 0;
    for (const auto& [what, n] : counts_) total += n;
    return total;
  }

 private:
  std::mutex mutex_;
  std::map<std::string, int> counts_;
};

std::unique_ptr<grpc::ClientContext> Ctx(const std::string& token, double timeout_s = 30) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->AddMetadata("authorization", "Bearer " + token);
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
  return context;
}

grpc::Status UploadPhoto(v1::Reconstruction::Stub& api, const std::string& token,
                         const std::string& job_id, const std::string& name,
                         const std::string& data) {
  auto context = Ctx(token);
  v1::UploadPhotoResponse response;
  auto stream = api.UploadPhoto(context.get(), &response);
  v1::UploadPhotoRequest header;
  header.mutable_header()->set_job_id(job_id);
  header.mutable_header()->set_name(name);
  header.mutable_header()->set_size_bytes(static_cast<int64_t>(data.size()));
  header.mutable_header()->set_sha256(svbrdf::common::Sha256Hex(data));
  stream->Write(header);
  for (size_t pos = 0; pos < data.size(); pos += 256 << 10) {
    v1::UploadPhotoRequest chunk;
    chunk.set_chunk(data.substr(pos, 256 << 10));
    if (!stream->Write(chunk)) break;
  }
  stream->WritesDone();
  grpc::Status status = stream->Finish();
  if (status.ok() && !response.photo().complete()) {
    return grpc::Status(grpc::StatusCode::DATA_LOSS, "upload not complete");
  }
  return status;
}

struct ServerSample {
  int max_threads = 0;
  int64_t max_rss_kb = 0;
};

void SampleServer(int pid, ServerSample* sample) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string key;
    int64_t value = 0;
    fields >> key >> value;
    if (key == "Threads:") sample->max_threads = std::max<int>(sample->max_threads, value);
    if (key == "VmRSS:") sample->max_rss_kb = std::max(sample->max_rss_kb, value);
  }
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(p * values.size()))];
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!ParseArgs(argc, argv, &args)) {
    std::fprintf(stderr,
                 "usage: load_benchmark --server ADDR --token-file F --worker-token-file F "
                 "--server-pid PID [--watchers N] [--uploaders N] [--jobs N] [--seconds S]\n");
    return 2;
  }
  grpc::ChannelArguments channel_args;
  channel_args.SetMaxReceiveMessageSize(4 << 20);
  // Several channels, as separate clients would have (one HTTP/2 connection each).
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int i = 0; i < 8; ++i) {
    channel_args.SetInt("svbrdf.load.channel", i);  // distinct arguments: distinct connections
    channels.push_back(
        grpc::CreateCustomChannel(args.server, grpc::InsecureChannelCredentials(), channel_args));
  }
  auto api_for = [&](int i) { return v1::Reconstruction::NewStub(channels[i % channels.size()]); };
  auto api = api_for(0);
  auto workers = v1::WorkerService::NewStub(channels[1]);
  Errors errors;

  // Running jobs for the watchers: one small photo each, committed, leased by our fake worker.
  std::vector<std::pair<std::string, uint32_t>> leases;  // job id, attempt
  for (int j = 0; j < args.jobs; ++j) {
    v1::CreateJobRequest create;
    create.set_name("load-watched-" + std::to_string(j));
    v1::Job job;
    if (grpc::Status s = api->CreateJob(Ctx(args.token).get(), create, &job); !s.ok()) {
      errors.Add("CreateJob (setup)", s);
      return 1;
    }
    if (grpc::Status s = UploadPhoto(*api, args.token, job.job_id(), "IMG_0001.jpg",
                                     "photo of job " + job.job_id());
        !s.ok()) {
      errors.Add("UploadPhoto (setup)", s);
      return 1;
    }
    v1::CommitJobRequest commit;
    commit.set_job_id(job.job_id());
    if (grpc::Status s = api->CommitJob(Ctx(args.token).get(), commit, &job); !s.ok()) {
      errors.Add("CommitJob (setup)", s);
      return 1;
    }
  }
  for (int j = 0; j < args.jobs; ++j) {
    v1::AcquireLeaseRequest request;
    request.set_worker_id("load-worker");
    request.set_wait_ms(5000);
    v1::AcquireLeaseResponse lease;
    if (grpc::Status s = workers->AcquireLease(Ctx(args.worker_token).get(), request, &lease);
        !s.ok() || !lease.has_lease()) {
      errors.Add("AcquireLease (setup)", s);
      return 1;
    }
    leases.emplace_back(lease.lease().job_id(), lease.lease().attempt());
  }

  std::atomic<bool> stop{false};
  std::atomic<int64_t> events_delivered{0}, bytes_uploaded{0}, photos_uploaded{0};
  std::atomic<int> watchers_ok{0}, watchers_bad{0};

  // Watchers: every event once, in order, until the job's terminal state.
  std::vector<std::thread> threads;
  for (int w = 0; w < args.watchers; ++w) {
    threads.emplace_back([&, w] {
      auto stub = api_for(w);
      v1::WatchJobRequest request;
      request.set_job_id(leases[w % leases.size()].first);
      request.set_until_terminal(true);
      auto context = Ctx(args.token, args.seconds + 120);
      auto reader = stub->WatchJob(context.get(), request);
      v1::JobEvent event;
      int64_t last = 0;
      bool in_order = true, ended = false;
      while (reader->Read(&event)) {
        in_order &= event.seq() == last + 1;
        last = event.seq();
        events_delivered.fetch_add(1);
        if (event.has_state_change() && event.state_change().to() == v1::SUCCEEDED) ended = true;
      }
      const grpc::Status status = reader->Finish();
      if (!status.ok()) errors.Add("WatchJob", status);
      (status.ok() && in_order && ended ? watchers_ok : watchers_bad).fetch_add(1);
    });
  }

  // The fake worker: progress and a log line per job every 100 ms.
  std::thread heartbeats([&] {
    int beat = 0;
    while (!stop.load()) {
      for (const auto& [job_id, attempt] : leases) {
        v1::HeartbeatRequest request;
        request.set_job_id(job_id);
        request.set_attempt(attempt);
        request.mutable_progress()->set_stage("svbrdf");
        request.mutable_progress()->set_fraction(std::min(1.0, beat / 1000.0));
        request.add_log_lines("beat " + std::to_string(beat));
        v1::HeartbeatResponse response;
        if (grpc::Status s = workers->Heartbeat(Ctx(args.worker_token).get(), request, &response);
            !s.ok()) {
          errors.Add("Heartbeat", s);
        }
      }
      ++beat;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });

  // Uploaders: create, three photos, delete.
  std::string pool(4 << 20, '\0');
  {
    std::mt19937 rng(7);
    for (char& c : pool) c = static_cast<char>(rng());
  }
  std::atomic<uint64_t> unique{0};
  for (int u = 0; u < args.uploaders; ++u) {
    threads.emplace_back([&, u] {
      auto stub = api_for(u + 3);
      std::mt19937 rng(u);
      int round = 0;
      while (!stop.load()) {
        v1::CreateJobRequest create;
        create.set_name("load-upload-" + std::to_string(u) + "-" + std::to_string(round++));
        v1::Job job;
        if (grpc::Status s = stub->CreateJob(Ctx(args.token).get(), create, &job); !s.ok()) {
          errors.Add("CreateJob", s);
          continue;
        }
        for (int p = 0; p < 3 && !stop.load(); ++p) {
          // A slice of the shared random pool, made unique by its first bytes: generating
          // fresh random bytes would cost the client more CPU than the server spends.
          const size_t size = (256 << 10) + rng() % (768 << 10);
          std::string data = pool.substr(rng() % (pool.size() - size), size);
          const uint64_t tag = unique.fetch_add(1);
          std::memcpy(data.data(), &tag, sizeof(tag));
          grpc::Status s = UploadPhoto(*stub, args.token, job.job_id(),
                                       "IMG_000" + std::to_string(p) + ".jpg", data);
          if (!s.ok()) {
            errors.Add("UploadPhoto", s);
          } else {
            bytes_uploaded.fetch_add(static_cast<int64_t>(data.size()));
            photos_uploaded.fetch_add(1);
          }
        }
        v1::DeleteJobRequest del;
        del.set_job_id(job.job_id());
        v1::DeleteJobResponse deleted;
        if (grpc::Status s = stub->DeleteJob(Ctx(args.token).get(), del, &deleted); !s.ok()) {
          errors.Add("DeleteJob", s);
        }
      }
    });
  }

  // Probes: unary latency under the load.
  std::mutex latency_mutex;
  std::vector<double> latencies_ms;
  std::vector<std::thread> probes;
  for (int p = 0; p < 2; ++p) {
    probes.emplace_back([&, p] {
      auto stub = api_for(p + 5);
      while (!stop.load()) {
        const auto start = Clock::now();
        grpc::Status s;
        if (p == 0) {
          v1::GetJobRequest request;
          request.set_job_id(leases[0].first);
          v1::GetJobResponse response;
          s = stub->GetJob(Ctx(args.token).get(), request, &response);
        } else {
          v1::ListJobsRequest request;
          request.set_page_size(20);
          v1::ListJobsResponse response;
          s = stub->ListJobs(Ctx(args.token).get(), request, &response);
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
        if (!s.ok()) errors.Add(p == 0 ? "GetJob" : "ListJobs", s);
        {
          std::lock_guard lock(latency_mutex);
          latencies_ms.push_back(ms);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });
  }

  ServerSample sample;
  const auto start = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - start).count() < args.seconds) {
    if (args.server_pid > 0) SampleServer(args.server_pid, &sample);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  stop.store(true);
  heartbeats.join();
  for (auto& probe : probes) probe.join();
  // End the watched jobs: every watcher must see SUCCEEDED and end.
  for (const auto& [job_id, attempt] : leases) {
    v1::CompleteJobRequest request;
    request.set_job_id(job_id);
    request.set_attempt(attempt);
    v1::CompleteJobResponse response;
    if (grpc::Status s = workers->CompleteJob(Ctx(args.worker_token).get(), request, &response);
        !s.ok()) {
      errors.Add("CompleteJob", s);
    }
  }
  for (auto& thread : threads) thread.join();
  if (args.server_pid > 0) SampleServer(args.server_pid, &sample);

  const int total_errors = errors.Total();
  std::printf(
      "load: %d watchers on %d jobs, %d uploaders, %.0f s\n"
      "  errors: %d\n"
      "  unary calls: %zu, p50 %.1f ms, p99 %.1f ms, max %.1f ms\n"
      "  watchers: %d complete and in order, %d not; %lld events delivered\n"
      "  uploads: %lld photos, %.1f MiB\n"
      "  server: up to %d threads, %.0f MiB resident\n",
      args.watchers, args.jobs, args.uploaders, args.seconds, total_errors, latencies_ms.size(),
      Percentile(latencies_ms, 0.5), Percentile(latencies_ms, 0.99), Percentile(latencies_ms, 1.0),
      watchers_ok.load(), watchers_bad.load(), static_cast<long long>(events_delivered.load()),
      static_cast<long long>(photos_uploaded.load()), bytes_uploaded.load() / 1048576.0,
      sample.max_threads, sample.max_rss_kb / 1024.0);
  return total_errors == 0 && watchers_bad.load() == 0 ? 0 : 1;
}
