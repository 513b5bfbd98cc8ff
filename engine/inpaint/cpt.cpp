#include "engine/inpaint/cpt.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace fl::inpaint {

CptFront::CptFront(const cv::Mat& target, const cv::Mat& known, const cv::Mat& confidence,
                   const cv::Mat& image, int patch)
    : target_(target), known_(known), conf_(confidence), image_(image), patch_(patch) {
  cv::cvtColor(image_, grey_, cv::COLOR_BGR2GRAY);
  const std::size_t n = target_.total();
  stamp_.assign(n, 0);
  rejected_.assign(n, 0);
  for (int y = 0; y < target_.rows; ++y)
    for (int x = 0; x < target_.cols; ++x)
      if (isFront(x, y)) push(x, y);
}

bool CptFront::isFront(int x, int y) const {
  if (!target_.at<uchar>(y, x)) return false;
  const int W = target_.cols, H = target_.rows;
  if (x == 0 || y == 0 || x == W - 1 || y == H - 1) return true;
  return !target_.at<uchar>(y, x - 1) || !target_.at<uchar>(y, x + 1) ||
         !target_.at<uchar>(y - 1, x) || !target_.at<uchar>(y + 1, x);
}

double CptFront::confidenceTerm(cv::Point p) const {
  const int r = patch_ / 2;
  double c = 0.0;
  for (int y = p.y - r; y <= p.y + r; ++y) {
    if (y < 0 || y >= target_.rows) continue;
    for (int x = p.x - r; x <= p.x + r; ++x) {
      if (x < 0 || x >= target_.cols || target_.at<uchar>(y, x)) continue;
      c += conf_.at<float>(y, x);
    }
  }
  return c / (double(patch_) * patch_);
}

double CptFront::priority(int px, int py) const {
  const int r = patch_ / 2, W = target_.cols, H = target_.rows;
  // Front normal from the target indicator's central differences.
  auto T = [&](int x, int y) {
    x = std::clamp(x, 0, W - 1);
    y = std::clamp(y, 0, H - 1);
    return target_.at<uchar>(y, x) ? 1.0 : 0.0;
  };
  double nx = (T(px + 1, py - 1) + 2 * T(px + 1, py) + T(px + 1, py + 1)) -
              (T(px - 1, py - 1) + 2 * T(px - 1, py) + T(px - 1, py + 1));
  double ny = (T(px - 1, py + 1) + 2 * T(px, py + 1) + T(px + 1, py + 1)) -
              (T(px - 1, py - 1) + 2 * T(px, py - 1) + T(px + 1, py - 1));
  const double nn = std::hypot(nx, ny);
  if (nn > 0) { nx /= nn; ny /= nn; }
  // Strongest gradient among known pixels of the patch whose neighbours are known too.
  double gx = 0, gy = 0, gbest = -1;
  auto K = [&](int x, int y) { return known_.at<uchar>(y, x) != 0; };
  for (int y = std::max(1, py - r); y <= std::min(H - 2, py + r); ++y)
    for (int x = std::max(1, px - r); x <= std::min(W - 2, px + r); ++x) {
      if (!K(x, y) || !K(x - 1, y) || !K(x + 1, y) || !K(x, y - 1) || !K(x, y + 1)) continue;
      const double dx = 0.5 * (grey_.at<float>(y, x + 1) - grey_.at<float>(y, x - 1));
      const double dy = 0.5 * (grey_.at<float>(y + 1, x) - grey_.at<float>(y - 1, x));
      const double m = dx * dx + dy * dy;
      if (m > gbest) { gbest = m; gx = dx; gy = dy; }
    }
  // Isophote = gradient rotated by 90°.
  const double D = std::abs(-gy * nx + gx * ny) + 1e-3;
  return confidenceTerm({px, py}) * D;
}

void CptFront::push(int x, int y) {
  const int idx = y * target_.cols + x;
  heap_.push({priority(x, y), idx, ++stamp_[idx]});
}

bool CptFront::pop(cv::Point& p) {
  while (!heap_.empty()) {
    const Entry e = heap_.top();
    heap_.pop();
    if (e.stamp != stamp_[e.index] || rejected_[e.index]) continue;
    const int x = e.index % target_.cols, y = e.index / target_.cols;
    if (!isFront(x, y)) continue;
    p = {x, y};
    return true;
  }
  return false;
}

void CptFront::reject(cv::Point p) {
  const int idx = p.y * target_.cols + p.x;
  if (!rejected_[idx]) ++rejected_count_;
  rejected_[idx] = 1;
}

void CptFront::markFilled(cv::Point q, float c) {
  target_.at<uchar>(q) = 0;
  known_.at<uchar>(q) = 255;
  conf_.at<float>(q) = c;
  const cv::Vec3f v = image_.at<cv::Vec3f>(q);
  grey_.at<float>(q) = 0.114f * v[0] + 0.587f * v[1] + 0.299f * v[2];
}

void CptFront::refresh(const cv::Rect& box) {
  const int r = patch_ / 2 + 1;
  const cv::Rect area = cv::Rect(box.x - r, box.y - r, box.width + 2 * r, box.height + 2 * r) &
                        cv::Rect(0, 0, target_.cols, target_.rows);
  for (int y = area.y; y < area.y + area.height; ++y)
    for (int x = area.x; x < area.x + area.width; ++x)
      if (isFront(x, y) && !rejected_[y * target_.cols + x]) push(x, y);
}

}  // namespace fl::inpaint
