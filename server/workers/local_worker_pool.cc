#include "server/workers/local_worker_pool.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_replace.h"
#include "common/logging/logging.h"
#include "common/subprocess/subprocess.h"

namespace svbrdf::server {

LocalWorkerPool::LocalWorkerPool(LocalWorkerPoolOptions options) : options_(std::move(options)) {}

LocalWorkerPool::~LocalWorkerPool() { Stop(); }

void LocalWorkerPool::Start() {
  for (int i = 0; i < options_.count; ++i) threads_.emplace_back([this, i] { Supervise(i); });
}

void LocalWorkerPool::Stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  cancel_.Cancel();
  stopping_cv_.notify_all();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

void LocalWorkerPool::Supervise(int index) {
  auto log = common::GetLogger("workers");
  common::SubprocessOptions sub;
  for (const std::string& arg : options_.argv) {
    sub.argv.push_back(absl::StrReplaceAll(arg, {{"{index}", std::to_string(index)}}));
  }
  sub.cancel = &cancel_;
  sub.kill_grace_s = options_.kill_grace_s;
  sub.on_line = [log, index](const std::string& line) { log->info("[{}] {}", index, line); };
  double backoff_s = options_.initial_backoff_s;
  while (true) {
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return;
    }
    ++starts_;
    const auto started = std::chrono::steady_clock::now();
    absl::StatusOr<common::SubprocessResult> result = common::RunSubprocess(sub);
    const double uptime_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    std::unique_lock lock(mutex_);
    if (stopping_) return;
    if (!result.ok()) {
      log->error("[{}] cannot start {}: {}", index, sub.argv.empty() ? "" : sub.argv[0],
                 result.status().ToString());
    } else {
      log->warn("[{}] worker exited (code {}, signal {}) after {:.1f} s; restarting in {:.1f} s",
                index, result->exit_code, result->term_signal, uptime_s,
                uptime_s >= options_.healthy_after_s ? options_.initial_backoff_s : backoff_s);
    }
    if (uptime_s >= options_.healthy_after_s) backoff_s = options_.initial_backoff_s;
    stopping_cv_.wait_for(lock, std::chrono::duration<double>(backoff_s),
                          [&] { return stopping_; });
    backoff_s = std::min(backoff_s * 2, options_.max_backoff_s);
  }
}

}  // namespace svbrdf::server
