// The hand edits of a window-interior parse (engine/grammar/edits.h) on a hand-made tree: each
// edit changes the split it names, locks what a re-parse must keep (ParseConstraints), keeps
// p_w (partitions) equal to the tree's panes, and the project form round-trips.
#include "engine/grammar/edits.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "engine/core/error.h"

namespace fl::grammar {
namespace {

// "0": vsplit at 0.4 (thickness 0.05) into "0/0" (a leaf) and "0/1", which is hsplit at 0.5
// (thickness 0.03) into two leaves: three panes.
EditableParse threePanes() {
  EditableParse g;
  g.quads = {{cv::Point2d(0, 0), cv::Point2d(0, 40), cv::Point2d(30, 40), cv::Point2d(30, 0)}};
  g.tree = treeFromDerivation({{"0", SplitOp::VSplit, 0.4, 0.05}, {"0/1", SplitOp::HSplit, 0.5, 0.03}});
  g.spreads = {{"0", 0.01, 0.002, 1.0}, {"0/1", 0.02, 0.003, 0.8}};
  g.window_size = {30, 40};
  g.partitions = g.tree.leafCount();
  return g;
}

TEST(GrammarEdits, TreeGeometryInWindowUnits) {
  const EditableParse g = threePanes();
  std::vector<SplitGeometry> splits;
  std::vector<LeafGeometry> leaves;
  treeGeometry(g.tree, splits, leaves);
  ASSERT_EQ(splits.size(), 2u);
  ASSERT_EQ(leaves.size(), 3u);
  EXPECT_EQ(splits[0].path, "0");
  EXPECT_EQ(splits[0].region, cv::Rect2d(0, 0, 1, 1));
  // The vsplit's bar runs across the whole width between the panes.
  EXPECT_DOUBLE_EQ(splits[0].bar.width, 1.0);
  EXPECT_NEAR(splits[0].bar.y + splits[0].bar.height / 2, 0.4, 1e-9);
  EXPECT_NEAR(splits[0].bar.height, 0.1, 1e-9);
  double area = 0;
  for (const auto& l : leaves) area += l.rect.area();
  for (const auto& s : splits) area += s.bar.area();
  EXPECT_NEAR(area, 1.0, 1e-9);  // panes and bars tile the window
  EXPECT_EQ(findNode(g.tree, "0/1")->op, SplitOp::HSplit);
  EXPECT_TRUE(findNode(g.tree, "0/1/0")->leaf);
  EXPECT_EQ(findNode(g.tree, "0/0/1"), nullptr);
  EXPECT_EQ(g.spread("0/1")->support, 0.8);
  EXPECT_EQ(g.spread("0/0"), nullptr);
}

TEST(GrammarEdits, SplitMovedIsClampedAndLockedWithItsParents) {
  const EditableParse g = withSplitMoved(threePanes(), "0/1", 0.7);
  EXPECT_DOUBLE_EQ(findNode(g.tree, "0/1")->ratio, 0.7);
  EXPECT_TRUE(g.isFixed("0/1"));
  EXPECT_TRUE(g.isFixed("0"));  // a fixed child only means something inside its parent's geometry
  ASSERT_EQ(g.constraints.fixed.size(), 2u);
  // Past the edge: the bar stays inside the region.
  const EditableParse far = withSplitMoved(g, "0/1", 1.5);
  EXPECT_LE(findNode(far.tree, "0/1")->ratio, 1.0 - 0.03);
  EXPECT_EQ(far.constraints.fixed.size(), 2u);  // locked once
  // A leaf or an unknown path: unchanged.
  EXPECT_TRUE(withSplitMoved(threePanes(), "0/0", 0.2).constraints.fixed.empty());
  EXPECT_TRUE(withSplitMoved(threePanes(), "7", 0.2).constraints.fixed.empty());
}

TEST(GrammarEdits, SplitThicknessLeavesBothPanesNonEmpty) {
  const EditableParse g = withSplitThickness(threePanes(), "0", 0.9);
  const ParseNode* n = findNode(g.tree, "0");
  EXPECT_LT(n->thickness, std::min(n->ratio, 1.0 - n->ratio));
  EXPECT_TRUE(g.isFixed("0"));
  EXPECT_DOUBLE_EQ(findNode(withSplitThickness(threePanes(), "0", -1).tree, "0")->thickness, 0.0);
}

TEST(GrammarEdits, LeafLockTogglesAndDropsAFixedSplitThere) {
  EditableParse g = threePanes();
  g.constraints.fixed.push_back({"0/0", SplitOp::HSplit, 0.5, 0.0});
  g = withLeafLockToggled(g, "0/0");
  EXPECT_TRUE(g.isNoSplitLeaf("0/0"));
  EXPECT_FALSE(g.isFixed("0/0"));
  g = withLeafLockToggled(g, "0/0");
  EXPECT_FALSE(g.isNoSplitLeaf("0/0"));
}

TEST(GrammarEdits, SplitUnlockedRemovesOnlyItsLock) {
  EditableParse g = withSplitMoved(threePanes(), "0/1", 0.6);
  g = withSplitUnlocked(g, "0/1");
  EXPECT_FALSE(g.isFixed("0/1"));
  EXPECT_TRUE(g.isFixed("0"));
  EXPECT_DOUBLE_EQ(findNode(g.tree, "0/1")->ratio, 0.6);  // the value stays, only the lock goes
}

TEST(GrammarEdits, SplitAddedGrowsPartitionsWithTheMedianBar) {
  EditableParse g = withLeafLockToggled(threePanes(), "0/0");
  g = withSplitAdded(g, "0/0", SplitOp::HSplit, 0.3);
  const ParseNode* n = findNode(g.tree, "0/0");
  ASSERT_FALSE(n->leaf);
  EXPECT_EQ(n->op, SplitOp::HSplit);
  EXPECT_DOUBLE_EQ(n->ratio, 0.3);
  EXPECT_DOUBLE_EQ(n->thickness, 0.05);  // median of {0.05, 0.03} (upper)
  EXPECT_EQ(g.partitions, 4);
  EXPECT_EQ(g.tree.leafCount(), 4);
  EXPECT_TRUE(g.isFixed("0/0"));
  EXPECT_TRUE(g.isFixed("0"));
  EXPECT_FALSE(g.isNoSplitLeaf("0/0"));  // the user split the pane they had locked
  ASSERT_NE(findNode(g.tree, "0/0/1"), nullptr);
  // Clamped so both panes stay non-empty; a split (not a leaf): unchanged.
  EXPECT_GT(findNode(withSplitAdded(threePanes(), "0/0", SplitOp::VSplit, 0.0).tree, "0/0")->ratio, 0.05);
  EXPECT_EQ(withSplitAdded(threePanes(), "0", SplitOp::VSplit, 0.5).partitions, 3);
}

TEST(GrammarEdits, SplitRemovedDropsEverythingBelowButKeepsTwoPanes) {
  EditableParse g = withSplitMoved(threePanes(), "0/1", 0.6);
  g = withLeafLockToggled(g, "0/1/0");
  g = withSplitRemoved(g, "0/1");
  EXPECT_TRUE(findNode(g.tree, "0/1")->leaf);
  EXPECT_EQ(g.partitions, 2);
  EXPECT_FALSE(g.isFixed("0/1"));
  EXPECT_TRUE(g.isFixed("0"));  // the split above stays as it was
  EXPECT_FALSE(g.isNoSplitLeaf("0/1/0"));
  EXPECT_EQ(g.spread("0/1"), nullptr);
  EXPECT_NE(g.spread("0"), nullptr);
  // The last split: two panes would become one (p_w >= 2, §6.2): refused.
  const EditableParse last = withSplitRemoved(g, "0");
  EXPECT_FALSE(findNode(last.tree, "0")->leaf);
  EXPECT_EQ(last.partitions, 2);
}

TEST(GrammarEdits, ProjectFormRoundTrips) {
  EditableParse g = withSplitMoved(threePanes(), "0/1", 0.6);
  g = withLeafLockToggled(g, "0/0");
  g.log_likelihood = -12.5;
  g.iterations = 300;
  const EditableParse r = EditableParse::fromJson(g.toJson(), "grammar");
  EXPECT_EQ(r.quads, g.quads);
  EXPECT_EQ(r.tree.toJson(), g.tree.toJson());
  EXPECT_EQ(r.constraints.toJson(), g.constraints.toJson());
  EXPECT_EQ(r.spreads.size(), g.spreads.size());
  EXPECT_EQ(r.window_size, g.window_size);
  EXPECT_EQ(r.partitions, 3);
  EXPECT_DOUBLE_EQ(r.log_likelihood, -12.5);
  EXPECT_EQ(r.iterations, 300);
  // The export is the engine's grammar.json with a spread per production of the derivation.
  const nlohmann::json x = g.exportJson();
  EXPECT_TRUE(x.contains("constraints"));
  nlohmann::json bad = g.toJson();
  bad["windows"][0] = {{0, 0}};
  EXPECT_THROW(EditableParse::fromJson(bad, "grammar"), InputError);
  EXPECT_THROW(EditableParse::fromJson(42, "grammar"), InputError);
}

}  // namespace
}  // namespace fl::grammar
