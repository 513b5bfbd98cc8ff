#include <chrono>
#include <cstdio>


#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/semantics/scrub.h"
#include "tests/engine/semantics/semantics_fixture.h"

namespace fl::semantics {
namespace {

using testing::makeOccludedFacade;
using testing::psnr;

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
    input = psnr(f.image, f.truth, region);
    got[toString(m)] = psnr(r.clean, f.truth, region);
    const cv::Mat clear = (f.occluded == 0) & r.tiled;
    const double outRecall = cv::countNonZero(r.outliers & region) / double(cv::countNonZero(region));
    const double outFalse = cv::countNonZero(r.outliers & clear) / double(cv::countNonZero(clear));
    std::printf("[ scrub    ] %-8s PSNR occluded %.2f dB (input %.2f), clear %.2f (input %.2f); outliers %.1f%% "
                "(recall %.2f, false %.3f), %d tiles replaced, %.0f ms\n",
                toString(m).c_str(), got[toString(m)], input, psnr(r.clean, f.truth, clear),
                psnr(f.image, f.truth, clear), 100 * r.outlier_fraction, outRecall, outFalse, r.replaced_tiles, ms);
  }
  EXPECT_GT(got["ppca"], input + 6.0);
  // Plain PCA keeps much of the foreground (thesis Fig. 6.7d): PPCA must beat it clearly.
  EXPECT_GT(got["ppca"], got["pca"] + 3.0);
  EXPECT_GT(got["pca"], input);
  EXPECT_GT(got["rpca"], got["pca"]);
  EXPECT_GT(got["exemplar"], input + 3.0);
}

}  // namespace
}  // namespace fl::semantics
