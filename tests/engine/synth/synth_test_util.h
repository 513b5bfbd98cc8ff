#pragma once
// Helpers of the synthetic-scene tests. Every generator is a pure function of its options and
// seed: the same seed gives a byte-identical scene, another seed another scene.
#include <tuple>
#include <utility>

#include <opencv2/core.hpp>

namespace fl::synth::test {

// Same size, type and bytes.
inline bool identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// `generate(o)` twice, then once for the next seed: the first two must be identical, the
// third must differ.
template <class Options, class Generate>
auto twiceThenNextSeed(Options o, Generate generate) {
  auto a = generate(o);
  auto b = generate(o);
  ++o.seed;
  auto c = generate(o);
  return std::tuple(std::move(a), std::move(b), std::move(c));
}

}  // namespace fl::synth::test
