// The windows of a lattice whose links no longer connect it (§5.5): after a local edit in the
// editor (a window deleted and redrawn, an edge removed) the MAP's links can cut a piece of the
// grid off the best lattice; extractLattices joins a linked piece that sits on the lattice's
// grid back into it, and latticeWindows places it by its grid offset. Before, the piece (under
// the lattice's 5 nodes) was dropped: CMP b0001 went from 12 windows to 9 after such an edit.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "engine/lattice/lattice.h"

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

}  // namespace
}  // namespace fl::lattice
