// The windows of a lattice whose links no longer connect it (§5.5): after a local edit in the
// editor (a window deleted and redrawn, an edge removed) the MAP's links can cut a piece of the
// grid off the best lattice; extractLattices joins a linked piece that sits on the lattice's
// grid back into it, and latticeWindows places it by its grid offset. Before, the piece (under
// the lattice's 5 nodes) was dropped: CMP b0001 went from 12 windows to 9 after such an edit.
// The row attachment of the learned path (detail::attachToRows) links what it attaches, so
// the editor, which rebuilds lattices and windows from the links alone, shows the same windows.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "engine/lattice/lattice.h"
#include "engine/lattice/lattice_internal.h"

namespace fl::lattice {
namespace {

// A 3 x 4 grid of 50 x 60 windows, 100 px apart; id = 4 * row + col.
struct Grid {
  std::vector<Token> tokens;
  static int id(int r, int c) { return 4 * r + c; }
  explicit Grid(double extraX = 0.0, double sizeFactor = 1.0) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        const double dx = c == 3 ? extraX : 0.0;
        const double f = c == 3 ? sizeFactor : 1.0;
        Token t = tokenFromRect({40.0 + 100.0 * c + dx, 40.0 + 100.0 * r, 50 * f, 60 * f}, 0.5);
        t.alignment = 0.5;
        tokens.push_back(t);
      }
  }
};

// The state of an edited lattice: window (1, 2) deleted (isolated), the right edge (0,2)->(0,3)
// removed by the user, (2,2)->(2,3) never linked: column 3 hangs on its own up links.
LatticeState editedState(const LatticeGraph& g) {
  LatticeState s(g.size());
  auto id = Grid::id;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      const bool gone = r == 1 && c == 2;
      if (gone) continue;
      if (c + 1 < 4 && !(r == 1 && c + 1 == 2) && !(c == 2)) s.setEdge(id(r, c), id(r, c + 1), Dir::Right, 0.0);
      if (r > 0 && !(r - 1 == 1 && c == 2)) s.setEdge(id(r, c), id(r - 1, c), Dir::Up, 0.0);
    }
  return s;
}

LatticeGraph graphOf(const Grid& grid) {
  LatticeGraph g;
  g.tokens = grid.tokens;
  g.kind = TokenKind::Quad;
  return g;
}

TEST(LatticeWindows, PieceCutOffTheGridJoinsTheLattice) {
  const Grid grid;
  const LatticeGraph g = graphOf(grid);
  const LatticeState s = editedState(g);
  const std::vector<Lattice> lattices = extractLattices(g, s, 5);
  ASSERT_EQ(lattices.size(), 1u);
  EXPECT_EQ(lattices.front().nodes.size(), 11u);  // 12 less the deleted window
  const std::vector<Window> windows = latticeWindows(g, s, lattices.front());
  ASSERT_EQ(windows.size(), 11u);
  std::map<int, std::pair<int, int>> rc;
  for (const auto& w : windows) rc[w.node] = {w.row, w.col};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      if (r == 1 && c == 2) {
        EXPECT_EQ(rc.count(Grid::id(r, c)), 0u);
        continue;
      }
      ASSERT_EQ(rc.count(Grid::id(r, c)), 1u) << r << "," << c;
      EXPECT_EQ(rc[Grid::id(r, c)], std::make_pair(r, c)) << r << "," << c;
    }
  // All lattices' windows: the same 11, each once.
  EXPECT_EQ(allLatticeWindows(g, s, lattices).size(), 11u);
}

TEST(LatticeWindows, PieceOffTheGridStaysApart) {
  // Column 3 shifted by 45 px (between two columns): another grid, not this lattice's.
  const Grid shifted(45.0);
  LatticeGraph g = graphOf(shifted);
  LatticeState s = editedState(g);
  std::vector<Lattice> lattices = extractLattices(g, s, 5);
  ASSERT_EQ(lattices.size(), 1u);
  EXPECT_EQ(lattices.front().nodes.size(), 8u);
  // Column 3 at half the windows' size (panes or ornaments on the grid): not windows of it.
  const Grid small(0.0, 0.5);
  g = graphOf(small);
  s = editedState(g);
  lattices = extractLattices(g, s, 5);
  ASSERT_EQ(lattices.size(), 1u);
  EXPECT_EQ(lattices.front().nodes.size(), 8u);
}

