// Brick spectra (thesis §5.2) on synthetic running-bond walls with known periods.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "engine/core/error.h"
#include "engine/lattice/bricks.h"
#include "engine/synth/bricks.h"

namespace fl::lattice {
namespace {

double wrapped(double a, double b, double period) {
  const double d = std::fmod(std::abs(a - b), period);
  return std::min(d, period - d);
}

TEST(Bricks, RecoversThePeriodsOriginAndRowShifts) {
  struct Case {
    double rowPitch, brickPitch, noise;
    std::uint64_t seed;
  };
  for (const Case& c : {Case{16.6, 38.4, 6, 1}, Case{12.3, 27.0, 12, 2}, Case{21.0, 47.7, 4, 3}}) {
    synth::BrickWallOptions o;
    o.row_pitch = c.rowPitch;
    o.brick_pitch = c.brickPitch;
    o.noise_sigma = c.noise;
    o.seed = c.seed;
    const synth::BrickWall wall = synth::generateBrickWall(o);
    const BrickResult r = estimateBricks(wall.image);
    // Mortar lines: predicted rows against the true lines; joints: each row's offset.
    double lineErr = 0, jointErr = 0;
    int matched = 0;
    for (const auto& row : r.rows) {
      const double centre = row.y0;  // a mortar line of the estimate (top of a row)
      lineErr = std::max(lineErr, wrapped(centre, wall.origin_y + 0.5 * o.mortar, wall.row_pitch));
      const int k = static_cast<int>(std::floor((row.y0 + 0.5 * r.h - wall.origin_y) / wall.row_pitch));
      if (k < 0 || k >= static_cast<int>(wall.row_offsets.size())) continue;
      jointErr = std::max(jointErr, wrapped(row.offset, wall.row_offsets[static_cast<std::size_t>(k)], wall.brick_pitch));
      ++matched;
    }
    std::printf("[bricks %.1fx%.1f noise %.0f] h %.3f (err %.3f) 2w %.3f (err %.3f) peak ratios %.0f/%.0f; "
                "mortar line err max %.2f px, joint err max %.2f px over %d rows\n",
                c.rowPitch, c.brickPitch, c.noise, r.h, std::abs(r.h - c.rowPitch), 2 * r.w,
                std::abs(2 * r.w - c.brickPitch), r.power_ratio_h, r.power_ratio_w, lineErr, jointErr, matched);
    EXPECT_NEAR(r.h, c.rowPitch, 1.0);  // §5.2: the period within 1 px
    EXPECT_NEAR(2 * r.w, c.brickPitch, 1.0);
    EXPECT_LT(lineErr, 1.5);
    EXPECT_LT(jointErr, 2.0);
    EXPECT_GE(matched, static_cast<int>(wall.row_offsets.size()) - 2);
    const auto j = toJson(r);
    EXPECT_EQ(j["rows"].size(), r.rows.size());
    EXPECT_EQ(drawBrickOverlay(wall.image, r).size(), wall.image.size());
  }
}

TEST(Bricks, BlankAndTinyImagesAreInputErrors) {
  cv::Mat blank(200, 300, CV_8UC3, cv::Scalar(120, 120, 120));
  cv::randn(blank, cv::Scalar(120, 120, 120), cv::Scalar(3, 3, 3));
  try {
    estimateBricks(blank);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no brick pattern"), std::string::npos) << e.what();
  }
  EXPECT_THROW(estimateBricks(cv::Mat(100, 100, CV_8UC1, cv::Scalar(77))), InputError);  // flat
  EXPECT_THROW(estimateBricks(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0))), InputError);
  EXPECT_THROW(estimateBricks(cv::Mat()), InputError);
}

}  // namespace
}  // namespace fl::lattice

#include "engine/lattice/evaluate.h"

namespace fl::lattice {
namespace {

TEST(WindowScoreTest, OneToOneMatchingAtIoU) {
  const std::vector<cv::Rect2d> truth = {{0, 0, 10, 10}, {20, 0, 10, 10}, {40, 0, 10, 10}};
  auto quad = [](double x, double y, double w, double h) {
    return std::array<cv::Point2d, 4>{cv::Point2d(x, y), cv::Point2d(x, y + h), cv::Point2d(x + w, y + h),
                                      cv::Point2d(x + w, y)};
  };
  // Exact, shifted by 2 px (IoU 0.67), a duplicate of the first, and one far off.
  const WindowScore s = scoreWindows({quad(0, 0, 10, 10), quad(22, 0, 10, 10), quad(0, 1, 10, 10), quad(100, 100, 5, 5)}, truth);
  EXPECT_EQ(s.true_positives, 2);
  EXPECT_EQ(s.predicted, 4);
  EXPECT_EQ(s.truth, 3);
  EXPECT_NEAR(s.f1(), 2 * 0.5 * (2.0 / 3) / (0.5 + 2.0 / 3), 1e-12);
  EXPECT_NEAR(polygonIoU({{0, 0}, {0, 10}, {10, 10}, {10, 0}}, {{5, 0}, {5, 10}, {15, 10}, {15, 0}}), 50.0 / 150, 1e-6);
  EXPECT_EQ(scoreWindows({}, truth).f1(), 0.0);
}

}  // namespace
}  // namespace fl::lattice

#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "engine/synth/render.h"

