#include "ui/workspaces/facade_workspace.h"

#include <chrono>

#include <QAction>
#include <QActionGroup>
#include <QApplication>
#include <QFileDialog>
#include <QMenu>
#include <QMenuBar>
#include <QScrollArea>
#include <QToolBar>
#include <QVBoxLayout>

#include <opencv2/imgproc.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"
#include "ui/tools/split_tool.h"
#include "ui/tools/tool.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

namespace lat = fl::lattice;
namespace gr = fl::grammar;

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Tokens drawn on the image: the job's preview between tokenizing and grouping.
cv::Mat tokenPreview(const cv::Mat& image, const std::vector<lat::Token>& tokens) {
  cv::Mat out = image.clone();
  for (const auto& t : tokens) {
    std::vector<cv::Point> pts;
    for (const auto& p : t.quad) pts.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::polylines(out, pts, true, cv::Scalar(60, 220, 255), 1, cv::LINE_AA);
  }
  return out;
}

// The lattice job: tokens (preview) then the MRF + MCMC grouping (thesis ch. 5).
FacadeLattice discover(const cv::Mat& image, const lat::LatticeOptions& o, const fl::JobContext& ctx) {
  const bool direct = !image.empty() && image.cols >= o.min_image_side && image.rows >= o.min_image_side &&
                      std::max(image.cols, image.rows) <= o.max_image_side;
  if (!direct) {
    // Bad sizes are refused with the engine's message; huge images are downscaled by it.
    lat::LatticeResult r = lat::discoverLattice(image, o, {}, ctx);
    std::vector<lat::Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
    return FacadeLattice::fromResult(r, std::move(tokens), {}, o.min_lattice_nodes);
  }
  const auto t0 = std::chrono::steady_clock::now();
  ctx.setProgress(0.0, "tokens");
  std::vector<lat::Token> tokens;
  lat::TokenKind kind = lat::TokenKind::Point;
  const fl::JobContext tc = ctx.sub(0.0, 0.4);
  switch (o.tokenizer) {
    case lat::TokenizerKind::Rectangles:
      tokens = lat::rectangleTokens(image, o.rectangles, tc);
      kind = lat::TokenKind::Quad;
      break;
    case lat::TokenizerKind::Dots: tokens = lat::dotTokens(image, o.dots, tc); break;
    case lat::TokenizerKind::Mser: tokens = lat::mserTokens(image, o.mser, tc); break;
    case lat::TokenizerKind::Ncc: tokens = lat::nccTokens(image, o.ncc, tc); break;
  }
  const double tokMs = msSince(t0);
  ctx.publishPreview(tokenPreview(image, tokens), std::to_string(tokens.size()) + " tokens");
  lat::LatticeResult r = lat::solveLattice(tokens, kind, image, o, {}, ctx.sub(0.4, 1.0));
  r.timings_ms.tokens = tokMs;
  return FacadeLattice::fromResult(r, std::move(tokens), {}, o.min_lattice_nodes);
}

}  // namespace

