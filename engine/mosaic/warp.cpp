#include "engine/mosaic/warp.h"

#include <cmath>
#include <algorithm>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

MosaicGeometry mosaicGeometry(const std::vector<geometry::Homography>& to_reference, cv::Size frame_size,
                              const std::vector<std::string>& names, std::int64_t max_pixels) {
  const auto name = [&](std::size_t t) {
    return t < names.size() ? names[t] : "frame " + std::to_string(t);
  };
  if (to_reference.empty()) throw InputError("sequence", "no frames to mosaic");
  double x0 = std::numeric_limits<double>::max(), y0 = x0;
  double x1 = std::numeric_limits<double>::lowest(), y1 = x1;
  std::size_t largest = 0;
  double largestArea = -1.0;
  const cv::Point2d corners[4] = {{0, 0}, {double(frame_size.width), 0},
                                  {double(frame_size.width), double(frame_size.height)},
                                  {0, double(frame_size.height)}};
  for (std::size_t t = 0; t < to_reference.size(); ++t) {
    const auto& H = to_reference[t];
    for (const auto& c : corners) {
      const double w = H(2, 0) * c.x + H(2, 1) * c.y + H(2, 2);
      if (!(w > 1e-9))
        throw InputError(name(t), "frame " + std::to_string(t) +
                                      " maps behind the camera of the reference frame; its "
                                      "registration is wrong");
    }
    const cv::Rect2d b = geometry::mappedBounds(H, frame_size);
    if (!std::isfinite(b.x) || !std::isfinite(b.y) || !std::isfinite(b.width) ||
        !std::isfinite(b.height))
      throw InputError(name(t), "frame " + std::to_string(t) + " has a non-finite homography");
    if (b.area() > largestArea) {
      largestArea = b.area();
      largest = t;
    }
    x0 = std::min(x0, b.x);
    y0 = std::min(y0, b.y);
    x1 = std::max(x1, b.x + b.width);
    y1 = std::max(y1, b.y + b.height);
  }
  const double fx0 = std::floor(x0), fy0 = std::floor(y0);
  const double w = std::ceil(x1) - fx0, h = std::ceil(y1) - fy0;
  if (w * h > static_cast<double>(max_pixels) || w > 1e6 || h > 1e6) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "the mosaic would be %.0fx%.0f = %.0f pixels (limit %lld)", w, h,
                  w * h, static_cast<long long>(max_pixels));
    throw InputError(name(largest), std::string(buf) + "; frame " + std::to_string(largest) +
                                        " has the largest footprint — its registration is "
                                        "probably wrong (or raise max_mosaic_pixels)");
  }
  MosaicGeometry g;
  g.size = {static_cast<int>(w), static_cast<int>(h)};
  g.offset = {-fx0, -fy0};
  const geometry::Homography T = geometry::translation(g.offset.x, g.offset.y);
  for (const auto& H : to_reference) g.to_mosaic.push_back(geometry::normalized(T * H));
  return g;
}

