// Learned window evidence (window_evidence.h): heatmap decoding and the MRF unary on synthetic
// ground truth (no model needed), and the shipped model (resources/models/windows.onnx) on
// synthetic facades with known windows: it loads, finds the windows, gives the same windows
// at 0.5x..4x, and an image without windows is not an error. Timings printed, never asserted.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/lattice/evaluate.h"
#include "engine/lattice/lattice.h"
#include "engine/lattice/local_resolve.h"
#include "engine/lattice/window_evidence.h"
#include "engine/synth/facade.h"
#include "engine/synth/render.h"

namespace fl::lattice {
namespace {

WindowHeatmap heatFrom(const cv::Mat& heat, double scale) {
  WindowHeatmap h;
  h.heat = heat;
  h.scale = scale;
  cv::integral(h.heat, h.integral, CV_64F);
  return h;
}

std::vector<std::array<cv::Point2d, 4>> quadsOf(const std::vector<Window>& ws, double f = 1.0) {
  std::vector<std::array<cv::Point2d, 4>> q;
  for (const auto& w : ws) {
    auto a = w.quad;
    for (auto& p : a) p *= f;
    q.push_back(a);
  }
  return q;
}

TEST(WindowEvidence, TokensAreTheShrunkBoxesGrownBack) {
  // Heat 0.9 on three boxes shrunk to 60 % (heat at half the image scale): the tokens are the
  // original boxes in image coordinates, best mean heat first.
  const std::vector<cv::Rect2d> boxes{{40, 40, 50, 70}, {140, 40, 50, 70}, {40, 160, 100, 40}};
  cv::Mat heat(150, 150, CV_32F, cv::Scalar(0.05));
  const double s = 0.5;
  float v = 0.95f;
  for (const auto& b : boxes) {
    const cv::Rect2d sh(b.x + 0.2 * b.width, b.y + 0.2 * b.height, 0.6 * b.width, 0.6 * b.height);
    heat(cv::Rect(cvRound(sh.x * s), cvRound(sh.y * s), cvRound(sh.width * s), cvRound(sh.height * s))).setTo(v);
    v -= 0.1f;
  }
  WindowEvidenceOptions o;
  o.extra_thresholds.clear();
  const auto toks = windowTokens(heatFrom(heat, s), o);
  ASSERT_EQ(toks.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const cv::Rect2d& b = boxes[i];
    const std::vector<cv::Point2d> truth{b.tl(), {b.x, b.y + b.height}, b.br(), {b.x + b.width, b.y}};
    EXPECT_GT(polygonIoU({toks[i].quad.begin(), toks[i].quad.end()}, truth), 0.85) << i;
    EXPECT_NEAR(toks[i].score, 0.95 - 0.1 * static_cast<double>(i), 1e-4);
  }
  // Blank heat: no tokens, no error.
  EXPECT_TRUE(windowTokens(heatFrom(cv::Mat(64, 64, CV_32F, cv::Scalar(0.1)), 1.0), o).empty());
}

TEST(WindowEvidence, ExtentChannelsGiveTheWholeBox) {
  // A 3-channel model's extent map (the whole box's width and height in heat px) at the pixels
  // of a ragged, off-centre heat blob: the token is the box of the blob's heat-weighted centroid
  // and the predicted size, not the blob's bounding box grown by 1/shrink.
  const cv::Rect2d box(50, 40, 40, 60);  // heat px = coordinates (scale 1)
  cv::Mat heat(160, 160, CV_32F, cv::Scalar(0.02));
  cv::Mat extent(160, 160, CV_32FC2, cv::Scalar(1, 1));
  // The blob: the centre 60 % box, plus a spur to the right (a ragged heatmap edge).
  const cv::Rect core(62, 58, 16, 24);
  heat(core).setTo(0.9);
  heat(cv::Rect(78, 68, 10, 3)).setTo(0.6);
  extent(cv::Rect(50, 40, 50, 60)).setTo(cv::Scalar(box.width, box.height));
  WindowHeatmap h = heatFrom(heat, 1.0);
  h.extent = extent;
  WindowEvidenceOptions o;
  o.extra_thresholds.clear();
  o.use_extent = true;  // off by default (window_evidence.h)
  const std::vector<cv::Point2d> truth{box.tl(), {box.x, box.y + box.height}, box.br(), {box.x + box.width, box.y}};
  o.extent_mode = WindowEvidenceOptions::ExtentMode::Extent;
  const auto withExtent = windowTokens(h, o);
  ASSERT_EQ(withExtent.size(), 1u);
  const double iouExtent = polygonIoU({withExtent[0].quad.begin(), withExtent[0].quad.end()}, truth);
  EXPECT_GT(iouExtent, 0.9);
  o.use_extent = false;  // the grown bounding box: the spur widens it
  const auto grown = windowTokens(h, o);
  ASSERT_EQ(grown.size(), 1u);
  EXPECT_LT(polygonIoU({grown[0].quad.begin(), grown[0].quad.end()}, truth), iouExtent);
  // Both: the two readings of the one component, the MRF picks.
  o.use_extent = true;
  o.extent_mode = WindowEvidenceOptions::ExtentMode::Both;
  const auto both = windowTokens(h, o);
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0].quad, grown[0].quad);
  EXPECT_EQ(both[1].quad, withExtent[0].quad);
}

