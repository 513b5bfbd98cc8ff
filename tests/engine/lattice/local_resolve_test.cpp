// The editor's local re-solve (engine/lattice/local_resolve.h): which links may change after
// hand edits, which are pinned, and which over-long edges near the edits are left out.
#include <algorithm>

#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "engine/lattice/local_resolve.h"

namespace fl::lattice {
namespace {

// A 3 x 3 grid of nodes 100 px apart (row-major from the top-left, ids 0..8) with every right
// and up link, plus `extra` nodes appended.
struct Grid {
  std::vector<cv::Point2d> centres;
  std::vector<EdgeRef> edges;
};

Grid grid(int extra = 0) {
  Grid g;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) g.centres.push_back({100.0 * c, 100.0 * r});
  for (int k = 0; k < extra; ++k) g.centres.push_back({-100.0, 100.0 * k});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int v = 3 * r + c;
      if (c < 2) g.edges.push_back({v, v + 1, Dir::Right});
      if (r > 0) g.edges.push_back({v, v - 3, Dir::Up});  // up = towards smaller y
    }
  return g;
}

TEST(LocalResolve, NeighbourhoodIsTheEditsAndTheirLinks) {
  const Grid g = grid();
  LatticeConstraints edits;
  edits.forbidden.push_back({0, 1, Dir::Right});
  EXPECT_EQ(editNeighbourhood(9, g.edges, edits, 0), (std::vector<int>{0, 1}));
  // One hop: the nodes linked to 0 or 1 in the current edges.
  EXPECT_EQ(editNeighbourhood(9, g.edges, edits, 1), (std::vector<int>{0, 1, 2, 3, 4}));
  // An added node is the last id.
  LatticeConstraints added;
  added.added_nodes.push_back({});
  EXPECT_EQ(editNeighbourhood(10, g.edges, added, 1), (std::vector<int>{9}));
}

TEST(LocalResolve, EdgesAwayFromTheEditsArePinned) {
  const Grid g = grid();
  LatticeConstraints edits;
  edits.deleted_nodes.push_back(8);  // the bottom-right node
  const LatticeConstraints c = localResolveConstraints(9, g.edges, edits, LocalResolveOptions{});
  EXPECT_EQ(c.initial_edges, g.edges);
  // Neighbourhood: 8 and its links 5, 7; every edge touching none of them is pinned.
  for (const auto& e : g.edges) {
    const bool near = e.from == 8 || e.to == 8 || e.from == 5 || e.to == 5 || e.from == 7 || e.to == 7;
    const bool pinned = std::find(c.pinned.begin(), c.pinned.end(), e) != c.pinned.end();
    EXPECT_EQ(pinned, !near) << e.from << "->" << e.to;
  }
  EXPECT_EQ(c.deleted_nodes, edits.deleted_nodes);
}

TEST(LocalResolve, OverlongEdgesNearTheEditsAreLeftOut) {
  Grid g = grid(1);  // node 9 at (-100, 0)
  const auto limit = edgeSpacing(g.edges, g.centres);
  EXPECT_DOUBLE_EQ(limit[0], 100.0);
  EXPECT_DOUBLE_EQ(limit[1], 100.0);
  std::vector<EdgeRef> edges = g.edges;
  edges.push_back({6, 0, Dir::Up});     // spans two rows, far from the edits: kept
  edges.push_back({9, 3, Dir::Right});  // 1.41 x the spacing, diagonal: kept (< 1.5)
  edges.push_back({9, 2, Dir::Right});  // from the new node across the grid (3x): left out
  edges.push_back({9, 1, Dir::Right});  // 2x, straight along the row (a skipped window): kept
  edges.push_back({9, 4, Dir::Right});  // 2.2x and diagonal (a fan-out): left out
  const std::vector<EdgeRef> pinned{{9, 0, Dir::Right}};
  edges.push_back(pinned[0]);           // the user's own edge: kept
  const int dropped = dropOverlongEdges(edges, g.centres, {9}, limit, pinned, LocalResolveOptions{});
  EXPECT_EQ(dropped, 2);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), EdgeRef{9, 1, Dir::Right}), 1);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), EdgeRef{9, 4, Dir::Right}), 0);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), EdgeRef{9, 2, Dir::Right}), 0);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), EdgeRef{6, 0, Dir::Up}), 1);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), EdgeRef{9, 3, Dir::Right}), 1);
  EXPECT_EQ(std::count(edges.begin(), edges.end(), pinned[0]), 1);
  LocalResolveOptions off;
  off.max_length = 0;
  EXPECT_EQ(dropOverlongEdges(edges, g.centres, {9}, limit, {}, off), 0);
}

TEST(LocalResolve, OnlyAdditionsMakeItLocal) {
  LatticeConstraints c;
  EXPECT_FALSE(wantsLocalResolve(c));
  c.deleted_nodes.push_back(3);
  c.forbidden.push_back({0, 1, Dir::Right});
  EXPECT_FALSE(wantsLocalResolve(c));  // removals alone: the whole chain re-links around them
  c.pinned.push_back({1, 2, Dir::Right});
  EXPECT_TRUE(wantsLocalResolve(c));
}

TEST(LocalResolve, BadOptionsAreRefused) {
  LocalResolveOptions o;
  o.hops = -1;
  EXPECT_THROW(o.Check(), OptionError);
  o.hops = 1;
  o.max_length = -2;
  EXPECT_THROW(o.Check(), OptionError);
  o.max_length = 3;  // more than max_skip
  EXPECT_THROW(o.Check(), OptionError);
}

}  // namespace
}  // namespace fl::lattice
