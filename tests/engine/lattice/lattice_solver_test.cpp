// Lattice discovery, continued from lattice_test.cpp (the same executable): MSER and NCC tokens,
// overlapping duplicates across lattices, the cached / incremental solver against a full solve,
// windows against the pane lattice inside them, token suppression and edge coverage.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/geometry/polygon.h"
#include "engine/lattice/lattice.h"
#include "engine/synth/facade_scene.h"
#include "tests/engine/test_util.h"
#include "tests/engine/lattice/lattice_test_util.h"

namespace fl::lattice {
namespace {

TEST(LatticeMser, GroupsMserTokensOfADotGrid) {
  DotGridSpec s;
  s.seed = 51;
  const DotGrid g = makeDots(s);
  LatticeOptions o = dotOptions();
  o.tokenizer = TokenizerKind::Mser;
  const LatticeResult r = discoverLattice(g.image, o);
  const EdgeStats st = scoreEdges(g, r);
  std::printf("[mser] tokens %d  recovered %d/%d  false %d of %d\n", r.tokens, st.recovered, st.trueEdges,
              st.falseEdges, st.found);
  EXPECT_GE(st.recall(), 0.9);
  EXPECT_LE(st.falseRate(), 0.05);
}

TEST(LatticeInput, LargeImagesAreTokenizedDownscaledInImageCoordinates) {
  DotGridSpec s;
  s.seed = 61;
  s.spacing = 60;
  const DotGrid g = makeDots(s);
  LatticeOptions o = dotOptions();
  o.max_image_side = g.image.cols / 2;
  const LatticeResult r = discoverLattice(g.image, o);
  EXPECT_EQ(r.image_size, g.image.size());
  const EdgeStats st = scoreEdges(g, r);  // matches nodes to dots in full-size coordinates
  EXPECT_GE(st.recall(), 0.98);
  EXPECT_LE(st.falseRate(), 0.02);
}

}  // namespace
}  // namespace fl::lattice

namespace fl::lattice {
namespace {

// §5.4: the NCC tokenizer on a noisy, smoothly deformed grid of dots, the patch one dot.
TEST(LatticeNcc, GroupsCorrelationPeaksOfAUserPatch) {
  DotGridSpec s;
  s.seed = 71;
  s.noise = 10;
  s.warp = 5;
  const DotGrid g = makeDots(s);
  LatticeOptions o = dotOptions();
  o.tokenizer = TokenizerKind::Ncc;
  const cv::Point c(cvRound(g.pos[12].x), cvRound(g.pos[12].y));
  o.ncc.patch = cv::Rect(c.x - 9, c.y - 9, 19, 19);
  const LatticeResult r = discoverLattice(g.image, o);
  const EdgeStats st = scoreEdges(g, r);
  std::printf("[ncc] tokens %d  recovered %d/%d  false %d of %d\n", r.tokens, st.recovered, st.trueEdges,
              st.falseEdges, st.found);
  EXPECT_GE(r.tokens, 78);
  EXPECT_LE(r.tokens, 84);
  EXPECT_GE(st.recall(), 0.95);
  EXPECT_LE(st.falseRate(), 0.03);
  // Bad patches are InputErrors naming the patch; a flat image gives no tokens.
  o.ncc.patch = cv::Rect(g.image.cols - 5, 0, 20, 20);
  EXPECT_THROW(discoverLattice(g.image, o), InputError);
  o.ncc.patch = cv::Rect();
  EXPECT_THROW(discoverLattice(g.image, o), InputError);
  o.ncc.patch = cv::Rect(10, 10, 20, 20);
  const LatticeResult blank = discoverLattice(cv::Mat(200, 200, CV_8UC1, cv::Scalar(90)), o);
  EXPECT_EQ(blank.tokens, 0);
  EXPECT_FALSE(blank.message.empty());
  EXPECT_EQ(tokenizerFromString("ncc"), TokenizerKind::Ncc);
}

}  // namespace
}  // namespace fl::lattice

