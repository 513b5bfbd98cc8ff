#include "engine/aerial/road_filters.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::aerial {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

void GaborBankOptions::Check() const {
  require(lambda_edge_m > 0, "lambda_edge", "λ1 must be > 0");
  require(lambda_road_m > 0, "lambda_road", "λ2 must be > 0");
  require(orientations >= 2 && orientations <= 64, "orientations", "orientations must be in [2, 64]");
  require(central_fraction > 0 && central_fraction <= 1, "central_fraction",
          "central fraction must be in (0, 1]");
  require(min_lambda_px >= 1, "min_lambda_px", "minimum wavelength must be >= 1 px");
  require(tile >= 8 && tile <= 1024, "tile", "tile must be in [8, 1024] px");
  require(max_tiles >= 4, "max_tiles", "max_tiles must be >= 4");
  require(road_median_px >= 0 && road_median_px <= 31, "road_median_px", "must be in [0, 31]");
  require(edge_median_px >= 0 && edge_median_px <= 31, "edge_median_px", "must be in [0, 31]");
}

cv::Mat gaborRoadKernel(double lambda, double angle, double centralFraction) {
  // Real part of eq. 3.2 with the road across-axis x' and along-axis y':
  //   RG = exp(−π(x'²/a² + y'²/b²)) · cos(2π x'/λ),
  // a = centralFraction·λ attenuates it across the width to the central bar (§3.2.2), b = 1.5λ
  // makes the pattern elliptical (orientation-selective). The window spans ±λ across — the
  // road's flanks — so NCC compares the central bar against its surroundings.
  const double a = centralFraction * lambda, b = 1.5 * lambda;
  const int half = static_cast<int>(std::ceil(1.5 * lambda));
  cv::Mat k(2 * half + 1, 2 * half + 1, CV_32F);
  const double c = std::cos(angle), s = std::sin(angle);
  for (int y = -half; y <= half; ++y)
    for (int x = -half; x <= half; ++x) {
      const double along = x * c + y * s, across = -x * s + y * c;
      const double v = std::exp(-kPi * (across * across / (a * a) + along * along / (b * b))) *
                       std::cos(2.0 * kPi * across / lambda);
      k.at<float>(y + half, x + half) = static_cast<float>(v);
    }
  k -= cv::mean(k)[0];
  const double n = cv::norm(k);
  if (n > 0) k /= n;
  return k;
}

RoadFilterBank::RoadFilterBank(const cv::Mat& gray, double mpp, const GaborBankOptions& options)
    : options_(options) {
  options_.Check();
  require(!gray.empty() && gray.channels() == 1, "image", "road filters need a gray image");
  require(mpp > 0, "metres_per_pixel", "map resolution must be > 0");
  lambda_[Edge] = std::max(options_.lambda_edge_m / mpp, options_.min_lambda_px);
  lambda_[Road] = std::max(options_.lambda_road_m / mpp, options_.min_lambda_px);
  const int K = options_.orientations;
  for (int s = 0; s < 2; ++s)
    for (int o = 0; o < K; ++o)
      kernels_.push_back(gaborRoadKernel(lambda_[s], kPi * o / K, options_.central_fraction));
  for (const auto& k : kernels_) pad_ = std::max(pad_, k.rows / 2);
  cv::Mat g8, f, fr;
  gray.convertTo(g8, CV_8U);
  if (options_.edge_median_px >= 3) {
    cv::Mat med;
    cv::medianBlur(g8, med, options_.edge_median_px | 1);
    med.convertTo(f, CV_32F);
  } else {
    gray.convertTo(f, CV_32F);
  }
  cv::copyMakeBorder(f, padded_, pad_, pad_ + options_.tile, pad_, pad_ + options_.tile,
                     cv::BORDER_REFLECT);
  if (options_.road_median_px >= 3) {
    cv::Mat med;
    cv::medianBlur(g8, med, options_.road_median_px | 1);
    med.convertTo(fr, CV_32F);
    cv::copyMakeBorder(fr, paddedRoad_, pad_, pad_ + options_.tile, pad_, pad_ + options_.tile,
                       cv::BORDER_REFLECT);
  } else {
    paddedRoad_ = padded_;
  }
  cv::integral(padded_, sum_[0], sqsum_[0], CV_64F, CV_64F);
  cv::integral(paddedRoad_, sum_[1], sqsum_[1], CV_64F, CV_64F);
  cols_ = gray.cols;
  rows_ = gray.rows;
}

