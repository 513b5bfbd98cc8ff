#include "engine/mosaic/pollution.h"

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

MadThreshold parseMadThreshold(const std::string& name) {
  if (name == "mean") return MadThreshold::Mean;
  if (name == "x84") return MadThreshold::X84;
  throw OptionError("threshold", "unknown MAD threshold '" + name + "' (expected mean or x84)");
}

std::string toString(MadThreshold t) { return t == MadThreshold::Mean ? "mean" : "x84"; }

void PollutionOptions::Check() const {
  require(x84_k > 0.0, "x84_k", "must be > 0");
  require(threshold_scale > 0.0, "threshold_scale", "must be > 0");
  require(majority_size >= 1 && majority_size % 2 == 1 && majority_size <= 31, "majority_size",
          "must be odd, in [1, 31]");
}

namespace {
std::vector<float> imagedValues(const cv::Mat& mad, const cv::Mat& coverage) {
  CV_Assert(mad.type() == CV_32F && mad.size() == coverage.size());
  cv::Mat cov8;
  cv::compare(coverage, 0, cov8, cv::CMP_GT);
  std::vector<float> v;
  v.reserve(static_cast<std::size_t>(cv::countNonZero(cov8)));
  for (int y = 0; y < mad.rows; ++y) {
    const float* m = mad.ptr<float>(y);
    const unsigned char* c = cov8.ptr<unsigned char>(y);
    for (int x = 0; x < mad.cols; ++x)
      if (c[x]) v.push_back(m[x]);
  }
  return v;
}

float medianOf(std::vector<float>& v) {
  if (v.empty()) return 0.0f;
  const std::size_t k = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}
}  // namespace

double madThreshold(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options) {
  options.Check();
  std::vector<float> v = imagedValues(mad, coverage);
  if (v.empty()) return 0.0;
  double t = 0.0;
  if (options.threshold == MadThreshold::Mean) {
    double sum = 0.0;
    for (float x : v) sum += x;
    t = sum / static_cast<double>(v.size());
  } else {
    const float med = medianOf(v);
    for (float& x : v) x = std::abs(x - med);
    t = med + options.x84_k * medianOf(v);
  }
  return t * options.threshold_scale;
}

cv::Mat majorityFilter(const cv::Mat& binary, int size) {
  CV_Assert(binary.type() == CV_8U && size >= 1 && size % 2 == 1);
  cv::Mat ones;
  cv::compare(binary, 0, ones, cv::CMP_GT);
  ones.convertTo(ones, CV_16U, 1.0 / 255.0);
  cv::Mat count;
  cv::boxFilter(ones, count, CV_32S, {size, size}, {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::Mat out;
  const int majority = (size * size) / 2;  // strictly more than half of the window (integer)
  cv::compare(count, majority, out, cv::CMP_GT);
  return out;
}

Pollution pollutionMask(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options) {
  return pollutionMask(mad, coverage, options, cv::Mat());
}

PollutionFloor pollutionFloor(const cv::Mat& median, const cv::Mat& mad, const cv::Mat& coverage,
                              double noise_k, double shift_px) {
  require(noise_k >= 0.0, "noise_k", "must be >= 0");
  require(shift_px >= 0.0, "shift_px", "must be >= 0 px");
  CV_Assert(median.size() == mad.size() && mad.type() == CV_32F && median.depth() == CV_8U);
  cv::Mat g(median.size(), CV_32F, cv::Scalar(0));
  std::vector<cv::Mat> ch;
  cv::split(median, ch);
  for (const cv::Mat& c : ch) {
    cv::Mat gx, gy, m;
    cv::Sobel(c, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);  // a unit ramp gives 1 grey level per px
    cv::Sobel(c, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
    cv::magnitude(gx, gy, m);
    g += m;
  }
  cv::dilate(g, g, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  PollutionFloor f;
  cv::Mat imaged;
  cv::compare(coverage, 0, imaged, cv::CMP_GT);
  std::vector<float> gs;
  for (int y = 0; y < g.rows; ++y)
    for (int x = 0; x < g.cols; ++x)
      if (imaged.at<uchar>(y, x)) gs.push_back(g.at<float>(y, x));
  if (!gs.empty()) {
    const std::size_t q = gs.size() / 4;
    std::nth_element(gs.begin(), gs.begin() + static_cast<std::ptrdiff_t>(q), gs.end());
    const float flat = gs[q];
    std::vector<float> ms;
    for (int y = 0; y < g.rows; ++y)
      for (int x = 0; x < g.cols; ++x)
        if (imaged.at<uchar>(y, x) && g.at<float>(y, x) <= flat) ms.push_back(mad.at<float>(y, x));
    f.noise = medianOf(ms);
  }
  f.floor = g * shift_px + noise_k * f.noise;
  return f;
}

Pollution pollutionMask(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options,
                        const cv::Mat& floor) {
  Pollution p;
  p.threshold = madThreshold(mad, coverage, options);
  cv::Mat imaged;
  cv::compare(coverage, 0, imaged, cv::CMP_GT);
  cv::Mat raw;
  if (floor.empty()) {
    cv::compare(mad, p.threshold, raw, cv::CMP_GT);
  } else {
    CV_Assert(floor.size() == mad.size() && floor.type() == CV_32F);
    cv::Mat t = cv::max(floor, p.threshold);
    cv::compare(mad, t, raw, cv::CMP_GT);
  }
  raw &= imaged;
  p.mask = majorityFilter(raw, options.majority_size) & imaged;
  const int n = cv::countNonZero(imaged);
  p.polluted_fraction = n ? double(cv::countNonZero(p.mask)) / n : 0.0;
  return p;
}

cv::Mat madVisualization(const cv::Mat& mad, double threshold) {
  double maxv = 0.0;
  cv::minMaxLoc(mad, nullptr, &maxv);
  double top = 2.0 * threshold;
  if (maxv > 0.0 && maxv < top) top = maxv;
  if (!(top > 0.0)) top = 1.0;
  cv::Mat vis;
  mad.convertTo(vis, CV_8U, 255.0 / top);
  return vis;
}

}  // namespace fl::mosaic
