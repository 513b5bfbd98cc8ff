#pragma once
// The frame chapter 6 works in. §6.1 (completion), §6.3 (extent from row/column sums "because
// of working with rectified images") and §6.4 (lattice-aligned tiles) assume a rectified,
// axis-aligned facade: with a rectification the frame is the rectified image, otherwise the
// image itself. Windows are quads in image coordinates; in the frame they are reduced to boxes.
// These helpers map masks, quads and rectangles between the two (nearest neighbour for masks;
// outside the rectified image a mask is 0).
#include <array>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/geometry/rectify.h"

namespace fl::semantics {

using Quad = std::array<cv::Point2d, 4>;  // TL, BL, BR, TR

struct SemanticsFrame {
  cv::Mat image;                            // the frame's pixels (rectified image, or the input)
  std::vector<cv::Rect2d> boxes;            // the windows' boxes in the frame (those inside it)
  std::vector<int> source;                  // for each box, the index of its input quad
  std::optional<geometry::Rectification> rect;  // image -> frame (none: the frame is the image)
  cv::Size image_size;                      // the input image's size
  bool rectified() const { return rect.has_value(); }
};

// The frame of `image` under `rect` (none: the image), with the boxes of `quads` (image
// coordinates) inside it; a quad whose box misses the rectified image is left out.
SemanticsFrame semanticsFrame(const cv::Mat& image, const std::vector<Quad>& quads,
                              const std::optional<geometry::Rectification>& rect);

cv::Mat maskToImage(const cv::Mat& mask, const SemanticsFrame& f);  // frame -> image pixels
cv::Mat maskToFrame(const cv::Mat& mask, const SemanticsFrame& f);  // image -> frame pixels
Quad quadToImage(const Quad& q, const SemanticsFrame& f);
Quad quadToFrame(const Quad& q, const SemanticsFrame& f);
// The image-pixel bounding box of a frame rectangle, clipped to the image.
cv::Rect rectToImage(const cv::Rect& r, const SemanticsFrame& f);

}  // namespace fl::semantics
