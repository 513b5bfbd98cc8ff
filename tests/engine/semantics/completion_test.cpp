#include <cstdio>
#include <memory>

#include <opencv2/imgproc.hpp>

#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/wall.h"
#include "engine/synth/facade_scene.h"

namespace fl::semantics {
namespace {

double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  return i / (a.area() + b.area() - i);
}

// Windows behind the occluders (and a few dropped at random, as missed detections) are hidden
// from completion; it must find them again (IoU >= 0.5) and infer nothing that is not a window,
// using the wall segmentation and extent of the same image.
TEST(Completion, RecoversHiddenWindowsAndHallucinatesNone) {
  int hiddenTotal = 0, found = 0, inferredTotal = 0, wrong = 0;
  for (std::uint64_t seed : {2u, 7u}) {
    synth::FacadeSceneOptions so;
    so.seed = seed;
    so.occluders = 3;
    const synth::FacadeScene scene = synth::generateFacadeScene(so);
    std::vector<cv::Rect2d> all, detected, hidden;
    Rng rng(seed);
    for (const auto& w : scene.windows) {
      all.push_back(boundingBox(w.corners));
      const bool drop = w.occluded_fraction > 0.15 || rng.bernoulli(0.1);
      (drop ? hidden : detected).push_back(all.back());
    }
    ASSERT_GE(hidden.size(), 2u) << "seed " << seed << ": the scene should hide some windows";
    const WallResult wall = segmentWall(scene.image, detected, WallOptions());
    for (CompletionMode mode : {CompletionMode::Regular, CompletionMode::Adaptive}) {
      CompletionOptions o;
      o.mode = mode;
      const CompletionResult r = completeLattice(detected, scene.image.size(), o, cv::Rect2d(wall.extent), wall.mask);
      int f = 0, bad = 0;
      double iouSum = 0;
      for (const auto& h : hidden) {
        double best = 0;
        for (const auto& w : r.windows)
          if (w.inferred) best = std::max(best, rectIou(w.rect, h));
        f += best >= 0.5;
        iouSum += best;
      }
      for (const auto& w : r.windows) {
        if (!w.inferred) continue;
        double best = 0;
        for (const auto& t : all) best = std::max(best, rectIou(w.rect, t));
        bad += best < 0.5;
        EXPECT_EQ((w.rect & cv::Rect2d(wall.extent)).area(), w.rect.area()) << "inferred outside the extent";
      }
      std::printf("[ complete ] seed %d %-8s: %zu detected, %zu hidden: recall %d/%zu (mean IoU %.2f), %d inferred, "
                  "%d not a window; rejected %d outside extent, %d plain wall\n",
                  static_cast<int>(seed), toString(mode).c_str(), detected.size(), hidden.size(), f, hidden.size(),
                  iouSum / hidden.size(), r.inferred, bad, r.rejected_extent, r.rejected_wall);
      EXPECT_EQ(r.grid.rows, scene.rows);
      EXPECT_EQ(r.grid.cols, scene.cols);
      if (mode == CompletionMode::Adaptive) {
        hiddenTotal += static_cast<int>(hidden.size());
        found += f;
        inferredTotal += r.inferred;
        wrong += bad;
      }
    }
  }
  EXPECT_GE(found, 0.9 * hiddenTotal);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(inferredTotal, found);
}

// Fig. 6.2: irregular spacing. Bays alternate 70 px and 120 px apart and the floors have
// different heights (50, 60, 40 px); two windows are missing. The adaptive variant (§6.1) puts
// them exactly where their row and column neighbours say (IoU 1 up to rounding), sized like the
// horizontal neighbour; the regular grid (median t-vectors) misplaces at least one of them. No
// extra window appears in the wide bays.
TEST(Completion, IrregularSpacingAdaptiveAlignsWithNeighbours) {
  const double xs[] = {55, 125, 245, 315, 435}, ys[] = {65, 175, 265}, hs[] = {50, 60, 40};
  std::vector<cv::Rect2d> detected, hidden;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 5; ++c) {
      const cv::Rect2d w(xs[c] - 15, ys[r] - hs[r] / 2, 30, hs[r]);
      ((r == 1 && c == 2) || (r == 2 && c == 4) ? hidden : detected).push_back(w);
    }
  double worst[2] = {1, 1};
  int inferred[2] = {0, 0};
  for (CompletionMode mode : {CompletionMode::Regular, CompletionMode::Adaptive}) {
    CompletionOptions o;
    o.mode = mode;
    const CompletionResult r = completeLattice(detected, {500, 320}, o, cv::Rect2d(20, 20, 450, 280));
    const int m = mode == CompletionMode::Adaptive;
    inferred[m] = r.inferred;
    for (const auto& h : hidden) {
      double best = 0;
      for (const auto& w : r.windows)
        if (w.inferred) best = std::max(best, rectIou(w.rect, h));
      worst[m] = std::min(worst[m], best);
    }
    std::printf("[ complete ] irregular %-8s: %d inferred, worst IoU with the hidden windows %.3f\n",
                toString(mode).c_str(), r.inferred, worst[m]);
  }
  EXPECT_EQ(inferred[1], 2);
  EXPECT_GT(worst[1], 0.99);
  EXPECT_LT(worst[0], worst[1]);
}

