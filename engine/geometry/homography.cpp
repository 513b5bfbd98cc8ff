#include "engine/geometry/homography.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fl::geometry {

cv::Point2d mapPoint(const Homography& H, const cv::Point2d& p) {
  const double x = H(0, 0) * p.x + H(0, 1) * p.y + H(0, 2);
  const double y = H(1, 0) * p.x + H(1, 1) * p.y + H(1, 2);
  const double w = H(2, 0) * p.x + H(2, 1) * p.y + H(2, 2);
  if (std::abs(w) < 1e-12) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan};
  }
  return {x / w, y / w};
}

std::vector<cv::Point2d> mapPoints(const Homography& H, const std::vector<cv::Point2d>& pts) {
  std::vector<cv::Point2d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back(mapPoint(H, p));
  return out;
}

cv::Rect2d mappedBounds(const Homography& H, cv::Size size) {
  const cv::Point2d corners[4] = {{0, 0}, {double(size.width), 0},
                                  {double(size.width), double(size.height)},
                                  {0, double(size.height)}};
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& c : corners) {
    const cv::Point2d q = mapPoint(H, c);
    x0 = std::min(x0, q.x);
    y0 = std::min(y0, q.y);
    x1 = std::max(x1, q.x);
    y1 = std::max(y1, q.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

Homography normalized(const Homography& H) {
  if (std::abs(H(2, 2)) < 1e-15) return H;
  return H * (1.0 / H(2, 2));
}

Homography translation(double tx, double ty) { return {1, 0, tx, 0, 1, ty, 0, 0, 1}; }

std::array<double, 9> toArray(const Homography& H) {
  std::array<double, 9> a{};
  for (int i = 0; i < 9; ++i) a[i] = H.val[i];
  return a;
}

Homography fromArray(const std::array<double, 9>& a) {
  Homography H;
  for (int i = 0; i < 9; ++i) H.val[i] = a[i];
  return H;
}

double cornerDistance(const Homography& H1, const Homography& H2, cv::Size size) {
  const cv::Point2d pts[5] = {{0, 0}, {double(size.width), 0},
                              {double(size.width), double(size.height)},
                              {0, double(size.height)},
                              {size.width / 2.0, size.height / 2.0}};
  double worst = 0.0;
  for (const auto& p : pts) {
    const cv::Point2d a = mapPoint(H1, p), b = mapPoint(H2, p);
    worst = std::max(worst, std::hypot(a.x - b.x, a.y - b.y));
  }
  return worst;
}

}  // namespace fl::geometry
