// Direct registration of every frame to the reference frame (mosaic::registerSequence,
// RegistrationOptions::direct_to_reference) and the absolute part of the Ω threshold
// (mosaic::pollutionFloor): on synthetic ground truth.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/registration.h"
#include "engine/synth/sequence.h"
#include "tests/engine/mosaic/sequence_frames.h"

namespace {

using namespace fl;

synth::SyntheticSequence sequence(std::uint64_t seed, int frames) {
  return test::smallSequence(seed, frames, {360, 240}, /*occluders=*/2);
}

// Largest corner error of the kept frames against the truth, relative to the reference.
double worstError(const mosaic::SequenceRegistration& reg, const synth::SyntheticSequence& s) {
  const int refInput = reg.kept[static_cast<std::size_t>(reg.reference)];
  double worst = 0.0;
  for (std::size_t i = 0; i < reg.kept.size(); ++i) {
    const int t = reg.kept[i];
    const geometry::Homography truth = s.frames[static_cast<std::size_t>(refInput)].to_mosaic.inv() *
                                   s.frames[static_cast<std::size_t>(t)].to_mosaic;
    worst = std::max(worst, geometry::cornerDistance(reg.to_reference[i], truth, s.frames[0].image.size()));
  }
  return worst;
}

TEST(DirectRegistration, FramesArePinnedToTheReferenceAndNoWorseThanTheChain) {
  const auto s = sequence(5, 10);
  mosaic::RegistrationOptions o;
  o.direct_to_reference = false;
  const auto chain = mosaic::registerSequence(test::framesOf(s), test::namesOf(s), o, JobContext());
  o.direct_to_reference = true;
  const auto direct = mosaic::registerSequence(test::framesOf(s), test::namesOf(s), o, JobContext());
  ASSERT_EQ(direct.kept.size(), 10u);
  EXPECT_TRUE(direct.dropped.empty());
  // The frames that overlap the reference frame enough are registered to it directly.
  EXPECT_GE(direct.direct_registered, 4);
  ASSERT_EQ(direct.direct_shift_px.size(), direct.kept.size());
  EXPECT_LT(direct.direct_shift_px[static_cast<std::size_t>(direct.reference)], 0.0);
  const double e0 = worstError(chain, s), e1 = worstError(direct, s);
  EXPECT_LT(e1, 2.0) << "chain " << e0;
  EXPECT_LT(e1, e0 + 0.5);
}

// The end frames of a long walk barely overlap the reference frame (here: below the required
// overlap), so the reference cannot anchor them; their anchored neighbours can. They are then
// pinned to the reference frame's plane through those neighbours, and no worse than the chain.
TEST(DirectRegistration, EndFramesAreAnchoredThroughTheirAnchoredNeighbours) {
  const auto s = sequence(5, 12);
  mosaic::RegistrationOptions o;
  o.direct_min_overlap = 0.45;
  o.max_unanchored_perspective = 0.0;  // keep every frame, to compare
  o.anchor_to_neighbours = false;
  const auto alone = mosaic::registerSequence(test::framesOf(s), test::namesOf(s), o, JobContext());
  o.anchor_to_neighbours = true;
  const auto through = mosaic::registerSequence(test::framesOf(s), test::namesOf(s), o, JobContext());
  ASSERT_EQ(through.kept.size(), 12u);
  EXPECT_EQ(alone.direct_via_neighbour, 0);
  EXPECT_GE(through.direct_via_neighbour, 2);
  EXPECT_EQ(through.direct_registered, alone.direct_registered + through.direct_via_neighbour);
  // Every frame but the reference is anchored, one way or the other.
  int anchored = 0;
  for (double d : through.direct_shift_px) anchored += d >= 0.0;
  EXPECT_EQ(anchored, 11);
  const double e0 = worstError(alone, s), e1 = worstError(through, s);
  EXPECT_LT(e1, 2.0) << "without " << e0;
  EXPECT_LT(e1, e0 + 0.5);
}

TEST(DirectRegistration, BadOptionsAreErrors) {
  mosaic::RegistrationOptions o;
  o.direct_max_shift = 0.0;
  EXPECT_THROW(o.Check(), OptionError);
  o = {};
  o.direct_reproj_px = -1.0;
  EXPECT_THROW(o.Check(), OptionError);
  o = {};
  o.max_unanchored_perspective = 0.5;
  EXPECT_THROW(o.Check(), OptionError);
  o.max_unanchored_perspective = 0.0;  // off
  EXPECT_NO_THROW(o.Check());
  o.max_skip_deviation = -0.1;
  EXPECT_THROW(o.Check(), OptionError);
}

// A wall with a vertical edge: its MAD is shift x gradient at the edge (misregistration) and
// small noise elsewhere; a blob on the flat wall has a large MAD (an occluder). The mean rule
// flags the edge; with the floor only the blob is left.
TEST(PollutionFloor, EdgesOfAMisregisteredWallAreToleratedOccludersAreNot) {
  const cv::Size size(200, 120);
  cv::Mat median(size, CV_8UC3, cv::Scalar(90, 110, 130));
  median(cv::Rect(100, 0, 100, 120)).setTo(cv::Scalar(30, 40, 50));
  cv::GaussianBlur(median, median, {0, 0}, 1.0);
  cv::Mat mad(size, CV_32F);
  cv::RNG rng(7);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) mad.at<float>(y, x) = static_cast<float>(3.0 + rng.uniform(0.0, 2.0));
  // 1 px of misregistration across the edge (columns 98-101): MAD ~ gradient summed over channels.
  for (int y = 0; y < size.height; ++y)
    for (int x = 98; x <= 101; ++x) mad.at<float>(y, x) = 60.0f;
  cv::Mat cov(size, CV_8U, cv::Scalar(10));
  mad(cv::Rect(30, 40, 20, 20)).setTo(150.0f);  // occluder on the flat wall

  mosaic::PollutionOptions po;
  const mosaic::Pollution plain = mosaic::pollutionMask(mad, cov, po);
  EXPECT_GT(cv::countNonZero(plain.mask(cv::Rect(97, 0, 6, 120))), 300);
  const mosaic::PollutionFloor f = mosaic::pollutionFloor(median, mad, cov, 3.0, 1.0);
  EXPECT_GT(f.noise, 3.0);
  EXPECT_LT(f.noise, 5.0);
  const mosaic::Pollution floored = mosaic::pollutionMask(mad, cov, po, f.floor);
  EXPECT_EQ(cv::countNonZero(floored.mask(cv::Rect(97, 0, 6, 120))), 0);
  EXPECT_GT(cv::countNonZero(floored.mask(cv::Rect(30, 40, 20, 20))), 300);
  EXPECT_LT(floored.polluted_fraction, plain.polluted_fraction);
  EXPECT_THROW(mosaic::pollutionFloor(median, mad, cov, -1.0, 1.0), OptionError);
}

}  // namespace
