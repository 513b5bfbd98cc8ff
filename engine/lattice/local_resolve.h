#pragma once
// The editor's Re-solve after hand edits, kept local. §5.3's MCMC re-decides every link of the
// graph, and on a real photo its MAP can be a sparser lattice than the one the user just
// corrected — after one window redrawn by hand on CMP b0001 the best lattice went from 12 to
// 5 windows, with an up edge 2.4 times the lattice's row spacing from the new node. The
// posterior alone does not protect what the user accepted, so a correction could make the
// lattice worse. A local re-solve re-decides only the links near the edits (every other
// current edge is pinned for the solve), and an edge touching the edits may not be much longer
// than the lattice's typical (median) edge of its direction: no fan-out across floors.
#include <array>
#include <vector>

#include "engine/lattice/lattice.h"

namespace fl::lattice {

struct LocalResolveOptions {
  int hops = 1;              // links (in the current edges) from an edited node whose edges may change
  double max_length = 1.5;   // x the median current edge of the direction; 0 = no limit
  void Check() const;        // OptionError for hops < 0 or max_length < 0
};

// The nodes whose links may change: the edited ones (added, deleted, quads moved, ends of
// pinned and forbidden edges) and those within `hops` links of them in `current`. Ascending.
std::vector<int> editNeighbourhood(int nodeCount, const std::vector<EdgeRef>& current,
                                   const LatticeConstraints& edits, int hops);

// `edits` with every edge of `current` that touches no node of the neighbourhood pinned (an
// edge the user forbade or that touches a deleted node is never pinned); initial_edges =
// `current`.
LatticeConstraints localResolveConstraints(int nodeCount, const std::vector<EdgeRef>& current,
                                           const LatticeConstraints& edits, const LocalResolveOptions& o);

// The median edge length of each direction (0 = right, 1 = up) of `edges`, between `centres`
// (0 for a direction without edges): the lattice's column and row spacing.
std::array<double, 2> edgeSpacing(const std::vector<EdgeRef>& edges, const std::vector<cv::Point2d>& centres);

// Removes from `edges` those touching a node of `around` that are longer than
// o.max_length x spacing[direction] (pinned ones are kept: the user drew them). Returns how many.
int dropOverlongEdges(std::vector<EdgeRef>& edges, const std::vector<cv::Point2d>& centres,
                      const std::vector<int>& around, const std::array<double, 2>& spacing,
                      const std::vector<EdgeRef>& pinned, const LocalResolveOptions& o);

}  // namespace fl::lattice
