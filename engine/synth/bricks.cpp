#include "engine/synth/bricks.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::synth {

void BrickWallOptions::Check() const {
  require(width >= 32 && height >= 32 && width <= 8192 && height <= 8192, "width/height",
          "must be in [32, 8192]");
  require(row_pitch >= 4 && row_pitch <= height / 2.0, "row_pitch", "must be in [4, height / 2]");
  require(brick_pitch >= 8 && brick_pitch <= width / 2.0, "brick_pitch", "must be in [8, width / 2]");
  require(mortar >= 1 && mortar < 0.5 * row_pitch, "mortar", "must be in [1, row_pitch / 2)");
  require(row_shift_sigma >= 0 && row_shift_sigma < 0.25 * brick_pitch, "row_shift_sigma",
          "must be in [0, brick_pitch / 4)");
  require(noise_sigma >= 0, "noise_sigma", "must be >= 0");
}

BrickWall generateBrickWall(const BrickWallOptions& o) {
  o.Check();
  Rng rng(o.seed);
  BrickWall w;
  w.row_pitch = o.row_pitch;
  w.brick_pitch = o.brick_pitch;
  w.origin_y = o.origin_y;
  // Rendered at 4x and averaged down: anti-aliased joints at sub-pixel positions.
  const int ss = 4;
  cv::Mat big(o.height * ss, o.width * ss, CV_32FC3, cv::Scalar(178, 186, 190));  // mortar (BGR)
  const int firstRow = -1 - static_cast<int>(std::floor(o.origin_y / o.row_pitch));
  const int rows = static_cast<int>(std::ceil((o.height - o.origin_y) / o.row_pitch)) + 1;
  for (int r = firstRow; r < rows; ++r) {
    double off = o.origin_x + ((r % 2 + 2) % 2) * 0.5 * o.brick_pitch + rng.normal(0, o.row_shift_sigma);
    off = std::fmod(std::fmod(off, o.brick_pitch) + o.brick_pitch, o.brick_pitch);
    if (r >= 0) w.row_offsets.push_back(off);
    const double y0 = o.origin_y + r * o.row_pitch + o.mortar, y1 = o.origin_y + (r + 1) * o.row_pitch;
    for (double x = off - o.brick_pitch; x < o.width + o.brick_pitch; x += o.brick_pitch) {
      const double x0 = x + 0.5 * o.mortar, x1 = x + o.brick_pitch - 0.5 * o.mortar;
      const double tone = rng.normal(0, 14);
      const cv::Scalar c(55 + tone * 0.6, 70 + tone * 0.8, 150 + tone);
      cv::rectangle(big, cv::Point(cvRound(x0 * ss), cvRound(y0 * ss)),
                    cv::Point(cvRound(x1 * ss) - 1, cvRound(y1 * ss) - 1), c, -1);
    }
  }
  cv::Mat small;
  cv::resize(big, small, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  if (o.noise_sigma > 0) {
    cv::Mat n(small.size(), CV_32FC3);
    cv::RNG cvr(static_cast<std::uint64_t>(o.seed) * 2654435761ULL + 1);
    cvr.fill(n, cv::RNG::NORMAL, 0, o.noise_sigma);
    small += n;
  }
  small.convertTo(w.image, CV_8UC3);
  return w;
}

}  // namespace fl::synth
