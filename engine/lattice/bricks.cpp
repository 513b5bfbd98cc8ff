#include "engine/lattice/bricks.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::lattice {

void BrickOptions::Check() const {
  require(min_period >= 2, "min_period", "must be >= 2 px");
  require(max_period_fraction > 0 && max_period_fraction <= 0.5, "max_period_fraction", "must be in (0, 0.5]");
  require(zero_pad >= 1 && zero_pad <= 64, "zero_pad", "must be in [1, 64]");
  require(min_peak_ratio >= 1, "min_peak_ratio", "must be >= 1");
}

double dominantPeriod(const std::vector<double>& f, double minPeriod, double maxPeriod, int zeroPad,
                      double* ratio) {
  const int n = static_cast<int>(f.size());
  if (ratio) *ratio = 0;
  if (n < 8 || maxPeriod < minPeriod) return 0;
  double mean = 0;
  for (double v : f) mean += v / n;
  // Mean removed and Hann-windowed (less leakage between neighbouring frequencies).
  const int m = cv::getOptimalDFTSize(n * zeroPad);
  cv::Mat in(1, m, CV_64F, cv::Scalar(0)), out;
  for (int i = 0; i < n; ++i)
    in.at<double>(0, i) = (f[static_cast<std::size_t>(i)] - mean) * (0.5 - 0.5 * std::cos(2 * CV_PI * (i + 0.5) / n));
  cv::dft(in, out, cv::DFT_COMPLEX_OUTPUT);
  std::vector<double> p(static_cast<std::size_t>(m / 2 + 1));
  for (int k = 0; k <= m / 2; ++k) {
    const cv::Vec2d c = out.at<cv::Vec2d>(0, k);
    p[static_cast<std::size_t>(k)] = c[0] * c[0] + c[1] * c[1];
  }
  const int kLo = std::max(1, static_cast<int>(std::floor(m / maxPeriod)));
  const int kHi = std::min(m / 2 - 1, static_cast<int>(std::ceil(m / minPeriod)));
  if (kHi <= kLo) return 0;
  int best = kLo;
  for (int k = kLo; k <= kHi; ++k)
    if (p[static_cast<std::size_t>(k)] > p[static_cast<std::size_t>(best)]) best = k;
  // Parabolic interpolation of the peak (in the log power, for a Gaussian-like lobe).
  double kk = best;
  if (best > 0 && best + 1 < static_cast<int>(p.size())) {
    const double a = std::log(p[static_cast<std::size_t>(best - 1)] + 1e-300),
                 b = std::log(p[static_cast<std::size_t>(best)] + 1e-300),
                 c = std::log(p[static_cast<std::size_t>(best) + 1] + 1e-300);
    const double den = a - 2 * b + c;
    if (den < 0) kk = best + 0.5 * (a - c) / den;
  }
  if (ratio && p[static_cast<std::size_t>(best)] <= 1e-18 * n * n) return 0;  // a flat function
  if (ratio) {
    std::vector<double> band(p.begin() + kLo, p.begin() + kHi + 1);
    std::nth_element(band.begin(), band.begin() + static_cast<long>(band.size() / 2), band.end());
    const double med = band[band.size() / 2];
    *ratio = med > 0 ? p[static_cast<std::size_t>(best)] / med : 1e9;
  }
  return m / kk;
}

namespace {

// Phase in [0, period) of f's component at 1 / period: where the periodic pattern peaks. For
// a mortar joint (two edges, one each side) this is the joint's centre, not one of its edges.
double bestPhase(const std::vector<double>& f, double period) {
  double re = 0, im = 0, mean = 0;
  for (double v : f) mean += v / static_cast<double>(f.size());
  for (std::size_t x = 0; x < f.size(); ++x) {
    const double a = 2 * CV_PI * static_cast<double>(x) / period;
    re += (f[x] - mean) * std::cos(a);
    im += (f[x] - mean) * std::sin(a);
  }
  double ph = std::atan2(im, re) / (2 * CV_PI) * period;
  if (ph < 0) ph += period;
  if (ph >= period) ph -= period;
  return ph;
}

}  // namespace

