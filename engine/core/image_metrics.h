#pragma once
// Image quality measures used by tests and benchmarks against synthetic ground truth.
#include <opencv2/core.hpp>

namespace fl {

// PSNR (dB, peak 255) of 8-bit image `a` against `b` (same size and channels) over the pixels
// where `mask` (8-bit, same size) is non-zero; an empty `mask` means every pixel. The mean
// squared error is averaged over pixels and channels and floored at 1e-12 (identical images give
// about 168 dB rather than infinity); a mask with no pixels gives that ceiling too.
// Throws std::invalid_argument on mismatched sizes or types.
double maskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask = {});

}  // namespace fl
