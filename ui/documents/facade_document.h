#pragma once
// The Facade workspace's document (Tiled's model, STYLE.md): the input image, the window
// lattice (thesis ch. 5) with the user's corrections, the split-grammar parse of the window
// interiors (§6.2) with its locks, and the options of both solvers. The lattice and the grammar
// are plain values; every edit replaces one of them through a command (ui/commands/
// facade_commands.h), which emits latticeChanged()/grammarChanged(). Both are saved in the
// project under corrections["facade"] and options["lattice"/"grammar"].
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/grammar/parser.h"
#include "engine/lattice/lattice.h"
#include "ui/documents/facade_semantics.h"
#include "ui/documents/image_document.h"

namespace fl::ui {

using Quad = std::array<cv::Point2d, 4>;  // TL, BL, BR, TR (image coordinates)

// The lattice as the editor holds it: the tokenizer's tokens (fixed until the next Find
// Windows), the user's edits (engine LatticeConstraints), the current edge configuration and
// what follows from it (lattices, windows of the selected lattice). Node ids are those of the
// engine: tokens first, then added nodes in order.
struct FacadeLattice {
  cv::Size image_size;
  fl::lattice::TokenKind kind = fl::lattice::TokenKind::Quad;
  std::vector<fl::lattice::Token> base_tokens;
  fl::lattice::LatticeConstraints constraints;  // pinned, forbidden, added, edited, deleted
  std::vector<fl::lattice::EdgeRef> edges;      // current configuration (canonical right/up)
  int min_lattice_nodes = 5;
  int selected = 0;                             // index into lattices: its windows are shown
  // Derived by refresh(): nodes with the edits applied, lattices, windows.
  std::vector<fl::lattice::Token> nodes;
  std::vector<fl::lattice::Lattice> lattices;
  std::vector<fl::lattice::Window> windows;
  // The last solver run.
  int iterations = 0, accepted = 0;
  double best_log_posterior = 0.0;
  std::vector<double> trace;
  fl::lattice::LatticeTimings timings_ms;
  std::string message;
  // The solver's graph of the last run (candidate neighbours with E_score, eq. 5.4) for the
  // selected node's heat map; shared, not saved (a reloaded project has none until re-solved).
  std::shared_ptr<const fl::lattice::LatticeGraph> graph;

  bool empty() const { return nodes.empty(); }
  int nodeCount() const { return static_cast<int>(nodes.size()); }
  bool isDeleted(int node) const;
  bool isAdded(int node) const { return node >= static_cast<int>(base_tokens.size()); }
  bool isEdited(int node) const;
  bool isPinned(const fl::lattice::EdgeRef& e) const;
  bool isForbidden(const fl::lattice::EdgeRef& e) const;
  bool hasEdge(const fl::lattice::EdgeRef& e) const;
  // Lattice index of each node (-1: in none), for colouring.
  std::vector<int> componentOf() const;

  // Recomputes nodes, lattices and windows from tokens, edits and edges.
  void refresh();
  // The nodes (edits applied) as a graph and the edges as a state: what refresh() takes its
  // lattices and windows from.
  struct Structure {
    fl::lattice::LatticeGraph graph;
    fl::lattice::LatticeState state;
  };
  Structure structure() const;

  // From a solver result: `tokens` are the tokenizer's (before the edits in `constraints`).
  static FacadeLattice fromResult(const fl::lattice::LatticeResult& r,
                                  std::vector<fl::lattice::Token> tokens,
                                  fl::lattice::LatticeConstraints constraints, int minLatticeNodes);
  // The result as lattice.json (engine/lattice toJson).
  nlohmann::json exportJson() const;
  // Project form (tokens, edits, edges, solver report); fromJson throws fl::InputError.
  nlohmann::json toJson() const;
  static FacadeLattice fromJson(const nlohmann::json& j, const std::string& where);
};

// Pure edits (each returns the edited copy, refreshed). Directions are inferred from the
// nodes' centres; a new edge is pinned, a removed edge forbidden.
FacadeLattice withCornerMoved(FacadeLattice l, int node, int corner, const cv::Point2d& pos);
FacadeLattice withEdgeAdded(FacadeLattice l, int a, int b);
FacadeLattice withEdgeRemoved(FacadeLattice l, const fl::lattice::EdgeRef& e);
FacadeLattice withNodeAdded(FacadeLattice l, const Quad& quad);
FacadeLattice withNodeDeleted(FacadeLattice l, int node);
// The canonical edge between two nodes (direction from the centres).
fl::lattice::EdgeRef edgeBetween(const FacadeLattice& l, int a, int b);

// The window-interior parse: the windows it was run on, the MAP tree, spreads and locks.
struct FacadeGrammar {
  std::vector<Quad> quads;
  fl::grammar::ParseNode tree;
  std::vector<fl::grammar::RuleSpread> spreads;
  fl::grammar::ParseConstraints constraints;  // fixed splits, no-split leaves
  cv::Size window_size;
  double log_likelihood = 0.0;
  int partitions = 0, iterations = 0, accepted = 0;

  bool empty() const { return quads.empty(); }
  const fl::grammar::RuleSpread* spread(const std::string& path) const;
  bool isFixed(const std::string& path) const;
  bool isNoSplitLeaf(const std::string& path) const;

