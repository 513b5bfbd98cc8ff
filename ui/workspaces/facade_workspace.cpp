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
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"
#include "ui/tools/semantics_tools.h"
#include "ui/tools/split_tool.h"
#include "ui/tools/tool.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

namespace lat = fl::lattice;
namespace gr = fl::grammar;
namespace sem = fl::semantics;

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
FacadeLattice discover(const cv::Mat& image, const lat::LatticeOptions& o, const fl::JobContext& ctx,
                       const std::optional<fl::geom::Rectification>& rect = std::nullopt) {
  if (rect) {
    // §5.3.1: on the rectified image (τ_θ = 0.1), coordinates mapped back to the image.
    lat::LatticeResult r = lat::discoverLatticeRectified(image, *rect, o, {}, ctx);
    std::vector<lat::Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
    return FacadeLattice::fromResult(r, std::move(tokens), {}, o.min_lattice_nodes);
  }
  const bool direct = o.tokenizer != lat::TokenizerKind::Learned && !image.empty() && image.cols >= o.min_image_side && image.rows >= o.min_image_side &&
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
    case lat::TokenizerKind::Learned: break;  // not direct: discoverLattice above
  }
  const double tokMs = msSince(t0);
  ctx.publishPreview(tokenPreview(image, tokens), std::to_string(tokens.size()) + " tokens");
  lat::LatticeResult r = lat::solveLattice(tokens, kind, image, o, {}, ctx.sub(0.4, 1.0));
  r.timings_ms.tokens = tokMs;
  return FacadeLattice::fromResult(r, std::move(tokens), {}, o.min_lattice_nodes);
}

// The cached graph fits when it was built from the same tokens with the same model options.
bool sameModel(const lat::ModelOptions& a, const lat::ModelOptions& b) {
  return std::tie(a.beta, a.gamma, a.gamma_points, a.missing_delta, a.sigma_col, a.sigma_cr, a.sigma_xc, a.overlap_term,
                  a.patch_size, a.min_pair_term, a.cone_half_angle_deg, a.neighbour_radius, a.max_candidates,
                  a.vote_distance, a.score_epsilon) ==
         std::tie(b.beta, b.gamma, b.gamma_points, b.missing_delta, b.sigma_col, b.sigma_cr, b.sigma_xc, b.overlap_term,
                  b.patch_size, b.min_pair_term, b.cone_half_angle_deg, b.neighbour_radius, b.max_candidates,
                  b.vote_distance, b.score_epsilon);
}

bool sameTokens(const std::vector<lat::Token>& a, const std::vector<lat::Token>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].quad != b[i].quad || a[i].center != b[i].center || a[i].score != b[i].score ||
        a[i].alignment != b[i].alignment)
      return false;
  return true;
}

// The installed window model (findWindowModel, as `facadelab-cli lattice` uses by default),
// loaded once per process: a few MB of ONNX read and parsed, shared by every run and document.
// Null when none is installed or it cannot be read; `problem` then says why.
std::shared_ptr<const lat::WindowModel> defaultWindowModel(std::string* problem) {
  static std::once_flag once;
  static std::shared_ptr<const lat::WindowModel> model;
  static std::string why;
  std::call_once(once, [] {
    const auto path = lat::findWindowModel();
    if (!path) {
      why = "no window model found (looked for";
      for (const auto& p : lat::windowModelSearchPath()) why += " " + p.string();
      why += ")";
      return;
    }
    try {
      model = lat::WindowModel::load(*path);
    } catch (const fl::Error& e) {
      why = "the window model " + path->string() + " cannot be read: " + e.what();
    }
  });
  if (!model && problem) *problem = why;
  return model;
}

