// The hand edits of a window lattice (engine/lattice/edits.h) on hand-made grids whose lattice
// and windows are known: each edit changes what it says and nothing else, the corrections are
// the solver's LatticeConstraints, and the project form round-trips.
#include "engine/lattice/edits.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "engine/core/error.h"
#include "engine/lattice/token.h"
#include "engine/synth/facade_scene.h"

namespace fl::lattice {
namespace {

Token box(double x, double y, double w = 20, double h = 30) {
  return tokenFromCorners({cv::Point2d(x, y), cv::Point2d(x, y + h), cv::Point2d(x + w, y + h), cv::Point2d(x + w, y)});
}

// A rows x cols grid of 20 x 30 boxes, 40 px apart in x and 50 in y, fully linked; tokens
// row-major, row 0 at the top.
EditableLattice grid(int rows, int cols, double x0 = 10, double y0 = 10) {
  EditableLattice l;
  l.image_size = {400, 400};
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) l.base_tokens.push_back(box(x0 + 40 * c, y0 + 50 * r));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const int k = r * cols + c;
      if (c + 1 < cols) l.edges.push_back({k, k + 1, Dir::Right});
      if (r > 0) l.edges.push_back({k, k - cols, Dir::Up});  // up = towards row 0 (image -y)
    }
  l.refresh();
  return l;
}

bool hasEdgeTouching(const EditableLattice& l, int node) {
  return std::any_of(l.edges.begin(), l.edges.end(), [&](const EdgeRef& e) { return e.from == node || e.to == node; });
}

TEST(LatticeEdits, RefreshFindsTheGridAndItsWindows) {
  const EditableLattice l = grid(3, 4);
  EXPECT_EQ(l.nodeCount(), 12);
  ASSERT_EQ(l.lattices.size(), 1u);
  EXPECT_EQ(l.lattices[0].nodes.size(), 12u);
  EXPECT_EQ(l.windows.size(), 12u);
  EXPECT_EQ(windowsPerLattice(l), std::vector<int>{12});
  for (int c : l.componentOf()) EXPECT_EQ(c, 0);
  // Below min_lattice_nodes there is no lattice and nothing selected.
  EditableLattice small = grid(1, 3);
  small.min_lattice_nodes = 5;
  small.refresh();
  EXPECT_TRUE(small.lattices.empty());
  EXPECT_TRUE(small.windows.empty());
  EXPECT_EQ(small.selected, 0);
}

TEST(LatticeEdits, EdgeBetweenFollowsTheCentres) {
  const EditableLattice l = grid(2, 2);  // 0 1 / 2 3
  EXPECT_EQ(edgeBetween(l, 1, 0), (EdgeRef{0, 1, Dir::Right}));
  EXPECT_EQ(edgeBetween(l, 0, 1), (EdgeRef{0, 1, Dir::Right}));
  EXPECT_EQ(edgeBetween(l, 0, 2), (EdgeRef{2, 0, Dir::Up}));  // from the lower node up
  EXPECT_EQ(edgeBetween(l, 2, 0), (EdgeRef{2, 0, Dir::Up}));
}

TEST(LatticeEdits, CornerMovedRecordsAnEditedQuadOnce) {
  const EditableLattice l = grid(2, 3);
  EditableLattice m = withCornerMoved(l, 4, 2, {75, 95});  // node 4: 50..70 x 60..90
  ASSERT_EQ(m.constraints.edited_quads.size(), 1u);
  EXPECT_EQ(m.constraints.edited_quads[0].first, 4);
  EXPECT_EQ(m.nodes[4].quad[2], cv::Point2d(75, 95));
  EXPECT_TRUE(m.isEdited(4));
  EXPECT_FALSE(m.isEdited(3));
  // The token itself stays the tokenizer's; a second move of the same node replaces the entry.
  EXPECT_EQ(m.base_tokens[4].quad, l.base_tokens[4].quad);
  m = withCornerMoved(m, 4, 0, {48, 58});
  ASSERT_EQ(m.constraints.edited_quads.size(), 1u);
  EXPECT_EQ(m.nodes[4].quad[0], cv::Point2d(48, 58));
  EXPECT_EQ(m.nodes[4].quad[2], cv::Point2d(75, 95));
  EXPECT_EQ(m.edges, l.edges);  // moving a corner links nothing new
  // An added node's corner moves its added quad.
  EditableLattice a = withNodeAdded(l, {cv::Point2d(300, 300), cv::Point2d(300, 330), cv::Point2d(320, 330),
                                        cv::Point2d(320, 300)});
  ASSERT_TRUE(a.isAdded(6));
  a = withCornerMoved(a, 6, 1, {295, 335});
  EXPECT_TRUE(a.constraints.edited_quads.empty());
  EXPECT_EQ(a.constraints.added_nodes[0][1], cv::Point2d(295, 335));
  EXPECT_EQ(a.nodes[6].quad[1], cv::Point2d(295, 335));
  // Out of range: unchanged.
  EXPECT_EQ(withCornerMoved(l, 99, 0, {1, 1}).constraints.edited_quads.size(), 0u);
  EXPECT_EQ(withCornerMoved(l, 0, 4, {1, 1}).constraints.edited_quads.size(), 0u);
}

