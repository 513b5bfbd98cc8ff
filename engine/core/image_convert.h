#pragma once
// Channel conversions that several engine stages did by hand: a grey image to measure on, a BGR
// one to draw an overlay on. Header-only so that core itself needs no opencv_imgproc; every
// caller already links it.
#include <array>
#include <cstddef>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl {

namespace detail {

// cvtColor with the code for the image's channel count (index 1 to 4); -1 there, or another
// count, returns the image as is, sharing its pixels.
inline cv::Mat convertByChannels(const cv::Mat& image, const std::array<int, 5>& code_by_channels) {
  const int ch = image.channels();
  const int code = ch >= 1 && ch <= 4 ? code_by_channels[static_cast<std::size_t>(ch)] : -1;
  if (code < 0) return image;
  cv::Mat out;
  cv::cvtColor(image, out, code);
  return out;
}

}  // namespace detail

// Grey of a BGR or BGRA image; any other (single-channel) image is returned as is, sharing its
// pixels, in its own depth.
inline cv::Mat toGray(const cv::Mat& image) {
  return detail::convertByChannels(image, {-1, -1, -1, cv::COLOR_BGR2GRAY, cv::COLOR_BGRA2GRAY});
}

// toGray in 8 bits (values converted, not rescaled). Throws InputError("image") on an empty image.
inline cv::Mat toGray8(const cv::Mat& image) {
  if (image.empty()) throw InputError("image", "the image is empty");
  cv::Mat gray = toGray(image);
  // convertTo allocates anew when the depth changes: the caller's pixels are never written.
  if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U);
  return gray;
}

// BGR of a grey or BGRA image; any other (three-channel) image is returned as is, sharing its
// pixels, in its own depth.
inline cv::Mat toBgr(const cv::Mat& image) {
  return detail::convertByChannels(image, {-1, cv::COLOR_GRAY2BGR, -1, -1, cv::COLOR_BGRA2BGR});
}

// An 8-bit BGR copy of the image to draw on: never shares the caller's pixels.
inline cv::Mat toBgr8Copy(const cv::Mat& image) {
  cv::Mat out = image.channels() == 1 || image.channels() == 4 ? toBgr(image) : image.clone();
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
  return out;
}

}  // namespace fl
