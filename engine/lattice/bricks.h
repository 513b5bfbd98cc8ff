#pragma once
// Brick spectra (thesis §5.2): the baseline texture analysis for brick walls. Absolute
// horizontal and vertical gradients averaged down columns (C(x)) and across rows (R(y)); their
// periodograms give the brick height h (the period of R) and half the brick width w (the
// period of C: running bond offsets every other row by half a brick); an origin aligns the
// predicted grid with C and R; every brick row then shifts independently to fit its joints.
#include <array>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::lattice {

struct BrickOptions {
  double min_period = 4.0;        // px: shortest period searched (h and w)
  double max_period_fraction = 0.25;  // longest period, x the function's length (>= 4 periods)
  int zero_pad = 16;              // periodogram zero padding factor (sub-pixel period)
  double min_peak_ratio = 30.0;   // peak power / median power: below it there is no brick
                                  // pattern (noise reaches ~15; brick walls 1000s)
  void Check() const;
};

struct BrickRow {
  double y0 = 0, y1 = 0;   // between mortar lines y0 and y1 = y0 + h
  double offset = 0;       // x of a vertical joint in this row, in [0, 2w)
  double shift = 0;        // offset minus the global running-bond prediction, in [-w, w)
  // The row's wall as runs [x0, x1) of columns measured on the wall (at least half of the
  // row's band is wall); one run over the whole width without a mask. Windows split a row.
  std::vector<std::array<double, 2>> spans;
};

struct BrickResult {
  cv::Size image_size;
  double h = 0;            // brick height (row period incl. mortar), px
  double w = 0;            // half the brick width (column-function period), px
  double origin_x = 0;     // phase of the joints in C(x), in [0, w): the spectral phase at 1/w
  double origin_y = 0;     // centre of a horizontal mortar line, in [0, h)
  double power_ratio_h = 0, power_ratio_w = 0;  // peak / median periodogram power
  std::vector<BrickRow> rows;  // every full brick row, top to bottom
  int wall_pixels = 0;         // pixels the spectra were measured on (the whole image without a mask)
  bool masked = false;         // measured on a wall mask
};

// Throws InputError for images without a periodic edge structure (a blank wall).
BrickResult estimateBricks(const cv::Mat& image, const BrickOptions& options = {},
                           const JobContext& ctx = JobContext());

// The same on the wall only: C(x) and R(y) average the gradients over the pixels where
// `wall_mask` (CV_8U, the image's size) is non-zero, eroded by 2 px so that window frames, the
// roof line and the mask's own border add no edges; rows need at least four bricks of wall.
// §5.2 warns that the spectra fail on "scenes containing more than one large region of
// texture": a whole facade (windows, roof, ground floor) is such a scene, its wall alone is
// not. An empty mask means the whole image. InputError("wall mask") for a mask of another
// size or type, or with too little wall (under 32 rows or columns of it).
BrickResult estimateBricks(const cv::Mat& image, const cv::Mat& wall_mask, const BrickOptions& options,
                           const JobContext& ctx = JobContext());

// The dominant period of a 1-D function by its zero-padded periodogram (peak refined by
// parabolic interpolation), searched in [minPeriod, maxPeriod]. `ratio` gets peak / median power.
double dominantPeriod(const std::vector<double>& f, double minPeriod, double maxPeriod, int zeroPad,
                      double* ratio = nullptr);

// bricks.json: {"image": {"width","height"}, "h", "w", "brick_width": 2w, "origin": [x, y],
//  "power_ratio": {"h","w"}, "wall_pixels", "masked", "rows": [{"y0","y1","offset","shift","spans": [[x0,x1]...]}]}
nlohmann::json toJson(const BrickResult& result);
// Mortar lines and each row's vertical joints drawn over a copy of the image (CV_8UC3), each
// row on its spans.
cv::Mat drawBrickOverlay(const cv::Mat& image, const BrickResult& result);

// The vertical joints of a row between x0 and x1: offset + k * 2w (§5.2), ascending. Empty when
// the period 2w is below 1 px (a loaded file's absurd value: no joints, no endless loop).
std::vector<double> brickJoints(const BrickRow& row, double w, double x0, double x1);

}  // namespace fl::lattice
