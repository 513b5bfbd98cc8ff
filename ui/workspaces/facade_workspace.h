#pragma once
// The Facade workspace (ch. 5-6): the facade image with the lattice and split
// overlay, a tool bar of editing tools (ui/tools), the Facade menu (Find Windows, Re-solve,
// Parse Windows, Re-parse, tokens toggle, exports) and the options panel. Every solver runs as
// a job through the host's JobRunner and lands as one undo step.
#include <memory>
#include <mutex>
#include <vector>

#include <opencv2/core.hpp>

#include <QHash>
#include <QList>
#include <QTimer>

#include "engine/lattice/mcmc.h"
#include "engine/lattice/model.h"
#include "engine/lattice/token.h"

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
  QString toolHint() const override;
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

  // Re-solve's chain, written by the MCMC observer on the worker, read by a GUI timer.
  struct LiveFeed {
    std::mutex mutex;
    std::vector<fl::lattice::EdgeRef> edges;
    std::vector<double> trace;
    int iteration = 0, iterations = 0, accepted = 0;
    double log_posterior = 0, best_log_posterior = 0;
    bool fresh = false;
  };
  std::shared_ptr<LiveFeed> feed_ = std::make_shared<LiveFeed>();

  // Re-solve's cached lattice graph (interactive: re-solve <= 0.3 s): pair terms and E_scores of the
  // discovery's tokens, built by the first re-solve and reused while the tokens, the image and
  // the model options stay the same (engine LatticeSolver; edits are applied to a copy).
  struct GraphCache {
    std::mutex mutex;
    std::shared_ptr<const fl::lattice::LatticeGraph> graph;
    std::vector<fl::lattice::Token> tokens;
    qint64 image_key = 0;
  };
  std::shared_ptr<GraphCache> graphCache_ = std::make_shared<GraphCache>();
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
