#pragma once
// Window detection scores against annotated rectangles (§5.5: precision / recall / F1 at
// IoU >= 0.5), for synthetic truth and real annotated facades (facadelab-cli eval lattice).
#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::lattice {

struct WindowScore {
  int true_positives = 0, predicted = 0, truth = 0;
  double precision() const { return predicted ? double(true_positives) / predicted : 0.0; }
  double recall() const { return truth ? double(true_positives) / truth : 0.0; }
  double f1() const {
    const double p = precision(), r = recall();
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  }
  WindowScore& operator+=(const WindowScore& o) {
    true_positives += o.true_positives;
    predicted += o.predicted;
    truth += o.truth;
    return *this;
  }
};

// IoU of a convex quad and a convex polygon (both given by their corners).
double polygonIoU(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b);

// One-to-one matching, best IoU pairs first, a pair counts when IoU >= minIoU.
WindowScore scoreWindows(const std::vector<std::array<cv::Point2d, 4>>& predicted,
                         const std::vector<cv::Rect2d>& truth, double minIoU = 0.5);

}  // namespace fl::lattice
