#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/semantics/window_openings.h"

namespace fl::semantics {
namespace {

// A synthetic idealised parse: three windows' glass (the window class's components) in one
// storey; a balcony railing 12 rows high in front of the lower part of the first two, behind a
// 1-px region boundary (void) line; the third has plain wall below. The openings of the first
// two run down to the railing's bottom, the third stays as it is.
TEST(WindowOpenings, GrowThroughTheBalconyInFrontAndStopAtTheWall) {
  cv::Mat front = cv::Mat::zeros(80, 120, CV_8U), pass = cv::Mat::zeros(80, 120, CV_8U);
  const std::vector<cv::Rect2d> glass = {{10, 10, 16, 20}, {40, 10, 16, 20}, {80, 10, 16, 20}};
  pass.row(30).colRange(0, 70).setTo(255);                // boundary line under the glass
  front(cv::Rect(5, 31, 60, 12)).setTo(255);              // the railing, rows 31..42
  pass.row(43).colRange(0, 70).setTo(255);                // boundary line under the railing
  const auto open = windowOpenings(front, pass, glass);
  ASSERT_EQ(open.size(), 3u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_DOUBLE_EQ(open[i].x, glass[i].x);
    EXPECT_DOUBLE_EQ(open[i].y, 10);
    EXPECT_DOUBLE_EQ(open[i].width, 16);
    EXPECT_DOUBLE_EQ(open[i].height, 33) << "window " << i << ": glass 10..29, void 30, railing 31..42";
  }
  EXPECT_EQ(open[2], glass[2]);
}

// A balcony under only a corner of the window is not in front of it; a balcony slab far taller
// than the window is cut at max_growth times the window's height.
TEST(WindowOpenings, PartialAndTallFronts) {
  cv::Mat front = cv::Mat::zeros(100, 60, CV_8U), pass = cv::Mat::zeros(100, 60, CV_8U);
  front(cv::Rect(0, 20, 5, 10)).setTo(255);  // 5 of the first window's 20 columns
  front(cv::Rect(30, 20, 20, 80)).setTo(255);  // under the whole second window, 80 rows
  const std::vector<cv::Rect2d> glass = {{0, 10, 20, 10}, {30, 10, 20, 10}};
  const auto open = windowOpenings(front, pass, glass);
  EXPECT_EQ(open[0], glass[0]);
  EXPECT_DOUBLE_EQ(open[1].height, 10 + 15) << "grown by 1.5 x its height";
  WindowOpeningOptions none;
  none.max_growth = 0;
  EXPECT_EQ(windowOpenings(front, pass, glass, none)[1], glass[1]);
}

TEST(WindowOpenings, BadInput) {
  const cv::Mat a = cv::Mat::zeros(10, 10, CV_8U), b = cv::Mat::zeros(10, 11, CV_8U);
  EXPECT_THROW(windowOpenings(a, b, {{1, 1, 2, 2}}), InputError);
  EXPECT_THROW(windowOpenings(cv::Mat::zeros(10, 10, CV_32F), a, {}), InputError);
  WindowOpeningOptions o;
  o.min_front_share = 0;
  EXPECT_THROW(o.Check(), OptionError);
  // boxes outside the masks come back unchanged
  const std::vector<cv::Rect2d> out = {{-50, -50, 5, 5}, {3, 9.5, 2, 4}, {20, 2, 3, 3}};
  EXPECT_EQ(windowOpenings(a, a, out), out);
}

}  // namespace
}  // namespace fl::semantics
