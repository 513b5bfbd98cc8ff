#include "engine/geometry/polygon.h"

#include <algorithm>
#include <cmath>

namespace fl::geometry {

double signedArea(const Polygon& poly) {
  const auto& p = poly.points;
  double a = 0.0;
  for (std::size_t i = 0, n = p.size(); i < n; ++i) {
    const auto& u = p[i];
    const auto& v = p[(i + 1) % n];
    a += u.x * v.y - v.x * u.y;
  }
  return 0.5 * a;
}

double perimeter(const Polygon& poly) {
  const auto& p = poly.points;
  double len = 0.0;
  for (std::size_t i = 0, n = p.size(); i < n; ++i) {
    const auto d = p[(i + 1) % n] - p[i];
    len += std::hypot(d.x, d.y);
  }
  return len;
}

bool contains(const Polygon& poly, const cv::Point2d& q) {
  const auto& p = poly.points;
  bool inside = false;
  for (std::size_t i = 0, n = p.size(), j = n - 1; i < n; j = i++) {
    if (((p[i].y > q.y) != (p[j].y > q.y)) &&
        (q.x < (p[j].x - p[i].x) * (q.y - p[i].y) / (p[j].y - p[i].y) + p[i].x))
      inside = !inside;
  }
  return inside;
}

namespace {
double cross(const cv::Point2d& o, const cv::Point2d& a, const cv::Point2d& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}
bool onSegment(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& p) {
  return std::min(a.x, b.x) - 1e-12 <= p.x && p.x <= std::max(a.x, b.x) + 1e-12 &&
         std::min(a.y, b.y) - 1e-12 <= p.y && p.y <= std::max(a.y, b.y) + 1e-12;
}
}  // namespace

bool segmentsIntersect(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& c,
                       const cv::Point2d& d) {
  const double d1 = cross(c, d, a), d2 = cross(c, d, b);
  const double d3 = cross(a, b, c), d4 = cross(a, b, d);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0)))
    return true;
  const double eps = 1e-12;
  if (std::abs(d1) < eps && onSegment(c, d, a)) return true;
  if (std::abs(d2) < eps && onSegment(c, d, b)) return true;
  if (std::abs(d3) < eps && onSegment(a, b, c)) return true;
  if (std::abs(d4) < eps && onSegment(a, b, d)) return true;
  return false;
}

bool isSimple(const Polygon& poly) {
  const auto& p = poly.points;
  const std::size_t n = p.size();
  if (n < 3) return false;
  for (std::size_t i = 0; i < n; ++i) {
    const auto d = p[(i + 1) % n] - p[i];
    if (std::hypot(d.x, d.y) < 1e-12) return false;
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const bool adjacent = (j == i + 1) || (i == 0 && j == n - 1);
      if (adjacent) continue;
      if (segmentsIntersect(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n])) return false;
    }
  }
  return std::abs(signedArea(poly)) > 1e-12;
}

Polygon cleaned(const Polygon& poly) {
  Polygon out;
  for (const auto& q : poly.points) {
    if (!out.points.empty() && std::hypot(q.x - out.points.back().x, q.y - out.points.back().y) < 1e-12)
      continue;
    out.points.push_back(q);
  }
  while (out.points.size() > 1 &&
         std::hypot(out.points.front().x - out.points.back().x,
                    out.points.front().y - out.points.back().y) < 1e-12)
    out.points.pop_back();
  return out;
}

}  // namespace fl::geometry
