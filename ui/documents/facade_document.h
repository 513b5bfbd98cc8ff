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

#include "engine/grammar/edits.h"
#include "engine/lattice/edits.h"
#include "ui/documents/facade_semantics.h"
#include "ui/documents/image_document.h"

namespace fl::ui {

using Quad = std::array<cv::Point2d, 4>;  // TL, BL, BR, TR (image coordinates)

// The document's lattice and parse are the engine's editable values (engine/lattice/edits.h,
// engine/grammar/edits.h): every hand edit is one of their pure functions, applied by a command.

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

  const lattice::EditableLattice& lattice() const { return lattice_; }
  const grammar::EditableParse& grammar() const { return grammar_; }
  const FacadeOptions& options() const { return options_; }
  const FacadeSemantics& semantics() const { return semantics_; }
  // Called by the commands only.
  void setLattice(lattice::EditableLattice lattice);
  void setGrammar(grammar::EditableParse grammar);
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
  lattice::EditableLattice lattice_;
  grammar::EditableParse grammar_;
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
