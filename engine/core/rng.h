#pragma once
// Seeded random numbers. Every stochastic algorithm takes a seed; same seed, same output.
// The distributions are implemented here (not std::*_distribution, whose output differs
// between standard libraries) so results are identical on every platform.
#include <cstdint>
#include <random>
#include <vector>

namespace fl {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) : engine_(seed) {}

  std::uint64_t next() { return engine_(); }
  // Uniform in [0, 1).
  double uniform();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [lo, hi] (inclusive).
  int uniformInt(int lo, int hi);
  // Normal with the given mean and standard deviation (Box–Muller).
  double normal(double mean = 0.0, double sigma = 1.0);
  bool bernoulli(double p) { return uniform() < p; }
  // Index drawn with probability proportional to weights (non-negative, not all zero).
  std::size_t categorical(const std::vector<double>& weights);
  // A derived, independent seed for a sub-task (e.g. one per frame or per thread).
  std::uint64_t split();

 private:
  std::mt19937_64 engine_;
  bool haveSpare_ = false;
  double spare_ = 0.0;
};

}  // namespace fl