WarpedFrame warpFrame(const cv::Mat& frame, const geometry::Homography& to_mosaic, cv::Size mosaic_size) {
  WarpedFrame wf;
  const cv::Rect2d b = geometry::mappedBounds(to_mosaic, frame.size());
  const int rx0 = std::max(0, static_cast<int>(std::floor(b.x)) - 1);
  const int ry0 = std::max(0, static_cast<int>(std::floor(b.y)) - 1);
  const int rx1 = std::min(mosaic_size.width, static_cast<int>(std::ceil(b.x + b.width)) + 1);
  const int ry1 = std::min(mosaic_size.height, static_cast<int>(std::ceil(b.y + b.height)) + 1);
  wf.roi = cv::Rect(rx0, ry0, std::max(0, rx1 - rx0), std::max(0, ry1 - ry0));
  if (wf.roi.empty()) {
    wf.image = cv::Mat(0, 0, frame.type());
    wf.mask = cv::Mat(0, 0, CV_8U);
    return wf;
  }
  const cv::Mat T(geometry::translation(-wf.roi.x, -wf.roi.y) * to_mosaic);
  cv::warpPerspective(frame, wf.image, T, wf.roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  // Bilinear warp of an all-255 image: exactly 255 only where all 4 taps are inside the frame.
  const cv::Mat ones(frame.size(), CV_8U, cv::Scalar(255));
  cv::warpPerspective(ones, wf.mask, T, wf.roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::compare(wf.mask, 255, wf.mask, cv::CMP_GE);
  cv::erode(wf.mask, wf.mask, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  wf.image.setTo(cv::Scalar::all(0), ~wf.mask);
  return wf;
}

cv::Mat WarpedFrame::fullImage(cv::Size mosaic_size) const {
  cv::Mat out(mosaic_size, image.type(), cv::Scalar::all(0));
  if (!roi.empty()) image.copyTo(out(roi));
  return out;
}

cv::Mat WarpedFrame::fullMask(cv::Size mosaic_size) const {
  cv::Mat out(mosaic_size, CV_8U, cv::Scalar(0));
  if (!roi.empty()) mask.copyTo(out(roi));
  return out;
}

namespace {
// Median of b/a per channel over common valid pixels: W_b ~ g * W_a. 1 if too few samples.
cv::Vec3d relativeGain(const WarpedFrame& a, const WarpedFrame& b) {
  cv::Vec3d g(1, 1, 1);
  const cv::Rect I = a.roi & b.roi;
  if (I.area() < 100 || a.image.type() != b.image.type()) return g;
  const int C = a.image.channels();
  std::vector<std::vector<float>> ratios(static_cast<std::size_t>(C));
  for (int y = I.y; y < I.y + I.height; y += 2) {
    const auto* ma = a.mask.ptr<unsigned char>(y - a.roi.y);
    const auto* mb = b.mask.ptr<unsigned char>(y - b.roi.y);
    const auto* pa = a.image.ptr<unsigned char>(y - a.roi.y);
    const auto* pb = b.image.ptr<unsigned char>(y - b.roi.y);
    for (int x = I.x; x < I.x + I.width; x += 2) {
      const int xa = x - a.roi.x, xb = x - b.roi.x;
      if (!ma[xa] || !mb[xb]) continue;
      for (int c = 0; c < C; ++c) {
        const int va = pa[xa * C + c], vb = pb[xb * C + c];
        // Dark and saturated values carry no gain information.
        if (va >= 16 && va <= 240 && vb >= 16 && vb <= 240)
          ratios[c].push_back(static_cast<float>(vb) / static_cast<float>(va));
      }
    }
  }
  for (int c = 0; c < std::min(C, 3); ++c) {
    auto& r = ratios[c];
    if (r.size() < 200) continue;
    std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
    const double m = r[r.size() / 2];
    if (m > 0.5 && m < 2.0) g[c] = m;
  }
  if (C == 1) g[1] = g[2] = g[0];
  return g;
}
}  // namespace

std::vector<cv::Vec3d> estimateExposure(const std::vector<WarpedFrame>& frames, int reference) {
  const int N = static_cast<int>(frames.size());
  std::vector<cv::Vec3d> e(static_cast<std::size_t>(N), cv::Vec3d(1, 1, 1));
  if (N == 0) return e;
  for (int t = reference - 1; t >= 0; --t) {
    const cv::Vec3d g = relativeGain(frames[t + 1], frames[t]);  // W_t ~ g W_t+1
    for (int c = 0; c < 3; ++c) e[t][c] = e[t + 1][c] * g[c];
  }
  for (int t = reference + 1; t < N; ++t) {
    const cv::Vec3d g = relativeGain(frames[t - 1], frames[t]);  // W_t ~ g W_t-1
    for (int c = 0; c < 3; ++c) e[t][c] = e[t - 1][c] * g[c];
  }
  for (int c = 0; c < 3; ++c) {
    double logSum = 0.0;
    for (const auto& v : e) logSum += std::log(v[c]);
    const double gm = std::exp(logSum / N);
    for (auto& v : e) v[c] /= gm;
  }
  return e;
}

std::vector<cv::Vec3d> estimateExposureToMedian(const std::vector<WarpedFrame>& frames, int reference,
                                                cv::Size mosaic_size, int stride, int iterations) {
  std::vector<cv::Vec3d> e = estimateExposure(frames, reference);
  const int N = static_cast<int>(frames.size());
  if (N < 3 || stride < 1) return e;
  const int C = frames[0].image.channels();
  std::vector<std::vector<float>> ratios(static_cast<std::size_t>(N * 3));
  std::vector<float> vals(static_cast<std::size_t>(N));
  std::vector<int> who;
  std::vector<float> raw(static_cast<std::size_t>(N * 3));
  for (int it = 0; it < iterations; ++it) {
    for (auto& r : ratios) r.clear();
    for (int y = stride / 2; y < mosaic_size.height; y += stride) {
      for (int x = stride / 2; x < mosaic_size.width; x += stride) {
        who.clear();
        for (int t = 0; t < N; ++t) {
          const WarpedFrame& f = frames[t];
          const int lx = x - f.roi.x, ly = y - f.roi.y;
          if (lx < 0 || ly < 0 || lx >= f.roi.width || ly >= f.roi.height) continue;
          if (!f.mask.ptr<unsigned char>(ly)[lx]) continue;
          const unsigned char* px = f.image.ptr<unsigned char>(ly) + lx * C;
          for (int c = 0; c < 3; ++c) raw[who.size() * 3 + c] = px[C == 1 ? 0 : c];
          who.push_back(t);
        }
        const int n = static_cast<int>(who.size());
        if (n < 3) continue;  // no consensus of two
        for (int c = 0; c < 3; ++c) {
          for (int i = 0; i < n; ++i) vals[i] = raw[i * 3 + c] / static_cast<float>(e[who[i]][c]);
          std::nth_element(vals.begin(), vals.begin() + n / 2, vals.begin() + n);
          const float m = vals[n / 2];
          if (m < 16.f || m > 240.f) continue;
          for (int i = 0; i < n; ++i) {
            const float v = raw[i * 3 + c];
            if (v >= 16.f && v <= 240.f) ratios[static_cast<std::size_t>(who[i] * 3 + c)].push_back(v / m);
          }
        }
      }
    }
    std::vector<cv::Vec3d> next = e;
    for (int t = 0; t < N; ++t)
      for (int c = 0; c < 3; ++c) {
        auto& r = ratios[static_cast<std::size_t>(t * 3 + c)];
        if (r.size() < 200) continue;
        std::nth_element(r.begin(), r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2), r.end());
        const double g = r[r.size() / 2];
        if (g > 0.5 && g < 2.0) next[t][c] = g;
      }
    for (int c = 0; c < 3; ++c) {
      double logSum = 0.0;
      for (const auto& v : next) logSum += std::log(v[c]);
      const double gm = std::exp(logSum / N);
      for (auto& v : next) v[c] /= gm;
    }
    e = next;
  }
  if (C == 1)
    for (auto& v : e) v[1] = v[2] = v[0];
  return e;
}

void compensateExposure(WarpedFrame& frame, const cv::Vec3d& exposure) {
  if (frame.image.empty()) return;
  cv::multiply(frame.image, cv::Scalar(1.0 / exposure[0], 1.0 / exposure[1], 1.0 / exposure[2]),
               frame.image);
}

}  // namespace fl::mosaic
