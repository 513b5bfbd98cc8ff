#include "ui/workspaces/facade_workspace.h"

#include <chrono>
#include <memory>
#include <mutex>
#include <tuple>

#include <QAction>
#include <QActionGroup>
#include <QApplication>
#include <QFileDialog>
#include <QFileInfo>
#include <QMainWindow>
#include <QMenu>
#include <QMenuBar>
#include <QScrollArea>
#include <QStatusBar>
#include <QToolBar>
#include <QVBoxLayout>

#include <opencv2/imgproc.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/geometry/homography.h"
#include "engine/io/image_io.h"
#include "engine/lattice/bricks.h"
#include "engine/lattice/local_resolve.h"
#include "engine/lattice/window_evidence.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "engine/lattice/edits.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"
#include "ui/tools/semantics_tools.h"
#include "ui/tools/split_tool.h"
#include "ui/tools/tool.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/facade_jobs.h"

namespace fl::ui {


namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

FacadeWorkspace::FacadeWorkspace(FacadeDocument* doc, QWidget* parent)
    : Workspace(QStringLiteral("facade"), tr("Facade"), QIcon(QStringLiteral(":/icons/facade.svg")), doc, parent),
      feed_(std::make_shared<jobs::LiveFeed>()),
      graphCache_(std::make_shared<jobs::GraphCache>()),
      doc_(doc),
      overlay_(new FacadeOverlay(doc)),
      tools_(ToolController::of(view_)),
      toolBar_(new QToolBar(this)),
      toolGroup_(new QActionGroup(this)) {
  view_->setPlaceholderText(
      tr("Facade workspace\n\nDrop a facade image here or use File ▸ Open Image…,\nthen Facade ▸ Find Windows (Ctrl+L)."));
  view_->scene()->addItem(overlay_);

  makeAction(QStringLiteral("findWindows"), tr("Find &Windows"), QKeySequence(Qt::CTRL | Qt::Key_L))
      ->setStatusTip(tr("Discover the window lattice: rectangle tokens, MRF, MCMC grouping (ch. 5)"));
  makeAction(QStringLiteral("findLike"), tr("Find Windows &Like This…"))
      ->setStatusTip(tr("Draw a box around one window: every window like it is found (NCC, §5.4) and added to the "
                        "lattice as one undo step"));
  makeAction(QStringLiteral("resolve"), tr("&Re-solve"), QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_L))
      ->setStatusTip(tr("Run the lattice MCMC again holding your edits fixed, starting from the current lattice"));
  makeAction(QStringLiteral("parse"), tr("&Parse Windows"), QKeySequence(Qt::CTRL | Qt::Key_G))
      ->setStatusTip(tr("Parse the window interiors with the split grammar (§6.2)"));
  makeAction(QStringLiteral("reparse"), tr("Re-pa&rse"), QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_G))
      ->setStatusTip(tr("Re-sample the window grammar around the locked splits and no-split panes"));
  QAction* tokens = makeAction(QStringLiteral("showTokens"), tr("Show &Tokens"), QKeySequence(Qt::Key_T));
  tokens->setCheckable(true);
  tokens->setShortcutContext(Qt::WidgetWithChildrenShortcut);
  makeAction(QStringLiteral("exportLattice"), tr("Export lattice.json…"));
  makeAction(QStringLiteral("exportGrammar"), tr("Export grammar.json…"));
  makeAction(QStringLiteral("complete"), tr("&Complete Lattice"), QKeySequence(Qt::CTRL | Qt::Key_K))
      ->setStatusTip(tr("Infer the occluded windows of the lattice (§6.1): drawn red, accept or reject each"));
  makeAction(QStringLiteral("segmentWall"), tr("Segment &Wall"), QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_W))
      ->setStatusTip(tr("Wall mask and facade extent from a colour GMM trained around the windows (§6.3)"));
  makeAction(QStringLiteral("scrub"), tr("&Scrub Foreground"), QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_U))
      ->setStatusTip(tr("Remove trees, cars and people by the lattice's repetition (§6.4)"));
  makeAction(QStringLiteral("findBricks"), tr("Find &Bricks"))
      ->setStatusTip(tr("Brick height and width from the edge-strength periodograms (§5.2)"));
  makeAction(QStringLiteral("rectifyAuto"), tr("Rectify &Automatically"))
      ->setStatusTip(tr("Rectify from the two dominant vanishing points (§5.3.1); Find Windows then works on the "
                        "rectified image"));
  makeAction(QStringLiteral("clearRectification"), tr("Clear Rectification"));
  makeAction(QStringLiteral("exportClean"), tr("Export Clean Texture…"));
  makeAction(QStringLiteral("acceptAll"), tr("Accept All Inferred"));
  for (const char* n : {"showWall", "showBricks", "showClean"}) {
    QAction* a = makeAction(QString::fromLatin1(n), n == std::string("showWall")     ? tr("Show Wall Mask")
                                                     : n == std::string("showBricks") ? tr("Show Brick Grid")
                                                                                      : tr("Show Scrubbed (Before/After)"));
    a->setCheckable(true);
  }
  action(QStringLiteral("showWall"))->setChecked(doc->showWall());
  action(QStringLiteral("showBricks"))->setChecked(doc->showBricks());
  connect(action(QStringLiteral("complete")), &QAction::triggered, this, [this]() { completeLattice(); });
  connect(action(QStringLiteral("segmentWall")), &QAction::triggered, this, [this]() { segmentWall(); });
  connect(action(QStringLiteral("scrub")), &QAction::triggered, this, [this]() { scrub(); });
  connect(action(QStringLiteral("findBricks")), &QAction::triggered, this, [this]() { findBricks(); });
  connect(action(QStringLiteral("rectifyAuto")), &QAction::triggered, this, [this]() { rectifyAuto(); });
  connect(action(QStringLiteral("clearRectification")), &QAction::triggered, this, [this]() { clearRectification(); });
  connect(action(QStringLiteral("acceptAll")), &QAction::triggered, this, [this]() {
    FacadeSemantics s = doc_->semantics();
    for (auto& w : s.inferred) w.accepted = true;
    doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Accept all inferred windows")));
  });
  connect(action(QStringLiteral("showWall")), &QAction::toggled, doc, &FacadeDocument::setShowWall);
  connect(action(QStringLiteral("showBricks")), &QAction::toggled, doc, &FacadeDocument::setShowBricks);
  connect(action(QStringLiteral("showClean")), &QAction::toggled, this,
          [this](bool on) { doc_->setShowClean(on, doc_->swipe()); });
  // Exports are named after the facade image (cmp_b0010_clean.png): "clean.png" was also the
  // Sequence's in the same remembered folder, and accepting it overwrote the other export.
  const auto exportName = [this](const QString& what) {
    return exportFileName(QString::fromStdString(doc_->imagePath().string()), what);
  };
  connect(action(QStringLiteral("exportClean")), &QAction::triggered, this, [this, exportName]() {
    const QString f = chooseSaveFile(this, tr("Export clean texture"), exportName(QStringLiteral("clean.png")), tr("Images (*.png *.tif *.tiff)"));
    if (!f.isEmpty()) exportClean(f);
  });
  connect(doc, &FacadeDocument::problem, this, [this](const QString& t, const QString& m) { report(t, m); });
  liveTimer_.setInterval(60);
  connect(&liveTimer_, &QTimer::timeout, this, &FacadeWorkspace::pollLive);
  connect(action(QStringLiteral("findWindows")), &QAction::triggered, this, [this]() { findWindows(); });
  connect(action(QStringLiteral("resolve")), &QAction::triggered, this, [this]() { resolve(); });
  connect(action(QStringLiteral("parse")), &QAction::triggered, this, [this]() { parseWindows(false); });
  connect(action(QStringLiteral("reparse")), &QAction::triggered, this, [this]() { parseWindows(true); });
  connect(tokens, &QAction::toggled, doc, &FacadeDocument::setShowTokens);
  connect(action(QStringLiteral("exportLattice")), &QAction::triggered, this, [this, exportName]() {
    const QString f = chooseSaveFile(this, tr("Export lattice"), exportName(QStringLiteral("lattice.json")), tr("JSON (*.json)"));
    if (!f.isEmpty()) exportLattice(f);
  });
  connect(action(QStringLiteral("exportGrammar")), &QAction::triggered, this, [this, exportName]() {
    const QString f = chooseSaveFile(this, tr("Export grammar"), exportName(QStringLiteral("grammar.json")), tr("JSON (*.json)"));
    if (!f.isEmpty()) exportGrammar(f);
  });

  // Tools: Pan plus the lattice and split tools, exclusive, with single-key shortcuts that only
  // act inside this workspace.
  toolBar_->setObjectName(QStringLiteral("facadeTools"));
  toolBar_->setToolButtonStyle(Qt::ToolButtonTextOnly);
  toolList_ = {new CornerTool(doc, overlay_, view_, this), new AddEdgeTool(doc, overlay_, view_, this),
               new RemoveEdgeTool(doc, overlay_, view_, this), new AddNodeTool(doc, overlay_, view_, this),
               new DeleteNodeTool(doc, overlay_, view_, this), new LikeThisTool(doc, overlay_, view_, this),
               new SplitTool(doc, overlay_, view_, this),
               new InferredTool(doc, overlay_, view_, this), new WallBrushTool(doc, overlay_, view_, this),
               new PatchTool(doc, overlay_, view_, this), new RectifyTool(doc, overlay_, view_, this)};
  // A chosen NCC patch runs Find Windows with the NCC tokenizer on it (§5.4).
  connect(static_cast<PatchTool*>(tool(QStringLiteral("nccPatch"))), &PatchTool::patchChosen, this,
          [this]() { findWindows(); });
  // A window drawn with Windows Like This finds its kind and adds it to the lattice (§5.4).
  connect(static_cast<LikeThisTool*>(tool(QStringLiteral("likeThis"))), &LikeThisTool::windowDrawn, this,
          [this](const QRectF& box) { findLike(box); });
  connect(action(QStringLiteral("findLike")), &QAction::triggered, this, [this]() { setTool(QStringLiteral("likeThis")); });
  QAction* pan = makeAction(QStringLiteral("tool.pan"), tr("Pan"), QKeySequence(Qt::Key_H));
  pan->setStatusTip(tr("Drag to pan, wheel to zoom"));
  QList<QAction*> toolActions{pan};
  for (FacadeTool* t : std::as_const(toolList_)) {
    QAction* a = makeAction(QStringLiteral("tool.") + t->id(), t->name(), QKeySequence(t->shortcut()));
    a->setStatusTip(t->statusTip());
    a->setToolTip(QStringLiteral("%1 (%2)\n%3").arg(t->name(), t->shortcut(), t->statusTip()));
    toolActions << a;
  }
  for (QAction* a : toolActions) {
    a->setCheckable(true);
    a->setShortcutContext(Qt::WidgetWithChildrenShortcut);
    toolGroup_->addAction(a);
    toolBar_->addAction(a);
    const QString id = a->objectName().mid(5);
    connect(a, &QAction::triggered, this, [this, id]() { setTool(id); });
  }
  pan->setChecked(true);
  connect(tools_, &ToolController::feedback, this, &Workspace::toolFeedback);

  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->setSpacing(0);
  layout->addWidget(toolBar_);
  layout->addWidget(view_, 1);

  FacadePanelActions pa;
  pa.findWindows = action(QStringLiteral("findWindows"));
  pa.resolve = action(QStringLiteral("resolve"));
  pa.parse = action(QStringLiteral("parse"));
  pa.reparse = action(QStringLiteral("reparse"));
  pa.showTokens = tokens;
  for (const char* n : {"complete", "acceptAll", "segmentWall", "scrub", "exportClean", "findBricks", "rectifyAuto",
                        "clearRectification", "showWall", "showBricks", "showClean"})
    pa.more.insert(QString::fromLatin1(n), action(QString::fromLatin1(n)));
  pa.brush = static_cast<WallBrushTool*>(tool(QStringLiteral("wallBrush")));
  // In a scroll area: the Options dock stays as small as the other workspaces' panels.
  auto* scroll = new QScrollArea(this);
  scroll->setObjectName(QStringLiteral("facadeOptions"));
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  panel_ = new FacadePanel(doc, pa, scroll);
  panel_->setObjectName(QStringLiteral("facadePanel"));
  scroll->setWidget(panel_);
  setOptionsWidget(scroll);
  scroll->hide();

  connect(doc, &FacadeDocument::latticeChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &FacadeDocument::grammarChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &FacadeDocument::semanticsChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &Document::layersChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &Document::lockedChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &FacadeDocument::viewStateChanged, this, [this, tokens]() {
    if (tokens->isChecked() != doc_->showTokens()) tokens->setChecked(doc_->showTokens());
    QAction* sc = action(QStringLiteral("showClean"));
    if (sc->isChecked() != doc_->showClean()) sc->setChecked(doc_->showClean());
  });
  updateActions();
}

