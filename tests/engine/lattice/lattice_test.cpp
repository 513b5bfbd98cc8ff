// Lattice discovery (thesis ch. 5) on synthetic ground truth: dot NRTs with deformation,
// distractors, missing nodes and noise; rendered facades with known windows; user constraints;
// determinism; bad input. Timings are printed, never asserted.
// The MSER / NCC / overlap / solver / detection tests are in lattice_solver_test.cpp; the dot-grid
// and synthetic-facade helpers both use are in lattice_test_util.h.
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
#include "tests/engine/lattice/lattice_test_util.h"

namespace fl::lattice {
namespace {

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
    const SynthFacadeDiscovery run = discoverOnSynthFacade(seed);
    const synth::FacadeTexture& tex = run.facade.texture;
    const cv::Mat& img = run.facade.image;
    const LatticeResult& r = run.result;
    const double total = run.discover_ms;
    const double f1 = windowF1(r, tex.windows, [](const auto& q, const synth::FacadeWindow& w) { return quadIoU(q, w.rect); });
    std::printf("[facade seed %d %s %dx%d] tokens %d  windows %zu/%zu  F1 %.2f  "
                "tokens %.0f ms graph %.0f ms mcmc %.0f ms total %.0f ms  accept %.3f\n",
                static_cast<int>(seed), tex.wall_style.c_str(), img.cols, img.rows, r.tokens, r.windows.size(),
                tex.windows.size(), f1, r.timings_ms.tokens, r.timings_ms.graph, r.timings_ms.mcmc, total,
                r.mcmc.acceptanceRate());
    f1Sum += f1;
    ++f1Count;
    EXPECT_EQ(r.min_lattice_nodes, 5) << "the thesis's path keeps §5.5's more-than-4-nodes rule";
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
  const SynthFacade facade = synthFacade(5);
  const synth::FacadeTexture& tex = facade.texture;
  const cv::Mat& img = facade.image;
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
