#include "engine/lattice/bricks.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"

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

// Mean of `g` along `dim` (0: down the columns, 1: across the rows) over the pixels where
// `w` (CV_32F, 1 = wall) is set; an entry with fewer than `minCount` wall pixels is invalid and
// takes the mean of the valid entries (zero once the periodogram removes the mean, so it adds
// no period). `valid` (if given) gets which entries were measured.
std::vector<double> maskedProfile(const cv::Mat& g, const cv::Mat& w, int dim, double minCount,
                                  std::vector<char>* valid = nullptr) {
  cv::Mat sum, count;
  cv::reduce(w.empty() ? g : g.mul(w), sum, dim, cv::REDUCE_SUM, CV_64F);
  if (w.empty())
    count = cv::Mat(sum.size(), CV_64F, cv::Scalar(dim == 0 ? g.rows : g.cols));
  else
    cv::reduce(w, count, dim, cv::REDUCE_SUM, CV_64F);
  const int n = static_cast<int>(sum.total());
  std::vector<double> f(static_cast<std::size_t>(n), 0.0);
  std::vector<char> ok(static_cast<std::size_t>(n), 0);
  double mean = 0;
  int good = 0;
  for (int i = 0; i < n; ++i) {
    const double c = count.at<double>(i), v = sum.at<double>(i);
    if (c >= minCount) {
      f[static_cast<std::size_t>(i)] = v / c;
      ok[static_cast<std::size_t>(i)] = 1;
      mean += f[static_cast<std::size_t>(i)];
      ++good;
    }
  }
  if (good > 0) mean /= good;
  for (int i = 0; i < n; ++i)
    if (!ok[static_cast<std::size_t>(i)]) f[static_cast<std::size_t>(i)] = mean;
  if (valid) *valid = std::move(ok);
  return f;
}

}  // namespace

BrickResult estimateBricks(const cv::Mat& image, const BrickOptions& o, const JobContext& ctx) {
  return estimateBricks(image, cv::Mat(), o, ctx);
}