TEST(WindowEvidence, ResidualRoundsKeepEveryWindowOnce) {
  // Bay pairs: windows at x = 40, 100 | 260, 320 | 480, 540 over 5 floors, i.e. two column
  // spacings (60 inside a pair, 160 between pairs). On this clean facade the first MAP already
  // links both spacings; the residual rounds and the row attachment
  // (LatticeOptions::residual_rounds, attach_min_heat) must then lose no window, add no
  // duplicate, and keep every window's lattice and node valid.
  cv::Mat image(560, 640, CV_8UC3, cv::Scalar(190, 200, 205));
  cv::Mat heat(560, 640, CV_32F, cv::Scalar(0.02));
  std::vector<cv::Rect2d> truth;
  for (int r = 0; r < 5; ++r)
    for (int x : {40, 100, 260, 320, 480, 540}) {
      const cv::Rect box(x, 40 + 100 * r, 40, 60);
      cv::rectangle(image, box, cv::Scalar(70, 60, 50), cv::FILLED);
      cv::rectangle(image, box, cv::Scalar(25, 25, 25), 3);
      const cv::Rect shrunk(box.x + 8, box.y + 12, 24, 36);
      heat(shrunk).setTo(0.95);
      truth.emplace_back(box);
    }
  LatticeOptions o;
  o.tokenizer = TokenizerKind::Learned;
  o.heatmap = std::make_shared<WindowHeatmap>(heatFrom(heat, 1.0));
  o.mcmc.seed = 2;
  o.residual_rounds = 0;
  const LatticeResult one = discoverLattice(image, o);
  o.residual_rounds = 2;
  const LatticeResult more = discoverLattice(image, o);
  const WindowScore s1 = scoreWindows(quadsOf(one.detections), truth, 0.5);
  const WindowScore s2 = scoreWindows(quadsOf(more.detections), truth, 0.5);
  std::printf("bay pairs: %zu lattices %d/%d windows without residual rounds, %zu lattices %d/%d with\n",
              one.lattices.size(), s1.true_positives, s1.truth, more.lattices.size(), s2.true_positives, s2.truth);
  EXPECT_GE(s2.true_positives, s1.true_positives);
  EXPECT_GE(s2.recall(), 0.9);
  EXPECT_GE(s2.precision(), 0.95);
  // The first solve's lattices, ids and state are kept; every window names a real lattice and
  // node, and no two windows overlap.
  ASSERT_GE(more.lattices.size(), one.lattices.size());
  for (const auto& w : more.detections) {
    ASSERT_GE(w.lattice, 0);
    ASSERT_LT(w.lattice, static_cast<int>(more.lattices.size()));
    const auto& nodes = more.lattices[static_cast<std::size_t>(w.lattice)].nodes;
    EXPECT_TRUE(std::binary_search(nodes.begin(), nodes.end(), w.node));
  }
  for (std::size_t i = 0; i < more.detections.size(); ++i)
    for (std::size_t j = i + 1; j < more.detections.size(); ++j)
      EXPECT_LT(polygonIoU({more.detections[i].quad.begin(), more.detections[i].quad.end()},
                           {more.detections[j].quad.begin(), more.detections[j].quad.end()}),
                0.2);
}

