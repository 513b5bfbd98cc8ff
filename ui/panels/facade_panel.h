#pragma once
// The Facade workspace's Options panel: the lattice options (bound to LatticeOptions: copy in,
// Check(), copy out as one merged undo step), Find Windows / Re-solve, the ranked list of
// discovered lattices (choosing one shows its windows), a summary of the user's constraints,
// the parse options (p_w) with Parse / Re-parse and the parse tree with spreads and locks.
#include <vector>

#include <QHash>
#include <QPointer>
#include <QString>
#include <QWidget>

class QAction;
class QCheckBox;
class QComboBox;
class QLabel;
class QListWidget;
class QSlider;
class QSpinBox;
class QTreeWidget;
class QVBoxLayout;

namespace fl::lattice {
struct EditableLattice;
}

namespace fl::ui {

class FacadeDocument;
struct FacadeSemantics;
class WallBrushTool;

struct FacadePanelActions {
  QAction* findWindows = nullptr;
  QAction* resolve = nullptr;
  QAction* parse = nullptr;
  QAction* reparse = nullptr;
  QAction* showTokens = nullptr;
  // Chapter 6 and the lattice extras by action name (complete, acceptAll, segmentWall, scrub,
  // exportClean, findBricks, rectifyAuto, clearRectification, showWall, showBricks, showClean).
  QHash<QString, QAction*> more;
  WallBrushTool* brush = nullptr;
};

class FacadePanel : public QWidget {
  Q_OBJECT

 public:
  FacadePanel(FacadeDocument* doc, const FacadePanelActions& actions, QWidget* parent = nullptr);
  QListWidget* latticeList() const { return lattices_; }
  QTreeWidget* parseTree() const { return tree_; }
  QComboBox* scrubMethod() const { return scrubMethod_; }
  QSlider* swipeSlider() const { return swipe_; }
  QLabel* traceLabel() const { return trace_; }

 private:
  void loadOptions();
  void storeOptions();
  void updateLattice();
  void updateGrammar();
  void updateInfo();
  void updateSemantics();
  void drawTrace(const std::vector<double>& trace, const QString& caption);

  QPointer<FacadeDocument> doc_;
  QLabel* info_;
  QComboBox* tokenizer_;
  QSpinBox* maxRect_;
  QSpinBox* coverage_;  // RectangleTokenizerOptions::coverage_threshold, 0 = off
  QCheckBox* rectified_;
  QSpinBox* iterations_;
  QSpinBox* burnIn_;
  QSpinBox* seed_;
  QLabel* optionError_;
  QListWidget* lattices_;
  QLabel* constraints_;
  QLabel* trace_;  // MCMC log-posterior trace of the last solve
  QSpinBox* partitions_;
  QSpinBox* parseIterations_;
  QSpinBox* parseSeed_;
  QTreeWidget* tree_;
  QLabel* inferredInfo_;
  QLabel* wallInfo_;
  QSpinBox* brushRadius_;
  QComboBox* scrubMethod_;
  QSpinBox* scrubBases_;
  QSlider* swipe_;
  QLabel* scrubInfo_;
  QLabel* extrasInfo_;
  bool loading_ = false;
};

// The Scrub result in one line (panel and log): tiles replaced whole and outlier pixels
// repainted, since either changes the image.
QString scrubSummary(const FacadeSemantics& s);

// One lattice's count in the one wording of the lattice list, the info text and the log:
// "#1: 50 windows (of 60 nodes)" (the nodes only where they differ). `windows`: lattice::windowsPerLattice.
QString latticeCountText(const lattice::EditableLattice& l, int lattice, const std::vector<int>& windows);
// The selected lattice's.
QString latticeCountText(const lattice::EditableLattice& l);
// "27 tokens, 24 edges, 1 lattice; shown #1: 14 windows (of 16 nodes)" (the tokens only
// `withTokens`): the one summary of the info text, Find Windows' and Re-solve's log lines.
QString latticeSummaryText(const lattice::EditableLattice& l, bool withTokens = true);

}  // namespace fl::ui
