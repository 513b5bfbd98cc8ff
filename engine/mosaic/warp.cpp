#include "engine/mosaic/warp.h"

#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

MosaicGeometry mosaicGeometry(const std::vector<geom::Homography>& to_reference, cv::Size frame_size,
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
    const cv::Rect2d b = geom::mappedBounds(H, frame_size);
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
  const geom::Homography T = geom::translation(g.offset.x, g.offset.y);
  for (const auto& H : to_reference) g.to_mosaic.push_back(geom::normalized(T * H));
  return g;
}

WarpedFrame warpFrame(const cv::Mat& frame, const geom::Homography& to_mosaic, cv::Size mosaic_size) {
  WarpedFrame wf;
  const cv::Rect2d b = geom::mappedBounds(to_mosaic, frame.size());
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
  const cv::Mat T(geom::translation(-wf.roi.x, -wf.roi.y) * to_mosaic);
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

}  // namespace fl::mosaic
