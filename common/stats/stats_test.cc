#include "common/stats/stats.h"

#include <gtest/gtest.h>

namespace svbrdf::common {
namespace {

TEST(StatsTest, MedianOfOddAndEvenCounts) {
  EXPECT_EQ(Median({3, 1, 2}), 2);
  EXPECT_EQ(Median({4, 1, 3, 2}), 3);  // the upper of the two middle values
  EXPECT_EQ(Median({}), 0);
}

TEST(StatsTest, QuantileByNearestRank) {
  std::vector<double> values = {5, 1, 4, 2, 3, 10, 9, 8, 7, 6};
  EXPECT_EQ(Quantile(&values, 0.0), 1);
  EXPECT_EQ(Quantile(&values, 0.5), 5);    // rank ceil(5) - 1 = 4
  EXPECT_EQ(Quantile(&values, 0.95), 10);  // rank ceil(9.5) - 1 = 9
  EXPECT_EQ(Quantile(&values, 0.01), 1);
  EXPECT_EQ(Quantile(&values, 1.0), 10);
  std::vector<double> empty;
  EXPECT_EQ(Quantile(&empty, 0.5), 0);
}

TEST(StatsTest, Mean) {
  EXPECT_DOUBLE_EQ(Mean({1, 2, 6}), 3);
  EXPECT_EQ(Mean({}), 0);
}

}  // namespace
}  // namespace svbrdf::common