int RoadFilterBank::orientationBin(double dx, double dy) const {
  double a = std::atan2(dy, dx);
  if (a < 0) a += kPi;
  if (a >= kPi) a -= kPi;
  const int K = options_.orientations;
  return static_cast<int>(std::lround(a / (kPi / K))) % K;
}

RoadFilterBank::Tile& RoadFilterBank::tileAt(int tx, int ty) {
  const std::int64_t key = (static_cast<std::int64_t>(ty) << 32) | static_cast<std::uint32_t>(tx);
  if (key == lastKey_ && last_) return *last_;
  auto it = tiles_.find(key);
  if (it == tiles_.end()) {
    auto tile = std::make_unique<Tile>();
    const std::size_t T = static_cast<std::size_t>(options_.tile);
    tile->values.assign(kernels_.size() * T * T, std::numeric_limits<float>::quiet_NaN());
    while (static_cast<int>(tiles_.size()) >= options_.max_tiles && !order_.empty()) {
      tiles_.erase(order_.front());
      order_.pop_front();
    }
    order_.push_back(key);
    it = tiles_.emplace(key, std::move(tile)).first;
    ++tilesComputed_;
  }
  lastKey_ = key;
  last_ = it->second.get();
  return *last_;
}

float RoadFilterBank::compute(int kernel, int ix, int iy) const {
  // NCC of a zero-mean, unit-norm kernel k with the window W: Σ k·W / ‖W − mean(W)‖
  // (= OpenCV's TM_CCOEFF_NORMED); the window's variance comes from the integral images.
  const cv::Mat& k = kernels_[static_cast<std::size_t>(kernel)];
  const int s = kernel >= options_.orientations ? 1 : 0;
  const cv::Mat& src = s ? paddedRoad_ : padded_;
  const int h = k.rows / 2, n = k.rows;
  const int x0 = ix + pad_ - h, y0 = iy + pad_ - h;
  double dot = 0.0;
  for (int r = 0; r < n; ++r) {
    const float* kr = k.ptr<float>(r);
    const float* ir = src.ptr<float>(y0 + r) + x0;
    float acc = 0.0f;
    for (int c = 0; c < n; ++c) acc += kr[c] * ir[c];
    dot += acc;
  }
  auto box = [&](const cv::Mat& I) {
    return I.at<double>(y0 + n, x0 + n) - I.at<double>(y0, x0 + n) - I.at<double>(y0 + n, x0) +
           I.at<double>(y0, x0);
  };
  const double sum = box(sum_[s]), sq = box(sqsum_[s]);
  const double var = sq - sum * sum / (static_cast<double>(n) * n);
  if (!(var > 1e-6)) return 0.0f;  // flat window: no defined correlation
  return static_cast<float>(std::clamp(dot / std::sqrt(var), -1.0, 1.0));
}

float RoadFilterBank::response(Scale scale, int orientation, double x, double y) {
  const int ix = static_cast<int>(std::lround(x)), iy = static_cast<int>(std::lround(y));
  if (ix < 0 || iy < 0 || ix >= cols_ || iy >= rows_) return 0.0f;
  const int T = options_.tile;
  Tile& t = tileAt(ix / T, iy / T);
  const int kernel = scale * options_.orientations + orientation;
  float& v = t.values[(static_cast<std::size_t>(kernel) * T + static_cast<std::size_t>(iy % T)) * T +
                      static_cast<std::size_t>(ix % T)];
  if (std::isnan(v)) {
    const auto t0 = std::chrono::steady_clock::now();
    v = compute(kernel, ix, iy);
    ++responsesComputed_;
    secondsFiltering_ +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return v;
}

}  // namespace fl::aerial