// A wide blank bay in an irregular facade: the grid's empty columns there are plain wall in the
// wall mask, so nothing is inferred in them (§6.1 with §6.3's mask).
TEST(Completion, BlankBayInAnIrregularFacadeGetsNoWindow) {
  const double xs[] = {55, 125, 345, 415};
  std::vector<cv::Rect2d> detected;
  cv::Mat wall(320, 500, CV_8U, cv::Scalar(255));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      const cv::Rect2d w(xs[c] - 15, 40 + 100 * r, 30, 50);
      detected.push_back(w);
      wall(cv::Rect(w)).setTo(0);
    }
  CompletionOptions o;
  const CompletionResult without = completeLattice(detected, {500, 320}, o, cv::Rect2d(20, 20, 450, 280));
  const CompletionResult with = completeLattice(detected, {500, 320}, o, cv::Rect2d(20, 20, 450, 280), wall);
  std::printf("[ complete ] blank bay: grid %d x %d, %d inferred without the wall mask, %d with (%d rejected as wall)\n",
              without.grid.rows, without.grid.cols, without.inferred, with.inferred, with.rejected_wall);
  ASSERT_GT(without.inferred, 0) << "the bay should leave empty grid columns";
  EXPECT_EQ(with.inferred, 0);
  EXPECT_EQ(with.rejected_wall, without.inferred);
}

// Per-floor grid (§6.1 adaptive on real facades): three upper floors 100 px apart and a ground
// floor 150 px below them (1.5 t-vectors: a taller storey, not a missing one), one window hidden
// on every floor. Every hidden window is found where its floor and bay say, the grid has 4
// rows, and nothing is inferred in the band between the first floor and the ground floor.
TEST(Completion, IrregularFloorHeightsMakeNoPhantomFloor) {
  const double ys[] = {65, 165, 265, 415};
  std::vector<cv::Rect2d> detected, hidden;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      const cv::Rect2d w(50 + 80 * c, ys[r] - 25, 30, 50);
      (c == (r + 1) % 5 ? hidden : detected).push_back(w);
    }
  const cv::Size size(460, 480);
  const CompletionResult r = completeLattice(detected, size, CompletionOptions());
  std::printf("[ complete ] irregular floors: grid %d x %d, %d inferred, %d tier(s)\n", r.grid.rows, r.grid.cols,
              r.inferred, r.tiers);
  EXPECT_EQ(r.grid.rows, 4);
  EXPECT_EQ(r.inferred, 4);
  for (const auto& h : hidden) {
    double best = 0;
    for (const auto& w : r.windows)
      if (w.inferred) best = std::max(best, rectIou(w.rect, h));
    EXPECT_GT(best, 0.99);
  }
  for (const auto& w : r.windows) EXPECT_FALSE(w.rect.y > 300 && w.rect.br().y < 380) << "a window between the floors";
}