FacadeWorkspace::FacadeWorkspace(FacadeDocument* doc, QWidget* parent)
    : Workspace(QStringLiteral("facade"), tr("Facade"), QIcon(QStringLiteral(":/icons/facade.svg")), doc, parent),
      doc_(doc),
      overlay_(new FacadeOverlay(doc)),
      tools_(new ToolController(view_, doc, this)),
      toolBar_(new QToolBar(this)),
      toolGroup_(new QActionGroup(this)) {
  view_->setPlaceholderText(
      tr("Facade workspace\n\nDrop a facade image here or use File ▸ Open Image…,\nthen Facade ▸ Find Windows (Ctrl+L)."));
  view_->scene()->addItem(overlay_);

  makeAction(QStringLiteral("findWindows"), tr("Find &Windows"), QKeySequence(Qt::CTRL | Qt::Key_L))
      ->setStatusTip(tr("Discover the window lattice: rectangle tokens, MRF, MCMC grouping (ch. 5)"));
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
  connect(action(QStringLiteral("findWindows")), &QAction::triggered, this, [this]() { findWindows(); });
  connect(action(QStringLiteral("resolve")), &QAction::triggered, this, [this]() { resolve(); });
  connect(action(QStringLiteral("parse")), &QAction::triggered, this, [this]() { parseWindows(false); });
  connect(action(QStringLiteral("reparse")), &QAction::triggered, this, [this]() { parseWindows(true); });
  connect(tokens, &QAction::toggled, doc, &FacadeDocument::setShowTokens);
  connect(action(QStringLiteral("exportLattice")), &QAction::triggered, this, [this]() {
    const QString f = QFileDialog::getSaveFileName(this, tr("Export lattice"), QStringLiteral("lattice.json"),
                                                   tr("JSON (*.json)"));
    if (!f.isEmpty()) exportLattice(f);
  });
  connect(action(QStringLiteral("exportGrammar")), &QAction::triggered, this, [this]() {
    const QString f = QFileDialog::getSaveFileName(this, tr("Export grammar"), QStringLiteral("grammar.json"),
                                                   tr("JSON (*.json)"));
    if (!f.isEmpty()) exportGrammar(f);
  });

  // Tools: Pan plus the lattice and split tools, exclusive, with single-key shortcuts that only
  // act inside this workspace.
  toolBar_->setObjectName(QStringLiteral("facadeTools"));
  toolBar_->setToolButtonStyle(Qt::ToolButtonTextOnly);
  toolList_ = {new CornerTool(doc, overlay_, view_, this), new AddEdgeTool(doc, overlay_, view_, this),
               new RemoveEdgeTool(doc, overlay_, view_, this), new AddNodeTool(doc, overlay_, view_, this),
               new DeleteNodeTool(doc, overlay_, view_, this), new SplitTool(doc, overlay_, view_, this)};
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
  // In a scroll area: the Options dock stays as small as the other workspaces' panels.
  auto* scroll = new QScrollArea(this);
  scroll->setObjectName(QStringLiteral("facadeOptions"));
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  panel_ = new FacadePanel(doc, pa, scroll);
  scroll->setWidget(panel_);
  setOptionsWidget(scroll);
  scroll->hide();

  connect(doc, &FacadeDocument::latticeChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &FacadeDocument::grammarChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &Document::layersChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &Document::lockedChanged, this, &FacadeWorkspace::updateActions);
  connect(doc, &FacadeDocument::viewStateChanged, this, [this, tokens]() {
    if (tokens->isChecked() != doc_->showTokens()) tokens->setChecked(doc_->showTokens());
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
  for (const char* n : {"findWindows", "resolve"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  for (const char* n : {"parse", "reparse"}) m->addAction(action(QString::fromLatin1(n)));
  m->addSeparator();
  m->addAction(action(QStringLiteral("showTokens")));
  QMenu* tm = m->addMenu(tr("&Tools"));
  for (QAction* a : toolGroup_->actions()) tm->addAction(a);
  m->addSeparator();
  m->addAction(action(QStringLiteral("exportLattice")));
  m->addAction(action(QStringLiteral("exportGrammar")));
  // File ▸ Export …: the window's File menu, before Quit.
  for (QAction* a : bar->actions()) {
    QMenu* file = a->menu();
    if (!file || file->title() != tr("&File")) continue;
    QAction* before = nullptr;
    for (QAction* fa : file->actions())
      if (fa->objectName() == QStringLiteral("quit")) before = fa;
    QAction* sep = file->insertSeparator(before);
    file->insertAction(before, action(QStringLiteral("exportLattice")));
    file->insertAction(before, action(QStringLiteral("exportGrammar")));
    (void)sep;
    break;
  }
}

void FacadeWorkspace::setTool(const QString& id) {
  FacadeTool* t = tool(id);
  tools_->setTool(t);
  if (QAction* a = action(QStringLiteral("tool.") + (t ? id : QStringLiteral("pan")))) a->setChecked(true);
  if (host()) host()->logInfo(tr("tool: %1").arg(t ? t->name() : tr("Pan")));
}

FacadeTool* FacadeWorkspace::tool(const QString& id) const {
  for (FacadeTool* t : toolList_)
    if (t->id() == id) return t;
  return nullptr;
}

void FacadeWorkspace::updateActions() {
  const bool idle = !doc_->isLocked();
  const bool image = doc_->hasImage();
  const FacadeLattice& l = doc_->lattice();
  action(QStringLiteral("findWindows"))->setEnabled(idle && image);
  action(QStringLiteral("resolve"))->setEnabled(idle && image && !l.empty());
  action(QStringLiteral("parse"))->setEnabled(idle && image && l.windows.size() >= 2);
  action(QStringLiteral("reparse"))->setEnabled(idle && image && !doc_->grammar().empty());
  action(QStringLiteral("exportLattice"))->setEnabled(!l.empty());
  action(QStringLiteral("exportGrammar"))->setEnabled(!doc_->grammar().empty());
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
  const lat::LatticeOptions o = doc_->options().lattice;
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();  // implicitly shared: the worker converts it
  QPointer<FacadeDocument> doc(doc_);
  const auto started = std::chrono::steady_clock::now();
  return host()->jobRunner()->start<FacadeLattice>(
      what, doc_,
      [pixels, o](const fl::JobContext& ctx) { return discover(FacadeDocument::toMat(pixels), o, ctx); },
      [this, doc, what, started](FacadeLattice&& l) {
        if (!doc) return;
        if (l.empty()) {
          // A blank wall: nothing to edit; the current lattice (if any) stays.
          report(what, QString::fromStdString(l.message.empty() ? std::string("no tokens found") : l.message));
          return;
        }
        const QString msg =
            tr("Find Windows: %1 tokens, %2 edges, %3 lattices, %4 windows (tokens %5 ms, graph %6 ms, MCMC %7 ms; "
               "job %8 ms)")
                .arg(l.base_tokens.size())
                .arg(l.edges.size())
                .arg(l.lattices.size())
                .arg(l.windows.size())
                .arg(l.timings_ms.tokens, 0, 'f', 0)
                .arg(l.timings_ms.graph, 0, 'f', 0)
                .arg(l.timings_ms.mcmc, 0, 'f', 0)
                .arg(msSince(started), 0, 'f', 0);
        const bool hadGrammar = !doc->grammar().empty();
        auto* cmd = new QUndoCommand(what);
        new ChangeLatticeCommand(doc, std::move(l), what, {}, cmd);
        if (hadGrammar) new ChangeGrammarCommand(doc, FacadeGrammar(), what, {}, cmd);  // new windows
        doc->undoStack()->push(cmd);
        if (host()) {
          host()->logInfo(msg);
          if (!doc->lattice().message.empty()) host()->logInfo(QString::fromStdString(doc->lattice().message));
        }
      });
}

bool FacadeWorkspace::resolve() {
  const QString what = tr("Re-solve");
  if (!ready(what)) return false;
  const FacadeLattice cur = doc_->lattice();
  if (cur.empty()) {
    report(what, tr("No lattice to re-solve: run Facade ▸ Find Windows first."));
    return false;
  }
  const lat::LatticeOptions o = doc_->options().lattice;
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<FacadeLattice>(
      what, doc_,
      [pixels, o, cur](const fl::JobContext& ctx) {
        lat::LatticeConstraints c = cur.constraints;
        c.initial_edges = cur.edges;  // warm start from the state the user sees
        const lat::LatticeResult r = lat::solveLattice(cur.base_tokens, cur.kind, FacadeDocument::toMat(pixels), o, c, ctx);
        return FacadeLattice::fromResult(r, cur.base_tokens, cur.constraints, o.min_lattice_nodes);
      },
      [this, doc, what](FacadeLattice&& l) {
        if (!doc) return;
        const QString msg = tr("Re-solve: %1 edges, %2 lattices, %3 windows (graph %4 ms, MCMC %5 ms)")
                                .arg(l.edges.size())
                                .arg(l.lattices.size())
                                .arg(l.windows.size())
                                .arg(l.timings_ms.graph, 0, 'f', 0)
                                .arg(l.timings_ms.mcmc, 0, 'f', 0);
        doc->undoStack()->push(new ChangeLatticeCommand(doc, std::move(l), what));
        if (host()) host()->logInfo(msg);
      });
}

bool FacadeWorkspace::parseWindows(bool keepConstraints) {
  const QString what = keepConstraints ? tr("Re-parse") : tr("Parse Windows");
  if (!ready(what)) return false;
  const FacadeGrammar& cur = doc_->grammar();
  std::vector<Quad> quads;
  for (const auto& w : doc_->lattice().windows) quads.push_back(w.quad);
  if (quads.size() < 2 && keepConstraints) quads = cur.quads;
  if (quads.size() < 2) {
    report(what, tr("The lattice has %1 window(s); parsing the interiors needs at least 2. Run Facade ▸ Find "
                    "Windows, or link windows by hand and re-solve.")
                     .arg(quads.size()));
    return false;
  }
  gr::ParseOptions o = doc_->options().grammar;
  try {
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  const gr::ParseConstraints c = keepConstraints ? cur.constraints : gr::ParseConstraints();
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<FacadeGrammar>(
      what, doc_,
      [pixels, o, c, quads](const fl::JobContext& ctx) {
        const cv::Mat image = FacadeDocument::toMat(pixels);
        const gr::ParseResult r = gr::parseWindows(image, quads, o, c, ctx);
        ctx.publishPreview(gr::drawParseOverlay(image, r, quads), "parse");
        return FacadeGrammar::fromResult(r, quads, c, o.partitions);
      },
      [this, doc, what](FacadeGrammar&& g) {
        if (!doc) return;
        QString rules;
        for (const auto& p : gr::derivationOf(g.tree))
          rules += QStringLiteral(" %1:%2[%3]").arg(QString::fromStdString(p.region),
                                                     QString::fromStdString(gr::toString(p.op)))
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
    fl::atomicWriteFile(file.toStdString(), doc_->lattice().exportJson().dump(1));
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
