#include "common/subprocess/subprocess.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <cstdlib>
#include <fstream>
#include <thread>

namespace svbrdf::common {
namespace {

// True while `pid` exists and is not a zombie waiting to be reaped by init.
bool Running(int pid) {
  for (int i = 0; i < 50; ++i) {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string line;
    if (!std::getline(stat, line)) return false;
    const size_t paren = line.rfind(')');
    if (paren != std::string::npos && paren + 2 < line.size() && line[paren + 2] == 'Z')
      return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

TEST(SubprocessTest, StreamsLinesAndExitCode) {
  SubprocessOptions o;
  o.argv = {"sh", "-c", "echo one; echo two >&2; exit 3"};
  std::vector<std::string> lines;
  o.on_line = [&](const std::string& l) { lines.push_back(l); };
  auto r = RunSubprocess(o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->exit_code, 3);
  EXPECT_FALSE(r->Succeeded());
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "one");
  EXPECT_EQ(r->TailText(), "one\ntwo");
}

TEST(SubprocessTest, EnvEntriesReachTheChildAndWinOverInheritedOnes) {
  ::setenv("SVBRDF_SUBPROCESS_TEST", "inherited", 1);
  ::setenv("SVBRDF_SUBPROCESS_KEPT", "kept", 1);
  SubprocessOptions o;
  o.argv = {"sh", "-c", "echo $SVBRDF_SUBPROCESS_TEST $SVBRDF_SUBPROCESS_KEPT $GLOG_logtostderr"};
  o.env = {"SVBRDF_SUBPROCESS_TEST=given"};
  o.env.insert(o.env.end(), kGlogToStderrEnv.begin(), kGlogToStderrEnv.end());
  auto r = RunSubprocess(o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->TailText(), "given kept 1");
}

TEST(SubprocessTest, MissingProgramIsNotFound) {
  SubprocessOptions o;
  o.argv = {"no-such-program-svbrdf"};
  auto r = RunSubprocess(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("no-such-program-svbrdf"), std::string::npos);
}

TEST(SubprocessTest, TimeoutEndsTheWholeProcessGroup) {
  SubprocessOptions o;
  // The child starts a grandchild that would outlive it; both must go.
  o.argv = {"sh", "-c", "sleep 30 & echo $!; wait"};
  o.timeout_s = 0.3;
  std::string grandchild;
  o.on_line = [&](const std::string& l) { grandchild = l; };
  auto r = RunSubprocess(o);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->timed_out);
  EXPECT_LT(r->seconds, 5);
  ASSERT_FALSE(grandchild.empty());
  EXPECT_FALSE(Running(std::stoi(grandchild))) << "grandchild " << grandchild << " still alive";
}

TEST(SubprocessTest, CancelStopsTheProgram) {
  CancelToken cancel;
  SubprocessOptions o;
  o.argv = {"sleep", "30"};
  o.cancel = &cancel;
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    cancel.Cancel();
  });
  auto r = RunSubprocess(o);
  canceller.join();
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->cancelled);
  EXPECT_EQ(r->term_signal, SIGTERM);
  EXPECT_LT(r->seconds, 5);
}

}  // namespace
}  // namespace svbrdf::common
