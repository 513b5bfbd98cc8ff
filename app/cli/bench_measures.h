#pragma once
// What the benchmark tables (`bench mosaic`, `bench clean`, `bench all`) measure besides wall
// time: the process's CPU time, and the median of N repeats. Benchmarks print them; no test
// asserts on them (STYLE.md).
#include <algorithm>
#include <ctime>
#include <vector>

namespace fl::cli {

// Process CPU time, ms: robust to other processes competing for the cores (the wall time is not).
inline double cpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

// The median of the repeats (0 for none).
inline double medianOf(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace fl::cli
