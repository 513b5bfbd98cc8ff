#pragma once
// The check every per-pixel probability output gets in the engine tests (wall, road, ...): one
// float per input pixel, all in [0, 1].
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

namespace fl::test {

// Fatal failures on a wrong size or type (wrap the call in ASSERT_NO_FATAL_FAILURE to stop the
// test there too), non-fatal ones on values outside [0, 1].
inline void checkProbabilityMap(const cv::Mat& p, cv::Size size) {
  ASSERT_EQ(p.size(), size);
  ASSERT_EQ(p.type(), CV_32F);
  double lo = 0, hi = 0;
  cv::minMaxLoc(p, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
}

}  // namespace fl::test
