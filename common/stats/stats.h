// Small order statistics shared by the stages and the evaluator (medians of depths, offsets,
// focal lengths; the evaluator's quantiles of distances and angles).
#pragma once

#include <vector>

namespace svbrdf::common {

// The element of rank n / 2 (of an even count, the upper of the two middle ones); 0 when empty.
double Median(std::vector<double> values);

// The q-quantile (q in [0, 1]) by the nearest-rank rule: the element of rank ceil(q n) - 1
// (clamped to the range); 0 when empty. `values` is reordered.
double Quantile(std::vector<double>* values, double q);

// 0 when empty.
double Mean(const std::vector<double>& values);

}  // namespace svbrdf::common
