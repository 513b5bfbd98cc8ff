#include "engine/semantics/frame.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/geometry/homography.h"
#include "engine/semantics/completion.h"

namespace fl::semantics {

SemanticsFrame semanticsFrame(const cv::Mat& image, const std::vector<Quad>& quads,
                              const std::optional<geometry::Rectification>& rect) {
  SemanticsFrame f;
  f.rect = rect;
  f.image_size = image.size();
  f.image = rect ? geometry::warpRectified(image, *rect) : image;
  const cv::Rect2d frame(0, 0, f.image.cols, f.image.rows);
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const cv::Rect2d b = boundingBox(quadToFrame(quads[i], f));
    // In the image frame a box is kept as it is (a bad lattice is the stage's error to report).
    if (!rect) {
      f.boxes.push_back(b);
      f.source.push_back(static_cast<int>(i));
      continue;
    }
    const cv::Rect2d inside = b & frame;
    if (inside.area() > 0) {
      f.boxes.push_back(inside);
      f.source.push_back(static_cast<int>(i));
    }
  }
  return f;
}

cv::Mat maskToImage(const cv::Mat& mask, const SemanticsFrame& f) {
  if (!f.rect || mask.empty()) return mask;
  cv::Mat out;
  cv::warpPerspective(mask, out, cv::Mat(f.rect->H), f.image_size, cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                      cv::BORDER_CONSTANT, cv::Scalar(0));
  return out;
}

cv::Mat maskToFrame(const cv::Mat& mask, const SemanticsFrame& f) {
  if (!f.rect || mask.empty()) return mask;
  cv::Mat out;
  cv::warpPerspective(mask, out, cv::Mat(f.rect->H), f.image.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                      cv::Scalar(0));
  return out;
}

Quad quadToImage(const Quad& q, const SemanticsFrame& f) {
  if (!f.rect) return q;
  const cv::Matx33d Hi = f.rect->H.inv();
  Quad out;
  for (std::size_t c = 0; c < 4; ++c) out[c] = geometry::mapPoint(Hi, q[c]);
  return out;
}

Quad quadToFrame(const Quad& q, const SemanticsFrame& f) {
  if (!f.rect) return q;
  Quad out;
  for (std::size_t c = 0; c < 4; ++c) out[c] = geometry::mapPoint(f.rect->H, q[c]);
  return out;
}

cv::Rect rectToImage(const cv::Rect& r, const SemanticsFrame& f) {
  if (!f.rect) return r;
  const cv::Rect2d b = boundingBox(quadToImage(quadOf(cv::Rect2d(r)), f));
  const cv::Rect i(cv::Point(static_cast<int>(std::floor(b.x)), static_cast<int>(std::floor(b.y))),
                   cv::Point(static_cast<int>(std::ceil(b.br().x)), static_cast<int>(std::ceil(b.br().y))));
  return i & cv::Rect(0, 0, f.image_size.width, f.image_size.height);
}

}  // namespace fl::semantics
