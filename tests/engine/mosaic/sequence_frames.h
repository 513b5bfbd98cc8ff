// The frames and names of a synthetic sequence as the mosaic job takes them.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/synth/sequence.h"

namespace fl::test {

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
