#pragma once
// Gabor road filter bank (§3.2.2): the real part of the Gabor function, attenuated across its
// width to an elliptical bar covering the central 40% of the road width, at two scales
// (λ1: edges and sidewalks, λ2: the road itself, §3.2.5) and 10 orientations in [0, π).
// Responses are normalised cross-correlations (NCC), so the negated (dark-road) filter's
// response is the negation. They are computed lazily — per pixel and orientation, on first
// use — in a cache of floating 61 × 61 px tiles (§3.2.2) around the particles, so only what the
// particles look at is ever filtered. Window statistics come from integral images.
#include <cstdint>
#include <deque>
#include <memory>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::aerial {

struct GaborBankOptions {
  double lambda_edge_m = 1.0;    // λ1 = 1 at 1 m/px §3.2.5
  double lambda_road_m = 10.0;   // λ2 = 10 ≈ road width §3.2.5
  int orientations = 10;         // equally spaced in [0, π) §3.2.2
  double central_fraction = 0.4; // across-width attenuation keeps the central 40% §3.2.2
  // Below ~3 px a sampled cosine aliases to a constant: wavelengths are clamped to this.
  double min_lambda_px = 3.0;
  int tile = 61;                 // floating tile, pixels §3.2.2
  // The λ2 (road body) responses are measured on a median-filtered image (this odd kernel, px;
  // 0 = off) so thin lane markings do not split a road into two lanes. Ours, not the thesis's.
  int road_median_px = 7;
  // The λ1 (edge) responses are measured on an image median-filtered with this odd kernel (px;
  // 0 = off): a 3 px median removes sub-pixel painted lines (a dashed centre line would
  // otherwise pair with a sidewalk as the two "edges" of one lane) and keeps the ≥ 1.5 px
  // sidewalks and kerbs the edge filter is for (§3.2.5). Ours, not the thesis's.
  int edge_median_px = 3;
  int max_tiles = 512;           // cache size (oldest tiles are dropped first)
  void Check() const;
};

// The filter kernel (CV_32F, zero mean, unit norm) for wavelength `lambdaPx` and road
// direction `angle` (radians, pixel frame: x right, y down).
cv::Mat gaborRoadKernel(double lambdaPx, double angle, double centralFraction);

class RoadFilterBank {
 public:
  enum Scale { Edge = 0, Road = 1 };
  // `gray`: CV_8U or CV_32F single channel; `metresPerPixel` scales λ1, λ2.
  RoadFilterBank(const cv::Mat& gray, double metresPerPixel, const GaborBankOptions& options);

  int orientations() const { return options_.orientations; }
  // Nearest orientation bin of a road direction given in pixel coordinates.
  int orientationBin(double dxPx, double dyPx) const;
  // NCC of the bright-bar filter at pixel (x, y) (rounded); 0 outside the image.
  float response(Scale scale, int orientation, double x, double y);
  double lambdaPx(Scale s) const { return lambda_[s]; }

  std::int64_t tilesComputed() const { return tilesComputed_; }
  std::int64_t responsesComputed() const { return responsesComputed_; }
  double secondsFiltering() const { return secondsFiltering_; }

 private:
  struct Tile {
    std::vector<float> values;  // [(scale * K + orientation) * T * T + row * T + col], NaN = not yet
  };
  Tile& tileAt(int tx, int ty);
  float compute(int kernel, int ix, int iy) const;

  GaborBankOptions options_;
  cv::Mat padded_;      // CV_32F, image with a reflected border of pad_ (λ1 filters)
  cv::Mat paddedRoad_;  // the same, median-filtered (λ2 filters)
  cv::Mat sum_[2], sqsum_[2];  // integral images of padded_ / paddedRoad_ (CV_64F)
  int pad_ = 0;
  int cols_ = 0, rows_ = 0;
  double lambda_[2] = {3.0, 10.0};
  std::vector<cv::Mat> kernels_;  // [scale * K + orientation]
  std::unordered_map<std::int64_t, std::unique_ptr<Tile>> tiles_;
  std::deque<std::int64_t> order_;
  std::int64_t lastKey_ = -1;
  Tile* last_ = nullptr;
  std::int64_t tilesComputed_ = 0;
  std::int64_t responsesComputed_ = 0;
  double secondsFiltering_ = 0.0;
};

}  // namespace fl::aerial
