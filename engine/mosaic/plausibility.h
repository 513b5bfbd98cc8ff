#pragma once
// Is a frame's homography one a camera walking past a facade can produce? (§4.1.1 assumes a
// lateral scan of one plane.) A frame that is another building, a rotated copy, or a view so
// oblique that its footprint explodes is not registered wrongly and then warped into a huge
// buffer: it is dropped, with the reason, and the sequence goes on without it.
#include <string>

#include <opencv2/core.hpp>

#include "engine/geometry/homography.h"

namespace fl::mosaic {

struct PlausibilityOptions {
  // Between neighbours (frame -> its kept neighbour): a lateral walk changes scale a little,
  // barely rotates, and moves by less than a frame.
  double max_pair_area_ratio = 2.5;     // footprint area vs the frame's, either way
  double max_pair_rotation_deg = 25.0;  // rotation of the frame's edges
  double max_pair_shift = 0.9;          // largest corner motion, in frame diagonals
  // To the reference (chained): obliquity grows with the distance walked, so looser bounds.
  double max_chain_area_ratio = 6.0;    // footprint area vs the frame's, either way
  double max_chain_bounds_ratio = 12.0; // footprint bounding box vs the frame's area
  double max_chain_rotation_deg = 35.0;
  // Projective terms: the homogeneous w of the frame's corners may differ by this factor at
  // most (w_max / w_min); beyond it the view is near grazing and a pixel of the frame covers
  // a streak of the mosaic.
  double max_perspective_ratio = 3.0;
  void Check() const;
};

// Empty when H (frame -> neighbour, frames of `size`) is plausible, else why not, in words
// ("rotates the frame by 91 degrees relative to its neighbour").
std::string implausiblePair(const geometry::Homography& H, cv::Size size, const PlausibilityOptions& o);

// Empty when H (frame -> reference) is plausible, else why not.
std::string implausibleChain(const geometry::Homography& H, cv::Size size, const PlausibilityOptions& o);

}  // namespace fl::mosaic
