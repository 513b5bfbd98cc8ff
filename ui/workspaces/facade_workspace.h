#pragma once
// The Facade workspace (issues 4 and 5, editor): the facade image with the lattice and split
// overlay, a tool bar of editing tools (ui/tools), the Facade menu (Find Windows, Re-solve,
// Parse Windows, Re-parse, tokens toggle, exports) and the options panel. Every solver runs as
// a job through the host's JobRunner and lands as one undo step.
#include <QHash>
#include <QList>

#include "ui/workspaces/workspace.h"

class QAction;
class QActionGroup;
class QToolBar;

namespace fl::ui {

class FacadeDocument;
class FacadeOverlay;
class FacadePanel;
class FacadeTool;
class ToolController;

class FacadeWorkspace : public Workspace {
  Q_OBJECT

 public:
  explicit FacadeWorkspace(FacadeDocument* doc, QWidget* parent = nullptr);

  FacadeDocument* facadeDocument() const { return doc_; }
  FacadeOverlay* overlay() const { return overlay_; }
  FacadePanel* panel() const { return panel_; }
  ToolController* toolController() const { return tools_; }
  QToolBar* toolBar() const { return toolBar_; }
  // Tools by id: "pan", "corner", "addEdge", "removeEdge", "addNode", "deleteNode", "split".
  void setTool(const QString& id);
  FacadeTool* tool(const QString& id) const;
  // Actions by name: "findWindows", "resolve", "parse", "reparse", "showTokens",
  // "exportLattice", "exportGrammar", "tool.<id>".
  QAction* action(const QString& name) const { return actions_.value(name); }

  void addMenus(QMenuBar* bar) override;

  // Facade ▸ Find Windows: tokenize + solve the current image (a job). False if not started.
  bool findWindows();
  // Facade ▸ Re-solve: MCMC again with the edits held fixed, warm-started from the current edges.
  bool resolve();
  // Facade ▸ Parse Windows (fresh) / Re-parse (around the current locks).
  bool parseWindows(bool keepConstraints = false);
  // File ▸ Export lattice.json / grammar.json (atomic). False (reported) on error.
  bool exportLattice(const QString& file);
  bool exportGrammar(const QString& file);

 private:
  QAction* makeAction(const QString& name, const QString& text, const QKeySequence& key = {});
  bool ready(const QString& what);
  void updateActions();
  void report(const QString& title, const QString& message);

  FacadeDocument* doc_;
  FacadeOverlay* overlay_;
  ToolController* tools_;
  QToolBar* toolBar_;
  FacadePanel* panel_ = nullptr;
  QActionGroup* toolGroup_;
  QList<FacadeTool*> toolList_;
  QHash<QString, QAction*> actions_;
};

}  // namespace fl::ui
