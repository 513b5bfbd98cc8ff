// Dense alignment on the dominant plane (engine/mosaic/plane_align): frames registered a few
// pixels off the facade (what sparse chains leave on real walks) are brought back onto it, with
// the occluders of the synthetic walk in front (they are a minority of each timeline).
#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/mosaic/plane_align.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/timeline.h"
#include "engine/mosaic/warp.h"
#include "engine/synth/sequence.h"

namespace {

using namespace fl;

struct Walk {
  synth::SyntheticSequence s;
  std::vector<cv::Mat> frames;
  std::vector<geometry::Homography> truth, perturbed;
  std::vector<cv::Vec3d> gains;
  std::vector<mosaic::WarpedFrame> warped;
};

// The synthetic walk with every frame but the reference moved by up to ~3 px (a shift and a
// slight rotation about the frame centre), warped by those wrong homographies.
Walk perturbedWalk(double amount = 1.0, int width = 360, int height = 240) {
  Walk u;
  synth::SequenceOptions so;
  so.frames = 8;
  so.width = width;
  so.height = height;
  so.seed = 7;
  u.s = synth::generateSequence(so);
  const cv::Size size = u.s.frames[0].image.size();
  for (std::size_t t = 0; t < u.s.frames.size(); ++t) {
    const auto& f = u.s.frames[t];
    u.frames.push_back(f.image);
    u.truth.push_back(f.to_mosaic);
    u.gains.push_back(f.gain);
    geometry::Homography P = geometry::Homography::eye();
    if (static_cast<int>(t) != u.s.reference) {
      const double a = 0.004 * ((t % 2) ? 1.0 : -1.0);  // ~0.5 px at the corners
      const double cx = size.width / 2.0, cy = size.height / 2.0;
      const geometry::Homography R(std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1);
      P = geometry::translation(amount * (1.5 + 0.3 * double(t)), amount * (-1.2 + 0.2 * double(t))) *
          geometry::translation(cx, cy) * R *
          geometry::translation(-cx, -cy);
    }
    u.perturbed.push_back(geometry::normalized(f.to_mosaic * P));
    u.warped.push_back(mosaic::warpFrame(f.image, u.perturbed.back(), u.s.mosaic_size));
    mosaic::compensateExposure(u.warped.back(), f.gain);
  }
  return u;
}

// Largest corner error of each frame relative to the reference frame (the consensus may move
// all frames together; only their agreement matters for the median).
double worstRelativeError(const std::vector<geometry::Homography>& H, const Walk& u) {
  const int ref = u.s.reference;
  double worst = 0.0;
  for (std::size_t t = 0; t < H.size(); ++t) {
    const geometry::Homography ours = H[static_cast<std::size_t>(ref)].inv() * H[t];
    const geometry::Homography truth = u.truth[static_cast<std::size_t>(ref)].inv() * u.truth[t];
    worst = std::max(worst, geometry::cornerDistance(ours, truth, u.frames[0].size()));
  }
  return worst;
}

double meanMad(const std::vector<mosaic::WarpedFrame>& warped, cv::Size size) {
  const mosaic::MedianMad mm = mosaic::medianMadMosaic(warped, size, JobContext());
  return cv::mean(mm.mad, mm.coverage > 0)[0];
}

TEST(PlaneAlign, FramesAFewPixelsOffThePlaneAreBroughtBack) {
  Walk u = perturbedWalk();
  const double before = worstRelativeError(u.perturbed, u);
  ASSERT_GT(before, 2.0);
  const double madBefore = meanMad(u.warped, u.s.mosaic_size);
  const mosaic::PlaneAlignResult r = mosaic::alignToDominantPlane(
      u.warped, u.frames, u.perturbed, u.gains, u.s.mosaic_size, mosaic::PlaneAlignOptions{}, 0, JobContext());
  ASSERT_EQ(r.to_mosaic.size(), u.frames.size());
  EXPECT_GE(r.corrected, static_cast<int>(u.frames.size()) - 2);
  const double after = worstRelativeError(r.to_mosaic, u);
  // At half the size of these 360x240 frames (the alignment scale) a few tenths of a pixel.
  EXPECT_LT(after, 1.0) << "before " << before;
  EXPECT_LT(after, 0.2 * before);
  // The re-warped frames agree better: the mean MAD (what the mean threshold of Ω follows) drops.
  const double madAfter = meanMad(u.warped, u.s.mosaic_size);
  EXPECT_LT(madAfter, 0.8 * madBefore) << madBefore << " -> " << madAfter;
  EXPECT_GT(r.region_fraction, 0.2);
}

TEST(PlaneAlign, AlignedFramesStayPut) {
  Walk u = perturbedWalk();
  // The true homographies: nothing to correct beyond interpolation noise.
  for (std::size_t t = 0; t < u.frames.size(); ++t) {
    u.warped[t] = mosaic::warpFrame(u.frames[t], u.truth[t], u.s.mosaic_size);
    mosaic::compensateExposure(u.warped[t], u.gains[t]);
  }
  const mosaic::PlaneAlignResult r = mosaic::alignToDominantPlane(
      u.warped, u.frames, u.truth, u.gains, u.s.mosaic_size, mosaic::PlaneAlignOptions{}, 0, JobContext());
  EXPECT_LT(worstRelativeError(r.to_mosaic, u), 0.6);
}

TEST(PlaneAlign, BadInputIsAClearError) {
  Walk u = perturbedWalk();
  mosaic::PlaneAlignOptions o;
  o.scale = 0.0;
  EXPECT_THROW(o.Check(), OptionError);
  std::vector<cv::Vec3d> fewGains(2, cv::Vec3d(1, 1, 1));
  EXPECT_THROW(mosaic::alignToDominantPlane(u.warped, u.frames, u.perturbed, fewGains, u.s.mosaic_size,
                                            mosaic::PlaneAlignOptions{}, 0, JobContext()),
               InputError);
  // A budget below what the scaled frames need: refused before allocating.
  EXPECT_THROW(mosaic::alignToDominantPlane(u.warped, u.frames, u.perturbed, u.gains, u.s.mosaic_size,
                                            mosaic::PlaneAlignOptions{}, 1000, JobContext()),
               BudgetError);
}

}  // namespace