// A 4x5 grid of equal dark quads on a light wall, their tokens, and a heatmap that says every
// quad is a window (0.97) except node 12 (row 2, column 2), which keeps the wall's 0.02.
struct ColdQuadGrid {
  cv::Mat image, heat;
  std::vector<Token> toks;
};

ColdQuadGrid gridWithOneColdQuad() {
  ColdQuadGrid g{cv::Mat(400, 500, CV_8UC3, cv::Scalar(200, 200, 200)),
                 cv::Mat(400, 500, CV_32F, cv::Scalar(0.02)), {}};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      const cv::Rect box(60 + 80 * c, 50 + 90 * r, 40, 50);
      cv::rectangle(g.image, box, cv::Scalar(60, 60, 60), cv::FILLED);
      cv::rectangle(g.image, box, cv::Scalar(20, 20, 20), 3);
      g.toks.push_back(tokenFromRect(box));
      if (!(r == 2 && c == 2)) g.heat(box).setTo(0.97);
    }
  return g;
}

TEST(WindowEvidence, UnaryKeepsNonWindowsOutOfTheLattice) {
  // A 4x5 grid of equal quads; the heatmap says every quad is a window except one. With a
  // unary that outweighs what linking a perfect grid node gains (its own and its neighbours'
  // degree terms, 2 x 1.75 per link, and the δ of missing links: λ 8 x logit(0.02) / 4 = -7.8
  // per link) the MAP leaves that one isolated; with weight 0 (the thesis's model) it is
  // linked like the others. (The default λ is a preference, not a veto: chosen on CMP,
  // window_evidence.h.)
  const auto [image, heat, toks] = gridWithOneColdQuad();
  const auto h = std::make_shared<WindowHeatmap>(heatFrom(heat, 1.0));
  LatticeOptions o;
  o.heatmap = h;
  o.mcmc.seed = 3;
  o.evidence.unary_weight = 16;
  const LatticeResult with = solveLattice(toks, TokenKind::Quad, image, o, {});
  ASSERT_EQ(with.graph.unary.size(), toks.size());
  EXPECT_NEAR(with.graph.unary[12], 16 * std::log(0.02 / 0.98), 1e-9);
  EXPECT_NEAR(with.graph.unary[0], 16 * std::log(0.97 / 0.03), 1e-4);
  // log Φ gains a quarter of the unary per link.
  LatticeState st(static_cast<int>(toks.size()));
  const double isolated = logPhi(with.graph, st, 0);
  st.setEdge(0, 1, Dir::Right, 0.0);
  // (One link, the left one still missing: the δ terms are the missing-vector δ either way.)
  EXPECT_NEAR(logPhi(with.graph, st, 0) - isolated, 0.25 * with.graph.unary[0] + degreeGamma(with.graph), 1e-9);
  const auto linked = [](const LatticeResult& r, int v) {
    const auto& s = r.mcmc.best;
    const auto k = static_cast<std::size_t>(v);
    return s.right[k] >= 0 || s.left[k] >= 0 || s.up[k] >= 0 || s.down[k] >= 0;
  };
  EXPECT_FALSE(linked(with, 12));
  int others = 0;
  for (int v = 0; v < 20; ++v) others += v != 12 && linked(with, v);
  EXPECT_EQ(others, 19);
  o.evidence.unary_weight = 0;
  const LatticeResult without = solveLattice(toks, TokenKind::Quad, image, o, {});
  EXPECT_TRUE(without.graph.unary.empty());
  EXPECT_TRUE(linked(without, 12));
}