  static FacadeGrammar fromResult(const fl::grammar::ParseResult& r, std::vector<Quad> quads,
                                  fl::grammar::ParseConstraints constraints, int partitions);
  // grammar.json (the engine's toJson).
  nlohmann::json exportJson() const;
  nlohmann::json toJson() const;
  static FacadeGrammar fromJson(const nlohmann::json& j, const std::string& where);
};

// A split of the tree in window-unit coordinates ([0,1]^2): its region and dividing bar.
struct SplitGeometry {
  std::string path;
  fl::grammar::SplitOp op;
  cv::Rect2d region, bar;
  double ratio, thickness;
};
struct LeafGeometry {
  std::string path;
  cv::Rect2d rect;
};
void treeGeometry(const fl::grammar::ParseNode& tree, std::vector<SplitGeometry>& splits,
                  std::vector<LeafGeometry>& leaves);
const fl::grammar::ParseNode* findNode(const fl::grammar::ParseNode& tree, const std::string& path);

// Moves split `path` to `ratio` and locks it (and the splits it lies in) as fixed productions.
FacadeGrammar withSplitMoved(FacadeGrammar g, const std::string& path, double ratio);
// Sets the bar half-width of split `path` (fraction of the region's extent) and locks it likewise.
FacadeGrammar withSplitThickness(FacadeGrammar g, const std::string& path, double thickness);
// Toggles the "must not split" lock of leaf `path`.
FacadeGrammar withLeafLockToggled(FacadeGrammar g, const std::string& path);
// Unlocks split `path` (removes its fixed production).
FacadeGrammar withSplitUnlocked(FacadeGrammar g, const std::string& path);
// Splits leaf `path` by `op` at `ratio` (window units within the leaf, clamped so both panes
// stay non-empty) with the median bar thickness of the tree's splits; the new split and the
// splits it lies in are locked, so a re-parse keeps it; p_w (partitions) grows by one.
// Unchanged if `path` is not a leaf.
FacadeGrammar withSplitAdded(FacadeGrammar g, const std::string& path, fl::grammar::SplitOp op, double ratio);
// Removes split `path` and everything below it (its region becomes one leaf, unlocked); the
// locks below it go; p_w shrinks accordingly. Unchanged if `path` is not a split, or if the
// tree would be left with fewer than 2 panes (p_w >= 2, §6.2).
FacadeGrammar withSplitRemoved(FacadeGrammar g, const std::string& path);

struct FacadeOptions {
  fl::lattice::LatticeOptions lattice;
  fl::grammar::ParseOptions grammar;
  void Check() const;  // throws fl::OptionError
  nlohmann::json latticeJson() const;
  nlohmann::json grammarJson() const;
  // Missing keys keep their defaults; wrong types throw fl::InputError naming `where`.
  static FacadeOptions fromJson(const nlohmann::json& lattice, const nlohmann::json& grammar,
                                const std::string& where);
};

class FacadeDocument : public ImageDocument {
  Q_OBJECT

 public:
  explicit FacadeDocument(QObject* parent = nullptr);

  const FacadeLattice& lattice() const { return lattice_; }
  const FacadeGrammar& grammar() const { return grammar_; }
  const FacadeOptions& options() const { return options_; }
  const FacadeSemantics& semantics() const { return semantics_; }
  // Called by the commands only.
  void setLattice(FacadeLattice lattice);
  void setGrammar(FacadeGrammar grammar);
  void setOptions(FacadeOptions options);
  void setSemantics(FacadeSemantics semantics);

  // The chain of a running Re-solve (view state: drawn instead of the lattice's edges while
  // set; cleared when the job ends).
  struct LiveSolve {
    std::vector<fl::lattice::EdgeRef> edges;  // the MAP so far
    std::vector<double> trace;
    int iteration = 0, iterations = 0, accepted = 0;
    double log_posterior = 0.0, best_log_posterior = 0.0;
    int updates = 0;  // snapshots received
  };
  const std::optional<LiveSolve>& liveSolve() const { return live_; }
  void setLiveSolve(std::optional<LiveSolve> live);
  // Layer toggles (view state): wall mask, brick grid, inferred windows, scrubbed texture with
  // its before/after swipe position in [0, 1] (0: all before, 1: all after).
  bool showWall() const { return showWall_; }
  void setShowWall(bool show);
  bool showBricks() const { return showBricks_; }
  void setShowBricks(bool show);
  bool showClean() const { return showClean_; }
  double swipe() const { return swipe_; }
  void setShowClean(bool show, double swipe);

  // View state (not undoable, not saved): token overlay toggle, selected node.
  bool showTokens() const { return showTokens_; }
  void setShowTokens(bool show);
  int selectedNode() const { return selectedNode_; }
  void setSelectedNode(int node);

  // The input's pixels as an 8-bit BGR cv::Mat (a deep copy; thread-safe: call on a worker
  // with a QImage copied on the GUI thread).
  static cv::Mat toMat(const QImage& image);
  QImage imagePixels() const;

  void writeTo(fl::io::Project& project) const override;
  // Sets the path (pixels come through a load job), the lattice, grammar and options.
  void readFrom(const fl::io::Project& project) override;
  void clear() override;
  // Problem found restoring the project's facade state (kept out of the way, not fatal).
  const QString& restoreProblem() const { return restoreProblem_; }

 Q_SIGNALS:
  void latticeChanged();
  void grammarChanged();
  void optionsChanged();
  void semanticsChanged();
  void viewStateChanged();
  // A tool's edit was refused (shown by the workspace as an error message).
  void problem(const QString& title, const QString& message);
  void liveSolveChanged();

 private:
  FacadeLattice lattice_;
  FacadeGrammar grammar_;
  FacadeOptions options_;
  FacadeSemantics semantics_;
  std::optional<LiveSolve> live_;
  bool showWall_ = true, showBricks_ = true, showClean_ = false;
  double swipe_ = 0.5;
  bool showTokens_ = false;
  int selectedNode_ = -1;
  QString restoreProblem_;
};

}  // namespace fl::ui
