#include "server/workers/local_worker_pool.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

TEST(LocalWorkerPoolTest, RestartsExitedWorkersWithBackoff) {
  LocalWorkerPoolOptions options;
  options.count = 2;
  options.argv = {"/bin/sh", "-c", "exit 3"};
  options.initial_backoff_s = 0.05;
  options.max_backoff_s = 0.1;
  LocalWorkerPool pool(options);
  pool.Start();
  std::this_thread::sleep_for(800ms);
  pool.Stop();
  // Each of the 2 workers restarted several times (backoff 0.05, 0.1, 0.1, ... s).
  EXPECT_GE(pool.starts(), 6);
  EXPECT_LE(pool.starts(), 40);
}

TEST(LocalWorkerPoolTest, StopEndsLongRunningWorkersAndTheirChildren) {
  const fs::path dir = fs::path(testing::TempDir()) / ("pool_" + std::to_string(getpid()));
  fs::create_directories(dir);
  LocalWorkerPoolOptions options;
  options.count = 2;
  // Each worker writes the pid of a child it starts, then waits.
  options.argv = {"/bin/sh", "-c",
                  "sleep 60 & echo $! > " + (dir / "child_{index}").string() + "; wait"};
  options.kill_grace_s = 0.5;
  LocalWorkerPool pool(options);
  pool.Start();
  for (int i = 0; i < 100 && !(fs::exists(dir / "child_0") && fs::exists(dir / "child_1")); ++i) {
    std::this_thread::sleep_for(20ms);
  }
  std::this_thread::sleep_for(100ms);
  const auto start = std::chrono::steady_clock::now();
  pool.Stop();
  EXPECT_LT(std::chrono::steady_clock::now() - start, 3s);
  EXPECT_EQ(pool.starts(), 2);
  for (const char* name : {"child_0", "child_1"}) {
    std::ifstream in(dir / name);
    pid_t child = 0;
    in >> child;
    ASSERT_GT(child, 0);
    // The worker's own children are gone too (the whole process group was ended).
    bool gone = false;
    for (int i = 0; i < 50 && !gone; ++i) {
      // Dead, or a zombie waiting for a reaper that is not ours.
      std::ifstream stat("/proc/" + std::to_string(child) + "/stat");
      std::string pid_field, comm, state;
      gone = kill(child, 0) != 0 || !(stat >> pid_field >> comm >> state) || state == "Z";
      if (!gone) std::this_thread::sleep_for(20ms);
    }
    EXPECT_TRUE(gone) << name;
  }
}

}  // namespace
}  // namespace svbrdf::server