QAction* FacadeWorkspace::makeAction(const QString& name, const QString& text, const QKeySequence& key) {
  auto* a = new QAction(text, this);
  a->setObjectName(name);
  if (!key.isEmpty()) a->setShortcut(key);
  addAction(a);  // shortcuts work while the workspace is shown
  actions_.insert(name, a);
  return a;
}

void FacadeWorkspace::addMenus(QMenuBar* bar) {
  QMenu* m = bar->addMenu(tr("F&acade"));
  m->setObjectName(QStringLiteral("facadeMenu"));
  for (const char* n : {"findWindows", "findLike", "resolve"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  for (const char* n : {"parse", "reparse"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  for (const char* n : {"complete", "acceptAll", "segmentWall", "scrub"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  for (const char* n : {"rectifyAuto", "clearRectification", "findBricks"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  m->addAction(action(QStringLiteral("showTokens")));
  for (const char* n : {"showWall", "showBricks", "showClean"}) m->addAction(action(QString::fromLatin1(n)));
  QMenu* tm = m->addMenu(tr("&Tools"));
  for (QAction* a : toolGroup_->actions()) tm->addAction(a);
  m->addSeparator();
  m->addAction(action(QStringLiteral("exportLattice")));
  m->addAction(action(QStringLiteral("exportGrammar")));
  m->addAction(action(QStringLiteral("exportClean")));
  // File ▸ Export: every export of every workspace in one place.
  if (QMenu* ex = host() ? host()->menu(QStringLiteral("export")) : nullptr) {
    ex->addSection(tr("Facade"));
    for (const char* n : {"exportLattice", "exportGrammar", "exportClean"}) ex->addAction(action(QString::fromLatin1(n)));
  }
}

void FacadeWorkspace::setTool(const QString& id) {
  FacadeTool* t = tool(id);
  tools_->setTool(t);
  if (QAction* a = action(QStringLiteral("tool.") + (t ? id : QStringLiteral("pan")))) a->setChecked(true);
  if (host()) host()->logInfo(tr("tool: %1").arg(t ? t->name() : tr("Pan")));
  Q_EMIT toolHintChanged();
}

QString FacadeWorkspace::toolHint() const {
  const AbstractTool* t = tools_->tool();
  return t ? QStringLiteral("%1 (%2): %3").arg(t->name(), t->shortcut(), t->statusTip())
           : tr("Pan (H): drag to pan, wheel to zoom, F fits — choose a tool in the bar above the image");
}

FacadeTool* FacadeWorkspace::tool(const QString& id) const {
  for (FacadeTool* t : toolList_)
    if (t->id() == id) return t;
  return nullptr;
}

void FacadeWorkspace::updateActions() {
  const bool idle = !doc_->isLocked();
  const bool image = doc_->hasImage();
  const lattice::EditableLattice& l = doc_->lattice();
  action(QStringLiteral("findWindows"))->setEnabled(idle && image);
  action(QStringLiteral("findLike"))->setEnabled(idle && image);
  action(QStringLiteral("resolve"))->setEnabled(idle && image && !l.empty());
  action(QStringLiteral("parse"))->setEnabled(idle && image && l.windows.size() >= 2);
  action(QStringLiteral("reparse"))->setEnabled(idle && image && !doc_->grammar().empty());
  action(QStringLiteral("exportLattice"))->setEnabled(!l.empty());
  action(QStringLiteral("exportGrammar"))->setEnabled(!doc_->grammar().empty());
  const FacadeSemantics& s = doc_->semantics();
  const bool windows = idle && image && l.windows.size() >= 2;
  action(QStringLiteral("complete"))->setEnabled(windows);
  action(QStringLiteral("segmentWall"))->setEnabled(windows);
  action(QStringLiteral("scrub"))->setEnabled(windows);
  action(QStringLiteral("acceptAll"))->setEnabled(idle && std::any_of(s.inferred.begin(), s.inferred.end(),
                                                                      [](const auto& w) { return !w.accepted; }));
  action(QStringLiteral("findBricks"))->setEnabled(idle && image);
  action(QStringLiteral("rectifyAuto"))->setEnabled(idle && image);
  action(QStringLiteral("clearRectification"))->setEnabled(idle && s.rectification.has_value());
  action(QStringLiteral("exportClean"))->setEnabled(!s.clean.empty());
  action(QStringLiteral("showClean"))->setEnabled(!s.clean.empty());
}

void FacadeWorkspace::report(const QString& title, const QString& message) {
  if (host())
    host()->reportError(title, message);
  else
    qWarning("%s: %s", qPrintable(title), qPrintable(message));
}

bool FacadeWorkspace::ready(const QString& what) {
  if (!host() || !host()->jobRunner()) return false;
  if (!doc_->hasImage()) {
    report(what, doc_->imagePath().empty() ? tr("No facade image: open one first (File ▸ Open Image…).")
                                           : tr("The facade image is still loading."));
    return false;
  }
  if (host()->jobRunner()->isBusy()) {
    report(what, tr("Another job (%1) is running; wait for it or cancel it.").arg(host()->jobRunner()->title()));
    return false;
  }
  return true;
}

bool FacadeWorkspace::findWindows() {
  const QString what = tr("Find Windows");
  if (!ready(what)) return false;
  std::string problem;
  const lattice::LatticeOptions o = jobs::withWindowModel(doc_->options().lattice, &problem);
  const QString fallback = problem.empty() ? QString()
                                           : tr("Learned window evidence unavailable (%1): using the rectangle "
                                                "tokens (§5.3.1) instead.")
                                                 .arg(QString::fromStdString(problem));
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  if (!fallback.isEmpty()) {
    if (host()) host()->logInfo(fallback);
    if (auto* mw = qobject_cast<QMainWindow*>(window())) mw->statusBar()->showMessage(fallback, 15000);
  }
  const QImage pixels = doc_->imagePixels();  // implicitly shared: the worker converts it
  QPointer<FacadeDocument> doc(doc_);
  const auto started = std::chrono::steady_clock::now();
  const std::optional<fl::geometry::Rectification> rect = doc_->semantics().rectification;
  return host()->jobRunner()->start<lattice::EditableLattice>(
      what, doc_,
      [pixels, o, rect](const fl::JobContext& ctx) { return jobs::discover(FacadeDocument::toMat(pixels), o, ctx, rect); },
      [this, doc, what, started](lattice::EditableLattice&& l) {
        if (!doc) return;
        if (l.empty()) {
          // A blank wall: nothing to edit; the current lattice (if any) stays.
          report(what, QString::fromStdString(l.message.empty() ? std::string("no tokens found") : l.message));
          return;
        }
        const QString msg =
            tr("Find Windows: %1 (tokens %2 ms, graph %3 ms, MCMC %4 ms; job %5 ms)")
                .arg(latticeSummaryText(l))
                .arg(l.timings_ms.tokens, 0, 'f', 0)
                .arg(l.timings_ms.graph, 0, 'f', 0)
                .arg(l.timings_ms.mcmc, 0, 'f', 0)
                .arg(msSince(started), 0, 'f', 0);
        const bool hadGrammar = !doc->grammar().empty();
        auto* cmd = new QUndoCommand(what);
        new ChangeLatticeCommand(doc, std::move(l), what, {}, cmd);
        if (hadGrammar) new ChangeGrammarCommand(doc, grammar::EditableParse(), what, {}, cmd);  // new windows
        if (!doc->semantics().inferred.empty() || !doc->semantics().completion_mode.empty()) {
          FacadeSemantics s = doc->semantics();  // the old lattice's completion no longer applies
          s.inferred.clear();
          s.completion_mode.clear();
          new ChangeSemanticsCommand(doc, std::move(s), what, {}, cmd);
        }
        doc->undoStack()->push(cmd);
        if (host()) {
          host()->logInfo(msg);
          if (!doc->lattice().message.empty()) host()->logInfo(QString::fromStdString(doc->lattice().message));
        }
      });
}

bool FacadeWorkspace::findLike(const QRectF& box) {
  const QString what = tr("Find Windows Like This");
  if (!ready(what)) return false;
  const QImage pixels = doc_->imagePixels();
  const QRect r = box.toAlignedRect().intersected(pixels.rect());
  if (r.width() < 4 || r.height() < 4) {
    report(what, tr("Draw a box around one whole window (at least 4 × 4 pixels, inside the image)."));
    return false;
  }
  // The current options with the NCC tokenizer on the drawn window (§5.4): the user's tokenizer
  // choice stays as it is (Find Windows still runs it), only this run correlates the box.
  lattice::LatticeOptions o = doc_->options().lattice;
  // With the installed window model as the nodes' evidence, as `lattice --tokenizer ncc --patch`
  // runs by default (--evidence auto): it ranks the NCC peaks that look like windows first.
  if (!o.window_model) o.window_model = jobs::defaultWindowModel(nullptr);
  o.tokenizer = lattice::TokenizerKind::Ncc;
  o.ncc.patch = cv::Rect(r.x(), r.y(), r.width(), r.height());
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const cv::Rect box_px = o.ncc.patch;
  const std::optional<fl::geometry::Rectification> rect = doc_->semantics().rectification;
  QPointer<FacadeDocument> doc(doc_);
  const auto started = std::chrono::steady_clock::now();
  return host()->jobRunner()->start<lattice::EditableLattice>(
      what, doc_,
      [pixels, o, box_px, rect](const fl::JobContext& ctx) {
        return jobs::discoverLike(FacadeDocument::toMat(pixels), o, box_px, ctx, rect);
      },
      [this, doc, what, box_px, started](lattice::EditableLattice&& found) {
        if (!doc) return;
        if (found.lattices.empty()) {
          // Nothing repeats like the drawn window: the lattice stays as it is.
          report(what, tr("No lattice of windows like the drawn one (%1 similar tokens)%2. Draw the box tightly "
                          "around one whole window, or add the windows by hand (Add Node).")
                           .arg(found.base_tokens.size())
                           .arg(found.message.empty() ? QString() : QStringLiteral(": ") + QString::fromStdString(found.message)));
          return;
        }
        lattice::LatticeAddReport rep;
        const int before = static_cast<int>(doc->lattice().windows.size());
        lattice::EditableLattice merged =
            lattice::withLatticeAdded(doc->lattice(), found, cv::Rect2d(box_px.x, box_px.y, box_px.width, box_px.height), &rep);
        const QString msg = tr("Find Windows Like This: %1 windows like the drawn one (%2 new, %3 already in the "
                               "lattice, %4 deleted by you left out); %5 edges added, %6 left to the current "
                               "lattice; shown %7 (was %8 windows; job %9 ms)")
                                .arg(rep.found_nodes)
                                .arg(rep.new_nodes)
                                .arg(rep.matched_nodes)
                                .arg(rep.skipped_deleted)
                                .arg(rep.new_edges)
                                .arg(rep.kept_edges)
                                .arg(latticeCountText(merged))
                                .arg(before)
                                .arg(msSince(started), 0, 'f', 0);
        // One undo step: the lattice, and what no longer applies to its new windows.
        auto* cmd = new QUndoCommand(what);
        new ChangeLatticeCommand(doc, std::move(merged), what, {}, cmd);
        if (!doc->grammar().empty()) new ChangeGrammarCommand(doc, grammar::EditableParse(), what, {}, cmd);
        if (!doc->semantics().inferred.empty() || !doc->semantics().completion_mode.empty()) {
          FacadeSemantics s = doc->semantics();
          s.inferred.clear();
          s.completion_mode.clear();
          new ChangeSemanticsCommand(doc, std::move(s), what, {}, cmd);
        }
        doc->undoStack()->push(cmd);
        if (host()) host()->logInfo(msg);
        if (auto* mw = qobject_cast<QMainWindow*>(window())) mw->statusBar()->showMessage(msg, 15000);
      });
}

bool FacadeWorkspace::resolve() {
  const QString what = tr("Re-solve");
  if (!ready(what)) return false;
  const lattice::EditableLattice cur = doc_->lattice();
  if (cur.empty()) {
    report(what, tr("No lattice to re-solve: run Facade ▸ Find Windows first."));
    return false;
  }
  // Re-solve keeps the found tokens; the model only has to satisfy the learned tokenizer's check.
  const lattice::LatticeOptions o = jobs::withWindowModel(doc_->options().lattice, nullptr);
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  auto feed = feed_;
  {
    std::lock_guard lock(feed->mutex);
    feed->fresh = false;
  }
  auto cache = graphCache_;
  const qint64 imageKey = pixels.cacheKey();
  const bool ok = host()->jobRunner()->start<lattice::EditableLattice>(
      what, doc_,
      [pixels, o, cur, feed, cache, imageKey](const fl::JobContext& ctx) {
        return jobs::resolve(FacadeDocument::toMat(pixels), o, cur, imageKey, *cache, *feed, ctx);
      },
      [this, doc, what](lattice::EditableLattice&& l) {
        if (!doc) return;
        const QString msg = tr("Re-solve: %1 (graph %2 ms, MCMC %3 ms)")
                                .arg(latticeSummaryText(l, false))
                                .arg(l.timings_ms.graph, 0, 'f', 0)
                                .arg(l.timings_ms.mcmc, 0, 'f', 0);
        doc->undoStack()->push(new ChangeLatticeCommand(doc, std::move(l), what));
        if (host())
          host()->logInfo(msg + tr(" — %1 live updates").arg(liveFrames_));
      });
  if (ok) {
    liveFrames_ = 0;
    liveTimer_.start();
    connect(host()->jobRunner(), &JobRunner::finished, this, [this]() {
      liveTimer_.stop();
      pollLive();  // the chain's last snapshot (its MAP) is shown too
      doc_->setLiveSolve(std::nullopt);
    }, Qt::SingleShotConnection);
  }
  return ok;
}

void FacadeWorkspace::pollLive() {
  FacadeDocument::LiveSolve live;
  {
    std::lock_guard lock(feed_->mutex);
    if (!feed_->fresh) return;
    feed_->fresh = false;
    live.edges = feed_->edges;
    live.trace = feed_->trace;
    live.iteration = feed_->iteration;
    live.iterations = feed_->iterations;
    live.accepted = feed_->accepted;
    live.log_posterior = feed_->log_posterior;
    live.best_log_posterior = feed_->best_log_posterior;
  }
  live.updates = ++liveFrames_;
  doc_->setLiveSolve(std::move(live));
}

bool FacadeWorkspace::parseWindows(bool keepConstraints) {
  const QString what = keepConstraints ? tr("Re-parse") : tr("Parse Windows");
  if (!ready(what)) return false;
  const grammar::EditableParse& cur = doc_->grammar();
  std::vector<Quad> quads;
  for (const auto& w : doc_->lattice().windows) quads.push_back(w.quad);
  if (quads.size() < 2 && keepConstraints) quads = cur.quads;
  if (quads.size() < 2) {
    report(what, tr("The lattice has %1 window(s); parsing the interiors needs at least 2. Run Facade ▸ Find "
                    "Windows, or link windows by hand and re-solve.")
                     .arg(quads.size()));
    return false;
  }
  grammar::ParseOptions o = doc_->options().grammar;
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const grammar::ParseConstraints c = keepConstraints ? cur.constraints : grammar::ParseConstraints();
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<grammar::EditableParse>(
      what, doc_,
      [pixels, o, c, quads](const fl::JobContext& ctx) {
        const cv::Mat image = FacadeDocument::toMat(pixels);
        const grammar::ParseResult r = grammar::parseWindows(image, quads, o, c, ctx);
        ctx.publishPreview(grammar::drawParseOverlay(image, r, quads), "parse");
        return grammar::EditableParse::fromResult(r, quads, c, o.partitions);
      },
      [this, doc, what](grammar::EditableParse&& g) {
        if (!doc) return;
        QString rules;
        for (const auto& p : grammar::derivationOf(g.tree))
          rules += QStringLiteral(" %1:%2[%3]").arg(QString::fromStdString(p.region),
                                                     QString::fromStdString(grammar::toString(p.op)))
                       .arg(p.ratio, 0, 'f', 3);
        const QString msg = tr("%1: %2 windows, %3 panes,%4 (accepted %5/%6)")
                                .arg(what)
                                .arg(g.quads.size())
                                .arg(g.tree.leafCount())
                                .arg(rules)
                                .arg(g.accepted)
                                .arg(g.iterations);
        doc->undoStack()->push(new ChangeGrammarCommand(doc, std::move(g), what));
        if (host()) host()->logInfo(msg);
      });
}

bool FacadeWorkspace::exportLattice(const QString& file) {
  if (doc_->lattice().empty()) {
    report(tr("Export lattice"), tr("No lattice yet: run Facade ▸ Find Windows first."));
    return false;
  }
  try {
    nlohmann::json j = doc_->lattice().exportJson();
    // §6.1: the accepted inferred windows join "windows" ("inferred": true, no node), as the
    // CLI's `complete` writes them; pending ones are listed apart, rejected ones are gone.
    nlohmann::json pending = nlohmann::json::array();
    for (const auto& w : doc_->semantics().inferred) {
      nlohmann::json q = nlohmann::json::array();
      for (const auto& p : w.quad) q.push_back({p.x, p.y});
      nlohmann::json e = {{"quad", q}, {"node", nullptr}, {"inferred", true}, {"row", w.row}, {"col", w.col}};
      (w.accepted ? j["windows"] : pending).push_back(e);
    }
    if (!pending.empty()) j["pending_inferred_windows"] = pending;
    fl::atomicWriteFile(file.toStdString(), j.dump(1));
  } catch (const std::exception& e) {
    report(tr("Export lattice"), QString::fromStdString(e.what()));
    return false;
  }
  if (host()) host()->logInfo(tr("exported %1").arg(file));
  return true;
}

bool FacadeWorkspace::exportGrammar(const QString& file) {
  if (doc_->grammar().empty()) {
    report(tr("Export grammar"), tr("No parse yet: run Facade ▸ Parse Windows first."));
    return false;
  }
  try {
    fl::atomicWriteFile(file.toStdString(), doc_->grammar().exportJson().dump(1));
  } catch (const std::exception& e) {
    report(tr("Export grammar"), QString::fromStdString(e.what()));
    return false;
  }
  if (host()) host()->logInfo(tr("exported %1").arg(file));
  return true;
}

}  // namespace fl::ui
