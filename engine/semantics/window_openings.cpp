#include "engine/semantics/window_openings.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"

namespace fl::semantics {

void WindowOpeningOptions::Check() const {
  require(min_front_share > 0 && min_front_share <= 1, "min_front_share", "must be in (0, 1]");
  require(max_growth >= 0 && std::isfinite(max_growth), "max_growth", "must be finite and >= 0");
}

std::vector<cv::Rect2d> windowOpenings(const cv::Mat& front, const cv::Mat& pass, std::vector<cv::Rect2d> windows,
                                       const WindowOpeningOptions& options) {
  options.Check();
  if (front.type() != CV_8UC1 || pass.type() != CV_8UC1) throw InputError("windowOpenings", "masks must be CV_8UC1");
  if (front.size() != pass.size()) throw InputError("windowOpenings", "the front and pass masks differ in size");
  for (auto& w : windows) {
    const int x0 = std::max(0, static_cast<int>(std::floor(w.x)));
    const int x1 = std::min(front.cols, static_cast<int>(std::ceil(w.x + w.width)));
    int y = static_cast<int>(std::ceil(w.y + w.height));
    if (x1 <= x0 || y < 0 || y >= front.rows || w.height <= 0) continue;
    const int stop = std::min(front.rows, y + static_cast<int>(std::floor(options.max_growth * w.height)));
    const double need = options.min_front_share * (x1 - x0);
    int end = y;  // one past the last front row of the opening
    for (; y < stop; ++y) {
      const cv::Range cols(x0, x1);
      const int nFront = cv::countNonZero(front.row(y).colRange(cols));
      if (nFront >= need) {
        end = y + 1;
        continue;
      }
      const int nPass = cv::countNonZero(front.row(y).colRange(cols) | pass.row(y).colRange(cols));
      if (nPass < need) break;
    }
    w.height = std::max(w.height, end - w.y);
  }
  return windows;
}

}  // namespace fl::semantics