TEST(LatticeEdits, EdgeAddedIsPinnedAndReplacesTheOldLinkOfItsDirection) {
  // 0 1 2 / 3 4 5: link 0 -> 2 (skipping 1) by hand.
  EditableLattice l = grid(2, 3);
  l = withEdgeRemoved(l, {1, 2, Dir::Right});  // forbidden now
  ASSERT_TRUE(l.isForbidden({1, 2, Dir::Right}));
  l = withNodeDeleted(l, 2);
  const EditableLattice e = withEdgeAdded(l, 2, 0);
  const EdgeRef want{0, 2, Dir::Right};
  EXPECT_TRUE(e.hasEdge(want));
  EXPECT_TRUE(e.isPinned(want));
  EXPECT_FALSE(e.hasEdge({0, 1, Dir::Right}));  // 0 had a right link: replaced
  EXPECT_FALSE(e.isDeleted(2));                 // linking a deleted node brings it back
  EXPECT_TRUE(e.isForbidden({1, 2, Dir::Right}));
  EXPECT_TRUE(e.hasEdge({3, 0, Dir::Up}));  // other directions untouched
  // Adding the forbidden edge itself un-forbids it; a self-edge or a bad id changes nothing.
  const EditableLattice f = withEdgeAdded(l, 1, 2);
  EXPECT_FALSE(f.isForbidden({1, 2, Dir::Right}));
  EXPECT_TRUE(f.isPinned({1, 2, Dir::Right}));
  EXPECT_EQ(withEdgeAdded(l, 1, 1).edges, l.edges);
  EXPECT_EQ(withEdgeAdded(l, 1, 40).edges, l.edges);
}

TEST(LatticeEdits, EdgeRemovedIsForbiddenAndUnpinned) {
  EditableLattice l = withEdgeAdded(grid(2, 3), 0, 1);
  ASSERT_TRUE(l.isPinned({0, 1, Dir::Right}));
  l = withEdgeRemoved(l, {0, 1, Dir::Right});
  EXPECT_FALSE(l.hasEdge({0, 1, Dir::Right}));
  EXPECT_FALSE(l.isPinned({0, 1, Dir::Right}));
  EXPECT_TRUE(l.isForbidden({0, 1, Dir::Right}));
  // Twice: forbidden once.
  l = withEdgeRemoved(l, {0, 1, Dir::Right});
  EXPECT_EQ(std::count(l.constraints.forbidden.begin(), l.constraints.forbidden.end(), EdgeRef{0, 1, Dir::Right}), 1);
}

TEST(LatticeEdits, NodeDeletedLosesItsLinksAndItsWindow) {
  const EditableLattice l = withEdgeAdded(grid(3, 4), 5, 6);
  const EditableLattice d = withNodeDeleted(l, 5);
  EXPECT_TRUE(d.isDeleted(5));
  EXPECT_FALSE(hasEdgeTouching(d, 5));
  EXPECT_TRUE(d.constraints.pinned.empty());
  EXPECT_TRUE(std::none_of(d.windows.begin(), d.windows.end(), [](const Window& w) { return w.node == 5; }));
  EXPECT_LT(d.windows.size(), l.windows.size());
  // Deleting again, or a node that does not exist: unchanged.
  EXPECT_EQ(withNodeDeleted(d, 5).constraints.deleted_nodes.size(), 1u);
  EXPECT_EQ(withNodeDeleted(d, -1).constraints.deleted_nodes.size(), 1u);
}

TEST(LatticeEdits, NodeAddedIsAppendedAfterTheTokens) {
  const EditableLattice l = grid(2, 3);
  const EditableLattice a = withNodeAdded(l, {cv::Point2d(200, 10), cv::Point2d(200, 40), cv::Point2d(220, 40),
                                              cv::Point2d(220, 10)});
  EXPECT_EQ(a.nodeCount(), 7);
  EXPECT_EQ(a.base_tokens.size(), 6u);
  EXPECT_TRUE(a.isAdded(6));
  EXPECT_NEAR(a.nodes[6].center.x, 210, 1e-9);
  EXPECT_FALSE(hasEdgeTouching(a, 6));  // linked by the user or the next Re-solve, not here
}

