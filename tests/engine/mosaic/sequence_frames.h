// The frames and names of a synthetic sequence as the mosaic job takes them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/synth/sequence.h"

namespace fl::test {

// A synthetic sequence of `frames` frames of `size` with `occluders` occluders (the generator's
// other options at their defaults): the mosaic tests' small sequences.
inline synth::SyntheticSequence smallSequence(std::uint64_t seed, int frames, cv::Size size = {300, 200},
                                              int occluders = synth::SequenceOptions().occluders) {
  synth::SequenceOptions so;
  so.frames = frames;
  so.width = size.width;
  so.height = size.height;
  so.occluders = occluders;
  so.seed = seed;
  return synth::generateSequence(so);
}

inline std::vector<cv::Mat> framesOf(const synth::SyntheticSequence& s) {
  std::vector<cv::Mat> f;
  for (const auto& fr : s.frames) f.push_back(fr.image);
  return f;
}

inline std::vector<std::string> namesOf(const synth::SyntheticSequence& s) {
  std::vector<std::string> n;
  for (const auto& fr : s.frames) n.push_back(fr.name);
  return n;
}

}  // namespace fl::test