namespace fl::lattice {
namespace {

// §5.2 "is prone to failure on scenes containing more than one large region of texture": a
// whole facade (windows on a grid, roof, cornice, ground floor) is one. Measured on the wall
// mask the spectra give the brick module of the synthetic facade within 1 px.
TEST(Bricks, OnAFacadeTheWallMaskGivesTheBrickModule) {
  int cases = 0;
  // Three resolutions: at 30 px/m the module is its 18 x 6 px minimum, at 90 and 100 px/m
  // 22.5 x 7.5 and 25 x 8.3 px (0.25 m x 0.083 m bricks).
  for (const auto& [seed, ppm] : {std::pair<std::uint64_t, double>{3, 30.0}, {7, 90.0}, {12, 100.0}}) {
    synth::FacadeOptions fo;
    fo.seed = seed;
    fo.pixels_per_metre = ppm;
    fo.wall = "brick";
    const synth::FacadeTexture tex = synth::generateFacade(fo);
    const cv::Mat image = synth::toBgr8(tex.image);
    ASSERT_GT(tex.brick_module.area(), 0);
    const BrickResult masked = estimateBricks(image, tex.wall_mask, BrickOptions{});
    double wholeH = 0, wholeW = 0;
    try {
      const BrickResult whole = estimateBricks(image);
      wholeH = whole.h;
      wholeW = 2 * whole.w;
    } catch (const InputError&) {
    }
    std::printf("[bricks facade seed %d %dx%d] truth h %.2f 2w %.2f; wall mask: h %.2f 2w %.2f (%zu rows, %d px); "
                "whole image: h %.2f 2w %.2f\n",
                static_cast<int>(seed), image.cols, image.rows, tex.brick_module.height, tex.brick_module.width,
                masked.h, 2 * masked.w, masked.rows.size(), masked.wall_pixels, wholeH, wholeW);
    EXPECT_TRUE(masked.masked);
    EXPECT_NEAR(masked.h, tex.brick_module.height, 1.0) << "seed " << seed;
    EXPECT_NEAR(2 * masked.w, tex.brick_module.width, 1.0) << "seed " << seed;
    // Rows lie on the wall: none starts above the first wall row.
    cv::Mat wallRows;
    cv::reduce(tex.wall_mask, wallRows, 1, cv::REDUCE_MAX);
    int firstWall = 0;
    while (firstWall < wallRows.rows && wallRows.at<uchar>(firstWall) == 0) ++firstWall;
    ASSERT_FALSE(masked.rows.empty());
    EXPECT_GE(masked.rows.front().y1, firstWall);
    EXPECT_EQ(drawBrickOverlay(image, masked).size(), image.size());
    ++cases;
  }
  // The rendered photo (frontal view, scaled): the module seen through the rectifying scale.
  synth::FacadeSceneOptions so;
  so.seed = 3;
  const synth::FacadeScene scene = synth::generateFacadeScene(so);
  if (scene.wall_style == "brick") {
    const double scale = scene.rectify(0, 0);  // frontal: image -> rectified is a scale + shift
    const BrickResult r = estimateBricks(scene.image, scene.wall_mask, BrickOptions{});
    std::printf("[bricks scene seed 3] truth h %.2f 2w %.2f; wall mask: h %.2f 2w %.2f\n",
                scene.brick_module.height / scale, scene.brick_module.width / scale, r.h, 2 * r.w);
    EXPECT_NEAR(r.h, scene.brick_module.height / scale, 1.0);
    EXPECT_NEAR(2 * r.w, scene.brick_module.width / scale, 1.0);
    ++cases;
  }
  EXPECT_EQ(cases, 4);
}

TEST(Bricks, BadWallMasksAreInputErrors) {
  const synth::BrickWall wall = synth::generateBrickWall({});
  const auto message = [&](const cv::Mat& mask) {
    try {
      estimateBricks(wall.image, mask, BrickOptions{});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(cv::Mat(10, 10, CV_8UC1, cv::Scalar(255))).find("wall mask"), std::string::npos);
  EXPECT_NE(message(cv::Mat(wall.image.size(), CV_8UC3, cv::Scalar::all(255))).find("single-channel"),
            std::string::npos);
  cv::Mat strip(wall.image.size(), CV_8UC1, cv::Scalar(0));
  strip.rowRange(0, 20).setTo(255);  // 20 rows of wall, 16 after the erosion
  EXPECT_NE(message(strip).find("too little wall"), std::string::npos);
  // A full mask is the whole image (border rows eroded away): the same periods.
  const BrickResult all = estimateBricks(wall.image, cv::Mat(wall.image.size(), CV_8UC1, cv::Scalar(255)), BrickOptions{});
  const BrickResult none = estimateBricks(wall.image);
  EXPECT_NEAR(all.h, none.h, 0.1);
  EXPECT_NEAR(all.w, none.w, 0.1);
}

}  // namespace
}  // namespace fl::lattice

// The joints the overlays draw (engine drawBrickOverlay and the editor's): offset + k * 2w within
// the span, none for an absurd period.
TEST(Bricks, JointsOfARowSpan) {
  fl::lattice::BrickRow row;
  row.offset = 3.0;
  EXPECT_EQ(fl::lattice::brickJoints(row, 5.0, 0.0, 25.0), (std::vector<double>{3.0, 13.0, 23.0}));
  EXPECT_EQ(fl::lattice::brickJoints(row, 5.0, 4.0, 23.0), (std::vector<double>{13.0}));  // x1 excluded
  EXPECT_EQ(fl::lattice::brickJoints(row, 5.0, -20.0, 0.0), (std::vector<double>{-17.0, -7.0}));
  EXPECT_TRUE(fl::lattice::brickJoints(row, 0.2, 0.0, 1e9).empty());
  EXPECT_TRUE(fl::lattice::brickJoints(row, 5.0, 0.0, std::numeric_limits<double>::infinity()).empty());
}
