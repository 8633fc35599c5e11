#include "common/stats/stats.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace svbrdf::common {

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

double Quantile(std::vector<double>* values, double q) {
  if (values->empty()) return 0;
  const size_t n = values->size();
  const size_t rank = std::clamp<size_t>(static_cast<size_t>(std::ceil(q * n)), 1, n) - 1;
  std::nth_element(values->begin(), values->begin() + rank, values->end());
  return (*values)[rank];
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return 0;
  return std::accumulate(values.begin(), values.end(), 0.0) / values.size();
}

}  // namespace svbrdf::common
