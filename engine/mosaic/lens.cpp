#include "engine/mosaic/lens.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

void RadialDistortion::Check() const {
  require(std::isfinite(k1) && std::abs(k1) <= 1.0, "k1", "must be in [-1, 1]");
  require(std::isfinite(k2) && std::abs(k2) <= 1.0, "k2", "must be in [-1, 1]");
  require(std::isfinite(focal_px) && focal_px >= 0.0, "focal_px", "must be >= 0 (0: max(w, h))");
}

namespace {

struct Intrinsics {
  double cx, cy, f;
};

Intrinsics intrinsics(cv::Size size, const RadialDistortion& d) {
  return {(size.width - 1) / 2.0, (size.height - 1) / 2.0,
          d.focal_px > 0.0 ? d.focal_px : double(std::max(size.width, size.height))};
}

// Zoom of the undistorted output (>= 1) keeping the border samples inside the input.
double outputZoom(cv::Size size, const RadialDistortion& d) {
  const Intrinsics K = intrinsics(size, d);
  const auto fits = [&](double zoom) {
    for (double fy : {0.0, 0.5, 1.0})
      for (double fx : {0.0, 0.5, 1.0}) {
        const cv::Point2d p(fx * (size.width - 1), fy * (size.height - 1));
        const cv::Point2d q =
            distortPoint({K.cx + (p.x - K.cx) / zoom, K.cy + (p.y - K.cy) / zoom}, size, d);
        if (q.x < 0 || q.y < 0 || q.x > size.width - 1 || q.y > size.height - 1) return false;
      }
    return true;
  };
  if (fits(1.0)) return 1.0;
  double lo = 1.0, hi = 4.0;
  if (!fits(hi)) return hi;
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    (fits(mid) ? hi : lo) = mid;
  }
  return hi;
}

// Builds the remap tables: for every output pixel, where to sample the input.
void buildMaps(cv::Size size, const RadialDistortion& d, bool undistort, cv::Mat& mx, cv::Mat& my) {
  mx.create(size, CV_32F);
  my.create(size, CV_32F);
  const Intrinsics K = intrinsics(size, d);
  const double zoom = undistort ? outputZoom(size, d) : 1.0;
  for (int y = 0; y < size.height; ++y) {
    float* px = mx.ptr<float>(y);
    float* py = my.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      // Undistorting: output pixel is undistorted, sample the distorted input where it lies.
      const cv::Point2d o(K.cx + (x - K.cx) / zoom, K.cy + (y - K.cy) / zoom);
      const cv::Point2d q = undistort ? distortPoint(o, size, d)
                                      : undistortPoint({double(x), double(y)}, size, d);
      px[x] = static_cast<float>(q.x);
      py[x] = static_cast<float>(q.y);
    }
  }
}

}  // namespace

cv::Point2d distortPoint(const cv::Point2d& p, cv::Size size, const RadialDistortion& d) {
  const Intrinsics K = intrinsics(size, d);
  const double x = (p.x - K.cx) / K.f, y = (p.y - K.cy) / K.f;
  const double r2 = x * x + y * y;
  const double s = 1.0 + d.k1 * r2 + d.k2 * r2 * r2;
  return {K.cx + K.f * x * s, K.cy + K.f * y * s};
}

cv::Point2d undistortPoint(const cv::Point2d& p, cv::Size size, const RadialDistortion& d) {
  const Intrinsics K = intrinsics(size, d);
  const double xd = (p.x - K.cx) / K.f, yd = (p.y - K.cy) / K.f;
  double x = xd, y = yd;
  for (int it = 0; it < 50; ++it) {
    const double r2 = x * x + y * y;
    const double s = 1.0 + d.k1 * r2 + d.k2 * r2 * r2;
    if (!(s > 1e-6)) break;
    const double nx = xd / s, ny = yd / s;
    const double delta = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (delta * K.f < 1e-9) break;
  }
  return {K.cx + K.f * x, K.cy + K.f * y};
}

cv::Mat undistortFrame(const cv::Mat& frame, const RadialDistortion& d) {
  d.Check();
  if (!d.active() || frame.empty()) return frame;
  cv::Mat mx, my, out;
  buildMaps(frame.size(), d, true, mx, my);
  cv::remap(frame, out, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

std::vector<cv::Mat> undistortFrames(const std::vector<cv::Mat>& frames, const RadialDistortion& d) {
  d.Check();
  if (!d.active() || frames.empty()) return frames;
  cv::Mat mx, my;
  buildMaps(frames[0].size(), d, true, mx, my);
  std::vector<cv::Mat> out(frames.size());
  for (std::size_t t = 0; t < frames.size(); ++t) {
    if (frames[t].size() != frames[0].size()) {
      out[t] = undistortFrame(frames[t], d);  // the mosaic job reports the size mismatch
      continue;
    }
    cv::remap(frames[t], out[t], mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  }
  return out;
}

cv::Mat distortFrame(const cv::Mat& frame, const RadialDistortion& d) {
  d.Check();
  if (!d.active() || frame.empty()) return frame;
  cv::Mat mx, my, out;
  buildMaps(frame.size(), d, false, mx, my);
  cv::remap(frame, out, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace fl::mosaic