TEST(LatticeEdits, ProjectFormRoundTrips) {
  EditableLattice l = grid(3, 4);
  l = withEdgeAdded(l, 0, 1);
  l = withEdgeRemoved(l, {5, 6, Dir::Right});
  l = withNodeDeleted(l, 11);
  l = withCornerMoved(l, 2, 3, {115, 8});
  l = withNodeAdded(l, {cv::Point2d(300, 300), cv::Point2d(300, 330), cv::Point2d(320, 330), cv::Point2d(320, 300)});
  l.iterations = 500;
  l.trace = {1.0, 2.5};
  l.message = "ok";
  const EditableLattice r = EditableLattice::fromJson(l.toJson(), "lattice");
  EXPECT_EQ(r.image_size, l.image_size);
  ASSERT_EQ(r.base_tokens.size(), l.base_tokens.size());
  for (std::size_t k = 0; k < l.base_tokens.size(); ++k) EXPECT_EQ(r.base_tokens[k].quad, l.base_tokens[k].quad);
  EXPECT_EQ(r.edges, l.edges);
  EXPECT_EQ(r.constraints.toJson(), l.constraints.toJson());
  EXPECT_EQ(r.nodeCount(), l.nodeCount());
  EXPECT_EQ(r.nodes[2].quad, l.nodes[2].quad);
  EXPECT_EQ(r.windows.size(), l.windows.size());
  EXPECT_EQ(r.iterations, 500);
  EXPECT_EQ(r.trace, l.trace);
  EXPECT_EQ(r.message, "ok");
  // The export is the engine's lattice.json with the constraints.
  const nlohmann::json x = l.exportJson();
  EXPECT_TRUE(x.contains("constraints"));
  EXPECT_EQ(x["selected_lattice"], l.selected);
}

TEST(LatticeEdits, ProjectFormRejectsNodesThatDoNotExist) {
  nlohmann::json j = grid(2, 3).toJson();
  j["edges"].push_back({{"from", 0}, {"to", 17}, {"dir", "right"}});
  EXPECT_THROW(EditableLattice::fromJson(j, "lattice"), InputError);
  nlohmann::json k = grid(2, 3).toJson();
  k["constraints"]["deleted_nodes"] = {9};
  EXPECT_THROW(EditableLattice::fromJson(k, "lattice"), InputError);
  nlohmann::json q = grid(2, 3).toJson();
  q["tokens"][0]["quad"] = {{0, 0}, {1, 1}};
  EXPECT_THROW(EditableLattice::fromJson(q, "lattice"), InputError);
  EXPECT_THROW(EditableLattice::fromJson(nlohmann::json::array(), "lattice"), InputError);
}

TEST(LatticeEdits, LatticeAddedKeepsTheUsersEdits) {
  // The current lattice: rows 1-2 of a 3 x 4 grid (row 0 missed), one edge pinned, one
  // forbidden, one node deleted, one added.
  EditableLattice cur = grid(2, 4, 10, 60);
  cur = withEdgeAdded(cur, 0, 1);  // pinned
  const EdgeRef forbidden{5, 6, Dir::Right};
  cur = withEdgeRemoved(cur, forbidden);
  cur = withNodeDeleted(cur, 7);
  cur = withNodeAdded(cur, {cv::Point2d(300, 300), cv::Point2d(300, 330), cv::Point2d(320, 330), cv::Point2d(320, 300)});
  ASSERT_EQ(cur.nodeCount(), 9);
  const cv::Point2d addedCentre = cur.nodes[8].center;
  // Found: the whole 3 x 4 grid, slightly off (another tokenizer), linked its own way.
  const EditableLattice found = grid(3, 4, 11, 11);
  LatticeAddReport rep;
  const EditableLattice out = withLatticeAdded(cur, found, cv::Rect2d(51, 11, 20, 30), &rep);
  EXPECT_EQ(rep.found_nodes, 12);
  EXPECT_EQ(rep.new_nodes, 4);      // row 0
  EXPECT_EQ(rep.matched_nodes, 7);  // rows 1-2 but the deleted one
  EXPECT_EQ(rep.skipped_deleted, 1);
  // Tokens: the 8 old, then the 4 new; the added node after them (renumbered 8 -> 12).
  ASSERT_EQ(out.base_tokens.size(), 12u);
  ASSERT_EQ(out.nodeCount(), 13);
  EXPECT_LT(cv::norm(out.nodes[12].center - addedCentre), 1e-9);
  EXPECT_TRUE(out.isAdded(12));
  EXPECT_EQ(out.constraints.pinned, cur.constraints.pinned);  // ids < 8: unchanged
  EXPECT_EQ(out.constraints.forbidden, cur.constraints.forbidden);
  EXPECT_FALSE(out.hasEdge(forbidden));
  EXPECT_TRUE(out.isDeleted(7));
  EXPECT_FALSE(hasEdgeTouching(out, 7));
  for (const auto& e : cur.edges) EXPECT_TRUE(out.hasEdge(e));  // every current link kept
  // The new row is linked to the old one (its windows are in the same lattice now).
  EXPECT_EQ(out.lattices.size(), 1u);
  EXPECT_GE(out.windows.size(), 10u);
  EXPECT_EQ(rep.selected, out.selected);
  EXPECT_EQ(rep.windows, static_cast<int>(out.windows.size()));
  EXPECT_FALSE(out.graph);  // the solver's graph named the old tokens
  // Into an empty lattice: the found one as it is.
  const EditableLattice fresh = withLatticeAdded(EditableLattice(), found, cv::Rect2d(51, 11, 20, 30));
  EXPECT_EQ(fresh.base_tokens.size(), found.base_tokens.size());
  EXPECT_EQ(fresh.edges, found.edges);
}


