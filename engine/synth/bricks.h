#pragma once
// A synthetic running-bond brick wall with known periods (ground truth for the brick spectra
// of thesis §5.2): rows of bricks `row_pitch` px apart, bricks `brick_pitch` px long (mortar
// included), every other row offset by half a brick, each row shifted by a small random
// amount, per-brick colour variation, mortar joints, noise.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::synth {

struct BrickWallOptions {
  int width = 480;
  int height = 360;
  double row_pitch = 16.6;     // px, brick height + mortar (the period h of §5.2)
  double brick_pitch = 38.4;   // px, brick length + mortar (2 w of §5.2)
  double mortar = 3.0;         // px, joint thickness
  double origin_x = 7.3;       // px, x of a vertical joint in row 0
  double origin_y = 5.2;       // px, y of the top of the first full mortar line
  double row_shift_sigma = 1.5;  // px, random per-row shift on top of the running bond
  double noise_sigma = 6.0;    // grey levels
  std::uint64_t seed = 1;
  void Check() const;
};

struct BrickWall {
  cv::Mat image;                   // CV_8UC3
  double row_pitch = 0, brick_pitch = 0;
  double origin_y = 0;             // top of mortar line 0; line r at origin_y + r * row_pitch
  // x of a vertical joint in brick row r (between mortar lines r and r + 1), in [0, brick_pitch).
  std::vector<double> row_offsets;
};

BrickWall generateBrickWall(const BrickWallOptions& options);

}  // namespace fl::synth