BrickResult estimateBricks(const cv::Mat& image, const BrickOptions& o, const JobContext& ctx) {
  o.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  if (image.cols < 32 || image.rows < 32)
    throw InputError("image", "the image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                  " pixels; brick analysis needs at least 32x32");
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else
    gray = image;
  gray.convertTo(gray, CV_32F);
  ctx.setProgress(0.0, "edge strength");
  cv::Mat gx, gy;
  cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 0.25);
  cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 0.25);
  gx = cv::abs(gx);
  gy = cv::abs(gy);
  // C(x): |dI/dx| averaged down the columns; R(y): |dI/dy| averaged across the rows.
  cv::Mat cx, ry;
  cv::reduce(gx, cx, 0, cv::REDUCE_AVG, CV_64F);
  cv::reduce(gy, ry, 1, cv::REDUCE_AVG, CV_64F);
  std::vector<double> C(cx.begin<double>(), cx.end<double>()), R(ry.begin<double>(), ry.end<double>());

  BrickResult res;
  res.image_size = image.size();
  res.h = dominantPeriod(R, o.min_period, o.max_period_fraction * R.size(), o.zero_pad, &res.power_ratio_h);
  res.w = dominantPeriod(C, o.min_period, o.max_period_fraction * C.size(), o.zero_pad, &res.power_ratio_w);
  if (res.h <= 0 || res.w <= 0 || res.power_ratio_h < o.min_peak_ratio || res.power_ratio_w < o.min_peak_ratio)
    throw InputError("image", "no brick pattern: the edge-strength spectra have no dominant period "
                              "(peak/median power " + std::to_string(res.power_ratio_h).substr(0, 5) + " rows, " +
                              std::to_string(res.power_ratio_w).substr(0, 5) + " columns; needs " +
                              std::to_string(o.min_peak_ratio).substr(0, 4) + ")");
  ctx.throwIfCancelled();
  ctx.setProgress(0.5, "origin");
  // Origin: the shifts (within one period) that best align the predicted grid with R and C.
  res.origin_y = bestPhase(R, res.h);
  res.origin_x = bestPhase(C, res.w);
  // Per-row shifts: each full brick row's own column function against joints every 2w.
  const double W = 2 * res.w;
  double y0 = res.origin_y;
  while (y0 - res.h >= 0) y0 -= res.h;
  // Global running bond: joints of row k at originX + (k parity) * w, with originX the phase of
  // the first full row (a C(x) peak is a joint of one of the two alternating row types).
  bool first = true;
  double globalX = 0;
  int k = 0;
  for (double top = y0; top + res.h <= image.rows; top += res.h, ++k) {
    // The row's interior, away from the mortar lines.
    const int a = static_cast<int>(std::ceil(top + 0.25 * res.h)), b = static_cast<int>(std::floor(top + 0.75 * res.h));
    if (b <= a) continue;
    cv::Mat band;
    cv::reduce(gx.rowRange(a, b), band, 0, cv::REDUCE_AVG, CV_64F);
    const std::vector<double> Cr(band.begin<double>(), band.end<double>());
    BrickRow row;
    row.y0 = top;
    row.y1 = top + res.h;
    row.offset = bestPhase(Cr, W);
    if (first) {
      // Which of the two joint phases of C does this row use? The one nearest its own offset.
      const double p0 = res.origin_x, p1 = res.origin_x + res.w;
      auto wrapDist = [&](double x, double y) {
        const double d = std::fmod(std::abs(x - y), W);
        return std::min(d, W - d);
      };
      globalX = wrapDist(row.offset, p0) <= wrapDist(row.offset, p1) ? p0 : p1;
      first = false;
    }
    const double predicted = std::fmod(globalX + (k % 2) * res.w, W);
    double s = std::fmod(row.offset - predicted, W);
    if (s < -res.w) s += W;
    if (s >= res.w) s -= W;
    row.shift = s;
    res.rows.push_back(row);
  }
  ctx.setProgress(1.0, "bricks");
  return res;
}

nlohmann::json toJson(const BrickResult& r) {
  nlohmann::json j;
  j["image"] = {{"width", r.image_size.width}, {"height", r.image_size.height}};
  j["h"] = r.h;
  j["w"] = r.w;
  j["brick_width"] = 2 * r.w;
  j["origin"] = {r.origin_x, r.origin_y};
  j["power_ratio"] = {{"h", r.power_ratio_h}, {"w", r.power_ratio_w}};
  j["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows)
    j["rows"].push_back({{"y0", row.y0}, {"y1", row.y1}, {"offset", row.offset}, {"shift", row.shift}});
  return j;
}

cv::Mat drawBrickOverlay(const cv::Mat& image, const BrickResult& r) {
  cv::Mat out;
  if (image.channels() == 1)
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else if (image.channels() == 4)
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  else
    out = image.clone();
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
  const int sh = 4;  // fixed-point drawing: sub-pixel positions
  const double f = 1 << sh;
  for (const auto& row : r.rows) {
    cv::line(out, cv::Point(0, cvRound(row.y0 * f)), cv::Point(cvRound(out.cols * f), cvRound(row.y0 * f)),
             cv::Scalar(0, 255, 0), 1, cv::LINE_AA, sh);
    for (double x = row.offset; x < out.cols; x += 2 * r.w)
      cv::line(out, cv::Point(cvRound(x * f), cvRound(row.y0 * f)), cv::Point(cvRound(x * f), cvRound(row.y1 * f)),
               cv::Scalar(0, 255, 255), 1, cv::LINE_AA, sh);
  }
  if (!r.rows.empty()) {
    const double yb = r.rows.back().y1;
    cv::line(out, cv::Point(0, cvRound(yb * f)), cv::Point(cvRound(out.cols * f), cvRound(yb * f)),
             cv::Scalar(0, 255, 0), 1, cv::LINE_AA, sh);
  }
  return out;
}

}  // namespace fl::lattice
