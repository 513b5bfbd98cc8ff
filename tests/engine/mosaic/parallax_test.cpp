// Parallax-aware Ω (engine/mosaic/parallax): on a plane-stabilised synthetic walk, a recess
// behind the facade plane (static, its parallax along the camera's motion) is released from
// the MAD's Ω; an occluder that moves on its own and a static one in front of the plane (its
// parallax against the camera's motion) stay in it.
#include <gtest/gtest.h>

#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/mosaic/parallax.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/timeline.h"
#include "engine/mosaic/warp.h"

namespace {

using namespace fl;

// Smooth colour texture (what a flow can follow), values about 128 ± 60.
cv::Mat texture(cv::Size size, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat n(size, CV_32FC3);
  rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(1));
  cv::GaussianBlur(n, n, {0, 0}, 2.5);
  cv::Mat out;
  n.convertTo(out, CV_8UC3, 160.0, 128.0);
  return out;
}

cv::Mat shifted(const cv::Mat& img, cv::Point2f d) {
  const cv::Matx23d T(1, 0, d.x, 0, 1, d.y);
  cv::Mat out;
  cv::warpAffine(img, out, T, img.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

double share(const cv::Mat& mask, const cv::Rect& r) {
  return double(cv::countNonZero(mask(r))) / r.area();
}

struct Scene {
  std::vector<mosaic::WarpedFrame> warped;
  std::vector<geometry::Homography> to_mosaic;
  cv::Rect recess{180, 60, 120, 140};   // behind the plane, k = +0.25
  cv::Rect mover{40, 80, 90, 140};      // jumps up and down by itself in 7 of 9 frames
  cv::Rect tree{360, 40, 80, 140};      // in front of the plane, k = -0.3 (at the reference)
  cv::Size size{480, 300};
  int reference = 4;
};

Scene makeScene() {
  Scene s;
  const cv::Mat plane = texture(s.size, 1), rec = texture(s.size, 2), occ = texture(s.size, 3),
                bark = texture(s.size, 4);
  cv::RNG rng(5);
  for (int t = 0; t < 9; ++t) {
    const cv::Point2f c(12.0f * float(t - s.reference), 0.0f);  // the camera walks to the right
    cv::Mat f = plane.clone();
    shifted(rec, 0.25f * c)(s.recess).copyTo(f(s.recess));
    if (t < 7) {
      const cv::Point2f jump(0.0f, float(rng.uniform(-9, 10)));
      shifted(occ, jump)(s.mover).copyTo(f(s.mover));
    }
    const cv::Point2f front = -0.3f * c;
    const cv::Rect at = cv::Rect(s.tree.tl() + cv::Point(cvRound(front.x), 0), s.tree.size()) &
                        cv::Rect({0, 0}, s.size);
    shifted(bark, front)(at).copyTo(f(at));
    cv::Mat noise(s.size, CV_16SC3);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(2));
    cv::Mat f16;
    f.convertTo(f16, CV_16SC3);
    f16 += noise;
    f16.convertTo(f, CV_8UC3);
    mosaic::WarpedFrame w;
    w.roi = cv::Rect({0, 0}, s.size);
    w.image = f;
    w.mask = cv::Mat(s.size, CV_8U, cv::Scalar(255));
    s.warped.push_back(w);
    // The frame's footprint moved by c on the plane (what the registration found).
    s.to_mosaic.push_back(geometry::translation(c.x, c.y));
  }
  return s;
}

TEST(ParallaxOmega, RecessBehindThePlaneIsReleasedOccludersStay) {
  const Scene s = makeScene();
  const mosaic::MedianMad mm = mosaic::medianMadMosaic(s.warped, s.size, JobContext());
  mosaic::PollutionOptions po;
  const mosaic::Pollution pol = mosaic::pollutionMask(mm.mad, mm.coverage, po);
  // The inner parts (the edges mix with the plane's parallax-free texture).
  const auto inner = [](const cv::Rect& r) { return cv::Rect(r.x + 14, r.y + 10, r.width - 28, r.height - 20); };
  // The MAD flags all three: the recess's parallax is pollution to §4.1.2's rule.
  EXPECT_GT(share(pol.mask, inner(s.recess)), 0.7);
  EXPECT_GT(share(pol.mask, inner(s.mover)), 0.9);
  EXPECT_GT(share(pol.mask, inner(s.tree)), 0.5);

  const mosaic::ParallaxOmega px =
      mosaic::parallaxOmega(s.warped, mm.median, mm.coverage, pol.mask, pol.threshold, s.to_mosaic,
                            s.reference, s.size, -1, po.majority_size, mosaic::ParallaxOptions{}, 1ll << 30,
                            JobContext());
  std::printf("[ PARALLAX   ] MAD Ω: recess %.2f mover %.2f tree %.2f; revised: %.2f %.2f %.2f; Ω %.3f -> %.3f\n",
              share(pol.mask, inner(s.recess)), share(pol.mask, inner(s.mover)), share(pol.mask, inner(s.tree)),
              share(px.mask, inner(s.recess)), share(px.mask, inner(s.mover)), share(px.mask, inner(s.tree)),
              pol.polluted_fraction, px.polluted_fraction);
  EXPECT_LT(share(px.mask, inner(s.recess)), 0.1) << "the recess is static structure behind the plane";
  EXPECT_GT(share(px.mask, inner(s.mover)), 0.9) << "what moves by itself stays Ω";
  EXPECT_GT(share(px.mask, inner(s.tree)), 0.8) << "static structure in front stays (or becomes) Ω";
  EXPECT_GT(px.removed_behind, 0.03);
  EXPECT_LT(px.polluted_fraction, pol.polluted_fraction);
  // The plane itself (away from the three regions) stays Φ.
  cv::Mat plane(s.size, CV_8U, cv::Scalar(255));
  for (const cv::Rect& r : {s.recess, s.mover, s.tree})
    plane(cv::Rect(r.x - 25, r.y - 10, r.width + 50, r.height + 20) & cv::Rect({0, 0}, s.size)).setTo(0);
  EXPECT_LT(double(cv::countNonZero(px.mask & plane)) / cv::countNonZero(plane), 0.02);

  // The same flows under a budget too small for them: a BudgetError before allocation.
  EXPECT_THROW(mosaic::parallaxOmega(s.warped, mm.median, mm.coverage, pol.mask, pol.threshold, s.to_mosaic,
                                     s.reference, s.size, -1, po.majority_size, mosaic::ParallaxOptions{},
                                     1 << 20, JobContext()),
               BudgetError);
}

TEST(ParallaxOmega, OptionsAreChecked) {
  mosaic::ParallaxOptions o;
  o.static_share = 0.0;
  EXPECT_THROW(o.Check(), OptionError);
  o = {};
  o.add_front_px = 0.5 * o.front_px;
  EXPECT_THROW(o.Check(), OptionError);
}

}  // namespace
