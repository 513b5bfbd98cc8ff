// Split-grammar parsing of window interiors (thesis §6.2) on synthetic facades whose truth
// includes the interior grammar.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>

#include "engine/core/error.h"
#include "engine/grammar/parser.h"
#include "engine/grammar/split_grammar.h"
#include "engine/synth/facade_scene.h"

namespace fl::grammar {
namespace {

struct Bar {
  bool vertical_cut;  // vsplit: cut along y (a horizontal bar); position = y centre
  double pos;
};

struct Scene {
  synth::FacadeScene scene;
  std::vector<std::array<cv::Point2d, 4>> quads;
};

const Scene& frontal(std::uint64_t seed) {
  static std::map<std::uint64_t, Scene> cache;
  auto it = cache.find(seed);
  if (it != cache.end()) return it->second;
  synth::FacadeSceneOptions o;
  o.seed = seed;
  Scene s;
  s.scene = synth::generateFacadeScene(o);
  for (const auto& w : s.scene.windows) s.quads.push_back(w.corners);
  return cache.emplace(seed, std::move(s)).first->second;
}

// Truth bars in rectified window coordinates (window size `size`), from the synth grammar
// applied to the glass (frame thickness as in engine/synth/facade.cpp), averaged over windows.
std::vector<Bar> truthBars(const synth::FacadeScene& sc, cv::Size size) {
  const double frameT = std::max(1.5, 0.08 * sc.pixels_per_metre);
  std::vector<Bar> mean;
  for (const auto& w : sc.windows) {
    const cv::Rect2d& r = w.rectified;
    const cv::Rect2d glass(r.x + frameT, r.y + frameT, r.width - 2 * frameT, r.height - 2 * frameT);
    std::vector<Bar> bw;
    std::function<void(const synth::SplitNode&, const cv::Rect2d&)> walk = [&](const synth::SplitNode& n,
                                                                              const cv::Rect2d& g) {
      if (n.rule == "leaf" || n.children.size() != 2) return;
      if (n.rule == "vsplit") {
        const double hs = n.ratio * g.height, th = n.thickness * g.height;
        bw.push_back({true, (g.y + hs - r.y) * size.height / r.height});
        walk(n.children[0], {g.x, g.y, g.width, hs - th});
        walk(n.children[1], {g.x, g.y + hs + th, g.width, g.height - hs - th});
      } else {
        const double ws = n.ratio * g.width, th = n.thickness * g.width;
        bw.push_back({false, (g.x + ws - r.x) * size.width / r.width});
        walk(n.children[0], {g.x, g.y, ws - th, g.height});
        walk(n.children[1], {g.x + ws + th, g.y, g.width - ws - th, g.height});
      }
    };
    walk(sc.grammar, glass);
    if (mean.empty())
      mean = bw;
    else
      for (std::size_t i = 0; i < bw.size(); ++i) mean[i].pos += bw[i].pos;
  }
  for (auto& b : mean) b.pos /= static_cast<double>(sc.windows.size());
  return mean;
}

std::vector<Bar> parsedBars(const ParseResult& r) {
  std::vector<cv::Rect2d> leaves, bars;
  std::vector<std::string> paths;
  applyTree(r.tree, cv::Rect2d(0, 0, r.window_size.width, r.window_size.height), leaves, bars, &paths);
  std::vector<Bar> out;
  std::map<std::string, SplitOp> ops;
  for (const auto& p : r.derivation) ops[p.region] = p.op;
  for (std::size_t i = 0; i < bars.size(); ++i) {
    const bool v = ops.at(paths[i]) == SplitOp::VSplit;
    out.push_back({v, v ? bars[i].y + bars[i].height / 2 : bars[i].x + bars[i].width / 2});
  }
  return out;
}

// Cut lines per orientation, merged when closer than 3 px (the two half-width bars of a 2x2
// grid derived vsplit-first or hsplit-first draw the same line).
std::vector<double> lines(const std::vector<Bar>& bars, bool vc) {
  std::vector<double> v;
  for (const auto& b : bars)
    if (b.vertical_cut == vc) v.push_back(b.pos);
  std::sort(v.begin(), v.end());
  std::vector<double> merged;
  std::vector<int> n;
  for (double x : v) {
    if (!merged.empty() && x - merged.back() / n.back() < 3.0) {
      merged.back() += x;
      ++n.back();
    } else {
      merged.push_back(x);
      n.push_back(1);
    }
  }
  for (std::size_t i = 0; i < merged.size(); ++i) merged[i] /= n[i];
  return merged;
}

// Largest distance between corresponding cut lines of truth and parse (1e9 if the numbers of
// lines differ: wrong topology).
double worstBarError(const std::vector<Bar>& truth, const std::vector<Bar>& parsed) {
  double worst = 0;
  for (bool vc : {true, false}) {
    const auto t = lines(truth, vc), p = lines(parsed, vc);
    if (t.size() != p.size()) return 1e9;
    for (std::size_t i = 0; i < t.size(); ++i) worst = std::max(worst, std::abs(t[i] - p[i]));
  }
  return worst;
}

TEST(SplitGrammar, DerivationTreeRoundTripAndSemanticRules) {
  const std::vector<Production> d{{"0", SplitOp::VSplit, 0.3, 0.02}, {"0/1", SplitOp::HSplit, 0.5, 0.03}};
  const ParseNode t = treeFromDerivation(d);
  EXPECT_EQ(t.leafCount(), 3);
  const auto back = derivationOf(t);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].region, "0/1");
  EXPECT_EQ(back[1].op, SplitOp::HSplit);
  const ParseNode j = ParseNode::fromJson(t.toJson(), "tree");
  EXPECT_EQ(j.toJson(), t.toJson());
  std::vector<cv::Rect2d> leaves, bars;
  applyTree(t, cv::Rect2d(0, 0, 100, 200), leaves, bars);
  ASSERT_EQ(leaves.size(), 3u);
  // vsplit: (x, y, w, a*h - th) and (x, y + a*h + th, w, h - a*h - th).
  EXPECT_DOUBLE_EQ(leaves[0].height, 0.3 * 200 - 0.02 * 200);
  EXPECT_DOUBLE_EQ(leaves[1].y, 0.3 * 200 + 0.02 * 200);
  EXPECT_DOUBLE_EQ(leaves[1].width, 50 - 3);
  EXPECT_THROW(treeFromDerivation({{"0/1", SplitOp::VSplit, 0.5, 0.0}}), InputError);
  EXPECT_THROW(Production::fromJson({{"region", "0"}, {"op", "diagonal"}, {"ratio", 0.5}}, "r"), InputError);
  EXPECT_THROW(Production::fromJson({{"region", "0"}, {"op", "vsplit"}, {"ratio", 1.5}}, "r"), InputError);
}