BrickResult estimateBricks(const cv::Mat& image, const cv::Mat& wallMask, const BrickOptions& o,
                           const JobContext& ctx) {
  o.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  if (image.cols < 32 || image.rows < 32)
    throw InputError("image", "the image is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                  " pixels; brick analysis needs at least 32x32");
  cv::Mat wall;  // CV_32F, 1 on the (eroded) wall; empty: the whole image
  int wallPixels = static_cast<int>(image.total());
  if (!wallMask.empty()) {
    if (wallMask.size() != image.size() || wallMask.type() != CV_8UC1)
      throw InputError("wall mask", "must be an 8-bit single-channel mask of the image's size (" +
                                        std::to_string(image.cols) + "x" + std::to_string(image.rows) + "), got " +
                                        std::to_string(wallMask.cols) + "x" + std::to_string(wallMask.rows) + " with " +
                                        std::to_string(wallMask.channels()) + " channel(s)");
    cv::Mat m = wallMask != 0, eroded;
    // 2 px: the 3x3 gradient of a pixel next to a window frame or the roof line sees that edge.
    cv::erode(m, eroded, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}), {-1, -1}, 1, cv::BORDER_CONSTANT,
              cv::Scalar(0));
    wallPixels = cv::countNonZero(eroded);
    cv::Mat rowsWithWall, colsWithWall;
    cv::reduce(eroded, rowsWithWall, 1, cv::REDUCE_MAX);
    cv::reduce(eroded, colsWithWall, 0, cv::REDUCE_MAX);
    const int nr = cv::countNonZero(rowsWithWall), nc = cv::countNonZero(colsWithWall);
    if (nr < 32 || nc < 32)
      throw InputError("wall mask", "too little wall for brick analysis: " + std::to_string(wallPixels) +
                                        " wall pixels over " + std::to_string(nc) + " columns and " + std::to_string(nr) +
                                        " rows (needs at least 32 of each, away from the mask's border)");
    eroded.convertTo(wall, CV_32F, 1.0 / 255.0);
  }
  cv::Mat gray = toGray(image);
  gray.convertTo(gray, CV_32F);
  ctx.setProgress(0.0, "edge strength");
  cv::Mat gx, gy;
  cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 0.25);
  cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 0.25);
  gx = cv::abs(gx);
  gy = cv::abs(gy);
  // C(x): |dI/dx| averaged down the columns; R(y): |dI/dy| averaged across the rows (on the
  // wall only, with a mask: a column or row needs 8 wall pixels to be measured).
  const std::vector<double> C = maskedProfile(gx, wall, 0, 8), R = maskedProfile(gy, wall, 1, 8);

  BrickResult res;
  res.image_size = image.size();
  res.wall_pixels = wallPixels;
  res.masked = !wall.empty();
  res.h = dominantPeriod(R, o.min_period, o.max_period_fraction * R.size(), o.zero_pad, &res.power_ratio_h);
  res.w = dominantPeriod(C, o.min_period, o.max_period_fraction * C.size(), o.zero_pad, &res.power_ratio_w);
  if (res.h <= 0 || res.w <= 0 || res.power_ratio_h < o.min_peak_ratio || res.power_ratio_w < o.min_peak_ratio)
    throw InputError("image", std::string("no brick pattern") + (res.masked ? " on the wall" : "") +
                                  ": the edge-strength spectra have no dominant period "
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
    // A column of the band is measured when at least half of it is wall; the row needs two
    // bricks (2W) of measured columns (always true without a mask: W <= cols / 2).
    std::vector<char> valid;
    const std::vector<double> Cr = maskedProfile(gx.rowRange(a, b), wall.empty() ? wall : wall.rowRange(a, b), 0,
                                                 std::max(1.0, 0.5 * (b - a)), &valid);
    const auto measured = std::count(valid.begin(), valid.end(), 1);
    if (static_cast<double>(measured) < 2 * W) continue;
    BrickRow row;
    row.y0 = top;
    row.y1 = top + res.h;
    // Runs of measured columns; a run under 3 px (a sliver between two window frames) is dropped.
    for (std::size_t x = 0; x < valid.size();) {
      if (!valid[x]) {
        ++x;
        continue;
      }
      const std::size_t start = x;
      while (x < valid.size() && valid[x]) ++x;
      if (x - start >= 3) row.spans.push_back({static_cast<double>(start), static_cast<double>(x)});
    }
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
  j["wall_pixels"] = r.wall_pixels;
  j["masked"] = r.masked;
  j["rows"] = nlohmann::json::array();
  for (const auto& row : r.rows)
    j["rows"].push_back({{"y0", row.y0}, {"y1", row.y1}, {"offset", row.offset}, {"shift", row.shift},
                         {"spans", row.spans}});
  return j;
}

cv::Mat drawBrickOverlay(const cv::Mat& image, const BrickResult& r) {
  cv::Mat out = toBgr8Copy(image);
  const int sh = 4;  // fixed-point drawing: sub-pixel positions
  const double f = 1 << sh;
  const auto line = [&](double xa, double ya, double xb, double yb, const cv::Scalar& c) {
    cv::line(out, cv::Point(cvRound(xa * f), cvRound(ya * f)), cv::Point(cvRound(xb * f), cvRound(yb * f)), c, 1,
             cv::LINE_AA, sh);
  };
  for (const auto& row : r.rows)
    for (const auto& [x0, x1] : row.spans) {
      line(x0, row.y0, x1, row.y0, cv::Scalar(0, 255, 0));
      line(x0, row.y1, x1, row.y1, cv::Scalar(0, 255, 0));
      for (double x : brickJoints(row, r.w, x0, x1)) line(x, row.y0, x, row.y1, cv::Scalar(0, 255, 255));
    }
  return out;
}

std::vector<double> brickJoints(const BrickRow& row, double w, double x0, double x1) {
  std::vector<double> xs;
  const double P = 2 * w;
  if (!(P >= 1) || !std::isfinite(x0) || !std::isfinite(x1) || !std::isfinite(row.offset)) return xs;
  for (double x = row.offset + std::ceil((x0 - row.offset) / P) * P; x < x1; x += P) xs.push_back(x);
  return xs;
}

}  // namespace fl::lattice
