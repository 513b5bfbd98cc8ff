#pragma once
// Small order statistics shared by the engine's modules (several kept their own copy before).
#include <algorithm>
#include <cstddef>
#include <vector>

namespace fl {

// The median of v, the upper of the two middle values for an even count (nth_element, no
// averaging: it is one of the values); 0 for an empty v.
inline double upperMedian(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace fl