TEST(GrammarParse, RecoversSplitPositionsOnFrontalFacades) {
  int good = 0, total = 0;
  for (std::uint64_t seed : {1, 2, 3, 4, 5, 6, 7, 8}) {
    const Scene& s = frontal(seed);
    ParseOptions o;
    o.partitions = s.scene.grammar.leafCount();
    o.seed = seed;
    const ParseResult r = parseWindows(s.scene.image, s.quads, o);
    const auto truth = truthBars(s.scene, r.window_size);
    const auto parsed = parsedBars(r);
    const double err = worstBarError(truth, parsed);
    std::printf("seed %d: p_w %d window %dx%d, worst split error %.2f px, accepted %d/%d\n",
                static_cast<int>(seed), o.partitions, r.window_size.width, r.window_size.height, err,
                r.accepted, r.iterations);
    ++total;
    if (err <= 2.0) ++good;
    ASSERT_EQ(r.tree.leafCount(), o.partitions);
    ASSERT_EQ(r.spreads.size(), r.derivation.size());
  }
  // The bar (§6.2): offsets within 2 px and the right topology in >= 90% of seeds (measured 8 of 8).
  EXPECT_GE(good, std::ceil(0.9 * total)) << "split offsets within 2 px in " << good << " of " << total << " facades";
}

TEST(GrammarParse, DeterministicForASeed) {
  const Scene& s = frontal(1);
  ParseOptions o;
  o.partitions = s.scene.grammar.leafCount();
  o.iterations = 800;
  o.burn_in = 100;
  o.seed = 7;
  const ParseResult a = parseWindows(s.scene.image, s.quads, o);
  const ParseResult b = parseWindows(s.scene.image, s.quads, o);
  EXPECT_EQ(a.tree.toJson(), b.tree.toJson());
  EXPECT_EQ(a.accepted, b.accepted);
  EXPECT_EQ(toJson(a, s.quads), toJson(b, s.quads));
}

TEST(GrammarParse, ConstraintsAreHonoured) {
  const Scene& s = frontal(2);
  ParseOptions o;
  o.partitions = 3;
  o.iterations = 1000;
  o.burn_in = 100;
  ParseConstraints c;
  c.fixed.push_back({"0", SplitOp::VSplit, 0.4, 0.03});
  c.leaves.push_back("0/0");
  const ParseResult r = parseWindows(s.scene.image, s.quads, o, c);
  ASSERT_FALSE(r.tree.leaf);
  EXPECT_EQ(r.tree.op, SplitOp::VSplit);
  EXPECT_DOUBLE_EQ(r.tree.ratio, 0.4);
  EXPECT_DOUBLE_EQ(r.tree.thickness, 0.03);
  EXPECT_TRUE(r.tree.children[0].leaf);
  EXPECT_FALSE(r.tree.children[1].leaf);
  EXPECT_EQ(r.tree.leafCount(), 3);
  ASSERT_FALSE(r.spreads.empty());
  EXPECT_NEAR(r.spreads[0].ratio_sd, 0.0, 1e-6);  // a fixed split does not move
  EXPECT_DOUBLE_EQ(r.spreads[0].support, 1.0);
  // Constraints JSON round trip.
  const ParseConstraints back = ParseConstraints::fromJson(c.toJson(), "c.json");
  EXPECT_EQ(back.toJson(), c.toJson());
}

TEST(GrammarParse, BadInputIsRefused) {
  const Scene& s = frontal(1);
  ParseOptions o;
  o.partitions = 3;
  EXPECT_THROW(parseWindows(s.scene.image, {s.quads[0]}, o), InputError);
  cv::Mat small(s.scene.image, cv::Rect(0, 0, 100, 100));
  EXPECT_THROW(parseWindows(small.clone(), s.quads, o), InputError);  // lattice of another image
  o.partitions = 1;
  EXPECT_THROW(parseWindows(s.scene.image, s.quads, o), OptionError);
  o.partitions = 1000;
  EXPECT_THROW(parseWindows(s.scene.image, s.quads, o), OptionError);
  o.partitions = 2;
  ParseConstraints c;
  c.fixed = {{"0", SplitOp::VSplit, 0.4, 0.03}, {"0/0", SplitOp::VSplit, 0.4, 0.03}};
  EXPECT_THROW(parseWindows(s.scene.image, s.quads, o, c), InputError);
  EXPECT_THROW(ParseConstraints::fromJson(nlohmann::json::parse(R"({"leaves": [3]})"), "c.json"), InputError);
}

}  // namespace
}  // namespace fl::grammar
