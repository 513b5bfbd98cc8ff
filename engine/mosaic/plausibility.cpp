#include "engine/mosaic/plausibility.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

void PlausibilityOptions::Check() const {
  require(max_pair_area_ratio > 1.0, "max_pair_area_ratio", "must be > 1");
  require(max_pair_rotation_deg > 0.0 && max_pair_rotation_deg <= 180.0, "max_pair_rotation_deg",
          "must be in (0, 180] degrees");
  require(max_pair_shift > 0.0, "max_pair_shift", "must be > 0 frame diagonals");
  require(max_chain_area_ratio > 1.0, "max_chain_area_ratio", "must be > 1");
  require(max_chain_bounds_ratio > 1.0, "max_chain_bounds_ratio", "must be > 1");
  require(max_chain_rotation_deg > 0.0 && max_chain_rotation_deg <= 180.0,
          "max_chain_rotation_deg", "must be in (0, 180] degrees");
  require(max_perspective_ratio > 1.0, "max_perspective_ratio", "must be > 1");
}

namespace {

std::string fmt(const char* f, double a, double b = 0.0) {
  char buf[200];
  std::snprintf(buf, sizeof buf, f, a, b);
  return buf;
}

struct Quad {
  std::vector<cv::Point2d> q;  // mapped corners TL, TR, BR, BL
  double w_min = 0.0, w_max = 0.0;
  bool in_front = true;
};

Quad mapCorners(const geometry::Homography& H, cv::Size size) {
  Quad r;
  const double W = size.width, Hh = size.height;
  const cv::Point2d c[4] = {{0, 0}, {W, 0}, {W, Hh}, {0, Hh}};
  r.w_min = 1e300;
  r.w_max = -1e300;
  for (const auto& p : c) {
    const double w = H(2, 0) * p.x + H(2, 1) * p.y + H(2, 2);
    r.w_min = std::min(r.w_min, w);
    r.w_max = std::max(r.w_max, w);
    if (!(w > 1e-9) || !std::isfinite(w)) r.in_front = false;
    r.q.push_back(geometry::mapPoint(H, p));
  }
  return r;
}

// Common checks: in front of the camera, finite, convex, not mirrored, projective terms,
// area ratio, rotation. Empty when fine.
std::string shapeProblem(const geometry::Homography& Hin, cv::Size size, double max_area, double max_rot,
                         double max_persp, const char* relative) {
  const geometry::Homography H = geometry::normalized(Hin);
  for (int k = 0; k < 9; ++k)
    if (!std::isfinite(H.val[k])) return "its homography is not finite";
  const Quad m = mapCorners(H, size);
  if (!m.in_front) return std::string("part of the frame maps behind the camera of ") + relative;
  std::vector<cv::Point2f> qf;
  for (const auto& p : m.q) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return "its homography maps a corner to infinity";
    qf.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  }
  if (!cv::isContourConvex(qf)) return std::string("its footprint in ") + relative + " is not a convex quadrilateral";
  const double signedArea = cv::contourArea(qf, true);
  // A mirror flips the orientation of the corners: compare with the unmapped frame's.
  const std::vector<cv::Point2f> frame = {{0.f, 0.f}, {float(size.width), 0.f},
                                          {float(size.width), float(size.height)}, {0.f, float(size.height)}};
  const double frameSigned = cv::contourArea(frame, true);
  if (signedArea * frameSigned <= 0.0) return std::string("its homography to ") + relative + " mirrors the frame";
  const double persp = m.w_max / m.w_min;
  if (persp > max_persp)
    return fmt("extreme projective terms (the homogeneous scale varies %.1fx across the frame)", persp);
  const double ratio = std::abs(signedArea) / std::abs(frameSigned);
  if (ratio > max_area || ratio < 1.0 / max_area)
    return fmt("its footprint is %.2fx the frame's area", ratio) + " in " + relative;
  // Rotation: the mapped top and left edges against the frame's axes.
  const double top = std::atan2(m.q[1].y - m.q[0].y, m.q[1].x - m.q[0].x);
  const double left = std::atan2(m.q[3].y - m.q[0].y, m.q[3].x - m.q[0].x) - M_PI / 2.0;
  auto wrap = [](double a) { return std::abs(std::remainder(a, 2.0 * M_PI)); };
  const double rot = std::max(wrap(top), wrap(left)) * 180.0 / M_PI;
  if (rot > max_rot) return fmt("it is rotated by %.0f degrees", rot) + " relative to " + relative;
  return {};
}

}  // namespace

std::string implausiblePair(const geometry::Homography& H, cv::Size size, const PlausibilityOptions& o) {
  std::string why = shapeProblem(H, size, o.max_pair_area_ratio, o.max_pair_rotation_deg,
                                 o.max_perspective_ratio, "its neighbour");
  if (!why.empty()) return why;
  const double diag = std::hypot(size.width, size.height);
  const double shift = geometry::cornerDistance(H, geometry::Homography::eye(), size) / diag;
  if (shift > o.max_pair_shift)
    return fmt("it moves by %.2f frame diagonals from its neighbour (a walk moves by less than a frame)", shift);
  return {};
}

std::string implausibleChain(const geometry::Homography& H, cv::Size size, const PlausibilityOptions& o) {
  std::string why = shapeProblem(H, size, o.max_chain_area_ratio, o.max_chain_rotation_deg,
                                 o.max_perspective_ratio, "the reference frame");
  if (!why.empty()) return why;
  const cv::Rect2d b = geometry::mappedBounds(H, size);
  const double ratio = b.area() / (double(size.width) * size.height);
  if (!(ratio <= o.max_chain_bounds_ratio))
    return fmt("its footprint's bounding box is %.1fx the frame's area (%.0f px wide)", ratio, b.width);
  return {};
}

}  // namespace fl::mosaic
