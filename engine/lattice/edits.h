#pragma once
// A window lattice (thesis ch. 5) with a user's corrections, and the edits on it. The editor's
// Facade workspace holds one of these; each hand edit ("move this corner", "add this edge",
// "delete this node") is a pure function here that returns the edited copy, and the editor's
// undo command only stores the before and after values (Tiled's model). Plain values, no Qt.
//
// The corrections are the engine's own LatticeConstraints (what `facadelab-cli lattice
// --constraints` reads), so a Re-solve re-runs §5.3's MCMC with exactly what the user did.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/lattice/lattice.h"
#include "engine/lattice/mcmc.h"
#include "engine/lattice/window_evidence.h"

namespace fl::lattice {

using Quad = std::array<cv::Point2d, 4>;  // TL, BL, BR, TR (image coordinates)

// The tokenizer's tokens (fixed until the next discovery), the user's edits, the current edge
// configuration and what follows from it (lattices, windows of the selected lattice). Node ids
// are those of the solver: tokens first, then added nodes in order.
struct EditableLattice {
  cv::Size image_size;
  TokenKind kind = TokenKind::Quad;
  std::vector<Token> base_tokens;
  LatticeConstraints constraints;  // pinned, forbidden, added, edited, deleted
  std::vector<EdgeRef> edges;      // current configuration (canonical right/up)
  int min_lattice_nodes = 5;
  int selected = 0;                // index into lattices: its windows are shown
  // Derived by refresh(): nodes with the edits applied, lattices, windows.
  std::vector<Token> nodes;
  std::vector<Lattice> lattices;
  std::vector<Window> windows;
  // The last solver run.
  int iterations = 0, accepted = 0;
  double best_log_posterior = 0.0;
  std::vector<double> trace;
  LatticeTimings timings_ms;
  std::string message;
  // The solver's graph of the last run (candidate neighbours with E_score, eq. 5.4), for a
  // selected node's heat map; shared, not saved (a reloaded project has none until re-solved).
  std::shared_ptr<const LatticeGraph> graph;
  // The window evidence the lattice was found with (the learned model's heatmap, the MRF's
  // unary; LatticeResult::heatmap). A re-solve scores with the same model at the same scale
  // (resolveLattice), or its MAP is another lattice: on CMP b0010 a Re-solve without a single
  // edit went from 24 edges to none. The heatmap is shared, not saved; `learned_evidence` is
  // saved, and a re-solve of a reloaded project computes the heatmap again from the model.
  std::shared_ptr<const WindowHeatmap> heatmap;
  bool learned_evidence = false;

  bool empty() const { return nodes.empty(); }
  int nodeCount() const { return static_cast<int>(nodes.size()); }
  bool isDeleted(int node) const;
  bool isAdded(int node) const { return node >= static_cast<int>(base_tokens.size()); }
  bool isEdited(int node) const;
  bool isPinned(const EdgeRef& e) const;
  bool isForbidden(const EdgeRef& e) const;
  bool hasEdge(const EdgeRef& e) const;
  // Lattice index of each node (-1: in none), for colouring.
  std::vector<int> componentOf() const;

  // Recomputes nodes, lattices and windows from tokens, edits and edges, by the solver's own
  // rule (added nodes appended, edited quads replaced; extractLattices, latticeWindows).
  void refresh();
  // The nodes (edits applied) as a graph and the edges as a state: what refresh() takes its
  // lattices and windows from.
  struct Structure {
    LatticeGraph graph;
    LatticeState state;
  };
  Structure structure() const;

  // From a solver result: `tokens` are the tokenizer's (before the edits in `constraints`).
  static EditableLattice fromResult(const LatticeResult& r, std::vector<Token> tokens,
                                    LatticeConstraints constraints, int minLatticeNodes);
  // The result as lattice.json (toJson(LatticeResult)) with the constraints.
  nlohmann::json exportJson() const;
  // Project form (tokens, edits, edges, solver report); fromJson throws fl::InputError naming
  // `where` (a node id out of range, a malformed quad or edge).
  nlohmann::json toJson() const;
  static EditableLattice fromJson(const nlohmann::json& j, const std::string& where);
};

// Pure edits (each returns the edited copy, refreshed; out-of-range ids return it unchanged).
// Directions are inferred from the nodes' centres; a new edge is pinned, a removed edge forbidden.
EditableLattice withCornerMoved(EditableLattice l, int node, int corner, const cv::Point2d& pos);
// A node has one link per direction: the new edge replaces the ends' old links of its direction.
EditableLattice withEdgeAdded(EditableLattice l, int a, int b);
EditableLattice withEdgeRemoved(EditableLattice l, const EdgeRef& e);
EditableLattice withNodeAdded(EditableLattice l, const Quad& quad);
EditableLattice withNodeDeleted(EditableLattice l, int node);
// The canonical edge between two nodes (direction from the centres: right, or up = image -y).
EdgeRef edgeBetween(const EditableLattice& l, int a, int b);

// Re-solves `l` (its tokens, the edits in `constraints`, a warm start in
// constraints.initial_edges) with §5.3's MCMC as the discovery that found it did: a lattice of
// the learned evidence on the image scaled to options.learned_solve_side, with the heatmap as
// unary and the evidence's γ, β (what discoverLattice runs); any other on `image` as it is
// (solveLattice). The heatmap is l.heatmap, else options.window_model's of the image; a learned
// lattice without either throws InputError (another posterior would re-decide the lattice).
// Coordinates of the result are `image`'s; its heatmap is the one used.
LatticeResult resolveLattice(const cv::Mat& image, const EditableLattice& l, const LatticeOptions& options,
                             const LatticeConstraints& constraints, const JobContext& ctx = JobContext(),
                             const McmcObserver& observer = {});

// What withLatticeAdded did, for a log line.
struct LatticeAddReport {
  int found_nodes = 0;      // windows of the found lattices (latticeWindows of each)
  int new_nodes = 0;        // of them, appended as tokens (no current node there)
  int matched_nodes = 0;    // of them, the same window as a current node: linked to it instead
  int skipped_deleted = 0;  // of them, on a node the user deleted: left out
  int new_edges = 0;        // edges added (mapped onto the current nodes)
  int kept_edges = 0;       // found edges left out: a current (or forbidden) link was there first
  int selected = -1;        // the lattice now selected (the one holding the drawn window)
  int windows = 0;          // its windows
};

// Adds the windows of `found`'s lattices (a fresh discovery on the same image, e.g. §5.4's NCC
// tokens of one window the user drew) and their links to `cur`, as one value:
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
// their quads (the patch rectangle), so they are drawn and edited like the others.
EditableLattice withLatticeAdded(EditableLattice cur, const EditableLattice& found, const cv::Rect2d& drawn,
                                 LatticeAddReport* report = nullptr);

// The windows of each of `l.lattices` (latticeWindows: a node overlapping a larger window of its
// lattice, or of less than half / more than twice the median size, is no window of its own).
std::vector<int> windowsPerLattice(const EditableLattice& l);

}  // namespace fl::lattice
