// Rectification (engine/geometry/rectify.h) and lattice discovery under perspective, on
// synthetic facade photographs with a known rectifying homography and window quads.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/geometry/rectify.h"
#include "engine/lattice/lattice.h"
#include "engine/synth/facade_scene.h"

namespace fl::lattice {
namespace {

double polyIoU(const std::array<cv::Point2d, 4>& q1, const std::array<cv::Point2d, 4>& q2) {
  std::vector<cv::Point2f> a, b, inter;
  for (const auto& p : q1) a.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  for (const auto& p : q2) b.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  const double i = cv::intersectConvexConvex(a, b, inter, true);
  const double u = std::abs(cv::contourArea(a)) + std::abs(cv::contourArea(b)) - i;
  return u > 0 ? i / u : 0.0;
}

double windowF1(const synth::FacadeScene& scene, const LatticeResult& r) {
  int tp = 0;
  std::vector<char> used(scene.windows.size(), 0);
  for (const auto& w : r.windows)
    for (std::size_t k = 0; k < scene.windows.size(); ++k)
      if (!used[k] && polyIoU(w.quad, scene.windows[k].corners) >= 0.5) {
        used[k] = 1;
        ++tp;
        break;
      }
  const double p = r.windows.empty() ? 0 : double(tp) / r.windows.size();
  const double rc = double(tp) / scene.windows.size();
  return p + rc > 0 ? 2 * p * rc / (p + rc) : 0.0;
}

// Scenes are shared between the tests (rendering one is the slow part).
const synth::FacadeScene& perspectiveScene(double deg, std::uint64_t seed) {
  static std::map<std::pair<double, std::uint64_t>, synth::FacadeScene> cache;
  auto it = cache.find({deg, seed});
  if (it != cache.end()) return it->second;
  synth::FacadeSceneOptions o;
  o.perspective_deg = deg;
  o.seed = seed;
  return cache.emplace(std::make_pair(deg, seed), synth::generateFacadeScene(o)).first->second;
}

// Window edges after rectification: the largest deviation from the axes over all windows, and
// the relative error of the windows' aspect ratio against the true rectified one.
struct RectError {
  double maxDeg = 0, meanDeg = 0, aspect = 0;
};
RectError rectError(const synth::FacadeScene& s, const geometry::Homography& H) {
  RectError e;
  for (const auto& w : s.windows) {
    const double d = geometry::maxAxisDeviationDeg(H, w.corners);
    e.maxDeg = std::max(e.maxDeg, d);
    e.meanDeg += d / s.windows.size();
    std::array<cv::Point2d, 4> m;
    for (int k = 0; k < 4; ++k) m[k] = geometry::mapPoint(H, w.corners[k]);
    const double width = 0.5 * (cv::norm(m[3] - m[0]) + cv::norm(m[2] - m[1]));
    const double height = 0.5 * (cv::norm(m[1] - m[0]) + cv::norm(m[2] - m[3]));
    const double truth = w.rectified.width / w.rectified.height;
    e.aspect = std::max(e.aspect, std::abs(width / height / truth - 1.0));
  }
  return e;
}

TEST(Rectify, AutomaticRectificationAlignsWindowEdgesWithTheAxes) {
  for (const auto& [deg, seed] : std::vector<std::pair<double, std::uint64_t>>{{-25, 3}, {25, 4}, {35, 5}}) {
    const synth::FacadeScene& s = perspectiveScene(deg, seed);
    const RectError before = rectError(s, geometry::Homography::eye());
    const geometry::Rectification r = geometry::estimateRectification(s.image);
    const RectError after = rectError(s, r.H);
    const RectError truth = rectError(s, s.rectify);
    std::printf("[rectify %+3.0f deg] segments %d (h %d, v %d) %s f %.0f px: window edges off-axis max %.2f "
                "mean %.2f deg (unrectified %.2f), aspect error %.1f%% (truth H %.2f deg)\n",
                deg, r.segments, r.inliers_horizontal, r.inliers_vertical, r.metric ? "metric" : "affine",
                r.focal_px, after.maxDeg, after.meanDeg, before.maxDeg, 100 * after.aspect, truth.maxDeg);
    // Measured: max 0.07 / 0.69 / 1.06 deg, mean 0.04 / 0.35 / 0.63 deg at -25 / 25 / 35 deg
    // (unrectified 7-11 deg); the horizontal vanishing point is within 0.02 deg, the error is
    // the vertical one (estimated finite, ~50 half-widths away, where the truth is at infinity).
    EXPECT_LT(after.maxDeg, 1.5) << deg;
    EXPECT_LT(after.meanDeg, 0.75) << deg;
    EXPECT_LT(after.maxDeg, 0.25 * before.maxDeg) << deg;
    if (r.metric) {
      EXPECT_LT(after.aspect, 0.15) << deg;
    }
    EXPECT_GT(r.size.area(), 0);
    EXPECT_LE(std::max(r.size.width, r.size.height), 2 * 800 + 1);
  }
}

// A yaw-only camera keeps the facade's vertical edges parallel: the vertical vanishing point is
// at infinity (w = 0), and a frontal view has both at infinity (H is then a scaling). A free
// least-squares fit put it at a finite, far point (~50 half-widths) and tilted the result.
TEST(Rectify, VanishingPointsAlreadyAtInfinityStayThere) {
  int atInfinity = 0;
  for (const auto& [deg, seed] : std::vector<std::pair<double, std::uint64_t>>{{0, 6}, {-25, 3}, {25, 4}, {35, 5}}) {
    const synth::FacadeScene& s = perspectiveScene(deg, seed);
    const geometry::Rectification r = geometry::estimateRectification(s.image);
    const RectError after = rectError(s, r.H);
    auto w = [](const cv::Vec3d& v) { return std::abs(v[2]) / std::hypot(v[0], v[1]); };
    std::printf("[rectify infinity %+3.0f deg] vertical vp |w|/|xy| %.3g (F %.1f, %d segs), horizontal %.3g "
                "(F %.1f, %d segs); off-axis max %.2f deg\n",
                deg, w(r.vp_vertical), r.convergence_F_vertical, r.inliers_vertical, w(r.vp_horizontal),
                r.convergence_F_horizontal, r.inliers_horizontal, after.maxDeg);
    atInfinity += r.vp_vertical[2] == 0.0;  // the truth: at infinity
    if (deg == 0) {
      EXPECT_EQ(r.vp_vertical[2], 0.0);
      EXPECT_EQ(r.vp_horizontal[2], 0.0);
      // Both at infinity: H keeps the (already axis-aligned) edges on the axes.
      EXPECT_LT(after.maxDeg, 0.3);
    } else {
      EXPECT_NE(r.vp_horizontal[2], 0.0) << deg;  // the horizontal edges converge
      EXPECT_LT(after.maxDeg, 1.0) << deg;
    }
  }
  // Measured: at infinity at 0, -25 and +35 deg (F 0.2, -0.1, -5.9); at +25 deg the vertical
  // segments give F 15.3 > 6.63 and the point stays finite (off-axis 0.69 deg; was 1.06 at +35).
  EXPECT_GE(atInfinity, 3);
}

TEST(Rectify, ManualFourPointsAndBadInput) {
  const synth::FacadeScene& s = perspectiveScene(25, 4);
  // The outer corners of the window grid: TL of the top-left window, BL of the bottom-left...
  const auto& w = s.windows;
  const int last = static_cast<int>(w.size()) - 1;
  const std::array<cv::Point2d, 4> c = {w[0].corners[0], w[static_cast<std::size_t>(last - s.cols + 1)].corners[1],
                                        w[static_cast<std::size_t>(last)].corners[2],
                                        w[static_cast<std::size_t>(s.cols - 1)].corners[3]};
  const geometry::Rectification r = geometry::rectificationFromCorners(s.image.size(), c);
  const RectError e = rectError(s, r.H);
  std::printf("[rectify manual 25 deg] window edges off-axis max %.2f mean %.2f deg\n", e.maxDeg, e.meanDeg);
  EXPECT_LT(e.maxDeg, 1.0);
  EXPECT_EQ(r.method, "manual");
  // Degenerate corners and blank walls are InputErrors with a message, not crashes.
  EXPECT_THROW(geometry::rectificationFromCorners(s.image.size(), {c[0], c[0], c[2], c[3]}), InputError);
  EXPECT_THROW(geometry::rectificationFromCorners(s.image.size(), {c[0], c[2], c[1], c[3]}), InputError);
  const cv::Mat blank(300, 400, CV_8UC3, cv::Scalar(120, 130, 140));
  try {
    geometry::estimateRectification(blank);
    FAIL() << "expected InputError";
  } catch (const InputError& e2) {
    EXPECT_NE(std::string(e2.what()).find("line segments"), std::string::npos) << e2.what();
  }
  // One family of lines only (horizontal stripes): no second vanishing point.
  cv::Mat stripes(300, 400, CV_8UC3, cv::Scalar(200, 200, 200));
  for (int y = 20; y < 300; y += 25) cv::rectangle(stripes, cv::Rect(10, y, 380, 8), cv::Scalar(40, 40, 40), -1);
  EXPECT_THROW(geometry::estimateRectification(stripes), InputError);
}

TEST(Rectify, LatticeOnPerspectiveAndRectifiedImages) {
  double sumP = 0, sumR = 0;
  int n = 0;
  for (const auto& [deg, seed] : std::vector<std::pair<double, std::uint64_t>>{{25, 4}}) {
    // Measured: F1 0.97 perspective / 1.00 rectified here, 0.93 / 1.00 at -25 deg (seed 3).
    const synth::FacadeScene& s = perspectiveScene(deg, seed);
    LatticeOptions o;
    o.mcmc.seed = seed;
    // The quad model on the perspective image, τ_θ = 0.3 (§5.3.1).
    const LatticeResult persp = discoverLattice(s.image, o);
    // Rectified automatically, τ_θ = 0.1; windows mapped back to the image.
    const geometry::Rectification rect = geometry::estimateRectification(s.image);
    const LatticeResult rectified = discoverLatticeRectified(s.image, rect, o);
    const double fP = windowF1(s, persp), fR = windowF1(s, rectified);
    std::printf("[lattice %+3.0f deg] perspective F1 %.2f (%zu windows), rectified F1 %.2f (%zu windows)\n", deg,
                fP, persp.windows.size(), fR, rectified.windows.size());
    ASSERT_TRUE(rectified.rectification.has_value());
    EXPECT_EQ(rectified.image_size, s.image.size());
    const auto j = toJson(rectified);
    EXPECT_EQ(j["rectification"]["H"].size(), 9u);
    sumP += fP;
    sumR += fR;
    ++n;
    EXPECT_GE(fP, 0.8) << deg;
    EXPECT_GE(fR, 0.9) << deg;
  }
  std::printf("[lattice perspective] mean F1 perspective %.2f rectified %.2f\n", sumP / n, sumR / n);
}

}  // namespace
}  // namespace fl::lattice
