#pragma once
// Whole-lattice operations of the Facade editor, beyond the single edits of facade_document.h:
// adding a lattice found by "Find Windows Like This" (§5.4 NCC tokens of one drawn window) to
// the lattice the user already has, and the per-lattice counts the panel and the log report.
// Plain values in, plain values out (no Qt).
#include <string>
#include <vector>

#include "ui/documents/facade_document.h"

namespace fl::ui {

// What withLatticeAdded did, for the log and the status bar.
struct LatticeAddReport {
  int found_nodes = 0;     // windows of the found lattices (latticeWindows of each)
  int new_nodes = 0;       // of them, appended as tokens (no current node there)
  int matched_nodes = 0;   // of them, the same window as a current node: linked to it instead
  int skipped_deleted = 0; // of them, on a node the user deleted: left out
  int new_edges = 0;       // edges added (mapped onto the current nodes)
  int kept_edges = 0;      // found edges left out: a current (or forbidden) link was there first
  int selected = -1;       // the lattice now selected (the one holding the drawn window)
  int windows = 0;         // its windows
};

// Adds the windows of `found`'s lattices (a fresh discovery on the same image) and their links
// to `cur`, as one value:
// - a found node on the same window as a current node (centres closer than a third of the
//   smaller node's size), or overlapping a node of a current lattice, *is* that node; one on a
//   node the user deleted stays deleted;
// - the other found nodes are appended to the tokens (added nodes keep their place after the
//   tokens: every id in the constraints and edges is renumbered);
// - a found edge is added where neither end already has a link in its direction and the user
//   has not forbidden it: the current lattice and every user edit (pins, forbidden edges, moved
//   and added nodes) are kept as they are.
// The lattice holding the node nearest the centre of `drawn` is selected. With an empty `cur`
// the result is `found` itself. Node tokens of another kind (NCC points on a quad lattice) keep
// their quads (the patch rectangle), so the editor draws and edits them like the others.
FacadeLattice withLatticeAdded(FacadeLattice cur, const FacadeLattice& found, const cv::Rect2d& drawn,
                               LatticeAddReport* report = nullptr);

// The windows of each of `l.lattices` (latticeWindows: a node overlapping a larger window of its
// lattice, or of less than half / more than twice the median size, is no window of its own).
std::vector<int> windowsPerLattice(const FacadeLattice& l);

}  // namespace fl::ui
