// Synthetic near-regular textures: node/edge truth, recoverability by thresholding +
// connected components (§5.5.2), rigid vs smooth deformation, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/synth/nrt.h"

namespace fl::synth {
namespace {

// Residual of the best affine fit (grid index -> position) over the nodes.
double affineResidual(const NrtScene& s) {
  cv::Mat A(static_cast<int>(s.nodes.size()), 3, CV_64F), bx(A.rows, 1, CV_64F), by(A.rows, 1, CV_64F);
  for (int i = 0; i < A.rows; ++i) {
    const auto& n = s.nodes[static_cast<std::size_t>(i)];
    A.at<double>(i, 0) = n.col;
    A.at<double>(i, 1) = n.row;
    A.at<double>(i, 2) = 1;
    bx.at<double>(i) = n.position.x;
    by.at<double>(i) = n.position.y;
  }
  cv::Mat cx, cy;
  cv::solve(A, bx, cx, cv::DECOMP_SVD);
  cv::solve(A, by, cy, cv::DECOMP_SVD);
  const cv::Mat rx = A * cx - bx, ry = A * cy - by;
  return std::sqrt((rx.dot(rx) + ry.dot(ry)) / A.rows);
}

TEST(SynthNrt, NodesAndEdgesMatchTheGrid) {
  NrtOptions o;
  o.rows = 7;
  o.cols = 9;
  o.missing = 5;
  o.distractors = 6;
  o.seed = 3;
  const NrtScene s = generateNrt(o);
  EXPECT_EQ(s.nodes.size(), static_cast<std::size_t>(7 * 9 - 5));
  EXPECT_EQ(s.missing.size(), 5u);
  EXPECT_EQ(s.distractors.size(), 6u);
  std::size_t expectRight = 0, expectUp = 0;
  std::vector<std::vector<int>> present(7, std::vector<int>(9, 0));
  for (const auto& n : s.nodes) present[static_cast<std::size_t>(n.row)][static_cast<std::size_t>(n.col)] = 1;
  for (int r = 0; r < 7; ++r)
    for (int c = 0; c < 9; ++c) {
      if (!present[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)]) continue;
      expectRight += c + 1 < 9 && present[static_cast<std::size_t>(r)][static_cast<std::size_t>(c + 1)];
      expectUp += r > 0 && present[static_cast<std::size_t>(r - 1)][static_cast<std::size_t>(c)];
    }
  EXPECT_EQ(s.right_edges.size(), expectRight);
  EXPECT_EQ(s.up_edges.size(), expectUp);
  for (const auto& [i, j] : s.right_edges) {
    const auto &a = s.nodes[static_cast<std::size_t>(i)], &b = s.nodes[static_cast<std::size_t>(j)];
    EXPECT_EQ(b.row, a.row);
    EXPECT_EQ(b.col, a.col + 1);
  }
  for (const auto& [i, j] : s.up_edges) {
    const auto &a = s.nodes[static_cast<std::size_t>(i)], &b = s.nodes[static_cast<std::size_t>(j)];
    EXPECT_EQ(b.row, a.row - 1);
    EXPECT_EQ(b.col, a.col);
  }
  for (const auto& n : s.nodes) {
    EXPECT_GE(n.position.x, s.texel_radius);
    EXPECT_GE(n.position.y, s.texel_radius);
    EXPECT_LE(n.position.x, o.width - 1 - s.texel_radius);
    EXPECT_LE(n.position.y, o.height - 1 - s.texel_radius);
  }
}

TEST(SynthNrt, ThresholdingRecoversTexelsAndDistractors) {
  NrtOptions o;
  o.missing = 4;
  o.distractors = 5;
  o.noise_sigma = 8;
  o.seed = 11;
  const NrtScene s = generateNrt(o);
  cv::Mat bin, labels, stats, centroids;
  cv::threshold(s.image, bin, 128, 255, cv::THRESH_BINARY_INV);
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8);
  int blobs = 0;
  for (int i = 1; i < n; ++i) blobs += stats.at<int>(i, cv::CC_STAT_AREA) >= 10;
  EXPECT_EQ(blobs, static_cast<int>(s.nodes.size() + s.distractors.size()));
  for (const auto& node : s.nodes) {
    double best = 1e300;
    for (int i = 1; i < n; ++i)
      best = std::min(best, cv::norm(cv::Point2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1)) - node.position));
    EXPECT_LT(best, 0.5) << node.row << "," << node.col;
  }
  // Nothing dark where a texel is missing.
  for (const auto& m : s.missing)
    EXPECT_GT(s.image.at<std::uint8_t>(cvRound(m.position.y), cvRound(m.position.x)), 150);
}

TEST(SynthNrt, RigidIsAffineSmoothIsNot) {
  NrtOptions o;
  o.deform = "rigid";
  o.seed = 2;
  const double rigid = affineResidual(generateNrt(o));
  o.deform = "smooth";
  const double smooth = affineResidual(generateNrt(o));
  EXPECT_LT(rigid, 1e-6);
  EXPECT_GT(smooth, 2.0);
}

TEST(SynthNrt, DeterministicAndValidated) {
  NrtOptions o;
  o.distractors = 3;
  o.missing = 2;
  o.noise_sigma = 5;
  o.seed = 8;
  const auto a = generateNrt(o), b = generateNrt(o);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0);
  EXPECT_EQ(nrtTruthJson(a).dump(), nrtTruthJson(b).dump());
  o.seed = 9;
  EXPECT_GT(cv::norm(a.image, generateNrt(o).image, cv::NORM_INF), 0);
  o.deform = "wobbly";
  EXPECT_THROW(generateNrt(o), OptionError);
  o = NrtOptions();
  o.missing = 63;
  EXPECT_THROW(generateNrt(o), OptionError);
}

TEST(SynthNrt, WritesFiles) {
  const auto s = generateNrt(NrtOptions());
  const auto dir = std::filesystem::temp_directory_path() / "fl_synth_nrt_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  writeNrt(s, dir);
  EXPECT_TRUE(std::filesystem::exists(dir / "image.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "truth.json"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fl::synth
