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
  EXPECT_THROW(segmentWall(f.image, {f.windows[0]}, WallOptions()), InputError);
  EXPECT_THROW(segmentWall(f.image, {cv::Rect2d(2000, 10, 20, 20), cv::Rect2d(2100, 10, 20, 20)}, WallOptions()),
               InputError);
  EXPECT_THROW(segmentWall(cv::Mat(), f.windows, WallOptions()), InputError);
  WallOptions o;
  o.max_components = 0;
  EXPECT_THROW(segmentWall(f.image, f.windows, o), OptionError);
}

}  // namespace
}  // namespace fl::semantics