namespace fl::lattice {
namespace {

bool overlapInOneLattice(const LatticeResult& r, int* a = nullptr, int* b = nullptr) {
  for (const auto& l : r.lattices)
    for (std::size_t i = 0; i < l.nodes.size(); ++i)
      for (std::size_t j = i + 1; j < l.nodes.size(); ++j)
        if (quadsOverlap(r.graph.tokens[static_cast<std::size_t>(l.nodes[i])],
                         r.graph.tokens[static_cast<std::size_t>(l.nodes[j])])) {
          if (a) *a = l.nodes[i];
          if (b) *b = l.nodes[j];
          return true;
        }
  return false;
}

// B_ovl over a whole lattice: a skewed duplicate of a window, pinned to the window's left
// neighbour (so it must stay), and the window itself, still linked up/down/right, would share one
// component; the window is cut out and its links go to the duplicate.
TEST(LatticeOverlap, ASkewedDuplicateNeverSharesALatticeWithItsWindow) {
  const SynthFacadeDiscovery run = discoverOnSynthFacade(4);
  const cv::Mat& img = run.facade.image;
  const LatticeOptions& o = run.options;
  const LatticeResult& first = run.result;
  ASSERT_FALSE(first.lattices.empty());
  EXPECT_FALSE(overlapInOneLattice(first));
  // A window of the best lattice with a left neighbour and two more links.
  int win = -1;
  for (int v : first.lattices.front().nodes) {
    const std::size_t k = static_cast<std::size_t>(v);
    const auto& s = first.mcmc.best;
    if (s.left[k] >= 0 && s.right[k] >= 0 && (s.up[k] >= 0 || s.down[k] >= 0)) {
      win = v;
      break;
    }
  }
  ASSERT_GE(win, 0);
  const int leftNb = first.mcmc.best.left[static_cast<std::size_t>(win)];
  std::array<cv::Point2d, 4> dup = first.graph.tokens[static_cast<std::size_t>(win)].quad;
  dup[2] += cv::Point2d(3, 2);  // bottom-right and top-right pulled out: a skewed copy
  dup[3] += cv::Point2d(4, -1);
  LatticeConstraints c;
  c.added_nodes.push_back(dup);
  const int dupId = first.graph.size();
  c.pinned.push_back({leftNb, dupId, Dir::Right});
  c.initial_edges = first.edges;
  std::vector<Token> tokens(first.graph.tokens.begin(), first.graph.tokens.begin() + first.tokens);
  LatticeOptions off = o;
  off.enforce_no_overlap = false;
  const LatticeResult without = solveLattice(tokens, TokenKind::Quad, img, off, c);
  const LatticeResult with = solveLattice(tokens, TokenKind::Quad, img, o, c);
  int a = -1, b = -1;
  const bool before = overlapInOneLattice(without, &a, &b);
  std::printf("[overlap] without enforcement: overlapping nodes %d and %d in one lattice: %s\n", a, b,
              before ? "yes" : "no");
  EXPECT_FALSE(overlapInOneLattice(with));
  EXPECT_NE(std::find(with.edges.begin(), with.edges.end(), EdgeRef{leftNb, dupId, Dir::Right}), with.edges.end());
  // The duplicate took the window's place: it has more than the pinned link.
  const std::size_t kd = static_cast<std::size_t>(dupId);
  const auto& s = with.mcmc.best;
  EXPECT_GE((s.right[kd] >= 0) + (s.up[kd] >= 0) + (s.down[kd] >= 0) + (s.left[kd] >= 0), 2);
  EXPECT_NEAR(with.mcmc.best_log_posterior, logPosterior(with.graph, with.mcmc.best), 1e-6);
}

// The editor's re-solve reuses the graph (LatticeSolver): same result as a full solve with the
// graph rebuilt, for a forbidden edge, an edited quad, an added node and a deleted node.
TEST(LatticeSolverTest, CachedResolveEqualsAFullSolve) {
  const SynthFacadeDiscovery run = discoverOnSynthFacade(5);
  const cv::Mat& img = run.facade.image;
  const LatticeOptions& o = run.options;
  const LatticeResult& first = run.result;
  ASSERT_GT(first.edges.size(), 10u);
  const std::vector<Token> tokens(first.graph.tokens.begin(), first.graph.tokens.begin() + first.tokens);
  const LatticeSolver solver(first.graph, first.tokens, img, o);
  LatticeConstraints c;
  c.initial_edges = first.edges;
  c.forbidden.push_back(first.edges[first.edges.size() / 3]);
  const int w0 = first.windows.front().node, w1 = first.windows.back().node;
  std::array<cv::Point2d, 4> q = first.graph.tokens[static_cast<std::size_t>(w0)].quad;
  for (auto& p : q) p += cv::Point2d(2, 1);
  c.edited_quads.emplace_back(w0, q);
  std::array<cv::Point2d, 4> added = first.graph.tokens[static_cast<std::size_t>(w1)].quad;
  for (auto& p : added) p += cv::Point2d(0, 40);
  c.added_nodes.push_back(added);
  c.deleted_nodes.push_back(first.windows[first.windows.size() / 2].node);
  for (const LatticeConstraints& cc : {LatticeConstraints{}, c}) {
    const LatticeResult full = solveLattice(tokens, TokenKind::Quad, img, o, cc);
    const LatticeResult cached = solver.solve(cc);
    ASSERT_EQ(full.graph.size(), cached.graph.size());
    for (int d = 0; d < 2; ++d)
      for (int k = 0; k < full.graph.size(); ++k) {
        const auto& a = full.graph.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
        const auto& b = cached.graph.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
        ASSERT_EQ(a.size(), b.size()) << "node " << k;
        for (std::size_t i = 0; i < a.size(); ++i) {
          EXPECT_EQ(a[i].node, b[i].node);
          EXPECT_DOUBLE_EQ(a[i].escore, b[i].escore);
        }
      }
    EXPECT_EQ(full.edges, cached.edges);
    EXPECT_DOUBLE_EQ(full.mcmc.best_log_posterior, cached.mcmc.best_log_posterior);
    std::printf("[re-solve] %zu constraints: graph full %.1f ms, cached %.1f ms; mcmc %.1f ms\n",
                cc.forbidden.size() + cc.edited_quads.size() + cc.added_nodes.size(), full.timings_ms.graph,
                cached.timings_ms.graph, cached.timings_ms.mcmc);
  }
}


// updateGraph with the candidate pools (interactive: re-solve <= 0.3 s after an edited or added
// quad) gives exactly the graph buildGraph gives on the edited tokens: candidates, E_scores,
// log B and reverse lists, for small and large moves, added nodes, a node edited twice.
TEST(LatticeSolverTest, IncrementalGraphUpdateEqualsARebuild) {
  const cv::Mat img = synthFacade(4).image;
  const std::vector<Token> tokens = rectangleTokens(img, RectangleTokenizerOptions{});
  ASSERT_GT(tokens.size(), 100u);
  ModelOptions mo;
  const LatticeGraph base = buildGraph(tokens, TokenKind::Quad, img, mo);
  ASSERT_TRUE(base.pools);
  auto shifted = [&](int id, cv::Point2d by) {
    std::array<cv::Point2d, 4> q = tokens[static_cast<std::size_t>(id)].quad;
    for (auto& p : q) p += by;
    return q;
  };
  const int n = static_cast<int>(tokens.size());
  struct Case {
    const char* name;
    std::vector<std::pair<int, std::array<cv::Point2d, 4>>> edits;
    std::vector<std::array<cv::Point2d, 4>> added;
  };
  const std::vector<Case> cases = {
      {"nudged quad", {{n / 2, shifted(n / 2, {2, 1})}}, {}},
      {"quad moved far", {{3, shifted(3, {0.3 * img.cols, 0.25 * img.rows})}}, {}},
      {"added node", {}, {shifted(5, {0, 40})}},
      {"several", {{1, shifted(1, {-4, 3})}, {n - 1, shifted(n - 1, {60, -30})}, {1, shifted(1, {9, 0})}},
       {shifted(7, {25, 0}), shifted(n / 3, {-30, 50})}},
  };
  for (const Case& c : cases) {
    std::vector<Token> edited = tokens;
    std::vector<int> changed;
    std::vector<cv::Point2d> oldCentres;
    for (const auto& q : c.added) {
      changed.push_back(static_cast<int>(edited.size()));
      edited.push_back(tokenFromCorners(q, 1.0));
    }
    for (const auto& [id, q] : c.edits) {
      oldCentres.push_back(edited[static_cast<std::size_t>(id)].center);
      edited[static_cast<std::size_t>(id)] = tokenFromCorners(q, edited[static_cast<std::size_t>(id)].score);
      changed.push_back(id);
    }
    const LatticeGraph full = buildGraph(edited, TokenKind::Quad, img, mo);
    LatticeGraph inc = base;
    inc.tokens = edited;
    updateGraph(inc, changed, oldCentres, img);
    EXPECT_FALSE(inc.pools) << c.name;  // stale after the edit
    ASSERT_EQ(full.size(), inc.size());
    int candidates = 0;
    for (int d = 0; d < 2; ++d)
      for (int k = 0; k < full.size(); ++k) {
        for (const auto* lists : {&full.out, &full.in}) {
          const auto& a = (*lists)[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
          const auto& b = (lists == &full.out ? inc.out : inc.in)[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
          ASSERT_EQ(a.size(), b.size()) << c.name << " node " << k << " dir " << d;
          for (std::size_t i = 0; i < a.size(); ++i) {
            ASSERT_EQ(a[i].node, b[i].node) << c.name << " node " << k;
            EXPECT_EQ(a[i].escore, b[i].escore) << c.name << " node " << k;
            EXPECT_EQ(a[i].logB, b[i].logB) << c.name << " node " << k;
          }
          candidates += static_cast<int>(a.size());
        }
      }
    EXPECT_GT(candidates, 1000) << c.name;
  }
}

}  // namespace
}  // namespace fl::lattice

namespace fl::lattice {
namespace {

// Detections across lattices keep the outermost repeated unit (§5.1): a 3 x 2 lattice of windows
// and, inside each window, two panes forming a 6 x 2 lattice of their own with stronger edges
// (twice the nodes, so the pane lattice ranks first by summed alignment). The windows are
// reported, not the panes.
TEST(LatticeDetections, WindowsWinOverThePaneLatticeInsideThem) {
  std::vector<Token> tokens;
  std::vector<int> windowIds;
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      Token w = tokenFromRect({40.0 + 100.0 * c, 40.0 + 100.0 * r, 50, 60}, 0.5);
      w.alignment = 0.5;
      windowIds.push_back(static_cast<int>(tokens.size()));
      tokens.push_back(w);
      for (int p = 0; p < 2; ++p) {
        Token pane = tokenFromRect({44.0 + 100.0 * c + 22.0 * p, 44.0 + 100.0 * r, 19, 52}, 0.6);
        pane.alignment = 0.6;
        tokens.push_back(pane);
      }
    }
  const LatticeGraph g = buildGraph(tokens, TokenKind::Quad, cv::Mat(), ModelOptions{});
  LatticeState s(g.size());
  // Window k = 3 * (row) + col has id 3 * k; its panes 3 * k + 1, 3 * k + 2.
  auto win = [](int r, int c) { return 3 * (3 * r + c); };
  auto pane = [](int r, int c, int p) { return 3 * (3 * r + c) + 1 + p; };
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      if (c + 1 < 3) s.setEdge(win(r, c), win(r, c + 1), Dir::Right, 0.0);
      if (r == 1) s.setEdge(win(r, c), win(0, c), Dir::Up, 0.0);
      s.setEdge(pane(r, c, 0), pane(r, c, 1), Dir::Right, 0.0);
      if (c + 1 < 3) s.setEdge(pane(r, c, 1), pane(r, c + 1, 0), Dir::Right, 0.0);
      if (r == 1)
        for (int p = 0; p < 2; ++p) s.setEdge(pane(r, c, p), pane(0, c, p), Dir::Up, 0.0);
    }
  const std::vector<Lattice> lattices = extractLattices(g, s, 5);
  ASSERT_EQ(lattices.size(), 2u);
  EXPECT_EQ(lattices.front().nodes.size(), 12u);  // the pane lattice ranks first
  const std::vector<Window> det = allLatticeWindows(g, s, lattices);
  std::vector<int> nodes;
  for (const auto& w : det) nodes.push_back(w.node);
  std::sort(nodes.begin(), nodes.end());
  EXPECT_EQ(nodes, windowIds);
  for (const auto& w : det) EXPECT_EQ(w.lattice, 1);
}

// nms_iou: no two rectangle tokens overlap above the threshold.
TEST(LatticeTokens, SuppressionLeavesNoOverlapAboveTheThreshold) {
  const cv::Mat img = synthFacade(3).image;
  RectangleTokenizerOptions o;
  o.nms_iou = 0.6;
  const std::vector<Token> toks = rectangleTokens(img, o);
  ASSERT_GT(toks.size(), 100u);
  auto box = [](const Token& t) {
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const auto& p : t.quad) {
      x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    }
    return cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
  };
  int worse = 0;
  for (std::size_t i = 0; i < toks.size(); ++i) {
    const cv::Rect2d a = box(toks[i]);
    for (std::size_t j = 0; j < i; ++j) {
      const cv::Rect2d b = box(toks[j]);
      const double in = (a & b).area();
      worse += in > 0.6 * (a.area() + b.area() - in) + 1e-9;
    }
  }
  EXPECT_EQ(worse, 0);
  o.nms_iou = 0.0;
  EXPECT_THROW(o.Check(), OptionError);
}


// Edge coverage (RectangleTokenizerOptions::coverage_threshold, tokenizers.cpp quadScore): a
// rectified facade of 5 x 6 dark two-pane windows on plaster, close together. A quad spanning
// two or three windows of a row (top and bottom sides on the windows' tops and bottoms, across
// the bare wall between them) or two floors of a column has nearly a window's mean boundary
// gradient (§5.3.1), and being larger it wins the overlap with the windows it spans (the window
// key alignment x sqrt(area) of latticeWindows / allLatticeWindows): by mean gradient alone the
// detections were such spanning quads (seen in the overlays). With the coverage (the smallest
// fraction of a side on an edge, coverage_threshold 10, opt-in) in the ranking and in
// Token::alignment, every window is a token and beats every spanning quad that contains it.
TEST(LatticeTokens, EdgeCoverageRanksWindowsOverQuadsSpanningSeveral) {
  cv::RNG rng(7);
  cv::Mat img(560, 600, CV_8UC3);
  rng.fill(img, cv::RNG::NORMAL, cv::Scalar::all(175), cv::Scalar::all(6));
  std::vector<cv::Rect2d> truth;
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 6; ++c) {
      const int w = 40 + static_cast<int>(rng.uniform(-2, 3)), h = 70 + static_cast<int>(rng.uniform(-2, 3));
      const cv::Rect rect(40 + 90 * c + static_cast<int>(rng.uniform(-2, 3)), 40 + 98 * r, w, h);
      cv::rectangle(img, rect, cv::Scalar::all(70 + rng.uniform(-8, 8)), cv::FILLED);
      // A mullion (two panes), lighter than the glass.
      cv::line(img, {rect.x + w / 2, rect.y}, {rect.x + w / 2, rect.y + h - 1}, cv::Scalar::all(150), 2);
      truth.emplace_back(rect.x, rect.y, rect.width, rect.height);
    }
  auto key = [](const Token& t) { return t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t)); };
  struct Stats {
    int windows = 0, spanning = 0, spanningWins = 0;
  };
  auto measure = [&](const RectangleTokenizerOptions& o) {
    const std::vector<Token> toks = rectangleTokens(img, o);
    Stats st;
    std::vector<double> bestKey(truth.size(), -1.0);  // best key of a token on each window
    for (std::size_t k = 0; k < truth.size(); ++k)
      for (const Token& t : toks)
        if (quadIoU(t.quad, truth[k]) >= 0.5) bestKey[k] = std::max(bestKey[k], key(t));
    for (double b : bestKey) st.windows += b >= 0;
    for (const Token& t : toks) {
      geometry::Polygon p;
      p.points.assign(t.quad.begin(), t.quad.end());
      std::vector<std::size_t> inside;
      for (std::size_t k = 0; k < truth.size(); ++k)
        if (geometry::contains(p, cv::Point2d(truth[k].x + 0.5 * truth[k].width, truth[k].y + 0.5 * truth[k].height)))
          inside.push_back(k);
      if (inside.size() < 2) continue;
      ++st.spanning;
      bool wins = false;  // beats the window token of one of the windows it spans
      for (std::size_t k : inside) wins = wins || key(t) > bestKey[k];
      st.spanningWins += wins;
    }
    return st;
  };
  RectangleTokenizerOptions o;
  o.tau_theta = 0.1;  // rectified
  EXPECT_EQ(o.coverage_threshold, 10.0);  // the default (tokenizers.h)
  const Stats cov = measure(o);
  o.coverage_threshold = 0.0;  // mean boundary gradient only (§5.3.1)
  const Stats mean = measure(o);
  std::printf("[coverage] %zu windows: coverage: %d windows tokenized, %d spanning quads, %d beat a window; "
              "mean gradient only: %d, %d, %d\n", truth.size(), cov.windows, cov.spanning, cov.spanningWins,
              mean.windows, mean.spanning, mean.spanningWins);
  // Measured: coverage 30 of 30 windows tokenized, 97 spanning quads, 0 beat a window; mean
  // gradient only 30, 124, 41.
  EXPECT_EQ(cov.windows, static_cast<int>(truth.size()));
  EXPECT_EQ(cov.spanningWins, 0);
  EXPECT_GT(mean.spanningWins, 0);  // the failure the coverage removes
  o.coverage_threshold = 10.0;
  for (const Token& t : rectangleTokens(img, o)) {  // coverage in [0, 1]
    EXPECT_GE(t.coverage, 0.0);
    EXPECT_LE(t.coverage, 1.0);
  }
  o.coverage_threshold = 0.0;
  for (const Token& t : rectangleTokens(img, o)) EXPECT_EQ(t.coverage, 1.0);  // off: not measured
}

}  // namespace
}  // namespace fl::lattice
