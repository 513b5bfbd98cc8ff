#pragma once
// Window boxes of a label map as openings, for scoring detected windows (§5.3) and completed
// lattices (§6.1) against an idealised parse. Such a parse (Paris Art-Deco) labels the balcony
// in front of a French window as balcony, so the window class's connected component is only the
// glass above the railing, about half of the opening; a window detector whose training boxes
// span the whole opening (CMP) is then scored as mislocated (IoU near 0.5) although it found the
// window. windowOpenings grows each window box down through the rows below it that lie mostly
// on the occluding class (`front`, the balcony); rows of `pass` pixels (the parse's 1-2 px region
// boundaries) are crossed but do not extend the box, any other row ends it.
#include <vector>

#include <opencv2/core.hpp>

namespace fl::semantics {

struct WindowOpeningOptions {
  // A row below a window continues the opening when at least this share of its pixels across
  // the window's width is `front` (or, with the front pixels, `pass`).
  double min_front_share = 0.5;
  // At most this many times the window's own height is added (a balcony runs on below a window
  // only as far as the railing: a taller run is a storey-wide balcony slab, not the opening).
  double max_growth = 1.5;
  void Check() const;
};

// `front`, `pass`: CV_8U masks of one size (non-zero = the class); boxes in their pixel
// coordinates (x, y, width, height). Returns the boxes grown downwards, in the same order; a box
// outside the masks is returned unchanged. Throws InputError on masks of another type or size.
std::vector<cv::Rect2d> windowOpenings(const cv::Mat& front, const cv::Mat& pass, std::vector<cv::Rect2d> windows,
                                       const WindowOpeningOptions& options = {});

}  // namespace fl::semantics
