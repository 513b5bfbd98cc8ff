#include "engine/lattice/evaluate.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include <opencv2/imgproc.hpp>

namespace fl::lattice {

double polygonIoU(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b) {
  std::vector<cv::Point2f> pa, pb, inter;
  for (const auto& p : a) pa.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  for (const auto& p : b) pb.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  if (pa.size() < 3 || pb.size() < 3) return 0.0;
  // intersectConvexConvex needs a consistent orientation.
  if (cv::contourArea(pa, true) < 0) std::reverse(pa.begin(), pa.end());
  if (cv::contourArea(pb, true) < 0) std::reverse(pb.begin(), pb.end());
  const double i = cv::intersectConvexConvex(pa, pb, inter, true);
  const double u = std::abs(cv::contourArea(pa)) + std::abs(cv::contourArea(pb)) - i;
  return u > 0 && i > 0 ? i / u : 0.0;
}

WindowScore scoreWindows(const std::vector<std::array<cv::Point2d, 4>>& predicted,
                         const std::vector<cv::Rect2d>& truth, double minIoU) {
  WindowScore s;
  s.predicted = static_cast<int>(predicted.size());
  s.truth = static_cast<int>(truth.size());
  std::vector<std::tuple<double, int, int>> pairs;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    const std::vector<cv::Point2d> q(predicted[i].begin(), predicted[i].end());
    cv::Rect2d bb = cv::boundingRect(std::vector<cv::Point2f>{cv::Point2f(q[0]), cv::Point2f(q[1]), cv::Point2f(q[2]), cv::Point2f(q[3])});
    for (std::size_t k = 0; k < truth.size(); ++k) {
      const cv::Rect2d& r = truth[k];
      if ((bb & r).area() <= 0) continue;
      const double iou = polygonIoU(q, {r.tl(), {r.x, r.y + r.height}, r.br(), {r.x + r.width, r.y}});
      if (iou >= minIoU) pairs.emplace_back(iou, static_cast<int>(i), static_cast<int>(k));
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return std::get<0>(a) > std::get<0>(b); });
  std::vector<char> usedP(predicted.size(), 0), usedT(truth.size(), 0);
  for (const auto& [iou, i, k] : pairs) {
    if (usedP[static_cast<std::size_t>(i)] || usedT[static_cast<std::size_t>(k)]) continue;
    usedP[static_cast<std::size_t>(i)] = usedT[static_cast<std::size_t>(k)] = 1;
    ++s.true_positives;
  }
  return s;
}

}  // namespace fl::lattice