// Tiers: three upper floors of 30 x 50 windows in 5 bays 80 px apart over a shop floor of
// 60 x 60 windows in 5 bays 110 px apart (another size and other bays). One upper window and one
// shop window are hidden. The shop floor is completed on its own grid: both hidden windows are
// found and no upper-floor-sized window is inferred in the shop floor.
TEST(Completion, ShopFloorOfOtherBaysIsItsOwnTier) {
  std::vector<cv::Rect2d> detected, hidden;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 6; ++c) {
      const cv::Rect2d w(50 + 80 * c, 40 + 100 * r, 30, 50);
      (r == 1 && c == 3 ? hidden : detected).push_back(w);
    }
  for (int c = 0; c < 5; ++c) {
    const cv::Rect2d w(40 + 110 * c, 340, 60, 60);
    (c == 2 ? hidden : detected).push_back(w);
  }
  const cv::Size size(560, 440);
  const CompletionResult r = completeLattice(detected, size, CompletionOptions());
  std::printf("[ complete ] shop floor: %d tier(s), %d inferred\n", r.tiers, r.inferred);
  EXPECT_EQ(r.tiers, 2);
  EXPECT_EQ(r.inferred, 2);
  for (const auto& h : hidden) {
    double best = 0;
    for (const auto& w : r.windows)
      if (w.inferred) best = std::max(best, rectIou(w.rect, h));
    EXPECT_GT(best, 0.99);
  }
  // One lattice over both (the old behaviour) puts upper-floor bays into the shop floor.
  CompletionOptions one;
  one.tiers = false;
  const CompletionResult single = completeLattice(detected, size, one);
  int wrong = 0;
  for (const auto& w : single.windows) {
    if (!w.inferred) continue;
    double best = 0;
    for (const auto& h : hidden) best = std::max(best, rectIou(w.rect, h));
    wrong += best < 0.5;
  }
  std::printf("[ complete ] shop floor, one lattice: %d inferred, %d not a window\n", single.inferred, wrong);
  EXPECT_GT(wrong, 0);
}

// The plain-wall test is evidence, not a veto: a gap among four discovered neighbours that the
// wall mask calls wall but where the window net sees a window (heat 0.7) scores
// 0.7 + 0.8 - 0.5 >= min_score and is kept; with heat 0.05 it scores 0.35 and is rejected (as
// plain wall).
TEST(Completion, WindowEvidenceOutweighsAPlainWallMask) {
  std::vector<cv::Rect2d> detected;
  const cv::Rect2d gap(50 + 80 * 2, 40 + 100 * 1, 30, 50);
  cv::Mat wall(340, 400, CV_8U, cv::Scalar(255));  // the mask calls the gap wall
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      const cv::Rect2d w(50 + 80 * c, 40 + 100 * r, 30, 50);
      if ((w & gap).area() > 0) continue;
      detected.push_back(w);
      wall(cv::Rect(w)).setTo(0);
    }
  CompletionEvidence ev;
  auto heat = std::make_shared<lattice::WindowHeatmap>();
  heat->heat = cv::Mat(wall.size(), CV_32F, cv::Scalar(0.05f));
  heat->heat(cv::Rect(gap)).setTo(0.7f);
  cv::integral(heat->heat, heat->integral, CV_64F);
  ev.heat = heat;
  CompletionOptions o;
  const CompletionResult kept = completeLattice(detected, wall.size(), o, std::nullopt, wall, ev);
  EXPECT_EQ(kept.inferred, 1);
  EXPECT_EQ(kept.rejected_wall, 0);
  ASSERT_EQ(kept.candidates.size(), 1u);
  EXPECT_EQ(kept.candidates[0].verdict, CandidateVerdict::Accepted);
  EXPECT_NEAR(kept.candidates[0].wall_fraction, 1.0, 1e-9);
  heat->heat.setTo(0.05f);
  cv::integral(heat->heat, heat->integral, CV_64F);
  const CompletionResult rejected = completeLattice(detected, wall.size(), o, std::nullopt, wall, ev);
  EXPECT_EQ(rejected.inferred, 0);
  EXPECT_EQ(rejected.rejected_wall, 1);
  EXPECT_EQ(rejected.candidates[0].verdict, CandidateVerdict::PlainWall);
}

TEST(Completion, GridParametersOfARegularLattice) {
  std::vector<GridWindow> w;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      if (!(r == 1 && c == 2)) w.push_back({cv::Rect2d(50 + 80 * c, 40 + 100 * r, 30, 50), 0, 0});
  const GridParams p = estimateGrid(w);
  EXPECT_NEAR(p.tx, 80, 1e-9);
  EXPECT_NEAR(p.ty, 100, 1e-9);
  EXPECT_EQ(p.rows, 3);
  EXPECT_EQ(p.cols, 4);
  EXPECT_NEAR(p.origin.x, 65, 1e-9);
  EXPECT_NEAR(p.origin.y, 65, 1e-9);
  std::vector<cv::Rect2d> rects;
  for (const auto& g : w) rects.push_back(g.rect);
  CompletionOptions o;
  o.extend = 0;
  const CompletionResult r = completeLattice(rects, {400, 400}, o);
  ASSERT_EQ(r.inferred, 1);
  for (const auto& x : r.windows)
    if (x.inferred) {
      EXPECT_NEAR(x.rect.x, 210, 1e-9);
      EXPECT_NEAR(x.rect.y, 140, 1e-9);
      EXPECT_EQ(x.row, 1);
      EXPECT_EQ(x.col, 2);
    }
}

