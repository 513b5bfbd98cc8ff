// Checks what `facadelab-cli mosaic` wrote (tests/cli/mosaic_e2e.cmake) against the truth that
// `facadelab-cli synth sequence` wrote — reading only the files, as a second tool would.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace {

namespace fs = std::filesystem;
const fs::path kWork = FACADELAB_CLI_WORK;

nlohmann::json readJson(const fs::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  return nlohmann::json::parse(in);
}

cv::Mat read(const fs::path& p, int flags = cv::IMREAD_UNCHANGED) {
  cv::Mat m = cv::imread(p.string(), flags);
  EXPECT_FALSE(m.empty()) << p;
  return m;
}

struct Outputs {
  cv::Mat median, mask, coverage, mad, facade, visible, truthCoverage;
  cv::Size size;
};

// Our outputs shifted into the truth's mosaic frame (both offsets are integers).
const Outputs& outputs() {
  static const Outputs o = [] {
    Outputs r;
    const auto reg = readJson(kWork / "out" / "registration.json");
    const auto truth = readJson(kWork / "seq" / "truth" / "homographies.json");
    const cv::Point2d d(truth["offset"][0].get<double>() - reg["offset"][0].get<double>(),
                        truth["offset"][1].get<double>() - reg["offset"][1].get<double>());
    r.facade = read(kWork / "seq" / "truth" / "facade.png", cv::IMREAD_COLOR);
    r.visible = read(kWork / "seq" / "truth" / "occlusion_count.png");
    r.truthCoverage = read(kWork / "seq" / "truth" / "coverage.png");
    r.size = r.facade.size();
    const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, d.x, 0, 1, d.y);
    auto shift = [&](const cv::Mat& m) {
      cv::Mat out;
      cv::warpAffine(m, out, M, r.size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
      return out;
    };
    r.median = shift(read(kWork / "out" / "median.png", cv::IMREAD_COLOR));
    r.mask = shift(read(kWork / "out" / "mask.png"));
    r.coverage = shift(read(kWork / "out" / "coverage.png"));
    r.mad = shift(read(kWork / "out" / "mad.tiff"));
    return r;
  }();
  return o;
}

TEST(CliMosaicOutputs, FileTypes) {
  const auto& o = outputs();
  EXPECT_EQ(o.median.type(), CV_8UC3);
  EXPECT_EQ(o.mask.type(), CV_8U);
  EXPECT_EQ(o.coverage.type(), CV_8U);
  EXPECT_EQ(o.mad.type(), CV_32F);
  double mx = 0;
  cv::minMaxLoc(o.coverage, nullptr, &mx);
  EXPECT_LE(mx, 18);
  EXPECT_GE(mx, 3);
}

// 255 where keep(frames covering the pixel in truth, frames seeing the facade there, frames the
// mosaic says cover it) holds, then eroded by a `side` x `side` square (off the region's edges).
template <class Keep>
cv::Mat erodedMaskWhere(const Outputs& o, int side, Keep keep) {
  cv::Mat m(o.size, CV_8U, cv::Scalar(0));
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      if (keep(o.truthCoverage.at<unsigned char>(y, x), o.visible.at<unsigned char>(y, x),
               o.coverage.at<unsigned char>(y, x)))
        m.at<unsigned char>(y, x) = 255;
  cv::erode(m, m, cv::getStructuringElement(cv::MORPH_RECT, {side, side}));
  return m;
}

TEST(CliMosaicOutputs, MedianMatchesTruthFacadeWhereMinorityOccluded) {
  const auto& o = outputs();
  const cv::Mat region = erodedMaskWhere(o, 5, [](int c, int v, int covered) {
    return c >= 3 && 2 * v > c && covered >= 3;
  });
  ASSERT_GT(cv::countNonZero(region), static_cast<int>(region.total() / 4));
  cv::Mat diff;
  cv::absdiff(o.median, o.facade, diff);
  const cv::Scalar mae = cv::mean(diff, region);
  const double err = (mae[0] + mae[1] + mae[2]) / 3.0;
  std::printf("median.png vs truth/facade.png: mean abs error %.2f gray levels\n", err);
  EXPECT_LT(err, 4.0);
}

TEST(CliMosaicOutputs, MaskCoversMajorityOccludedTimelines) {
  const auto& o = outputs();
  const cv::Mat major = erodedMaskWhere(o, 3, [](int c, int v, int) { return c >= 4 && v >= 1 && 2 * v < c; });
  const int n = cv::countNonZero(major);
  ASSERT_GT(n, 50);
  const double inMask = double(cv::countNonZero(o.mask & major)) / n;
  std::printf("mask.png covers %.1f%% of majority-occluded pixels\n", 100 * inMask);
  EXPECT_GT(inMask, 0.8);
}

}  // namespace
