#include "engine/core/image_metrics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace fl {

double maskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  if (a.size() != b.size() || a.type() != b.type() || a.depth() != CV_8U)
    throw std::invalid_argument("maskedPsnr: the images must be 8-bit and of the same size and type");
  if (!mask.empty() && (mask.size() != a.size() || mask.type() != CV_8UC1))
    throw std::invalid_argument("maskedPsnr: the mask must be 8-bit single-channel and of the images' size");
  cv::Mat d;
  cv::absdiff(a, b, d);
  d.convertTo(d, CV_64F);
  d = d.mul(d);
  const int n = mask.empty() ? static_cast<int>(a.total()) : cv::countNonZero(mask);
  double mse = 0;
  if (n > 0) {
    const cv::Scalar s = mask.empty() ? cv::sum(d) : cv::sum(d.setTo(0, mask == 0));
    for (int c = 0; c < a.channels(); ++c) mse += s[c];
    mse /= static_cast<double>(n) * a.channels();
  }
  return 10.0 * std::log10(255.0 * 255.0 / std::max(mse, 1e-12));
}

}  // namespace fl
