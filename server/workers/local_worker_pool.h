// Supervises the local worker processes of `svbrdf-server --local-workers N` (docs/DESIGN.md,
// "The service"): N copies of one command line, each in its own process group, restarted with
// exponential backoff when they exit (1 s, 2 s, 4 s ... capped, reset after a minute of uptime),
// and stopped with SIGTERM (then SIGKILL after a grace period) on Stop(). Output lines go to the
// "workers" logger with the worker's index.
#pragma once

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/progress/progress.h"

namespace svbrdf::server {

struct LocalWorkerPoolOptions {
  int count = 1;                  // worker processes, >= 0
  std::vector<std::string> argv;  // the command; "{index}" in an argument becomes 0..count-1
  double initial_backoff_s = 1;   // delay before the first restart, seconds
  double max_backoff_s = 30;      // cap of the doubling delay, seconds
  double healthy_after_s = 60;    // an uptime this long resets the backoff, seconds
  double kill_grace_s = 10;       // SIGTERM -> SIGKILL on Stop(), seconds (the worker drains)
};

class LocalWorkerPool {
 public:
  explicit LocalWorkerPool(LocalWorkerPoolOptions options);
  ~LocalWorkerPool();  // Stop()

  void Start();
  // Ends every worker (SIGTERM, then SIGKILL after kill_grace_s) and waits for them.
  void Stop();
  // Starts of worker processes so far (first starts and restarts).
  int starts() const { return starts_.load(); }

 private:
  void Supervise(int index);

  LocalWorkerPoolOptions options_;
  common::CancelToken cancel_;
  std::mutex mutex_;
  std::condition_variable stopping_cv_;
  bool stopping_ = false;
  std::atomic<int> starts_{0};
  std::vector<std::thread> threads_;
};

}  // namespace svbrdf::server
