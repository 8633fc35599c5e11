#include "common/progress/progress.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace svbrdf::common {
namespace {

TEST(ProgressTest, DeliversEveryEventFromManyThreads) {
  int count = 0;
  double last = -1;
  Progress progress([&](const ProgressEvent& e) {
    ++count;  // the sink is serialised by Progress
    last = e.fraction;
  });
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) progress.Report("mvs", 0.5, "x");
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(count, 4000);
  EXPECT_EQ(last, 0.5);
  Progress silent;
  silent.Report("sfm", 1, "dropped");  // no sink: no crash
}

TEST(CancelTokenTest, CheckTurnsCancelledAfterCancel) {
  CancelToken token;
  EXPECT_TRUE(token.Check("sfm").ok());
  token.Cancel();
  const absl::Status s = token.Check("sfm");
  EXPECT_EQ(s.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(s.message(), "sfm cancelled");
}

}  // namespace
}  // namespace svbrdf::common
