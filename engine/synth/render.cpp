#include "engine/synth/render.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/rng.h"

namespace fl::synth {

cv::Matx33d rotationYawPitchRoll(double yaw, double pitch, double roll) {
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  const double cp = std::cos(pitch), sp = std::sin(pitch);
  const double cr = std::cos(roll), sr = std::sin(roll);
  const cv::Matx33d Ry(cy, 0, sy, 0, 1, 0, -sy, 0, cy);
  const cv::Matx33d Rx(1, 0, 0, 0, cp, -sp, 0, sp, cp);
  const cv::Matx33d Rz(cr, -sr, 0, sr, cr, 0, 0, 0, 1);
  return Rz * Rx * Ry;
}

geometry::Homography planeToImage(const PinholeCamera& cam, double depth, cv::Point2d origin,
                              double pixels_per_metre) {
  const cv::Matx33d P(1, 0, -cam.C[0], 0, 1, -cam.C[1], 0, 0, depth - cam.C[2]);
  const double s = 1.0 / pixels_per_metre;
  const cv::Matx33d A(s, 0, origin.x, 0, s, origin.y, 0, 0, 1);
  return geometry::normalized(cam.K * cam.R * P * A);
}

cv::Mat renderPlane(const cv::Mat& texture, const geometry::Homography& H, cv::Size size) {
  cv::Mat out;
  cv::warpPerspective(texture, out, cv::Mat(H), size, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

void compositeSprite(cv::Mat& canvas, cv::Mat& coverage, const Sprite& sprite,
                     const geometry::Homography& H) {
  // Only the sprite's footprint is warped (its bounding box in the image), for speed.
  const cv::Rect2d b = geometry::mappedBounds(H, sprite.alpha.size());
  const cv::Rect roi = cv::Rect(static_cast<int>(std::floor(b.x)) - 1,
                                static_cast<int>(std::floor(b.y)) - 1,
                                static_cast<int>(std::ceil(b.width)) + 3,
                                static_cast<int>(std::ceil(b.height)) + 3) &
                       cv::Rect(0, 0, canvas.cols, canvas.rows);
  if (roi.empty()) return;
  const geometry::Homography Hroi = geometry::translation(-roi.x, -roi.y) * H;
  cv::Mat color, alpha;
  cv::warpPerspective(sprite.premultiplied, color, cv::Mat(Hroi), roi.size(), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::warpPerspective(sprite.alpha, alpha, cv::Mat(Hroi), roi.size(), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::Mat dst = canvas(roi);
  cv::Mat cov = coverage(roi);
  for (int y = 0; y < roi.height; ++y) {
    auto* d = dst.ptr<cv::Vec3f>(y);
    auto* c = cov.ptr<float>(y);
    const auto* s = color.ptr<cv::Vec3f>(y);
    const auto* a = alpha.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      const float al = std::clamp(a[x], 0.0f, 1.0f);
      if (al <= 0.0f) continue;
      d[x] = d[x] * (1.0f - al) + s[x];
      c[x] = 1.0f - (1.0f - c[x]) * (1.0f - al);
    }
  }
}

cv::Mat valueNoise(cv::Size size, double cell, int octaves, std::uint64_t seed) {
  Rng rng(seed);
  cv::Mat acc(size, CV_32F, cv::Scalar(0));
  double amp = 1.0, total = 0.0;
  for (int o = 0; o < octaves; ++o) {
    const int gw = std::max(2, static_cast<int>(std::ceil(size.width / cell)) + 2);
    const int gh = std::max(2, static_cast<int>(std::ceil(size.height / cell)) + 2);
    cv::Mat grid(gh, gw, CV_32F);
    for (int y = 0; y < gh; ++y)
      for (int x = 0; x < gw; ++x) grid.at<float>(y, x) = static_cast<float>(rng.uniform(-1, 1));
    cv::Mat up;
    cv::resize(grid, up, cv::Size(static_cast<int>(gw * cell), static_cast<int>(gh * cell)), 0, 0,
               cv::INTER_CUBIC);
    acc += up(cv::Rect(0, 0, size.width, size.height)) * amp;
    total += amp;
    amp *= 0.5;
    cell = std::max(1.0, cell * 0.5);
  }
  acc /= total;
  return acc;
}

cv::Mat toBgr8(const cv::Mat& image) {
  cv::Mat out;
  image.convertTo(out, CV_8U);  // saturate_cast rounds and clamps
  return out;
}

}  // namespace fl::synth