// The shipped window model (source tree), loaded once; null when it is not there.
std::shared_ptr<const WindowModel> model() {
  static std::shared_ptr<const WindowModel> m = [] {
    const auto path = findWindowModel();
    return path ? std::shared_ptr<const WindowModel>(WindowModel::load(*path)) : std::shared_ptr<const WindowModel>();
  }();
  return m;
}

// A learned-evidence discovery on a synthetic street photo (occluders, off the model's work
// scale), as the editor's Find Windows holds it.
EditableLattice discovered(const cv::Mat& image, const LatticeOptions& o) {
  const LatticeResult r = discoverLattice(image, o);
  std::vector<Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
  return EditableLattice::fromResult(r, std::move(tokens), {}, r.min_lattice_nodes);
}

TEST(LatticeEdits, ResolveOfALearnedLatticeKeepsWhatDiscoveryFound) {
  if (!model()) GTEST_SKIP() << "no window model in this tree";
  const synth::FacadeSceneOptions so{.width = 900, .height = 700, .rows = 4, .cols = 5, .occluders = 2, .seed = 4};
  const cv::Mat image = synth::generateFacadeScene(so).image;
  LatticeOptions o;
  o.tokenizer = TokenizerKind::Learned;
  o.window_model = model();
  const EditableLattice l = discovered(image, o);
  ASSERT_TRUE(l.heatmap);
  ASSERT_TRUE(l.learned_evidence);
  ASSERT_FALSE(l.windows.empty());
  LatticeConstraints warm;
  warm.initial_edges = l.edges;  // the editor's Re-solve: a warm start, no edits
  const LatticeResult re = resolveLattice(image, l, o, warm);
  EXPECT_EQ(re.min_lattice_nodes, o.learned_min_lattice_nodes) << "a learned re-solve keeps the learned rule";
  const EditableLattice again = EditableLattice::fromResult(re, l.base_tokens, {}, re.min_lattice_nodes);
  // The same posterior from the same state: the lattice stays (the chain may only improve it).
  std::printf("discovery: %zu edges, %zu windows; re-solve: %zu edges, %zu windows\n", l.edges.size(),
              l.windows.size(), again.edges.size(), again.windows.size());
  EXPECT_GE(again.windows.size(), l.windows.size());
  EXPECT_GE(again.edges.size() * 10, l.edges.size() * 9);
  for (std::size_t k = 0; k < l.base_tokens.size(); ++k)
    EXPECT_LT(cv::norm(again.nodes[k].center - l.nodes[k].center), 1e-6);  // image coordinates
  // Under the thesis's model on the full image (what the editor ran before) the same warm start
  // is another posterior: recorded, not asserted.
  const LatticeResult thesis = solveLattice(l.base_tokens, l.kind, image, o, warm);
  std::printf("thesis model on the full image: %zu edges\n", thesis.edges.size());
  // A reloaded project has no heatmap: the model's, computed again, is the same evidence.
  EditableLattice reloaded = EditableLattice::fromJson(l.toJson(), "lattice");
  EXPECT_TRUE(reloaded.learned_evidence);
  EXPECT_FALSE(reloaded.heatmap);
  const LatticeResult r2 = resolveLattice(image, reloaded, o, warm);
  EXPECT_EQ(r2.edges.size(), again.edges.size());
  // Without the model or the heatmap a learned lattice is not re-solved under another model.
  LatticeOptions none;
  EXPECT_THROW(resolveLattice(image, reloaded, none, warm), InputError);
}

}  // namespace
}  // namespace fl::lattice
