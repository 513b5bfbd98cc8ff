#include <chrono>
#include <cstdio>

#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/semantics/wall.h"
#include "tests/engine/semantics/semantics_fixture.h"

namespace fl::semantics {
namespace {

using testing::iou;
using testing::makeOccludedFacade;

TEST(Wall, MaskMatchesTheVisibleWall) {
  for (std::uint64_t seed : {3u, 5u}) {  // brick, plaster
    const auto f = makeOccludedFacade(seed, 2, 4);
    const auto t0 = std::chrono::steady_clock::now();
    const WallResult r = segmentWall(f.image, f.windows, WallOptions());
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const cv::Mat visible = f.scene.wall_mask & (f.occluded == 0);
    const double v = iou(r.mask, visible), full = iou(r.mask, f.scene.wall_mask), raw = iou(r.raw_mask, visible);
    std::printf("[ wall     ] seed %d (%s): IoU visible wall %.3f (raw %.3f), full wall %.3f; %zu components, %.0f ms\n",
                static_cast<int>(seed), f.scene.wall_style.c_str(), v, raw, full, r.gmm.size(), ms);
    EXPECT_GT(v, 0.9);
    // The extent: the bounding box of the true wall (roof edge to pavement, image-wide here).
    cv::Mat pts;
    cv::findNonZero(f.scene.wall_mask, pts);
    const cv::Rect truth = cv::boundingRect(pts);
    const double e = (r.extent & truth).area() / static_cast<double>((r.extent | truth).area());
    std::printf("[ wall     ] extent [%d %d %d %d] vs true wall box [%d %d %d %d]: IoU %.3f\n", r.extent.x, r.extent.y,
                r.extent.width, r.extent.height, truth.x, truth.y, truth.width, truth.height, e);
    EXPECT_GT(e, 0.9);
    for (const auto& w : f.windows) EXPECT_EQ((cv::Rect2d(r.extent) & w).area(), w.area());
  }
}

// Without a lattice (0 or 1 windows) the wall is still segmented: trained on the image centre,
// the extent read around the wall's centre of mass. The synthetic facade's wall covers most of
// the image, so the mask must still find most of it.
TEST(Wall, SegmentsWithoutALattice) {
  const auto f = makeOccludedFacade(5, 0, 0);
  for (const std::vector<cv::Rect2d>& windows : {std::vector<cv::Rect2d>{}, std::vector<cv::Rect2d>{f.windows[0]}}) {
    const WallResult r = segmentWall(f.image, windows, WallOptions());
    EXPECT_TRUE(r.centre_seed);
    EXPECT_FALSE(r.used_prior);
    const double v = iou(r.mask, f.scene.wall_mask);
    std::printf("[ wall     ] %zu window(s), centre seed: IoU wall %.3f, extent [%d %d %d %d]\n", windows.size(), v,
                r.extent.x, r.extent.y, r.extent.width, r.extent.height);
    EXPECT_GT(v, 0.7);
    EXPECT_GT(r.extent.area(), f.image.total() / 4);
  }
}

// A prior gates the colour clusters and accepts what it is sure of: where it says "not wall"
// (a strip of real wall, as a learned prior would say of a neighbour's wall of the same colour)
// the mask is empty, where it is sure of wall (a window's box) the mask is set, elsewhere the
// §6.3 colour model decides as without a prior.
TEST(Wall, PriorGatesAndAcceptsTheColourModel) {
  const auto f = makeOccludedFacade(5, 0, 0);
  const cv::Rect strip(0, f.image.rows / 2 - 10, f.image.cols / 3, 20);
  const cv::Rect window = cv::Rect(f.windows[3]);
  cv::Mat prior(f.image.size(), CV_32F, cv::Scalar(0.75f));
  prior(strip).setTo(0.05f);
  prior(window).setTo(0.97f);
  WallOptions o;
  o.cut_windows = false;
  o.prior_seed = 0.7, o.prior_floor = 0.3, o.prior_accept = 0.9;  // 0.75 lies between floor and accept
  const WallResult without = segmentWall(f.image, f.windows, o);
  const WallResult with = segmentWall(f.image, f.windows, o, JobContext(), prior);
  EXPECT_TRUE(with.used_prior);
  EXPECT_FALSE(without.used_prior);
  EXPECT_GT(cv::countNonZero(without.mask(strip) & f.scene.wall_mask(strip)), strip.area() / 4);
  EXPECT_LT(cv::countNonZero(with.mask(strip)), strip.area() / 100);  // the cleanup may close a few corners
  EXPECT_LT(cv::countNonZero(without.mask(window)), window.area() / 2);
  EXPECT_GT(cv::countNonZero(with.mask(window)), window.area() * 9 / 10);
  // Elsewhere (prior 0.75: between floor and accept) the colour model's answer is kept.
  cv::Mat rest(f.image.size(), CV_8U, cv::Scalar(255));
  rest(strip).setTo(0);
  rest(window).setTo(0);
  EXPECT_GT(iou(with.mask & rest, without.mask & rest), 0.95);
  EXPECT_THROW(segmentWall(f.image, f.windows, WallOptions(), JobContext(), cv::Mat(3, 3, CV_32F)), InputError);
}

// WallOptions::clip_to_extent: no wall outside the facade extent, and clipping only removes
// wall (a prior that accepts everything makes wall of the roof and the pavement too).
TEST(Wall, ClipToExtentKeepsTheWallInsideTheExtent) {
  const auto f = makeOccludedFacade(3, 2, 4);
  const cv::Mat prior(f.image.size(), CV_32F, cv::Scalar(0.95f));
  WallOptions o;
  const WallResult without = segmentWall(f.image, f.windows, o, JobContext(), prior);
  o.clip_to_extent = true;
  const WallResult clipped = segmentWall(f.image, f.windows, o, JobContext(), prior);
  cv::Mat outside(f.image.size(), CV_8U, cv::Scalar(255));
  outside(clipped.extent).setTo(0);
  EXPECT_EQ(cv::countNonZero(clipped.mask & outside), 0);
  EXPECT_EQ(cv::countNonZero(clipped.mask & ~without.mask), 0);
  EXPECT_GT(cv::countNonZero(clipped.mask), 0);
  for (const auto& w : f.windows) EXPECT_EQ((cv::Rect2d(clipped.extent) & w).area(), w.area());
}

// Per photo, an unsure prior is left out (WallOptions::prior_min_confidence): a map of 0.5
// everywhere has confidence 0, one of 0 and 1 confidence 1, and below the threshold the mask is
// §6.3's own; at or above it the prior gates as before.
TEST(Wall, UnsurePriorIsLeftOutPerPhoto) {
  const auto f = makeOccludedFacade(5, 0, 0);
  cv::Mat unsure(f.image.size(), CV_32F, cv::Scalar(0.55f)), sure(f.image.size(), CV_32F, cv::Scalar(1.0f));
  sure(cv::Rect(0, 0, f.image.cols / 4, f.image.rows)).setTo(0.0f);
  EXPECT_NEAR(priorConfidence(unsure), 0.1, 1e-6);
  EXPECT_NEAR(priorConfidence(sure), 1.0, 1e-6);
  WallOptions o;
  o.prior_min_confidence = 0.3;
  const WallResult thesis = segmentWall(f.image, f.windows, o);
  const WallResult a = segmentWall(f.image, f.windows, o, JobContext(), unsure);
  EXPECT_FALSE(a.used_prior);
  EXPECT_NEAR(a.prior_confidence, 0.1, 1e-6);
  EXPECT_EQ(cv::countNonZero(a.mask != thesis.mask), 0);
  const WallResult b = segmentWall(f.image, f.windows, o, JobContext(), sure);
  EXPECT_TRUE(b.used_prior);
  EXPECT_EQ(cv::countNonZero(b.mask(cv::Rect(0, 0, f.image.cols / 4 - 4, f.image.rows))), 0);  // gated off
  EXPECT_EQ(thesis.prior_confidence, -1);
  o.prior_min_confidence = 1.5;
  EXPECT_THROW(o.Check(), OptionError);
}

// Same seed, same mask and GMM (the EM's subsample and k-means++ start come from the seed).
TEST(Wall, DeterministicForASeed) {
  const auto f = makeOccludedFacade(5, 2, 4);
  WallOptions o;
  o.seed = 11;
  const WallResult a = segmentWall(f.image, f.windows, o), b = segmentWall(f.image, f.windows, o);
  EXPECT_EQ(cv::countNonZero(a.mask != b.mask), 0);
  ASSERT_EQ(a.gmm.size(), b.gmm.size());
  for (std::size_t i = 0; i < a.gmm.size(); ++i) EXPECT_EQ(a.gmm[i].mean, b.gmm[i].mean);
  EXPECT_EQ(a.bic, b.bic);
}

}  // namespace
}  // namespace fl::semantics

namespace fl::semantics {
namespace {

TEST(Wall, BadInputIsAClearError) {
  struct {
    cv::Mat image = cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 110, 160));
    std::vector<cv::Rect2d> windows = {cv::Rect2d(40, 40, 30, 50), cv::Rect2d(120, 40, 30, 50), cv::Rect2d(200, 40, 30, 50)};
  } f;
  EXPECT_NO_THROW(segmentWall(f.image, {f.windows[0]}, WallOptions()));  // no lattice: the image centre
  EXPECT_THROW(segmentWall(cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)), {}, WallOptions()), InputError);  // too small
  EXPECT_THROW(segmentWall(f.image, {cv::Rect2d(2000, 10, 20, 20), cv::Rect2d(2100, 10, 20, 20)}, WallOptions()),
               InputError);
  EXPECT_THROW(segmentWall(cv::Mat(), f.windows, WallOptions()), InputError);
  WallOptions o;
  o.max_components = 0;
  EXPECT_THROW(segmentWall(f.image, f.windows, o), OptionError);
}

}  // namespace
}  // namespace fl::semantics