TEST(LatticeWindows, ConnectedLatticeIsUnchanged) {
  const Grid grid;
  const LatticeGraph g = graphOf(grid);
  LatticeState s(g.size());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      if (c + 1 < 4) s.setEdge(Grid::id(r, c), Grid::id(r, c + 1), Dir::Right, 0.0);
      if (r > 0) s.setEdge(Grid::id(r, c), Grid::id(r - 1, c), Dir::Up, 0.0);
    }
  const std::vector<Lattice> lattices = extractLattices(g, s, 5);
  ASSERT_EQ(lattices.size(), 1u);
  const std::vector<Window> windows = latticeWindows(g, s, lattices.front());
  ASSERT_EQ(windows.size(), 12u);
  for (const auto& w : windows) EXPECT_EQ(Grid::id(w.row, w.col), w.node);
}


// The editor's rebuild of a result (ui FacadeLattice::refresh): a state from `edges` alone,
// extractLattices, latticeWindows of the best lattice.
std::vector<Window> rebuiltWindows(const LatticeGraph& g, const std::vector<EdgeRef>& edges, int minNodes) {
  LatticeState s(g.size());
  for (const auto& e : edges) s.setEdge(e.from, e.to, e.dir, 0.0);
  const std::vector<Lattice> lattices = extractLattices(g, s, minNodes);
  return lattices.empty() ? std::vector<Window>{} : latticeWindows(g, s, lattices.front());
}

TEST(LatticeWindows, AttachedWindowsAreLinked) {
  // The 3 x 4 grid linked but for two windows: (1, 3) with no link at all (a bay's last window
  // the MAP left out), and (0, 1), which the right link (0, 0) -> (0, 2) spans over. Both are
  // hot (heat 0.9, the others 0.5): the row attachment puts them on the lattice, each with a
  // link, and the editor's rebuild from the links gives the same windows at the same places.
  Grid grid;
  auto id = Grid::id;
  const int lone = id(1, 3), spanned = id(0, 1);
  grid.tokens[static_cast<std::size_t>(lone)].score = 0.9;
  grid.tokens[static_cast<std::size_t>(spanned)].score = 0.9;
  LatticeResult res;
  res.graph = graphOf(grid);
  res.tokens = res.graph.size();
  LatticeState s(res.graph.size());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      const int v = id(r, c);
      if (v == lone || v == spanned) continue;
      if (c + 1 < 4 && id(r, c + 1) != lone && id(r, c + 1) != spanned) s.setEdge(v, id(r, c + 1), Dir::Right, 0.0);
      if (r > 0 && id(r - 1, c) != lone && id(r - 1, c) != spanned) s.setEdge(v, id(r - 1, c), Dir::Up, 0.0);
    }
  s.setEdge(id(0, 0), id(0, 2), Dir::Right, 0.0);
  res.edges = stateEdges(s);
  res.lattices = extractLattices(res.graph, s, 5);
  ASSERT_EQ(res.lattices.size(), 1u);
  ASSERT_EQ(res.lattices.front().nodes.size(), 10u);
  res.windows = latticeWindows(res.graph, s, res.lattices.front());
  res.detections = allLatticeWindows(res.graph, s, res.lattices);
  ASSERT_EQ(res.detections.size(), 10u);
  LatticeOptions o;
  o.attach_min_heat = 0.6;
  detail::attachToRows(res, o);
  ASSERT_EQ(res.windows.size(), 12u);
  ASSERT_EQ(res.detections.size(), 12u);
  // Every window has a link, and sits at its grid place.
  std::vector<int> degree(static_cast<std::size_t>(res.graph.size()), 0);
  for (const auto& e : res.edges) ++degree[static_cast<std::size_t>(e.from)], ++degree[static_cast<std::size_t>(e.to)];
  for (const auto& w : res.detections) EXPECT_GT(degree[static_cast<std::size_t>(w.node)], 0) << w.node;
  for (const auto& w : res.windows) EXPECT_EQ(id(w.row, w.col), w.node);
  // The editor's rebuild: the same windows, rows and columns.
  const std::vector<Window> rebuilt = rebuiltWindows(res.graph, res.edges, 5);
  ASSERT_EQ(rebuilt.size(), res.windows.size());
  for (std::size_t k = 0; k < rebuilt.size(); ++k) {
    EXPECT_EQ(rebuilt[k].node, res.windows[k].node);
    EXPECT_EQ(rebuilt[k].row, res.windows[k].row);
    EXPECT_EQ(rebuilt[k].col, res.windows[k].col);
  }
  // A hot token over a window is never attached (one window seen twice).
  LatticeResult again = res;
  Token dup = grid.tokens[static_cast<std::size_t>(id(2, 2))];
  dup.score = 0.95;
  again.graph.tokens.push_back(dup);
  again.tokens = again.graph.size();
  detail::attachToRows(again, o);
  EXPECT_EQ(again.detections.size(), 12u);
}

}  // namespace
}  // namespace fl::lattice