namespace {

using namespace fl;

// Four frames of a vertical edge, two shifted a pixel left and two a pixel right (a slight
// misregistration), with an occluder of two different colours in two of them on the flat part.
std::vector<mosaic::WarpedFrame> edgeFrames() {
  std::vector<mosaic::WarpedFrame> fs;
  const int shifts[4] = {-1, -1, 1, 1};
  for (int t = 0; t < 4; ++t) {
    mosaic::WarpedFrame f;
    f.roi = cv::Rect(0, 0, 40, 40);
    f.image = cv::Mat(40, 40, CV_8UC3, cv::Scalar::all(200));
    f.image(cv::Rect(0, 0, 20 + shifts[t], 40)).setTo(cv::Scalar::all(50));
    if (t < 2) f.image(cv::Rect(28, 4, 12, 14)).setTo(cv::Scalar::all(t == 0 ? 20 : 90));
    f.mask = cv::Mat(40, 40, CV_8U, cv::Scalar(255));
    fs.push_back(f);
  }
  return fs;
}

TEST(TolerantMad, MisregisteredEdgesAreToleratedOccludersAreNot) {
  const auto fs = edgeFrames();
  const mosaic::MedianMad mm = mosaic::medianMadMosaic(fs, {40, 40}, JobContext());
  const cv::Mat tol = mosaic::tolerantMad(fs, mm.median, mm.coverage, 2, JobContext());
  // At the edge the plain MAD is large (half the frames on each side), the tolerant one nil.
  EXPECT_GT(mm.mad.at<float>(30, 19), 100.0f);
  EXPECT_NEAR(tol.at<float>(30, 19), 0.0f, 1e-3);
  EXPECT_NEAR(tol.at<float>(30, 20), 0.0f, 1e-3);
  // Inside the occluder: both see the same spread.
  EXPECT_GT(mm.mad.at<float>(10, 34), 100.0f);
  EXPECT_NEAR(tol.at<float>(10, 34), mm.mad.at<float>(10, 34), 3.0f);
  // Radius 0 is the plain MAD; a bad radius is an option error.
  const cv::Mat zero = mosaic::tolerantMad(fs, mm.median, mm.coverage, 0, JobContext());
  EXPECT_LE(cv::norm(zero, mm.mad, cv::NORM_INF), 1.6);
  EXPECT_THROW(mosaic::tolerantMad(fs, mm.median, mm.coverage, 11, JobContext()), OptionError);
}

}  // namespace
