#pragma once
// The Facade workspace (ch. 5-6): the facade image with the lattice and split
// overlay, a tool bar of editing tools (ui/tools), the Facade menu (Find Windows, Re-solve,
// Parse Windows, Re-parse, tokens toggle, exports) and the options panel. Every solver runs as
// a job through the host's JobRunner and lands as one undo step.
#include <memory>
#include <vector>

#include <QHash>
#include <QList>
#include <QTimer>

#include "ui/workspaces/workspace.h"

class QAction;
class QActionGroup;
class QRectF;
class QToolBar;

namespace fl::ui {

namespace jobs {
struct LiveFeed;
struct GraphCache;
}  // namespace jobs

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
  // Tools by id: "pan", "corner", "addEdge", "removeEdge", "addNode", "deleteNode", "likeThis",
  // "split", "inferred", "wallBrush", "nccPatch", "rectify".
  void setTool(const QString& id);
  QString toolHint() const override;
  FacadeTool* tool(const QString& id) const;
  // Actions by name: "findWindows", "resolve", "parse", "reparse", "showTokens",
  // "exportLattice", "exportGrammar", "tool.<id>".
  QAction* action(const QString& name) const { return actions_.value(name); }

  void addMenus(QMenuBar* bar) override;

  // Facade ▸ Find Windows: tokenize + solve the current image (a job). False if not started.
  bool findWindows();
  // Facade ▸ Find Windows Like This (the "likeThis" tool's box, image pixels): the NCC tokens of
  // the box and their lattice (§5.4), added to the current lattice as one undo step (the user's
  // edits kept: engine/lattice/edits.h withLatticeAdded). False if not started.
  bool findLike(const QRectF& box);
  // Facade ▸ Re-solve: MCMC again with the edits held fixed, warm-started from the current edges.
  bool resolve();
  // Facade ▸ Parse Windows (fresh) / Re-parse (around the current locks).
  bool parseWindows(bool keepConstraints = false);
  // File ▸ Export lattice.json / grammar.json (atomic). False (reported) on error.
  bool exportLattice(const QString& file);
  bool exportGrammar(const QString& file);
  // Facade ▸ Complete Lattice (§6.1): inferred windows of the selected lattice (a job; uses the
  // wall mask and extent when segmented, else segments them first). With a rectification both
  // run on the rectified image; the results are mapped back to image coordinates.
  bool completeLattice();
  // Facade ▸ Segment Wall (§6.3): the wall mask and facade extent (a job; on the rectified image
  // when there is a rectification, the mask mapped back to the image).
  bool segmentWall();
  // Facade ▸ Scrub (§6.4): foreground removal with the semantics' method (a job); the result is
  // previewed with a before/after swipe.
  bool scrub();
  // File ▸ Export Clean Texture: the scrubbed (rectified) texture, PNG or TIFF by extension,
  // plus FILE.json with the lattice, grammar, rectification and scrub report (atomic).
  bool exportClean(const QString& file);
  // Facade ▸ Find Bricks (§5.2): the brick grid (a job).
  bool findBricks();
  // Facade ▸ Rectify Automatically (§5.3.1 vanishing points, a job) / Clear Rectification.
  bool rectifyAuto();
  void clearRectification();
  // Live Re-solve snapshots shown so far (tests).
  int liveFrames() const { return liveFrames_; }

 private:
  QAction* makeAction(const QString& name, const QString& text, const QKeySequence& key = {});
  bool ready(const QString& what);
  void updateActions();
  void report(const QString& title, const QString& message);
  void pollLive();

  // Re-solve's live chain and cached graph (facade_jobs.h), shared with its worker.
  std::shared_ptr<jobs::LiveFeed> feed_;
  std::shared_ptr<jobs::GraphCache> graphCache_;
  QTimer liveTimer_;
  int liveFrames_ = 0;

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