// The options a lattice job runs with: the learned tokenizer without a model gets the installed
// one; when there is none it runs the thesis's §5.3.1 rectangles instead, and `fallback` says so
// (the caller shows it: a Find Windows that quietly changed its tokens would be misleading).
lat::LatticeOptions withWindowModel(lat::LatticeOptions o, QString* fallback) {
  if (o.tokenizer != lat::TokenizerKind::Learned || o.window_model || o.heatmap) return o;
  std::string problem;
  o.window_model = defaultWindowModel(&problem);
  if (!o.window_model) {
    o.tokenizer = lat::TokenizerKind::Rectangles;
    if (fallback)
      *fallback = QCoreApplication::translate("FacadeWorkspace", "Learned window evidence unavailable (%1): using the "
                                                                 "rectangle tokens (§5.3.1) instead.")
                      .arg(QString::fromStdString(problem));
  }
  return o;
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
  connect(action(QStringLiteral("exportClean")), &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export clean texture"), QStringLiteral("clean.png"), tr("Images (*.png *.tif *.tiff)"));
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
  connect(action(QStringLiteral("exportLattice")), &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export lattice"), QStringLiteral("lattice.json"), tr("JSON (*.json)"));
    if (!f.isEmpty()) exportLattice(f);
  });
  connect(action(QStringLiteral("exportGrammar")), &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export grammar"), QStringLiteral("grammar.json"), tr("JSON (*.json)"));
    if (!f.isEmpty()) exportGrammar(f);
  });

  // Tools: Pan plus the lattice and split tools, exclusive, with single-key shortcuts that only
  // act inside this workspace.
  toolBar_->setObjectName(QStringLiteral("facadeTools"));
  toolBar_->setToolButtonStyle(Qt::ToolButtonTextOnly);
  toolList_ = {new CornerTool(doc, overlay_, view_, this), new AddEdgeTool(doc, overlay_, view_, this),
               new RemoveEdgeTool(doc, overlay_, view_, this), new AddNodeTool(doc, overlay_, view_, this),
               new DeleteNodeTool(doc, overlay_, view_, this), new SplitTool(doc, overlay_, view_, this),
               new InferredTool(doc, overlay_, view_, this), new WallBrushTool(doc, overlay_, view_, this),
               new PatchTool(doc, overlay_, view_, this), new RectifyTool(doc, overlay_, view_, this)};
  // A chosen NCC patch runs Find Windows with the NCC tokenizer on it (§5.4).
  connect(static_cast<PatchTool*>(toolList_[8]), &PatchTool::patchChosen, this, [this]() { findWindows(); });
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
  for (const char* n : {"findWindows", "resolve"}) m->addAction(action(QString::fromLatin1(n)));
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
  const FacadeTool* t = tools_->tool();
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
  const FacadeLattice& l = doc_->lattice();
  action(QStringLiteral("findWindows"))->setEnabled(idle && image);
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
  QString fallback;
  const lat::LatticeOptions o = withWindowModel(doc_->options().lattice, &fallback);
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
  const std::optional<fl::geom::Rectification> rect = doc_->semantics().rectification;
  return host()->jobRunner()->start<FacadeLattice>(
      what, doc_,
      [pixels, o, rect](const fl::JobContext& ctx) { return discover(FacadeDocument::toMat(pixels), o, ctx, rect); },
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

bool FacadeWorkspace::resolve() {
  const QString what = tr("Re-solve");
  if (!ready(what)) return false;
  const FacadeLattice cur = doc_->lattice();
  if (cur.empty()) {
    report(what, tr("No lattice to re-solve: run Facade ▸ Find Windows first."));
    return false;
  }
  // Re-solve keeps the found tokens; the model only has to satisfy the learned tokenizer's check.
  const lat::LatticeOptions o = withWindowModel(doc_->options().lattice, nullptr);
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
  const bool ok = host()->jobRunner()->start<FacadeLattice>(
      what, doc_,
      [pixels, o, cur, feed, cache, imageKey](const fl::JobContext& ctx) {
        // After the user added something (a node, a moved quad, a pinned edge) the chain
        // re-decides only the links near the edits: the rest of the corrected lattice is
        // pinned, and no edge near them fans out (engine/lattice/local_resolve.h: a correction
        // must never make the lattice worse). Otherwise §5.3's MCMC on the whole graph.
        const lat::LocalResolveOptions local;
        const bool edited = lat::wantsLocalResolve(cur.constraints);
        lat::LatticeConstraints c = cur.constraints;
        c.initial_edges = cur.edges;  // warm start from the state the user sees
        if (edited) c = lat::localResolveConstraints(cur.nodeCount(), cur.edges, cur.constraints, local);
        // The chain's MAP so far and its trace go to the GUI (~30 Hz, the last one always).
        auto last = std::chrono::steady_clock::now() - std::chrono::seconds(1);
        const int total = o.mcmc.iterations;
        const lat::McmcObserver observer = [feed, &last, total](const lat::McmcSnapshot& snap) {
          const auto now = std::chrono::steady_clock::now();
          if (snap.iteration < total && now - last < std::chrono::milliseconds(30)) return;
          last = now;
          // The current state while running (the chain moving), the MAP at the end (what lands).
          std::vector<lat::EdgeRef> edges = lat::stateEdges(snap.iteration >= total ? snap.best : snap.state);
          std::lock_guard lock(feed->mutex);
          feed->edges = std::move(edges);
          feed->trace = snap.trace;
          feed->iteration = snap.iteration;
          feed->iterations = total;
          feed->accepted = snap.accepted;
          feed->log_posterior = snap.log_posterior;
          feed->best_log_posterior = snap.best_log_posterior;
          feed->fresh = true;
        };
        const cv::Mat image = FacadeDocument::toMat(pixels);
        std::shared_ptr<const lat::LatticeGraph> graph;
        {
          std::lock_guard lock(cache->mutex);
          if (cache->graph && cache->image_key == imageKey && cache->graph->kind == cur.kind &&
              sameModel(cache->graph->options, o.model) && sameTokens(cache->tokens, cur.base_tokens))
            graph = cache->graph;
        }
        const bool cached = graph != nullptr;
        if (!cached) {
          // First re-solve of these tokens: the graph is built once (the slow part) and kept.
          const lat::LatticeSolver built(cur.base_tokens, cur.kind, image, o, ctx.sub(0.0, 0.5));
          graph = std::make_shared<const lat::LatticeGraph>(built.graph());
          std::lock_guard lock(cache->mutex);
          cache->graph = graph;
          cache->tokens = cur.base_tokens;
          cache->image_key = imageKey;
        }
        const lat::LatticeSolver solver(*graph, static_cast<int>(cur.base_tokens.size()), image, o);
        lat::LatticeResult r = solver.solve(c, cached ? ctx : ctx.sub(0.5, 1.0), observer);
        if (edited) {
          std::vector<cv::Point2d> before, after;
          for (const auto& n : cur.nodes) before.push_back(n.center);
          for (const auto& t : r.graph.tokens) after.push_back(t.center);
          const int dropped = lat::dropOverlongEdges(
              r.edges, after, lat::editNeighbourhood(cur.nodeCount(), cur.edges, cur.constraints, local.hops),
              lat::edgeSpacing(cur.edges, before), cur.constraints.pinned, local);
          if (dropped > 0)
            ctx.info("re-solve: " + std::to_string(dropped) +
                     " edge(s) near the edits longer than the lattice's spacing left out");
        }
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

// --- Chapter 6 and the lattice extras -----------------------------------------------------

namespace {

// The wall of the semantics if it fits the image (a project restored against another image has a
// mask of the wrong size: it is not used).
bool wallFits(const FacadeSemantics& s, const QImage& image) {
  return s.hasWall() && s.wall_mask.cols == image.width() && s.wall_mask.rows == image.height();
}

struct WallOut {
  cv::Mat mask;             // image pixels
  cv::Rect extent;          // image pixels
  cv::Rect extent_rectified;  // rectified pixels (segmented on the rectified image), else empty
  int components = 0;
};

using Quads = std::vector<std::array<cv::Point2d, 4>>;

// The wall of a ch. 6 job run, in image pixels (and the extent in the rectified frame, if any).
WallOut wallOut(const fl::pipeline::FacadeJobResult& r) {
  WallOut o;
  o.mask = r.wall_mask;
  o.extent = r.extent;
  if (r.frame.rectified()) o.extent_rectified = r.wall.extent;
  o.components = static_cast<int>(r.wall.gmm.size());
  return o;
}

// The learned wall prior shipped in resources/models/, loaded once (none: the thesis's wall
// model alone, as `facade --thesis-wall`).
std::shared_ptr<const fl::semantics::WallEvidence> shippedWallModel() {
  static const std::shared_ptr<const fl::semantics::WallEvidence> model =
      []() -> std::shared_ptr<const fl::semantics::WallEvidence> {
    const auto path = fl::semantics::defaultWallModelPath();
    if (path.empty()) return nullptr;
    try {
      return std::make_shared<const fl::semantics::WallEvidence>(fl::semantics::WallEvidence::load(path));
    } catch (const fl::Error&) {
      return nullptr;  // a damaged model file: the thesis's wall model
    }
  }();
  return model;
}

// The ch. 6 job (engine/pipeline/facade_job) on the workspace's windows, in its rectified frame
// if it has one: the same code the CLI's `facade`, `segment`, `complete` and `scrub` run. The
// stages asked for are strict: one that cannot run is the action's error.
fl::pipeline::FacadeJobResult runStages(const QImage& pixels, const Quads& quads,
                                        const std::optional<fl::geom::Rectification>& rect,
                                        fl::pipeline::FacadeJobOptions o, const fl::JobContext& ctx,
                                        const cv::Mat& wallMask = cv::Mat(), const cv::Rect& extentFrame = cv::Rect()) {
  o.discover = false;
  o.parse = false;
  o.strict = true;
  fl::pipeline::FacadeJobInput in;
  in.image = FacadeDocument::toMat(pixels);
  in.windows = quads;
  in.rectification = rect;
  in.wall_mask = wallMask;
  in.extent_frame = extentFrame;
  in.wall_evidence = shippedWallModel();
  return fl::pipeline::runFacadeJob(in, o, ctx);
}

Quads windowQuads(const FacadeDocument& doc, bool withAccepted) {
  Quads q;
  for (const auto& w : doc.lattice().windows) q.push_back(w.quad);
  if (withAccepted)
    for (const auto& w : doc.semantics().inferred)
      if (w.accepted) q.push_back(w.quad);
  return q;
}

// Where Find Bricks measures the spectra (§5.2 fails on scenes with more than one texture
// region): the segmented wall if there is one (`onWall`: wallFits), else the image without the windows of the
// selected lattice (each grown by 3 px for its frame), else the whole image (empty mask).
cv::Mat brickWallMask(const FacadeSemantics& s, bool onWall, const Quads& windows, const QImage& image) {
  if (onWall) return s.wall_mask.clone();
  if (windows.empty()) return {};
  cv::Mat holes(image.height(), image.width(), CV_8UC1, cv::Scalar(0));
  for (const auto& q : windows) {
    std::array<cv::Point, 4> p;
    for (std::size_t c = 0; c < 4; ++c) p[c] = cv::Point(cvRound(q[c].x), cvRound(q[c].y));
    cv::fillConvexPoly(holes, p.data(), 4, cv::Scalar(255));
  }
  cv::dilate(holes, holes, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  return holes == 0;
}

void applyWall(FacadeSemantics& s, const WallOut& w) {
  s.wall_mask = w.mask;
  s.extent = w.extent;
  s.extent_rectified = w.extent_rectified;
  s.wall_components = w.components;
  s.wall_edits = 0;
}

}  // namespace

bool FacadeWorkspace::completeLattice() {
  const QString what = tr("Complete Lattice");
  if (!ready(what)) return false;
  const Quads quads = windowQuads(*doc_, false);
  if (quads.size() < 2) {
    report(what, tr("The selected lattice has %1 window(s); completion needs at least 2 (Facade ▸ Find Windows).")
                     .arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const FacadeSemantics cur = doc_->semantics();
  const bool haveWall = wallFits(cur, pixels);
  struct Out {
    sem::CompletionResult completion;
    std::vector<std::array<cv::Point2d, 4>> inferred;  // image coordinates
    std::optional<WallOut> wall;  // segmented in the job when there was none
  };
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<Out>(
      what, doc_,
      [pixels, quads, cur, haveWall](const fl::JobContext& ctx) {
        Out out;
        // §6.1 uses the extent (§6.3) to place no window outside the facade: with no wall yet,
        // the job segments it first; with a rectification, the grid is completed there.
        fl::pipeline::FacadeJobOptions o;  // §6.1 adaptive (per floor), as the CLI's default
        o.segment = !haveWall;
        o.scrub = false;
        const cv::Rect extentFrame = !haveWall ? cv::Rect() : cur.rectification ? cur.extent_rectified : cur.extent;
        const auto r = runStages(pixels, quads, cur.rectification, o, ctx, haveWall ? cur.wall_mask : cv::Mat(),
                                 extentFrame);
        if (!haveWall) out.wall = wallOut(r);
        out.completion = r.completion;
        for (std::size_t k = 0; k < r.completion.windows.size(); ++k)
          if (r.completion.windows[k].inferred) out.inferred.push_back(r.all_windows[k]);
        ctx.setProgress(1.0, "done");
        return out;
      },
      [this, doc, what](Out&& out) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        if (out.wall) applyWall(s, *out.wall);
        s.inferred.clear();
        std::size_t k = 0;
        for (const auto& w : out.completion.windows)
          if (w.inferred) s.inferred.push_back({out.inferred[k++], w.row, w.col, false});
        s.completion_mode = sem::toString(sem::CompletionMode::Adaptive);
        s.completion_rejected_extent = out.completion.rejected_extent;
        s.completion_rejected_wall = out.completion.rejected_wall;
        const int n = static_cast<int>(s.inferred.size());
        const bool rectified = s.rectification.has_value();
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        if (host())
          host()->logInfo(tr("Complete Lattice%6: %1 inferred windows (%2 x %3 grid; %4 outside the extent, %5 plain "
                             "wall not inferred)")
                              .arg(n)
                              .arg(out.completion.grid.rows)
                              .arg(out.completion.grid.cols)
                              .arg(out.completion.rejected_extent)
                              .arg(out.completion.rejected_wall)
                              .arg(rectified ? tr(" (on the rectified image)") : QString()));
      });
}

bool FacadeWorkspace::segmentWall() {
  const QString what = tr("Segment Wall");
  if (!ready(what)) return false;
  const Quads quads = windowQuads(*doc_, true);
  if (quads.size() < 2) {
    report(what, tr("The wall model is trained around the windows: the lattice has %1 (at least 2 needed).")
                     .arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const std::optional<fl::geom::Rectification> rect = doc_->semantics().rectification;
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<WallOut>(
      what, doc_,
      [pixels, quads, rect](const fl::JobContext& ctx) {
        // §6.3 reads the extent from row/column sums "because of working with rectified images":
        // with a rectification the wall is segmented there and the mask mapped back.
        fl::pipeline::FacadeJobOptions o;
        o.complete = o.scrub = false;
        return wallOut(runStages(pixels, quads, rect, o, ctx));
      },
      [this, doc, what](WallOut&& w) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        applyWall(s, w);
        const bool rectified = !w.extent_rectified.empty();
        const double share = 100.0 * s.wallPixels() / std::max(1, w.mask.cols * w.mask.rows);
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowWall(true);
        if (host())
          host()->logInfo(tr("Segment Wall%7: %1 % wall, %2 GMM components, extent %3,%4 %5x%6")
                              .arg(share, 0, 'f', 1)
                              .arg(w.components)
                              .arg(w.extent.x)
                              .arg(w.extent.y)
                              .arg(w.extent.width)
                              .arg(w.extent.height)
                              .arg(rectified ? tr(" (on the rectified image)") : QString()));
      });
}

bool FacadeWorkspace::scrub() {
  const QString what = tr("Scrub");
  if (!ready(what)) return false;
  const FacadeSemantics cur = doc_->semantics();
  sem::ScrubOptions o;
  try {
    o.method = sem::scrubMethodFromString(cur.scrub_method);
    o.bases = cur.scrub_bases;
    o.Check();
  } catch (const fl::Error& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  std::vector<std::array<cv::Point2d, 4>> quads;
  for (const auto& w : doc_->lattice().windows) quads.push_back(w.quad);
  for (const auto& w : cur.inferred)
    if (w.accepted) quads.push_back(w.quad);
  if (quads.size() < 2) {
    report(what, tr("Scrubbing tiles the facade by its lattice: %1 window(s), at least 2 needed.").arg(quads.size()));
    return false;
  }
  const QImage pixels = doc_->imagePixels();
  const std::optional<fl::geom::Rectification> rect = cur.rectification;
  struct Out {
    sem::ScrubResult r;
    double ms = 0;
  };
  QPointer<FacadeDocument> doc(doc_);
  const auto started = std::chrono::steady_clock::now();
  return host()->jobRunner()->start<Out>(
      what, doc_,
      [pixels, quads, o, rect](const fl::JobContext& ctx) {
        // §6.4 works on the rectified facade: the texture exported is the rectified one.
        fl::pipeline::FacadeJobOptions jo;
        jo.segment = jo.complete = false;
        jo.scrub_options = o;
        jo.seed = o.seed;
        const auto t0 = std::chrono::steady_clock::now();
        Out out;
        out.r = runStages(pixels, quads, rect, jo, ctx).scrub;
        out.ms = msSince(t0);
        ctx.publishPreview(out.r.clean, "scrubbed");
        return out;
      },
      [this, doc, what, started](Out&& out) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        s.clean = out.r.clean;
        s.outliers = out.r.outliers;
        s.outlier_fraction = out.r.outlier_fraction;
        s.replaced_tiles = out.r.replaced_tiles;
        s.tiles = static_cast<int>(out.r.grid.rects.size());
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowClean(true, doc->swipe());
        if (host())
          host()->logInfo(tr("Scrub (%1, %2 bases): %3; scrub %4 ms, job %5 ms")
                              .arg(QString::fromStdString(doc->semantics().scrub_method))
                              .arg(out.r.bases)
                              .arg(scrubSummary(doc->semantics()))
                              .arg(out.ms, 0, 'f', 0)
                              .arg(msSince(started), 0, 'f', 0));
      });
}

bool FacadeWorkspace::exportClean(const QString& file) {
  const QString what = tr("Export clean texture");
  const FacadeSemantics& s = doc_->semantics();
  if (s.clean.empty()) {
    report(what, tr("No scrubbed texture yet: run Facade ▸ Scrub Foreground first."));
    return false;
  }
  const QString ext = QFileInfo(file).suffix().toLower();
  if (ext != QStringLiteral("png") && ext != QStringLiteral("tif") && ext != QStringLiteral("tiff")) {
    report(what, tr("%1: the clean texture is written as PNG or TIFF (.png, .tif)").arg(file));
    return false;
  }
  try {
    // The image first, then its sidecar: both atomic, so neither is ever half written.
    fl::io::writeImage(file.toStdString(), s.clean);
    nlohmann::json j;
    j["image"] = QFileInfo(file).fileName().toStdString();
    j["size"] = {s.clean.cols, s.clean.rows};
    j["lattice"] = doc_->lattice().empty() ? nlohmann::json(nullptr) : doc_->lattice().exportJson();
    j["grammar"] = doc_->grammar().empty() ? nlohmann::json(nullptr) : doc_->grammar().exportJson();
    j["rectification"] = s.rectification ? lat::rectificationJson(*s.rectification) : nlohmann::json(nullptr);
    j["scrub"] = {{"method", s.scrub_method},     {"bases", s.scrub_bases},       {"tiles", s.tiles},
                  {"replaced_tiles", s.replaced_tiles}, {"outlier_fraction", s.outlier_fraction}};
    nlohmann::json inferred = nlohmann::json::array();
    for (const auto& w : s.inferred) {
      nlohmann::json q = nlohmann::json::array();
      for (const auto& p : w.quad) q.push_back({p.x, p.y});
      inferred.push_back({{"quad", q}, {"row", w.row}, {"col", w.col}, {"accepted", w.accepted}});
    }
    j["inferred_windows"] = inferred;
    if (!s.extent.empty()) j["extent"] = {s.extent.x, s.extent.y, s.extent.width, s.extent.height};
    fl::atomicWriteFile(sidecarPath(file).toStdString(), j.dump(1));
  } catch (const std::exception& e) {
    report(what, QString::fromStdString(e.what()));
    return false;
  }
  if (host()) host()->logInfo(tr("exported %1 (+ %2)").arg(file, QFileInfo(sidecarPath(file)).fileName()));
  return true;
}

bool FacadeWorkspace::findBricks() {
  const QString what = tr("Find Bricks");
  if (!ready(what)) return false;
  const QImage pixels = doc_->imagePixels();
  const bool onWall = wallFits(doc_->semantics(), pixels);
  const Quads windows = windowQuads(*doc_, true);
  const cv::Mat mask = brickWallMask(doc_->semantics(), onWall, windows, pixels);
  const QString where = onWall ? tr("on the segmented wall")
                        : mask.empty() ? tr("on the whole image")
                                       : tr("on the image without its %1 windows").arg(windows.size());
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<lat::BrickResult>(
      what, doc_,
      [pixels, mask](const fl::JobContext& ctx) {
        return lat::estimateBricks(FacadeDocument::toMat(pixels), mask, {}, ctx);
      },
      [this, doc, what, where](lat::BrickResult&& b) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        const QString msg = tr("Find Bricks %1: h %2 px, brick width %3 px, %4 rows")
                                .arg(where)
                                .arg(b.h, 0, 'f', 2)
                                .arg(2 * b.w, 0, 'f', 2)
                                .arg(b.rows.size());
        s.bricks = std::move(b);
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        doc->setShowBricks(true);
        if (host()) host()->logInfo(msg);
      });
}

bool FacadeWorkspace::rectifyAuto() {
  const QString what = tr("Rectify");
  if (!ready(what)) return false;
  const QImage pixels = doc_->imagePixels();
  QPointer<FacadeDocument> doc(doc_);
  return host()->jobRunner()->start<fl::geom::Rectification>(
      what, doc_,
      [pixels](const fl::JobContext& ctx) {
        const cv::Mat image = FacadeDocument::toMat(pixels);
        fl::geom::Rectification r = fl::geom::estimateRectification(image, {}, ctx);
        ctx.publishPreview(fl::geom::warpRectified(image, r), "rectified");
        return r;
      },
      [this, doc, what](fl::geom::Rectification&& r) {
        if (!doc) return;
        FacadeSemantics s = doc->semantics();
        const QString msg = tr("Rectify: %1, %2 segments (%3 / %4 on the vanishing points), rectified %5x%6")
                                .arg(r.metric ? tr("metric, f = %1 px").arg(r.focal_px, 0, 'f', 0) : tr("affine"))
                                .arg(r.segments)
                                .arg(r.inliers_horizontal)
                                .arg(r.inliers_vertical)
                                .arg(r.size.width)
                                .arg(r.size.height);
        s.rectification = std::move(r);
        s.extent_rectified = {};  // of another rectification (the image extent stays)
        doc->undoStack()->push(new ChangeSemanticsCommand(doc, std::move(s), what));
        if (host()) host()->logInfo(msg + tr(" — Find Windows now works on the rectified image"));
      });
}

void FacadeWorkspace::clearRectification() {
  if (!doc_->semantics().rectification || doc_->isLocked()) return;
  FacadeSemantics s = doc_->semantics();
  s.rectification.reset();
  s.extent_rectified = {};
  doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Clear rectification")));
}

}  // namespace fl::ui
