// Synthetic facade texture and facade photograph: determinism, grammar semantics (§6.2),
// window quads inside the image, rectification to an axis-aligned near-regular grid.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "tests/engine/synth/synth_test_util.h"

namespace fl::synth {
namespace {

using test::identical;

TEST(SynthFacade, GrammarFollowsThesisSplitSemantics) {
  // vsplit[a=0.25, th=0.05] on (0,0,100,200): children (0,0,100,50-10), (0,60,100,140).
  SplitNode n;
  n.rule = "vsplit";
  n.ratio = 0.25;
  n.thickness = 0.05;
  n.children = {SplitNode{}, SplitNode{}};
  std::vector<cv::Rect2d> leaves, bars;
  applyGrammar(n, {0, 0, 100, 200}, leaves, bars);
  ASSERT_EQ(leaves.size(), 2u);
  ASSERT_EQ(bars.size(), 1u);
  EXPECT_DOUBLE_EQ(leaves[0].height, 40.0);
  EXPECT_DOUBLE_EQ(leaves[1].y, 60.0);
  EXPECT_DOUBLE_EQ(leaves[1].height, 140.0);
  EXPECT_DOUBLE_EQ(bars[0].y, 40.0);
  EXPECT_DOUBLE_EQ(bars[0].height, 20.0);
  EXPECT_EQ(n.leafCount(), 2);
  EXPECT_EQ(n.toJson()["rule"], "vsplit");
}

TEST(SynthFacade, TextureWindowsOnNearRegularGrid) {
  FacadeOptions o;
  o.rows = 3;
  o.cols = 6;
  o.seed = 5;
  const FacadeTexture t = generateFacade(o);
  ASSERT_EQ(t.windows.size(), 18u);
  EXPECT_EQ(t.image.type(), CV_32FC3);
  EXPECT_GE(t.grammar.leafCount(), 2);
  for (const auto& w : t.windows) {
    EXPECT_TRUE((cv::Rect2d(0, 0, t.image.cols, t.image.rows) & w.rect) == w.rect);
    // The wall mask excludes windows.
    const cv::Point c(static_cast<int>(w.rect.x + w.rect.width / 2),
                      static_cast<int>(w.rect.y + w.rect.height / 2));
    EXPECT_EQ(t.wall_mask.at<std::uint8_t>(c), 0);
    // Columns sit on the spacing grid within the jitter.
    const double expected = (o.side_margin + (w.col + 0.5) * o.column_spacing) * o.pixels_per_metre;
    EXPECT_NEAR(w.rect.x + w.rect.width / 2, expected, 0.15 * o.pixels_per_metre);
  }
  // Same floor, same window size (per-floor variation only).
  EXPECT_DOUBLE_EQ(t.windows[0].rect.width, t.windows[5].rect.width);
  EXPECT_GT(cv::countNonZero(t.wall_mask), t.image.total() / 4);
}

TEST(SynthFacade, SceneDeterministic) {
  FacadeSceneOptions o;
  o.width = 400;
  o.height = 300;
  o.occluders = 2;
  o.seed = 9;
  const auto [a, b, c] = test::twiceThenNextSeed(o, [](const FacadeSceneOptions& x) { return generateFacadeScene(x); });
  EXPECT_TRUE(identical(a.image, b.image));
  EXPECT_TRUE(identical(a.occluder_mask, b.occluder_mask));
  EXPECT_EQ(facadeTruthJson(a).dump(), facadeTruthJson(b).dump());
  EXPECT_FALSE(identical(a.image, c.image));
}

void checkScene(const FacadeScene& s, int rows, int cols) {
  ASSERT_EQ(static_cast<int>(s.windows.size()), rows * cols);
  const cv::Rect2d img(0, 0, s.image.cols, s.image.rows);
  std::vector<double> centreX(static_cast<std::size_t>(cols), 0.0);
  for (const auto& w : s.windows) {
    EXPECT_EQ(w.index, w.row * cols + w.col);
    for (const auto& p : w.corners) EXPECT_TRUE(img.contains(p)) << w.index;
    // Rectified corners: TL, BL, BR, TR of an axis-aligned rectangle.
    const auto r = geometry::mapPoints(s.rectify, {w.corners.begin(), w.corners.end()});
    EXPECT_NEAR(r[0].x, r[1].x, 0.05);  // left edge vertical
    EXPECT_NEAR(r[2].x, r[3].x, 0.05);  // right edge vertical
    EXPECT_NEAR(r[0].y, r[3].y, 0.05);  // top edge horizontal
    EXPECT_NEAR(r[1].y, r[2].y, 0.05);  // bottom edge horizontal
    EXPECT_LT(r[0].y, r[1].y);          // TL above BL
    EXPECT_LT(r[1].x, r[2].x);          // BL left of BR
    EXPECT_NEAR(r[0].x, w.rectified.x, 0.05);
    EXPECT_NEAR(r[0].y, w.rectified.y, 0.05);
    if (w.row == 0) centreX[static_cast<std::size_t>(w.col)] = (r[0].x + r[2].x) / 2;
  }
  // Near-regular: column spacing constant within 5%; windows in a column aligned.
  if (cols >= 3) {
    const double step = (centreX.back() - centreX.front()) / (cols - 1);
    for (int c = 1; c < cols; ++c)
      EXPECT_NEAR(centreX[static_cast<std::size_t>(c)] - centreX[static_cast<std::size_t>(c - 1)],
                  step, 0.05 * step);
  }
  EXPECT_EQ(static_cast<int>(s.right_edges.size()), rows * (cols - 1));
  EXPECT_EQ(static_cast<int>(s.up_edges.size()), (rows - 1) * cols);
  for (const auto& [i, j] : s.right_edges) {
    EXPECT_EQ(s.windows[static_cast<std::size_t>(j)].row, s.windows[static_cast<std::size_t>(i)].row);
    EXPECT_EQ(s.windows[static_cast<std::size_t>(j)].col, s.windows[static_cast<std::size_t>(i)].col + 1);
  }
  for (const auto& [i, j] : s.up_edges) {
    EXPECT_EQ(s.windows[static_cast<std::size_t>(j)].row, s.windows[static_cast<std::size_t>(i)].row - 1);
    EXPECT_EQ(s.windows[static_cast<std::size_t>(j)].col, s.windows[static_cast<std::size_t>(i)].col);
  }
}

TEST(SynthFacade, FrontoParallelSceneTruth) {
  FacadeSceneOptions o;
  o.seed = 4;
  const auto s = generateFacadeScene(o);
  EXPECT_EQ(s.image.size(), cv::Size(800, 600));
  checkScene(s, 4, 5);
  EXPECT_EQ(cv::countNonZero(s.occluder_mask), 0);
  // Windows are distinct from the wall: the glass differs from the wall's mean colour.
  const cv::Scalar wallMean = cv::mean(s.image, s.wall_mask);
  EXPECT_GT(cv::countNonZero(s.wall_mask), 800 * 600 / 5);
  cv::Mat winMask(s.image.size(), CV_8U, cv::Scalar(0));
  for (const auto& w : s.windows) {
    std::vector<cv::Point> pts;
    for (const auto& p : w.corners) pts.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::fillConvexPoly(winMask, pts, cv::Scalar(255));
  }
  EXPECT_EQ(cv::countNonZero(winMask & s.wall_mask), 0);
  const cv::Scalar winMean = cv::mean(s.image, winMask);
  EXPECT_GT(cv::norm(wallMean - winMean), 20.0);
}

TEST(SynthFacade, PerspectiveSceneWithOccluders) {
  FacadeSceneOptions o;
  o.seed = 2;
  o.perspective_deg = 30;
  o.occluders = 3;
  o.rows = 3;
  o.cols = 4;
  o.width = 640;
  o.height = 480;
  const auto s = generateFacadeScene(o);
  checkScene(s, 3, 4);
  EXPECT_GT(cv::countNonZero(s.occluder_mask), 2000);
  EXPECT_EQ(s.occluder_kinds.size(), 3u);
  // Perspective: the near (right, for positive yaw towards +X) column is taller than the far one.
  const auto& tl = s.windows[0].corners;
  const auto& tr = s.windows[3].corners;
  const double hLeft = tl[1].y - tl[0].y, hRight = tr[1].y - tr[0].y;
  EXPECT_GT(std::abs(hLeft - hRight), 0.05 * std::max(hLeft, hRight));
}

TEST(SynthFacade, RejectsBadOptions) {
  FacadeSceneOptions o;
  o.perspective_deg = 80;
  EXPECT_THROW(generateFacadeScene(o), OptionError);
  FacadeOptions f;
  f.rows = 0;
  EXPECT_THROW(generateFacade(f), OptionError);
}

TEST(SynthFacade, WritesFiles) {
  FacadeSceneOptions o;
  o.width = 320;
  o.height = 240;
  const auto s = generateFacadeScene(o);
  const auto dir = std::filesystem::temp_directory_path() / "fl_synth_facade_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  writeFacadeScene(s, dir);
  for (const char* p : {"image.png", "truth.json", "wall_mask.png", "occluder_mask.png"})
    EXPECT_TRUE(std::filesystem::exists(dir / p)) << p;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fl::synth