TEST(Completion, BadInputIsAClearError) {
  EXPECT_THROW(completeLattice({cv::Rect2d(0, 0, 10, 10)}, {100, 100}, CompletionOptions()), InputError);
  EXPECT_THROW(completeLattice({cv::Rect2d(0, 0, 10, 10), cv::Rect2d(0, 0, 0, 10)}, {100, 100}, CompletionOptions()),
               InputError);
  CompletionOptions o;
  o.extend = -1;
  EXPECT_THROW(completeLattice({cv::Rect2d(0, 0, 10, 10), cv::Rect2d(20, 0, 10, 10)}, {100, 100}, o), OptionError);
  EXPECT_THROW(completionModeFromString("magic"), OptionError);
}

// Beyond §6.1 (CompletionEvidence): a 3 x 4 lattice whose top-right window and a window of the
// right column are missing. The right column stands in front of a neighbour (the learned wall
// likelihood is 0 there): its gap is not inferred. The other gap is on wall and gets the window
// evidence's heat as confidence; min_confidence rejects it when the heat there is low.
TEST(Completion, LearnedEvidenceKeepsInferredWindowsOnWallWithAConfidence) {
  std::vector<cv::Rect2d> detected;
  const cv::Rect2d onWall(50 + 80 * 1, 40 + 100 * 1, 30, 50), offWall(50 + 80 * 3, 40 + 100 * 2, 30, 50);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      const cv::Rect2d w(50 + 80 * c, 40 + 100 * r, 30, 50);
      if ((w & onWall).area() <= 0 && (w & offWall).area() <= 0) detected.push_back(w);
    }
  const cv::Size size(400, 340);
  CompletionEvidence ev;
  ev.wall_prior = cv::Mat(size, CV_32F, cv::Scalar(0.9f));
  ev.wall_prior(cv::Rect(265, 0, 135, 340)).setTo(0.0f);  // the neighbour, right of x = 265
  auto heat = std::make_shared<lattice::WindowHeatmap>();
  heat->heat = cv::Mat(size, CV_32F, cv::Scalar(0.05f));
  heat->heat(cv::Rect(onWall)).setTo(0.8f);
  cv::integral(heat->heat, heat->integral, CV_64F);
  heat->scale = 1.0;
  ev.heat = heat;
  CompletionOptions o;
  const CompletionResult without = completeLattice(detected, size, o);
  EXPECT_EQ(without.inferred, 2);
  const CompletionResult r = completeLattice(detected, size, o, std::nullopt, cv::Mat(), ev);
  ASSERT_EQ(r.inferred, 1);
  EXPECT_EQ(r.rejected_off_wall, 1);
  for (const auto& w : r.windows) {
    EXPECT_GE(w.confidence, 0.0);
    if (!w.inferred) continue;
    EXPECT_GT(rectIou(w.rect, onWall), 0.99);
    EXPECT_NEAR(w.window_evidence, 0.8, 1e-6);
    // Combined score 0.8 + 0.8 * 1 (four discovered neighbours) + 0.4 * 0.9, clipped to 1.
    EXPECT_NEAR(w.confidence, 1.0, 1e-6);
    EXPECT_NEAR(w.ring_wall, 0.9, 1e-6);
  }
  o.min_score = 2.5;  // above the gap's combined score (1.96)
  const CompletionResult strict = completeLattice(detected, size, o, std::nullopt, cv::Mat(), ev);
  EXPECT_EQ(strict.inferred, 0);
  EXPECT_EQ(strict.rejected_evidence, 1);
  // Without window evidence the confidence is the wall around the window.
  ev.heat = nullptr;
  o.min_confidence = 0;
  o.min_score = CompletionOptions().min_score;
  const CompletionResult wallOnly = completeLattice(detected, size, o, std::nullopt, cv::Mat(), ev);
  for (const auto& w : wallOnly.windows)
    if (w.inferred) {
      EXPECT_NEAR(w.confidence, 0.9, 1e-6);
    }
  // A prior of another size is an error, not a crash.
  ev.wall_prior = cv::Mat(10, 10, CV_32F, cv::Scalar(1));
  EXPECT_THROW(completeLattice(detected, size, o, std::nullopt, cv::Mat(), ev), InputError);
}

}  // namespace
}  // namespace fl::semantics