// The shipped model (source tree or install), loaded once.
std::shared_ptr<const WindowModel> shippedModel() {
  static std::shared_ptr<const WindowModel> m = [] {
    const auto path = findWindowModel();
    if (!path) return std::shared_ptr<const WindowModel>();
    const auto t0 = std::chrono::steady_clock::now();
    auto model = WindowModel::load(*path);
    std::printf("window model %s: loaded in %.0f ms\n", path->string().c_str(),
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    return std::shared_ptr<const WindowModel>(model);
  }();
  return m;
}

TEST(WindowEvidence, ShippedModelIsFound) {
  ASSERT_TRUE(findWindowModel().has_value()) << "resources/models/windows.onnx is part of the source tree";
  ASSERT_TRUE(shippedModel());
  EXPECT_THROW(WindowModel::load("/nonexistent/windows.onnx"), InputError);
}

struct SynthFacade {
  cv::Mat image;
  std::vector<cv::Rect2d> windows;
};

SynthFacade synthFacade(std::uint64_t seed) {
  synth::FacadeOptions fo;
  fo.seed = seed;
  const synth::FacadeTexture t = synth::generateFacade(fo);
  SynthFacade f;
  f.image = synth::toBgr8(t.image);
  for (const auto& w : t.windows) f.windows.push_back(w.rect);
  return f;
}

LatticeOptions learnedOptions() {
  LatticeOptions o;
  o.tokenizer = TokenizerKind::Learned;
  o.window_model = shippedModel();
  o.mcmc.seed = 1;
  return o;
}

TEST(WindowEvidence, ShippedModelFindsSyntheticFacadeWindows) {
  ASSERT_TRUE(shippedModel());
  for (std::uint64_t seed : {1, 2}) {
    const SynthFacade f = synthFacade(seed);
    const auto t0 = std::chrono::steady_clock::now();
    const LatticeResult r = discoverLattice(f.image, learnedOptions());
    const WindowScore s = scoreWindows(quadsOf(r.detections), f.windows, 0.5);
    std::printf("seed %d %dx%d: %d tokens, %zu lattices, %d/%d windows found (%d found), F1 %.3f, %.0f ms "
                "(evidence %.0f ms)\n",
                static_cast<int>(seed), f.image.cols, f.image.rows, r.tokens, r.lattices.size(), s.true_positives,
                s.truth, s.predicted, s.f1(),
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(),
                r.timings_ms.evidence);
    EXPECT_GE(s.f1(), 0.8) << "seed " << seed;
  }
}

TEST(WindowEvidence, SameWindowsFromHalfToFourTimesTheSize) {
  ASSERT_TRUE(shippedModel());
  const SynthFacade f = synthFacade(1);
  const LatticeResult ref = discoverLattice(f.image, learnedOptions());
  ASSERT_GE(ref.detections.size(), 10u);
  std::vector<cv::Rect2d> refBoxes;
  for (const auto& w : ref.detections) refBoxes.push_back(cv::Rect2d(w.quad[0], w.quad[2]));
  for (double k : {0.5, 2.0, 4.0}) {
    cv::Mat big;
    cv::resize(f.image, big, cv::Size(), k, k, k < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    const LatticeResult r = discoverLattice(big, learnedOptions());
    // Mapped back to the original's pixels, the windows are the original's (IoU >= 0.7).
    const WindowScore s = scoreWindows(quadsOf(r.detections, 1.0 / k), refBoxes, 0.7);
    std::printf("x%.1f (%dx%d): %d windows, %d of the original's %zu at IoU 0.7\n", k, big.cols, big.rows,
                s.predicted, s.true_positives, refBoxes.size());
    EXPECT_GE(s.precision(), 0.9) << "x" << k;
    EXPECT_GE(s.recall(), 0.9) << "x" << k;
  }
}

TEST(WindowEvidence, LocalResolveKeepsFormerWindows) {
  // The grid above, node 12 cold (heat 0.02) under a unary that vetoes it, but linked in the
  // state the user corrects (they kept it as a window). A solve free to re-decide it drops it
  // (warm start, no pinned edge: §5.3's chain on the whole graph); the editor's local re-solve
  // after an edit next to it (a pinned edge 13 -> 14, so 12's links are free) must not: a
  // correction never makes the lattice worse, the node keeps its links.
  const auto [image, heat, toks] = gridWithOneColdQuad();
  LatticeOptions o;
  o.heatmap = std::make_shared<WindowHeatmap>(heatFrom(heat, 1.0));
  o.mcmc.seed = 3;
  o.evidence.unary_weight = 16;
  std::vector<EdgeRef> grid;  // the user's state: every grid link
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      if (c + 1 < 5) grid.push_back({5 * r + c, 5 * r + c + 1, Dir::Right});
      if (r > 0) grid.push_back({5 * r + c, 5 * (r - 1) + c, Dir::Up});
    }
  auto windowsOf = [](const LatticeResult& r) {
    std::vector<int> nodes;
    for (const auto& w : r.detections) nodes.push_back(w.node);
    std::sort(nodes.begin(), nodes.end());
    return nodes;
  };
  auto has = [](const std::vector<int>& v, int x) { return std::binary_search(v.begin(), v.end(), x); };
  LatticeConstraints warm;
  warm.initial_edges = grid;
  const LatticeResult global = solveLattice(toks, TokenKind::Quad, image, o, warm);
  EXPECT_FALSE(has(windowsOf(global), 12)) << "the chain alone drops the cold node";
  LatticeConstraints edits;
  edits.pinned.push_back({13, 14, Dir::Right});
  const LatticeConstraints local = localResolveConstraints(static_cast<int>(toks.size()), grid, edits, {});
  const std::vector<int> around = editNeighbourhood(static_cast<int>(toks.size()), grid, edits, 1);
  ASSERT_TRUE(std::binary_search(around.begin(), around.end(), 12));
  const LatticeResult solved = solveLattice(toks, TokenKind::Quad, image, o, local);
  const std::vector<int> after = windowsOf(solved);
  EXPECT_EQ(after.size(), 20u);
  for (int v = 0; v < 20; ++v) EXPECT_TRUE(has(after, v)) << v;
  EXPECT_NE(std::find(solved.edges.begin(), solved.edges.end(), EdgeRef{13, 14, Dir::Right}), solved.edges.end());
}

TEST(WindowEvidence, EveryWindowHasALink) {
  // The editor rebuilds a result's lattices and windows from its links alone
  // (FacadeLattice::refresh: extractLattices, latticeWindows); a window without a link, as the
  // row attachment used to add, was in the job's windows and not in the editor's. On the
  // synthetic 4 x 5 facade of the editor-vs-job test (and two more): every window of every
  // lattice has a link, and the rebuild gives the best lattice's windows.
  ASSERT_TRUE(shippedModel());
  for (std::uint64_t seed : {3, 1, 2}) {
    synth::FacadeOptions fo;
    fo.rows = 4;
    fo.cols = 5;
    fo.pixels_per_metre = 24.0;
    fo.wall = "plaster";
    fo.seed = seed;
    const cv::Mat image = synth::toBgr8(synth::generateFacade(fo).image);
    LatticeOptions o;
    o.tokenizer = TokenizerKind::Learned;
    o.window_model = shippedModel();
    const LatticeResult r = discoverLattice(image, o);
    ASSERT_FALSE(r.windows.empty()) << seed;
    EXPECT_EQ(r.min_lattice_nodes, o.learned_min_lattice_nodes) << "the learned evidence's lattice rule";
    for (const auto& l : r.lattices) EXPECT_GE(static_cast<int>(l.nodes.size()), o.learned_min_lattice_nodes);
    std::vector<int> degree(static_cast<std::size_t>(r.graph.size()), 0);
    for (const auto& e : r.edges) ++degree[static_cast<std::size_t>(e.from)], ++degree[static_cast<std::size_t>(e.to)];
    for (const auto& w : r.detections) EXPECT_GT(degree[static_cast<std::size_t>(w.node)], 0) << "seed " << seed;
    LatticeState s(r.graph.size());
    for (const auto& e : r.edges) s.setEdge(e.from, e.to, e.dir, 0.0);
    const std::vector<Lattice> lattices = extractLattices(r.graph, s, r.min_lattice_nodes);
    ASSERT_FALSE(lattices.empty());
    const std::vector<Window> rebuilt = latticeWindows(r.graph, s, lattices.front());
    std::printf("seed %d: %zu windows, %zu detections, rebuilt from the links %zu\n", static_cast<int>(seed),
                r.windows.size(), r.detections.size(), rebuilt.size());
    ASSERT_EQ(rebuilt.size(), r.windows.size()) << "seed " << seed;
    for (std::size_t k = 0; k < rebuilt.size(); ++k) EXPECT_EQ(rebuilt[k].node, r.windows[k].node) << "seed " << seed;
  }
}

TEST(WindowEvidence, FinePassOnlyForSmallOrFewWindows) {
  // First-pass heat (scale 0.5: heat px per image px) on a grid of shrunk window boxes: the
  // fine pass is asked for when the windows are small at the work scale or too few, never
  // with fine_scale 1.
  const auto grid = [](int side, int n) {
    cv::Mat heat(400, 400, CV_32F, cv::Scalar(0.02));
    for (int i = 0; i < n; ++i) {
      const int r = i / 8, c = i % 8;
      heat(cv::Rect(10 + 45 * c, 10 + 45 * r, side, side + 4)).setTo(0.9);
    }
    return heatFrom(heat, 0.5);
  };
  WindowEvidenceOptions o;
  double med = 0;
  // 6 heat px grown by 1/0.6 = 10 work px < 14: small.
  EXPECT_TRUE(needsFinePass(grid(6, 40), o, &med));
  EXPECT_NEAR(med, 10.0, 0.5);
  // 20 heat px -> 33 work px: the first pass is enough.
  EXPECT_FALSE(needsFinePass(grid(20, 40), o, &med));
  EXPECT_NEAR(med, 33.3, 0.5);
  // Big but only 3 hypotheses: look again.
  EXPECT_TRUE(needsFinePass(grid(20, 3), o));
  o.fine_scale = 1.0;
  EXPECT_FALSE(needsFinePass(grid(6, 40), o));
  o.fine_scale = 8.0;
  EXPECT_THROW(o.Check(), OptionError);
}

TEST(WindowEvidence, MinAreaIsInWorkPixels) {
  // A blob of 4 x 4 heat px is 16 work px at work_factor 1 (kept, min_area 6) but 4 work px
  // on a map fused at twice the work scale (dropped): the fine pass changes the map's
  // resolution, not what counts as noise.
  cv::Mat heat(64, 64, CV_32F, cv::Scalar(0.02));
  heat(cv::Rect(20, 20, 4, 4)).setTo(0.9);
  WindowHeatmap h = heatFrom(heat, 1.0);
  WindowEvidenceOptions o;
  EXPECT_EQ(windowTokens(h, o).size(), 1u);
  h.work_factor = 2.0;
  EXPECT_TRUE(windowTokens(h, o).empty());
}

TEST(WindowEvidence, FinePassFindsTinyWindows) {
  // A synthetic facade of 24 floors x 30 bays: at the net's 512 px work scale its windows
  // are about 8 x 10 px, smaller than any window the net was trained on. The fine pass (the
  // net on the image at fine_scale x, 1.5 by default) must find more of them than the first
  // pass alone.
  ASSERT_TRUE(shippedModel());
  synth::FacadeOptions fo;
  fo.rows = 24;
  fo.cols = 30;
  fo.pixels_per_metre = 12.0;
  fo.seed = 3;
  const synth::FacadeTexture t = synth::generateFacade(fo);
  const cv::Mat image = synth::toBgr8(t.image);
  std::vector<cv::Rect2d> truth;
  for (const auto& w : t.windows) truth.push_back(w.rect);
  LatticeOptions o = learnedOptions();
  o.evidence.fine_scale = 1.0;
  const LatticeResult coarse = discoverLattice(image, o);
  o.evidence.fine_scale = WindowEvidenceOptions{}.fine_scale;  // the default (1.5)
  ASSERT_GT(o.evidence.fine_scale, 1.0);
  const LatticeResult fine = discoverLattice(image, o);
  ASSERT_TRUE(fine.heatmap);
  EXPECT_GT(fine.heatmap->work_factor, 1.0) << "the fine pass did not run";
  const WindowScore sc = scoreWindows(quadsOf(coarse.detections), truth, 0.5);
  const WindowScore sf = scoreWindows(quadsOf(fine.detections), truth, 0.5);
  std::printf("%dx%d, %zu windows: first pass only F1 %.3f (%d found, %d true), with the fine pass F1 %.3f "
              "(%d found, %d true; evidence %.0f ms vs %.0f ms)\n",
              image.cols, image.rows, truth.size(), sc.f1(), sc.predicted, sc.true_positives, sf.f1(), sf.predicted,
              sf.true_positives, fine.timings_ms.evidence, coarse.timings_ms.evidence);
  // Measured: first pass F1 0.51 (286 of 720), with the fine pass 0.88 (629) at 2x, 0.93 (659) at 1.5x.
  EXPECT_GE(sf.recall(), sc.recall() + 0.2);
  EXPECT_GE(sf.f1(), 0.8);
}

TEST(WindowEvidence, NothingToFindIsNotAnError) {
  ASSERT_TRUE(shippedModel());
  const cv::Mat blank(300, 400, CV_8UC3, cv::Scalar(180, 190, 200));
  LatticeResult r;
  ASSERT_NO_THROW(r = discoverLattice(blank, learnedOptions()));
  EXPECT_TRUE(r.detections.empty());
  EXPECT_FALSE(r.message.empty());
}

}  // namespace
}  // namespace fl::lattice
