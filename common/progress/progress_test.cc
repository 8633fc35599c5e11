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
      for (int i = 0; i < 1000; ++i) progress.Report(common::Stage::kMvs, 0.5, "x");
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(count, 4000);
  EXPECT_EQ(last, 0.5);
  Progress silent;
  silent.Report(common::Stage::kSfm, 1, "dropped");  // no sink: no crash
}

// A part maps its fractions into its share of the stage, renames sub-steps to the stage, prefixes
// its messages and never goes back when it restarts its own count.
TEST(ProgressPartTest, MapsRenamesAndOnlyMovesForward) {
  std::vector<ProgressEvent> seen;
  Progress whole([&](const ProgressEvent& e) { seen.push_back(e); });
  Progress part = ProgressPart(whole, common::Stage::kSvbrdf, 0.5, 0.75, "round 1: ");
  part.Report(common::Stage::kSvbrdf, 0.0, "a");
  part.Report(common::Stage::kSvbrdf, 0.4, "b");
  part.Report(common::Stage::kSvbrdf, 0.2, "c");  // a restarted count: stays at 0.4's share
  part.Report(common::Stage::kMvs, 1.5, "d");     // clamped to the part's end
  ASSERT_EQ(seen.size(), 4u);
  EXPECT_DOUBLE_EQ(seen[0].fraction, 0.5);
  EXPECT_DOUBLE_EQ(seen[1].fraction, 0.6);
  EXPECT_DOUBLE_EQ(seen[2].fraction, 0.6);
  EXPECT_DOUBLE_EQ(seen[3].fraction, 0.75);
  for (const ProgressEvent& e : seen) EXPECT_EQ(e.stage, Stage::kSvbrdf);
  EXPECT_EQ(seen[0].message, "round 1: a");
  // Parts of parts compose: the middle of the second half of [0, 0.5].
  Progress outer = ProgressPart(whole, common::Stage::kSvbrdf, 0.0, 0.5);
  Progress inner = ProgressPart(outer, common::Stage::kSvbrdf, 0.5, 1.0);
  inner.Report(common::Stage::kSvbrdf, 0.5, "e");
  EXPECT_DOUBLE_EQ(seen.back().fraction, 0.375);
  Progress silent = ProgressPart(Progress(), common::Stage::kSvbrdf, 0, 1);
  silent.Report(common::Stage::kSvbrdf, 0.5, "dropped");  // no sink at the end: no crash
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
