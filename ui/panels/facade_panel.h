#pragma once
// The Facade workspace's Options panel: the lattice options (bound to LatticeOptions: copy in,
// Check(), copy out as one merged undo step), Find Windows / Re-solve, the ranked list of
// discovered lattices (choosing one shows its windows), a summary of the user's constraints,
// the parse options (p_w) with Parse / Re-parse and the parse tree with spreads and locks.
#include <QPointer>
#include <QWidget>

class QAction;
class QCheckBox;
class QComboBox;
class QLabel;
class QListWidget;
class QSpinBox;
class QTreeWidget;
class QVBoxLayout;

namespace fl::ui {

class FacadeDocument;

struct FacadePanelActions {
  QAction* findWindows = nullptr;
  QAction* resolve = nullptr;
  QAction* parse = nullptr;
  QAction* reparse = nullptr;
  QAction* showTokens = nullptr;
};

class FacadePanel : public QWidget {
  Q_OBJECT

 public:
  FacadePanel(FacadeDocument* doc, const FacadePanelActions& actions, QWidget* parent = nullptr);
  QListWidget* latticeList() const { return lattices_; }
  QTreeWidget* parseTree() const { return tree_; }

 private:
  void loadOptions();
  void storeOptions();
  void updateLattice();
  void updateGrammar();
  void updateInfo();

  QPointer<FacadeDocument> doc_;
  QLabel* info_;
  QComboBox* tokenizer_;
  QSpinBox* maxRect_;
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
  bool loading_ = false;
};

}  // namespace fl::ui
