// Lattice discovery (thesis ch. 5) on synthetic ground truth: dot NRTs with deformation,
// distractors, missing nodes and noise; rendered facades with known windows; user constraints;
// determinism; bad input. Timings are printed, never asserted.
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
#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "engine/synth/render.h"
#include "tests/engine/test_util.h"

namespace fl::lattice {
namespace {

struct DotGrid {
  cv::Mat image;
  int rows = 0, cols = 0;
  double spacing = 0;
  std::vector<cv::Point2d> pos;   // row-major
  std::vector<char> present;      // row-major
};

struct DotGridSpec {
  int rows = 8, cols = 10;
  double spacing = 40;
  double jitter = 1.0;        // px, per dot
  double warp = 0.0;          // px amplitude of a smooth sinusoidal deformation
  double rotation_deg = 0.0;
  int distractors = 0;
  double missing = 0.0;       // fraction of missing dots
  double noise = 0.0;         // grey-level sigma
  std::uint64_t seed = 1;
};

DotGrid makeDots(const DotGridSpec& s) {
  Rng rng(s.seed);
  DotGrid g;
  g.rows = s.rows;
  g.cols = s.cols;
  g.spacing = s.spacing;
  const int w = static_cast<int>((s.cols + 2) * s.spacing), h = static_cast<int>((s.rows + 2) * s.spacing);
  g.image = cv::Mat(h, w, CV_8UC1, cv::Scalar(230));
  const double th = s.rotation_deg * CV_PI / 180, c = std::cos(th), sn = std::sin(th);
  const cv::Point2d mid(w / 2.0, h / 2.0);
  for (int r = 0; r < s.rows; ++r)
    for (int k = 0; k < s.cols; ++k) {
      double x = (k + 1.5) * s.spacing - mid.x, y = (r + 1.5) * s.spacing - mid.y;
      x += s.warp * std::sin(y / (3.0 * s.spacing)) + rng.normal(0, s.jitter);
      y += s.warp * std::sin(x / (4.0 * s.spacing)) + rng.normal(0, s.jitter);
      const cv::Point2d p(mid.x + c * x - sn * y, mid.y + sn * x + c * y);
      g.pos.push_back(p);
      const bool here = !rng.bernoulli(s.missing);
      g.present.push_back(here);
      if (here) cv::circle(g.image, cv::Point(cvRound(p.x), cvRound(p.y)), 5, cv::Scalar(30), -1, cv::LINE_AA);
    }
  for (int d = 0; d < s.distractors; ++d) {
    // Distractors between lattice points (never on them).
    for (int tries = 0; tries < 100; ++tries) {
      const cv::Point2d p(rng.uniform(10, w - 10), rng.uniform(10, h - 10));
      bool ok = true;
      for (const auto& q : g.pos) ok = ok && cv::norm(p - q) > 0.35 * s.spacing;
      if (!ok) continue;
      cv::circle(g.image, cv::Point(cvRound(p.x), cvRound(p.y)), 4, cv::Scalar(30), -1, cv::LINE_AA);
      break;
    }
  }
  if (s.noise > 0) {
    cv::Mat n(g.image.size(), CV_32F);
    cv::randn(n, 0, s.noise);  // cv RNG: deterministic for a fixed state
    cv::Mat f;
    g.image.convertTo(f, CV_32F);
    f += n;
    f.convertTo(g.image, CV_8U);
  }
  return g;
}

struct EdgeStats {
  int trueEdges = 0, recovered = 0, found = 0, falseEdges = 0;
  double recall() const { return trueEdges ? double(recovered) / trueEdges : 0; }
  double falseRate() const { return found ? double(falseEdges) / found : 0; }
};

// Grid cell (row-major index) of each node: the present dot within 0.3 spacings, else -1.
std::vector<int> gridCells(const DotGrid& g, const LatticeResult& r) {
  const auto& toks = r.graph.tokens;
  std::vector<int> cell(toks.size(), -1);
  for (std::size_t i = 0; i < toks.size(); ++i) {
    double best = 0.3 * g.spacing;
    for (std::size_t p = 0; p < g.pos.size(); ++p)
      if (g.present[p] && cv::norm(toks[i].center - g.pos[p]) < best) {
        best = cv::norm(toks[i].center - g.pos[p]);
        cell[i] = static_cast<int>(p);
      }
  }
  return cell;
}

EdgeStats scoreEdges(const DotGrid& g, const LatticeResult& r) {
  const std::vector<int> cell = gridCells(g, r);
  EdgeStats s;
  for (int r0 = 0; r0 < g.rows; ++r0)
    for (int c0 = 0; c0 < g.cols; ++c0) {
      const int p = r0 * g.cols + c0;
      if (!g.present[static_cast<std::size_t>(p)]) continue;
      if (c0 + 1 < g.cols && g.present[static_cast<std::size_t>(p + 1)]) ++s.trueEdges;
      if (r0 > 0 && g.present[static_cast<std::size_t>(p - g.cols)]) ++s.trueEdges;
    }
  for (const auto& e : r.edges) {
    ++s.found;
    const int a = cell[static_cast<std::size_t>(e.from)], b = cell[static_cast<std::size_t>(e.to)];
    if (a < 0 || b < 0) {
      ++s.falseEdges;
      continue;
    }
    const int ra = a / g.cols, ca = a % g.cols, rb = b / g.cols, cb = b % g.cols;
    if (e.dir == Dir::Right && ra == rb && cb == ca + 1) { ++s.recovered; continue; }
    if (e.dir == Dir::Up && ca == cb && rb == ra - 1) { ++s.recovered; continue; }
    // Across missing dots only (the relaxed lattice of §5.1 links over gaps): neither.
    bool gap = false;
    if (e.dir == Dir::Right && ra == rb && cb > ca + 1) {
      gap = true;
      for (int c = ca + 1; c < cb; ++c) gap = gap && !g.present[static_cast<std::size_t>(ra * g.cols + c)];
    }
    if (e.dir == Dir::Up && ca == cb && rb < ra - 1) {
      gap = true;
      for (int q = rb + 1; q < ra; ++q) gap = gap && !g.present[static_cast<std::size_t>(q * g.cols + ca)];
    }
    if (!gap) ++s.falseEdges;
  }
  return s;
}

LatticeOptions dotOptions(std::uint64_t seed = 7) {
  LatticeOptions o;
  o.tokenizer = TokenizerKind::Dots;
  o.mcmc.seed = seed;
  return o;
}

TEST(LatticeDots, RecoversSyntheticNrtEdges) {
  struct Case {
    const char* name;
    DotGridSpec spec;
  };
  std::vector<Case> cases;
  { DotGridSpec s; s.seed = 11; cases.push_back({"rigid", s}); }
  { DotGridSpec s; s.seed = 12; s.warp = 8; s.rotation_deg = 8; cases.push_back({"smooth deformation", s}); }
  { DotGridSpec s; s.seed = 13; s.distractors = 12; cases.push_back({"distractors", s}); }
  { DotGridSpec s; s.seed = 14; s.missing = 0.05; cases.push_back({"missing nodes", s}); }
  { DotGridSpec s; s.seed = 15; s.noise = 12; s.jitter = 2.0; cases.push_back({"noise", s}); }
  EdgeStats total;
  for (const auto& c : cases) {
    const DotGrid g = makeDots(c.spec);
    const LatticeResult r = discoverLattice(g.image, dotOptions());
    const EdgeStats s = scoreEdges(g, r);
    std::printf("[dots %-18s] tokens %3d  true %3d  recovered %3d (%.1f%%)  found %3d  false %2d (%.1f%%)"
                "  accept %.3f  graph %.1f ms  mcmc %.1f ms\n",
                c.name, r.tokens, s.trueEdges, s.recovered, 100 * s.recall(), s.found, s.falseEdges,
                100 * s.falseRate(), r.mcmc.acceptanceRate(), r.timings_ms.graph, r.timings_ms.mcmc);
    EXPECT_GE(s.recall(), 0.98) << c.name;
    EXPECT_LE(s.falseRate(), 0.02) << c.name;
    ASSERT_FALSE(r.lattices.empty()) << c.name;
    total.trueEdges += s.trueEdges;
    total.recovered += s.recovered;
    total.found += s.found;
    total.falseEdges += s.falseEdges;
  }
  std::printf("[dots total] recall %.2f%%  false %.2f%%\n", 100 * total.recall(), 100 * total.falseRate());
}

TEST(LatticeDots, McmcImprovesOnTheInitialisationAndRecordsATrace) {
  DotGridSpec s;
  s.seed = 21;
  s.distractors = 10;
  s.warp = 6;
  const DotGrid g = makeDots(s);
  const LatticeResult r = discoverLattice(g.image, dotOptions());
  EXPECT_GE(r.mcmc.best_log_posterior, r.mcmc.initial_log_posterior - 1e-9);
  EXPECT_EQ(r.mcmc.trace.size(), 1000u);
  EXPECT_GT(r.mcmc.accepted, 0);
  EXPECT_LT(r.mcmc.accepted, r.mcmc.iterations);
  // The reported best equals the posterior of the reported state.
  EXPECT_NEAR(r.mcmc.best_log_posterior, logPosterior(r.graph, r.mcmc.best), 1e-6);
  // Every edge is consistent: right/left and up/down links mirror each other.
  const auto& st = r.mcmc.best;
  for (int i = 0; i < st.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(i);
    if (st.right[k] >= 0) {
      EXPECT_EQ(st.left[static_cast<std::size_t>(st.right[k])], i);
    }
    if (st.up[k] >= 0) {
      EXPECT_EQ(st.down[static_cast<std::size_t>(st.up[k])], i);
    }
  }
  // The best lattice holds every grid dot, each at its true (row, col) relative to the others,
  // and at most a couple of distractors.
  ASSERT_FALSE(r.lattices.empty());
  const std::vector<int> cell = gridCells(g, r);
  int onGrid = 0, offGrid = 0;
  std::map<int, int> dr, dc;  // window row/col minus true row/col: one value each
  for (const auto& w : r.windows) {
    const int p = cell[static_cast<std::size_t>(w.node)];
    if (p < 0) {
      ++offGrid;
      continue;
    }
    ++onGrid;
    ++dr[w.row - p / g.cols];
    ++dc[w.col - p % g.cols];
  }
  EXPECT_EQ(onGrid, 80);
  EXPECT_LE(offGrid, 2);
  ASSERT_FALSE(dr.empty());
  int bestR = 0, bestC = 0;
  for (const auto& [k, v] : dr) bestR = std::max(bestR, v);
  for (const auto& [k, v] : dc) bestC = std::max(bestC, v);
  EXPECT_EQ(bestR, 80) << "rows of the lattice are not the grid's rows";
  EXPECT_EQ(bestC, 80) << "columns of the lattice are not the grid's columns";
}

TEST(LatticeDots, DeterministicForASeed) {
  DotGridSpec s;
  s.seed = 31;
  s.distractors = 8;
  s.warp = 5;
  const DotGrid g = makeDots(s);
  const LatticeResult a = discoverLattice(g.image, dotOptions(5));
  const LatticeResult b = discoverLattice(g.image, dotOptions(5));
  EXPECT_EQ(a.edges, b.edges);
  EXPECT_EQ(a.mcmc.best_log_posterior, b.mcmc.best_log_posterior);
  EXPECT_EQ(a.mcmc.trace, b.mcmc.trace);
  EXPECT_EQ(toJson(a)["edges"], toJson(b)["edges"]);
  // Re-solving with no edits from the previous state is deterministic too.
  LatticeConstraints warm;
  warm.initial_edges = a.edges;
  const LatticeResult c = discoverLattice(g.image, dotOptions(5), warm);
  const LatticeResult d = discoverLattice(g.image, dotOptions(5), warm);
  EXPECT_EQ(c.edges, d.edges);
}

// polishMap (mcmc.h): greedy ascent never lowers the posterior, takes out links that the
// model rejects, keeps pinned ones, and gives the same state twice.
TEST(LatticeDots, PolishRemovesWorseLinksAndKeepsPinnedOnes) {
  DotGridSpec spec;
  spec.seed = 13;
  spec.distractors = 12;
  const DotGrid dots = makeDots(spec);
  LatticeOptions o = dotOptions();
  o.mcmc.polish_sweeps = 0;
  const LatticeResult r = discoverLattice(dots.image, o);
  const LatticeGraph& g = r.graph;
  // Spoil the MAP: every node with a right link takes its worst right candidate instead.
  LatticeState spoiled = r.mcmc.best;
  std::vector<EdgeRef> bad;
  for (int k = 0; k < g.size() && bad.size() < 10; ++k) {
    const auto& cands = g.out[0][static_cast<std::size_t>(k)];
    if (spoiled.right[static_cast<std::size_t>(k)] < 0 || cands.size() < 2) continue;
    const int worst = cands.back().node;
    if (worst == spoiled.right[static_cast<std::size_t>(k)]) continue;
    spoiled.setEdge(k, worst, Dir::Right, cands.back().logB);
    bad.push_back({k, worst, Dir::Right});
  }
  ASSERT_GE(bad.size(), 5u);
  const double lpSpoiled = logPosterior(g, spoiled);
  LatticeState polished = spoiled;
  const int changes = polishMap(g, polished, {}, 20);
  const double lpPolished = logPosterior(g, polished);
  int badLeft = 0;
  for (const auto& e : bad) badLeft += polished.right[static_cast<std::size_t>(e.from)] == e.to;
  std::printf("[polish] %zu spoiled links: log p %.1f -> %.1f (MAP %.1f), %d changes, %d spoiled links left\n",
              bad.size(), lpSpoiled, lpPolished, logPosterior(g, r.mcmc.best), changes, badLeft);
  EXPECT_GT(changes, 0);
  EXPECT_GT(lpPolished, lpSpoiled);
  EXPECT_LT(badLeft, static_cast<int>(bad.size()) / 2);
  // Polishing a polished state changes nothing; the same input gives the same state.
  LatticeState again = polished;
  EXPECT_EQ(polishMap(g, again, {}, 20), 0);
  LatticeState twice = spoiled;
  polishMap(g, twice, {}, 20);
  EXPECT_EQ(stateEdges(twice), stateEdges(polished));
  // Pinned spoiled links stay, and the rest of the state still improves.
  LatticeState pinnedState = spoiled;
  polishMap(g, pinnedState, bad, 20);
  for (const auto& e : bad) EXPECT_EQ(pinnedState.right[static_cast<std::size_t>(e.from)], e.to);
  EXPECT_GE(logPosterior(g, pinnedState), lpSpoiled);
}

TEST(LatticeConstraintsTest, PinnedPresentForbiddenAbsent) {
  DotGridSpec s;
  s.seed = 41;
  const DotGrid g = makeDots(s);
  const LatticeResult first = discoverLattice(g.image, dotOptions());
  ASSERT_GT(first.edges.size(), 20u);
  // Forbid a true edge of the result, pin a wrong one (a node to its diagonal neighbour).
  const EdgeRef forbidden = first.edges[first.edges.size() / 2];
  int a = -1, diag = -1;
  for (int i = 0; i < first.mcmc.best.size() && diag < 0; ++i) {
    const int r = first.mcmc.best.right[static_cast<std::size_t>(i)];
    if (r < 0) continue;
    const int ru = first.mcmc.best.up[static_cast<std::size_t>(r)];
    if (ru >= 0 && i != forbidden.from && i != forbidden.to) {
      a = i;
      diag = ru;
    }
  }
  ASSERT_GE(diag, 0);
  LatticeConstraints c;
  c.forbidden.push_back(forbidden);
  c.pinned.push_back({a, diag, Dir::Right});
  c.initial_edges = first.edges;
  // Through the JSON format, as the CLI and the editor pass them.
  const LatticeConstraints parsed = LatticeConstraints::fromJson(c.toJson(), "constraints.json");
  const LatticeResult r = discoverLattice(g.image, dotOptions(), parsed);
  EXPECT_NE(std::find(r.edges.begin(), r.edges.end(), EdgeRef{a, diag, Dir::Right}), r.edges.end());
  EXPECT_EQ(std::find(r.edges.begin(), r.edges.end(), forbidden), r.edges.end());
  // The rest of the lattice survives the edits.
  EXPECT_GT(r.edges.size(), first.edges.size() - 6);
}

// Files on disk: number overflow and absurd nesting are InputErrors naming the file (found by
// fuzzing the io readers; the same guard is used here).
TEST(LatticeConstraintsTest, BadConstraintsFilesAreInputErrors) {
  const test::TempDir dir;
  const auto load = [&](const std::string& name, const std::string& text) {
    test::writeText(dir / name, text);
    return test::errorOf<InputError>([&] { LatticeConstraints::load(dir / name); });
  };
  EXPECT_NE(load("overflow.json", R"({"pinned": [{"from": 1e400, "to": 2}]})").find("overflow.json"),
            std::string::npos);
  EXPECT_NE(load("deep.json", std::string(5000, '[') + std::string(5000, ']')).find("deep.json"),
            std::string::npos);
  EXPECT_NE(load("garbage.json", "{pinned").find("not valid JSON"), std::string::npos);
  EXPECT_NE(load("nan.json", "{\"pinned\": [NaN]}").find("nan.json"), std::string::npos);
}

TEST(LatticeConstraintsTest, BadConstraintsAreInputErrors) {
  const auto parse = [](const char* text) {
    return LatticeConstraints::fromJson(nlohmann::json::parse(text), "c.json");
  };
  EXPECT_THROW(parse(R"({"pinned": [{"from": 1, "to": 1, "dir": "right"}]})"), InputError);
  EXPECT_THROW(parse(R"({"pinned": [{"from": 1, "to": 2, "dir": "sideways"}]})"), InputError);
  EXPECT_THROW(parse(R"({"pinned": [{"from": -3, "to": 2}]})"), InputError);
  EXPECT_THROW(parse(R"({"added_nodes": [{"quad": [[0,0],[1,1]]}]})"), InputError);
  EXPECT_THROW(parse(R"({"added_nodes": [{"quad": [[0,0],[0,1],[1,1],[1,1e400]]}]})"), std::exception);
  EXPECT_THROW(parse(R"({"pinnned": []})"), InputError);
  EXPECT_THROW(parse(R"([1,2])"), InputError);
  const LatticeConstraints flipped = parse(R"({"forbidden": [{"from": 4, "to": 2, "dir": "left"}]})");
  ASSERT_EQ(flipped.forbidden.size(), 1u);
  EXPECT_EQ(flipped.forbidden[0], (EdgeRef{2, 4, Dir::Right}));
  // A node id beyond the lattice names the field.
  DotGridSpec s;
  const DotGrid g = makeDots(s);
  LatticeConstraints c;
  c.pinned.push_back({0, 5000, Dir::Up});
  try {
    discoverLattice(g.image, dotOptions(), c);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pinned[0].to"), std::string::npos) << e.what();
  }
}

TEST(LatticeInput, BlankImageGivesAnEmptyLatticeWithAMessage) {
  const cv::Mat blank(240, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  for (auto kind : {TokenizerKind::Rectangles, TokenizerKind::Dots, TokenizerKind::Mser}) {
    LatticeOptions o;
    o.tokenizer = kind;
    const LatticeResult r = discoverLattice(blank, o);
    EXPECT_EQ(r.tokens, 0) << toString(kind);
    EXPECT_TRUE(r.edges.empty());
    EXPECT_TRUE(r.lattices.empty());
    EXPECT_FALSE(r.message.empty());
    EXPECT_EQ(toJson(r)["nodes"].size(), 0u);
  }
}

TEST(LatticeInput, TinyAndEmptyImagesAreRefused) {
  LatticeOptions o;
  try {
    discoverLattice(cv::Mat(8, 8, CV_8UC3, cv::Scalar(0)), o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("8x8"), std::string::npos) << e.what();
  }
  EXPECT_THROW(discoverLattice(cv::Mat(), o), InputError);
  o.mcmc.burn_in = o.mcmc.iterations;
  EXPECT_THROW(o.Check(), OptionError);
}

TEST(LatticeTokens, OrderAndGeometry) {
  const Token t = tokenFromCorners({cv::Point2d(10, 50), cv::Point2d(40, 10), cv::Point2d(10, 10), cv::Point2d(40, 50)});
  EXPECT_EQ(t.quad[0], cv::Point2d(10, 10));  // TL
  EXPECT_EQ(t.quad[1], cv::Point2d(10, 50));  // BL
  EXPECT_EQ(t.quad[2], cv::Point2d(40, 50));  // BR
  EXPECT_EQ(t.quad[3], cv::Point2d(40, 10));  // TR
  EXPECT_DOUBLE_EQ(tokenWidth(t), 30);
  EXPECT_DOUBLE_EQ(tokenHeight(t), 40);
}

TEST(LatticeTokens, LineSegmentsOfARectangle) {
  cv::Mat img(200, 200, CV_8UC3, cv::Scalar(200, 200, 200));
  cv::rectangle(img, cv::Rect(50, 60, 80, 50), cv::Scalar(40, 40, 40), -1);
  RectangleTokenizerOptions o;
  const auto lines = detectLineSegments(img, o);
  int horiz = 0, vert = 0;
  for (const auto& l : lines) {
    if (l.length() > 40 && (l.angle < 0.1 || l.angle > CV_PI - 0.1)) ++horiz;
    if (l.length() > 30 && std::abs(l.angle - CV_PI / 2) < 0.1) ++vert;
  }
  EXPECT_GE(horiz, 2);
  EXPECT_GE(vert, 2);
  const auto rects = rectangleTokens(img, o);
  ASSERT_FALSE(rects.empty());
  // The best hypothesis is the rectangle itself, within a pixel or two.
  const Token& b = rects.front();
  EXPECT_NEAR(b.quad[0].x, 50, 2.0);
  EXPECT_NEAR(b.quad[0].y, 60, 2.0);
  EXPECT_NEAR(b.quad[2].x, 130, 2.0);
  EXPECT_NEAR(b.quad[2].y, 110, 2.0);
}

double quadIoU(const std::array<cv::Point2d, 4>& q, const cv::Rect2d& r) {
  std::vector<cv::Point2f> a, b, inter;
  for (const auto& p : q) a.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  b = {{float(r.x), float(r.y)}, {float(r.x), float(r.y + r.height)},
       {float(r.x + r.width), float(r.y + r.height)}, {float(r.x + r.width), float(r.y)}};
  const double i = cv::intersectConvexConvex(a, b, inter, true);
  const double u = std::abs(cv::contourArea(a)) + r.area() - i;
  return u > 0 ? i / u : 0.0;
}

// Window F1 at IoU >= 0.5 of a result's best-lattice windows against true quads (one match per
// true window).
template <class Truth, class IoU>
double windowF1(const LatticeResult& r, const std::vector<Truth>& truth, IoU iou) {
  int tp = 0;
  std::vector<char> used(truth.size(), 0);
  for (const auto& w : r.windows)
    for (std::size_t k = 0; k < truth.size(); ++k)
      if (!used[k] && iou(w.quad, truth[k]) >= 0.5) {
        used[k] = 1;
        ++tp;
        break;
      }
  const double prec = r.windows.empty() ? 0 : double(tp) / r.windows.size();
  const double rec = truth.empty() ? 0 : double(tp) / truth.size();
  return prec + rec > 0 ? 2 * prec * rec / (prec + rec) : 0;
}

double quadQuadIoU(const std::array<cv::Point2d, 4>& q, const std::array<cv::Point2d, 4>& r) {
  std::vector<cv::Point2f> a, b, inter;
  for (const auto& p : q) a.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  for (const auto& p : r) b.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  const double i = cv::intersectConvexConvex(a, b, inter, true);
  const double u = std::abs(cv::contourArea(a)) + std::abs(cv::contourArea(b)) - i;
  return u > 0 ? i / u : 0.0;
}

// The bar (§5.5): window F1 >= 0.9 at IoU >= 0.5 on `synth facade` output. Frontal facade
// textures, seeds 1-10 (brick walls: seeds 1 and 8; the others plaster), the default options.
TEST(LatticeFacade, FindsTheWindowsOfSyntheticFacades) {
  double f1Sum = 0;
  int f1Count = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    synth::FacadeOptions fo;
    fo.seed = seed;
    const synth::FacadeTexture tex = synth::generateFacade(fo);
    const cv::Mat img = synth::toBgr8(tex.image);
    LatticeOptions o;
    o.mcmc.seed = seed;
    const auto t0 = std::chrono::steady_clock::now();
    const LatticeResult r = discoverLattice(img, o);
    const double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double f1 = windowF1(r, tex.windows, [](const auto& q, const synth::FacadeWindow& w) { return quadIoU(q, w.rect); });
    std::printf("[facade seed %d %s %dx%d] tokens %d  windows %zu/%zu  F1 %.2f  "
                "tokens %.0f ms graph %.0f ms mcmc %.0f ms total %.0f ms  accept %.3f\n",
                static_cast<int>(seed), tex.wall_style.c_str(), img.cols, img.rows, r.tokens, r.windows.size(),
                tex.windows.size(), f1, r.timings_ms.tokens, r.timings_ms.graph, r.timings_ms.mcmc, total,
                r.mcmc.acceptanceRate());
    f1Sum += f1;
    ++f1Count;
    // Measured, seeds 1-10: 0.95 1.00 1.00 0.95 1.00 1.00 1.00 1.00 1.00 0.95 (mean 0.985).
    // Before the polished MAP, the sqrt(area) lattice ranking, the per-node nesting test, edge
    // coverage on and γ 1.75: 0.80 0.95 0.95 1.00 1.00 0.98 0.92 0.92 0.85 0.87 (mean 0.92),
    // and a facade fell below 0.9 on a different MCMC seed each time. Over MCMC seeds +0, +100,
    // ..., +400 (50 runs) 49 are >= 0.9 now, the lowest 0.86 (brick seed 1; 43 of 50 before).
    EXPECT_GE(f1, 0.9) << "seed " << seed;
  }
  const double mean = f1Sum / f1Count;
  std::printf("[facade] mean F1 %.3f over %d seeds\n", mean, f1Count);
  EXPECT_GE(mean, 0.9);
}

// The same bar on perspective views with occluders (`synth facade --perspective 20
// --occluders 2`): the quad model on the unrectified image, τ_θ = 0.3 (§5.3.1), seeds 1-5
// (brick walls: 3 and 4).
TEST(LatticeFacade, FindsTheWindowsOfPerspectiveFacadesWithOccluders) {
  double f1Sum = 0;
  int f1Count = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    synth::FacadeSceneOptions so;
    so.seed = seed;
    so.perspective_deg = 20;
    so.occluders = 2;
    const synth::FacadeScene sc = synth::generateFacadeScene(so);
    LatticeOptions o;
    o.mcmc.seed = seed;
    const LatticeResult r = discoverLattice(sc.image, o);
    const double f1 = windowF1(r, sc.windows, [](const auto& q, const synth::WindowQuad& w) { return quadQuadIoU(q, w.corners); });
    std::printf("[facade perspective seed %d %s] tokens %d  windows %zu/%zu  F1 %.2f  tokens %.0f ms\n",
                static_cast<int>(seed), sc.wall_style.c_str(), r.tokens, r.windows.size(), sc.windows.size(), f1,
                r.timings_ms.tokens);
    f1Sum += f1;
    ++f1Count;
    // Measured: 0.95 0.97 0.95 0.95 0.95 (mean 0.95; before the polished MAP and the ranking
    // changes 0.92 0.95 0.89 0.97 0.95).
    EXPECT_GE(f1, 0.9) << "seed " << seed;
  }
  const double mean = f1Sum / f1Count;
  std::printf("[facade perspective] mean F1 %.3f over %d seeds\n", mean, f1Count);
  EXPECT_GE(mean, 0.9);
}

// Multi-scale rectangle hypotheses (RectangleTokenizerOptions::extra_scales): the half-size
// image's hypotheses, mapped back and refined on the full image, keep every window covered and
// stay in full-image coordinates; bad factors are option errors.
TEST(LatticeTokens, ExtraScalesKeepTheWindowsCovered) {
  synth::FacadeOptions fo;
  fo.seed = 5;
  const synth::FacadeTexture tex = synth::generateFacade(fo);
  const cv::Mat img = synth::toBgr8(tex.image);
  RectangleTokenizerOptions one, two;
  two.extra_scales = {0.5};
  auto covered = [&](const std::vector<Token>& toks) {
    int hit = 0;
    for (const auto& w : tex.windows)
      for (const auto& t : toks)
        if (quadIoU(t.quad, w.rect) >= 0.5) {
          ++hit;
          break;
        }
    return hit;
  };
  const std::vector<Token> a = rectangleTokens(img, one), b = rectangleTokens(img, two);
  const int ha = covered(a), hb = covered(b);
  std::printf("[extra scales] windows covered: one scale %d/%zu, + 0.5: %d/%zu\n", ha, tex.windows.size(), hb,
              tex.windows.size());
  EXPECT_GE(hb, static_cast<int>(0.95 * tex.windows.size()));
  for (const auto& t : b)
    for (const auto& p : t.quad) {
      EXPECT_GT(p.x, -5.0);
      EXPECT_LT(p.x, img.cols + 5.0);
      EXPECT_GT(p.y, -5.0);
      EXPECT_LT(p.y, img.rows + 5.0);
    }
  two.extra_scales = {1.5};
  EXPECT_THROW(two.Check(), OptionError);
}

TEST(LatticeBench, Facade800x600) {
  synth::FacadeOptions fo;
  fo.seed = 9;
  fo.rows = 5;
  fo.cols = 7;
  const synth::FacadeTexture tex = synth::generateFacade(fo);
  cv::Mat img;
  cv::resize(synth::toBgr8(tex.image), img, cv::Size(800, 600), 0, 0, cv::INTER_AREA);
  LatticeOptions o;
  const auto t0 = std::chrono::steady_clock::now();
  const LatticeResult r = discoverLattice(img, o);
  const double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[bench 800x600 facade] tokens %d: tokens %.1f ms, graph/E_score %.1f ms, MCMC %d it %.1f ms, "
              "total %.1f ms; best lattice %zu windows\n",
              r.tokens, r.timings_ms.tokens, r.timings_ms.graph, r.mcmc.iterations, r.timings_ms.mcmc,
              total, r.windows.size());
  EXPECT_GT(r.tokens, 0);
}

}  // namespace
}  // namespace fl::lattice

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
  synth::FacadeOptions fo;
  fo.seed = 4;
  const cv::Mat img = synth::toBgr8(synth::generateFacade(fo).image);
  LatticeOptions o;
  o.mcmc.seed = 4;
  const LatticeResult first = discoverLattice(img, o);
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
  synth::FacadeOptions fo;
  fo.seed = 5;
  const cv::Mat img = synth::toBgr8(synth::generateFacade(fo).image);
  LatticeOptions o;
  o.mcmc.seed = 5;
  const LatticeResult first = discoverLattice(img, o);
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
  synth::FacadeOptions fo;
  fo.seed = 4;
  const cv::Mat img = synth::toBgr8(synth::generateFacade(fo).image);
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
  synth::FacadeOptions fo;
  fo.seed = 3;
  const cv::Mat img = synth::toBgr8(synth::generateFacade(fo).image);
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
