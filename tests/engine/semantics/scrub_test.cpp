#include <chrono>
#include <cstdio>


#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/semantics/scrub.h"
#include "tests/engine/semantics/semantics_fixture.h"

namespace fl::semantics {
namespace {

using testing::makeOccludedFacade;

TEST(Scrub, EveryMethodRaisesPsnrInTheOccludedTiles) {
  const auto f = makeOccludedFacade(3, 2, 6);
  double input = 0;
  std::map<std::string, double> got;
  for (ScrubMethod m : {ScrubMethod::Ppca, ScrubMethod::Pca, ScrubMethod::Rpca, ScrubMethod::Exemplar}) {
    ScrubOptions o;
    o.method = m;
    const auto t0 = std::chrono::steady_clock::now();
    const ScrubResult r = scrubFacade(f.image, f.windows, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const cv::Mat region = f.occluded & r.tiled;
    ASSERT_GT(cv::countNonZero(region), 2000);
    input = maskedPsnr(f.image, f.truth, region);
    got[toString(m)] = maskedPsnr(r.clean, f.truth, region);
    const cv::Mat clear = (f.occluded == 0) & r.tiled;
    const double outRecall = cv::countNonZero(r.outliers & region) / double(cv::countNonZero(region));
    const double outFalse = cv::countNonZero(r.outliers & clear) / double(cv::countNonZero(clear));
    std::printf("[ scrub    ] %-8s PSNR occluded %.2f dB (input %.2f), clear %.2f (input %.2f); outliers %.1f%% "
                "(recall %.2f, false %.3f), %d tiles replaced, %.0f ms\n",
                toString(m).c_str(), got[toString(m)], input, maskedPsnr(r.clean, f.truth, clear),
                maskedPsnr(f.image, f.truth, clear), 100 * r.outlier_fraction, outRecall, outFalse, r.replaced_tiles, ms);
  }
  EXPECT_GT(got["ppca"], input + 6.0);  // the bar (§6.4): +6 dB in the occluded tiles
  // Plain PCA keeps much of the foreground (thesis Fig. 6.7d): PPCA must beat it clearly.
  EXPECT_GT(got["ppca"], got["pca"] + 3.0);
  EXPECT_GT(got["pca"], input);
  EXPECT_GT(got["rpca"], got["pca"]);
  EXPECT_GT(got["exemplar"], input + 3.0);
}

// The facade cut by the image border: edge tiles are fractional; PPCA treats the missing part as
// missing data and still cleans them. Same seed, same output.
TEST(Scrub, PpcaHandlesFractionalEdgeTilesDeterministically) {
  const auto f = makeOccludedFacade(3, 2, 6);
  // Cut through the left window column's tiles (and everything left of them).
  const int x0 = static_cast<int>(f.windows[0].x + f.windows[0].width / 2);
  const cv::Rect crop(x0, 0, f.image.cols - x0, f.image.rows);
  std::vector<cv::Rect2d> windows;
  for (const auto& w : f.windows) windows.push_back(w - cv::Point2d(x0, 0));
  const cv::Mat image = f.image(crop).clone(), truth = f.truth(crop).clone(), occluded = f.occluded(crop).clone();
  const ScrubResult r = scrubFacade(image, windows, ScrubOptions());
  EXPECT_GE(r.fractional_tiles, 4);
  cv::Mat edge = cv::Mat::zeros(image.size(), CV_8U);
  edge(cv::Rect(0, 0, static_cast<int>(windows[1].x), image.rows)).setTo(255);
  const cv::Mat region = occluded & r.tiled, edgeRegion = region & edge;
  const double in = maskedPsnr(image, truth, region), out = maskedPsnr(r.clean, truth, region);
  const double inEdge = maskedPsnr(image, truth, edgeRegion), outEdge = maskedPsnr(r.clean, truth, edgeRegion);
  std::printf("[ scrub    ] cropped: %d fractional tiles; occluded PSNR %.2f -> %.2f dB, in the edge tiles %.2f -> %.2f dB "
              "(%d px)\n", r.fractional_tiles, in, out, inEdge, outEdge, cv::countNonZero(edgeRegion));
  EXPECT_GT(out, in + 6.0);
  ASSERT_GT(cv::countNonZero(edgeRegion), 500);
  EXPECT_GT(outEdge, inEdge + 3.0);
  const ScrubResult again = scrubFacade(image, windows, ScrubOptions());
  EXPECT_EQ(cv::norm(r.clean, again.clean, cv::NORM_INF), 0.0);
}

TEST(Scrub, BadInputIsAClearError) {
  const cv::Mat image(200, 200, CV_8UC3, cv::Scalar(100, 120, 140));
  EXPECT_THROW(scrubFacade(image, {cv::Rect2d(10, 10, 20, 30)}, ScrubOptions()), InputError);
  EXPECT_THROW(scrubFacade(image, {cv::Rect2d(500, 10, 20, 30), cv::Rect2d(550, 10, 20, 30)}, ScrubOptions()),
               InputError);
  EXPECT_THROW(scrubFacade(cv::Mat(), {cv::Rect2d(10, 10, 20, 30), cv::Rect2d(50, 10, 20, 30)}, ScrubOptions()),
               InputError);
  ScrubOptions o;
  o.bases = 0;
  EXPECT_THROW(scrubFacade(image, {cv::Rect2d(10, 10, 20, 30), cv::Rect2d(50, 10, 20, 30)}, o), OptionError);
  EXPECT_THROW(scrubMethodFromString("magic"), OptionError);
}

}  // namespace
}  // namespace fl::semantics
