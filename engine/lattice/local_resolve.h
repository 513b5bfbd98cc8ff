#pragma once
// The editor's Re-solve after hand edits, kept local. §5.3's MCMC re-decides every link of the
// graph, and on a real photo its MAP can be a sparser lattice than the one the user just
// corrected — after one window redrawn by hand on CMP b0001 the best lattice went from 12 to
// 5 windows, with an up edge 2.4 times the lattice's row spacing from the new node. The
// posterior alone does not protect what the user accepted, so a correction could make the
// lattice worse. A local re-solve re-decides only the links near the edits (every other
// current edge is pinned for the solve), and an edge touching the edits may not fan out: longer
// than 1.5 x the lattice's median edge of its direction it must run straight along its row or
// column (an edge over one missing window is lattice structure that completion infers from,
// §5.5), and it may never span more than 2.5 of them.
#include <array>
#include <vector>

#include "engine/lattice/lattice.h"

namespace fl::lattice {

struct LocalResolveOptions {
  int hops = 1;              // links (in the current edges) from an edited node whose edges may change
  double max_length = 1.5;   // x the median current edge of the direction, unless straight; 0 = no limit
  double max_skip = 2.5;     // x the median: never longer, straight or not (one missing window skipped)
  double max_skew_deg = 10;  // "straight": within this angle of its row (right) or column (up)
  void Check() const;        // OptionError for hops < 0 or max_length < 0
};

// Whether a re-solve after `edits` should be local: when the user added something (a node, a
// moved quad, a pinned edge), which the rest of the lattice must not be re-decided around.
// Removals alone (deleted nodes, forbidden edges) leave the whole chain free, as §5.5's
// completion of a removed window needs (the lattice re-links around the hole; measured: the
// editor's hidden-window test infers nothing when that re-solve is local).
bool wantsLocalResolve(const LatticeConstraints& edits);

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
// o.max_length x spacing[direction] and skewed more than o.max_skew_deg, or longer than
// o.max_skip x spacing (pinned ones are kept: the user drew them). Returns how many.
int dropOverlongEdges(std::vector<EdgeRef>& edges, const std::vector<cv::Point2d>& centres,
                      const std::vector<int>& around, const std::array<double, 2>& spacing,
                      const std::vector<EdgeRef>& pinned, const LocalResolveOptions& o);

}  // namespace fl::lattice
