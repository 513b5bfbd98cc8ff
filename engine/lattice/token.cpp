#include "engine/lattice/token.h"

#include <algorithm>
#include <cmath>

namespace fl::lattice {

Token tokenFromRect(const cv::Rect2d& r, double score) {
  Token t;
  t.quad = {cv::Point2d(r.x, r.y), cv::Point2d(r.x, r.y + r.height),
            cv::Point2d(r.x + r.width, r.y + r.height), cv::Point2d(r.x + r.width, r.y)};
  t.center = cv::Point2d(r.x + 0.5 * r.width, r.y + 0.5 * r.height);
  t.score = score;
  return t;
}

Token tokenFromCorners(const std::array<cv::Point2d, 4>& c, double score) {
  // Order by angle around the centroid (image y down): TL, BL, BR, TR is anti-clockwise on
  // screen, i.e. increasing atan2(-(y - cy), x - cx) starting from the top-left quadrant.
  cv::Point2d m(0, 0);
  for (const auto& p : c) m += p;
  m *= 0.25;
  std::array<cv::Point2d, 4> s = c;
  std::sort(s.begin(), s.end(), [&](const cv::Point2d& a, const cv::Point2d& b) {
    return std::atan2(-(a.y - m.y), a.x - m.x) < std::atan2(-(b.y - m.y), b.x - m.x);
  });
  // Sorted by increasing angle (y up): BL, BR, TR, TL for an axis-aligned box. TL, BL, BR, TR
  // (anti-clockwise on screen) continues that cyclic order from the top-left corner, the one
  // with the smallest x + y.
  int tl = 0;
  for (int i = 1; i < 4; ++i)
    if (s[i].x + s[i].y < s[tl].x + s[tl].y) tl = i;
  Token t;
  for (int k = 0; k < 4; ++k) t.quad[k] = s[(tl + k) % 4];
  t.center = m;
  t.score = score;
  return t;
}

double tokenWidth(const Token& t) {
  return 0.5 * (cv::norm(t.quad[3] - t.quad[0]) + cv::norm(t.quad[2] - t.quad[1]));
}

double tokenHeight(const Token& t) {
  return 0.5 * (cv::norm(t.quad[1] - t.quad[0]) + cv::norm(t.quad[2] - t.quad[3]));
}

}  // namespace fl::lattice
