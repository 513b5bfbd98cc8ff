// Facade workspace UI tests, semantics part (ch. 6) and the lattice extras (ch. 5): real
// widgets (menu actions, panel buttons and sliders, tool bar, mouse drags on the image view)
// under QT_QPA_PLATFORM=offscreen, on synthetic facades with ground truth (engine/synth). They
// assert document outcomes measured against the truth (an inferred window's IoU with the hidden
// window, mask pixel counts, exported pixels under the occluders), never timings.
#include <memory>

#include <QtTest>

#include <QCheckBox>
#include <QComboBox>
#include <QLabel>
#include <QMenuBar>
#include <QSlider>
#include <QSpinBox>
#include <QToolBar>
#include <QToolButton>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/semantics/completion.h"
#include "engine/synth/bricks.h"
#include "engine/synth/facade_scene.h"
#include "tests/ui/facade_test_util.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/autosave.h"
#include "ui/documents/facade_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/facade_panel.h"
#include "ui/tools/lattice_tools.h"
#include "ui/tools/semantics_tools.h"
#include "ui/tools/tool.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/facade_jobs.h"
#include "ui/workspaces/facade_workspace.h"

using fl::ui::FacadeDocument;
using fl::lattice::EditableLattice;
using fl::ui::FacadeWorkspace;
using fl::ui::MainWindow;
using namespace fl::ui::test;

namespace {

// Clicks the panel's button of an action (the Options dock), as a user would.
void clickPanel(FacadeWorkspace* ws, const QString& action) {
  auto* b = ws->panel()->findChild<QToolButton*>(action + QStringLiteral("Button"));
  QVERIFY2(b, qPrintable(action));
  QVERIFY2(b->isEnabled(), qPrintable(action + QStringLiteral(" is disabled")));
  b->click();
}

double iou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  return i / std::max(1e-9, a.area() + b.area() - i);
}

QPointF qcentre(const std::array<cv::Point2d, 4>& q) {
  const cv::Rect2d r = fl::semantics::boundingBox(q);
  return {r.x + r.width / 2, r.y + r.height / 2};
}

// The inner window of the lattice the tests hide: the last window with a node that is not in
// the first row nor in the first or last column (nullptr when there is none). The last row is
// not excluded (it never was: the old copies computed the last row but did not use it).
const fl::lattice::Window* innerWindow(const EditableLattice& l) {
  int maxCol = 0;
  for (const auto& win : l.windows) maxCol = std::max(maxCol, win.col);
  const fl::lattice::Window* inner = nullptr;
  for (const auto& win : l.windows)
    if (win.row > 0 && win.col > 0 && win.col < maxCol && win.node >= 0) inner = &win;
  return inner;
}

// Takes the inner window of the lattice away (innerWindow()): its node with the Delete Node
// tool, then every other token hypothesis of that window (the tokenizer proposes a few per
// window: frames, glass, skewed variants) so that re-solving cannot link it again; then
// re-solves. Returns the hidden window's box (empty on failure).
cv::Rect2d hideInnerWindow(MainWindow& w) {
  auto* ws = facadeWs(w);
  FacadeDocument* doc = ws->facadeDocument();
  const fl::lattice::Window* inner = innerWindow(doc->lattice());
  if (!inner) return {};
  const cv::Rect2d hidden = fl::semantics::boundingBox(inner->quad);
  const QPointF at = qcentre(inner->quad);
  const int innerNode = inner->node;
  chooseTool(ws, QStringLiteral("deleteNode"));
  click(ws->view(), at);
  if (!doc->lattice().isDeleted(innerNode)) return {};
  int deleted = 1;
  // Until no window of the re-solved lattice overlaps the hidden one (a skewed or partial
  // hypothesis of it can be linked in its place), at most 4 rounds.
  for (int round = 0; round < 4; ++round) {
    for (int n = 0; n < doc->lattice().nodeCount(); ++n)
      if (!doc->lattice().isDeleted(n) &&
          iou(fl::semantics::boundingBox(doc->lattice().nodes[static_cast<std::size_t>(n)].quad), hidden) >= 0.1) {
        doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(doc, fl::lattice::withNodeDeleted(doc->lattice(), n), "delete"));
        ++deleted;
      }
    ws->action(QStringLiteral("resolve"))->trigger();
    if (!w.waitForJobs(60000)) return {};
    bool overlap = false;
    for (const auto& win : doc->lattice().windows)
      overlap = overlap || iou(fl::semantics::boundingBox(win.quad), hidden) >= 0.1;
    qInfo("round %d: deleted %d token hypotheses of the hidden window, %zu windows left%s", round, deleted,
          doc->lattice().windows.size(), overlap ? ", one still overlaps it" : "");
    if (!overlap) return hidden;
  }
  return {};
}

}  // namespace

class FacadeSemanticsTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void resolveShowsLiveChain();
  void inferredAcceptRejectSurvivesReload();
  void wallBrushStrokesOneUndoStep();
  void scrubPreviewSwipeAndExport();
  void scrubbedTextureSurvivesReopen();
  void nccPatchRunsNccTokenizer();
  void brickGridOverlay();
  void bricksOfAFacadeOnItsWall();
  void rectifyFourPointsAndAuto();
  void rectifiedSegmentAndComplete();
  void badSemanticsReportedClearly();
  void wallPriorKeptForItsFrame();

 private:
  // The rectification tests' set-up: the perspective facade opened and fitted, the 4-point
  // rectify tool chosen. A failure is recorded (QTest::currentTestFailed()).
  void openPerspectiveForRectify(MainWindow& w);
  // The outer corners of the perspective truth's window grid in the order the rectify tool takes
  // them: TL of the top-left window, BL of the bottom-left one, BR of the bottom-right, TR of the
  // top-right.
  std::array<cv::Point2d, 4> perspectiveOuterCorners() const;
  QTemporaryDir tmp_;
  QString facade_, occluded_, bricks_, perspective_;
  fl::synth::FacadeScene scene_, occScene_, perspScene_;
  fl::synth::BrickWall wall_;
};

void FacadeSemanticsTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  fl::ui::test::initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-semantics-test"));
  // The synthetic truth's bars are §6.3's: no learned wall net (it is measured on real photos).
  qputenv("FACADELAB_MODEL_DIR", tmp_.filePath(QStringLiteral("no-models")).toUtf8());
  fl::synth::FacadeSceneOptions o = fl::ui::test::smallFacadeScene();
  facade_ = tmp_.filePath(QStringLiteral("facade.png"));
  QVERIFY(fl::ui::test::writeFacadePhoto(facade_, o, &scene_));
  o.occluders = 2;
  occluded_ = tmp_.filePath(QStringLiteral("occluded.png"));
  QVERIFY(fl::ui::test::writeFacadePhoto(occluded_, o, &occScene_));
  o.occluders = 0;
  o.perspective_deg = 25;
  perspective_ = tmp_.filePath(QStringLiteral("perspective.png"));
  QVERIFY(fl::ui::test::writeFacadePhoto(perspective_, o, &perspScene_));
  wall_ = fl::synth::generateBrickWall({});
  bricks_ = tmp_.filePath(QStringLiteral("bricks.png"));
  QVERIFY(cv::imwrite(bricks_.toStdString(), wall_.image));
}

void FacadeSemanticsTest::openPerspectiveForRectify(MainWindow& w) {
  QVERIFY(openImageAndWait(w, perspective_));
  auto* ws = facadeWs(w);
  ws->view()->fitToWindow();
  QApplication::processEvents();
  chooseTool(ws, QStringLiteral("rectify"));
}

std::array<cv::Point2d, 4> FacadeSemanticsTest::perspectiveOuterCorners() const {
  const int cols = perspScene_.cols, rows = perspScene_.rows;
  return {perspScene_.windows[0].corners[0],
          perspScene_.windows[static_cast<std::size_t>((rows - 1) * cols)].corners[1],
          perspScene_.windows[static_cast<std::size_t>(rows * cols - 1)].corners[2],
          perspScene_.windows[static_cast<std::size_t>(cols - 1)].corners[3]};
}

// Re-solve with many iterations: the chain's state reaches the overlay and the panel's plot
// while the job runs, and the last live state is the MAP that lands as the undo step.
void FacadeSemanticsTest::resolveShowsLiveChain() {
  auto [w, ws, doc] = findWindowsIn(facade_);
  QVERIFY(doc);
  auto* iters = ws->panel()->findChild<QSpinBox*>(QStringLiteral("latticeIterations"));
  QVERIFY(iters);
  iters->setValue(1000000);  // the panel's maximum: ~0.25 s on a quiet machine, seconds when loaded
  QCOMPARE(doc->options().lattice.mcmc.iterations, 1000000);
  int liveSignals = 0, midRun = 0;
  std::vector<fl::lattice::EdgeRef> lastLive;
  std::size_t lastTrace = 0;
  bool traceGrew = false, shotTaken = false;
  connect(doc, &FacadeDocument::liveSolveChanged, this, [&]() {
    if (!doc->liveSolve()) return;
    ++liveSignals;
    const auto& l = *doc->liveSolve();
    if (l.iteration < l.iterations) ++midRun;
    if (l.iteration < l.iterations && l.iteration > l.iterations / 3 && !shotTaken) {
      shotTaken = true;
      qInfo("live shot at iteration %d of %d (job running: %d)", l.iteration, l.iterations, w->jobRunner()->isBusy());
      shot(w.get(), "live_resolve");
      shot(ws->panel()->traceLabel(), "live_trace");
    }
    if (l.trace.size() > lastTrace && lastTrace > 0) traceGrew = true;
    lastTrace = l.trace.size();
    lastLive = l.edges;
  });
  clickPanel(ws, QStringLiteral("resolve"));
  QVERIFY(w->jobRunner()->isBusy());
  QVERIFY(jobSucceeded(*w, 120000));
  qInfo("live re-solve: %d snapshots (%d mid-run), MCMC %.0f ms", liveSignals, midRun, doc->lattice().timings_ms.mcmc);
  // The GUI polls the feed every 60 ms: a run shorter than ~2 polls can only show one mid-run state.
  QVERIFY2(midRun >= 1, qPrintable(QString::number(midRun)));
  if (doc->lattice().timings_ms.mcmc >= 250) QVERIFY2(midRun >= 2, qPrintable(QString::number(midRun)));
  QVERIFY(traceGrew);
  QVERIFY(!doc->liveSolve());  // cleared when the job ends
  QCOMPARE(ws->liveFrames(), liveSignals);
  // The last snapshot is the chain's MAP, the edges that landed.
  auto sorted = [](std::vector<fl::lattice::EdgeRef> v) {
    std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) {
      return std::tie(a.from, a.to, a.dir) < std::tie(b.from, b.to, b.dir);
    });
    return v;
  };
  QVERIFY(sorted(lastLive) == sorted(doc->lattice().edges));
  QVERIFY(!doc->lattice().windows.empty());
  QCOMPARE(doc->lattice().iterations, 1000000);
}

// Hide a window from the lattice (Delete Node), re-solve, complete: the hidden window comes back
// inferred (red) at the truth's place; reject one, accept another; both survive save/reload and
// the export lists only what was kept.
void FacadeSemanticsTest::inferredAcceptRejectSurvivesReload() {
  const QString project = tmp_.filePath(QStringLiteral("inferred.facadelab"));
  fl::ui::FacadeSemantics saved;
  cv::Rect2d hidden;
  {
    auto [w, ws, doc] = findWindowsIn(facade_);
    QVERIFY(doc);
    const EditableLattice& l = doc->lattice();
    QVERIFY(l.windows.size() >= 8);
    const fl::lattice::Window* inner = innerWindow(l);
    QVERIFY(inner);
    hidden = fl::semantics::boundingBox(inner->quad);
    const QPointF at = qcentre(inner->quad);
    const int innerNode = inner->node;
    // Delete the window's node with the tool, then every other token hypothesis of that window
    // (the tokenizer proposes a few per window: frames, glass, skewed variants) so that
    // re-solving cannot link it again.
    chooseTool(ws, QStringLiteral("deleteNode"));
    click(ws->view(), at);
    QVERIFY(doc->lattice().isDeleted(innerNode));
    int deleted = 1;
    for (int n = 0; n < doc->lattice().nodeCount(); ++n)
      if (!doc->lattice().isDeleted(n) &&
          iou(fl::semantics::boundingBox(doc->lattice().nodes[static_cast<std::size_t>(n)].quad), hidden) >= 0.2) {
        doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(doc, fl::lattice::withNodeDeleted(doc->lattice(), n), "delete"));
        ++deleted;
      }
    qInfo("deleted %d token hypotheses of the hidden window", deleted);
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(w->waitForJobs(60000));
    for (const auto& win : doc->lattice().windows) QVERIFY(iou(fl::semantics::boundingBox(win.quad), hidden) < 0.5);
    const int steps = doc->undoStack()->count();
    clickPanel(ws, QStringLiteral("complete"));
    QVERIFY(jobSucceeded(*w));
    QCOMPARE(doc->undoStack()->count(), steps + 1);
    const auto& inf = doc->semantics().inferred;
    QVERIFY2(!inf.empty(), "the hidden window is inferred");
    double best = 0;
    int hiddenIdx = -1;
    for (std::size_t i = 0; i < inf.size(); ++i) {
      const double v = iou(fl::semantics::boundingBox(inf[i].quad), hidden);
      if (v > best) best = v, hiddenIdx = static_cast<int>(i);
      // None outside the facade's extent (§6.1).
      const cv::Rect2d ib = fl::semantics::boundingBox(inf[i].quad);
      const cv::Rect ext = doc->semantics().extent;
      QVERIFY(ib.x >= ext.x - 0.2 * ib.width && ib.x + ib.width <= ext.x + ext.width + 0.2 * ib.width);
    }
    qInfo("completion: %zu inferred, IoU with the hidden window %.3f", inf.size(), best);
    QVERIFY2(best >= 0.5, qPrintable(QString::number(best)));
    QVERIFY(doc->semantics().hasWall());  // segmented for the extent on the way
    // Accept the hidden window (click), reject another one if there is (right click), else
    // reject the hidden one after accepting it on a second pass.
    chooseTool(ws, QStringLiteral("inferred"));
    click(ws->view(), qcentre(inf[static_cast<std::size_t>(hiddenIdx)].quad));
    QVERIFY(doc->semantics().inferred[static_cast<std::size_t>(hiddenIdx)].accepted);
    shot(w.get(), "inferred_accepted");
    const std::size_t before = doc->semantics().inferred.size();
    // Reject: a right-click on an added, synthetic false one — we add it through completion's
    // own list: choose any other inferred window, or the accepted one's neighbour cell.
    int other = -1;
    for (std::size_t i = 0; i < doc->semantics().inferred.size(); ++i)
      if (static_cast<int>(i) != hiddenIdx) other = static_cast<int>(i);
    const auto rejectedQuad = other >= 0 ? doc->semantics().inferred[static_cast<std::size_t>(other)].quad
                                         : doc->semantics().inferred[static_cast<std::size_t>(hiddenIdx)].quad;
    if (other < 0) {
      // Only one inferred window: reject it, undo, and keep the accepted state for the save.
      click(ws->view(), qcentre(rejectedQuad), Qt::RightButton);
      QCOMPARE(doc->semantics().inferred.size(), before - 1);
      doc->undoStack()->undo();
      QCOMPARE(doc->semantics().inferred.size(), before);
      QVERIFY(doc->semantics().inferred[static_cast<std::size_t>(hiddenIdx)].accepted);
    } else {
      click(ws->view(), qcentre(rejectedQuad), Qt::RightButton);
      QCOMPARE(doc->semantics().inferred.size(), before - 1);
    }
    QVERIFY(w->saveProjectAs(project));
    saved = doc->semantics();
    const QString lj = tmp_.filePath(QStringLiteral("inferred_lattice.json"));
    QVERIFY(ws->exportLattice(lj));
    QFile f(lj);
    QVERIFY(f.open(QIODevice::ReadOnly));
    const auto j = nlohmann::json::parse(f.readAll().toStdString());
    int inferredWindows = 0;
    for (const auto& win : j["windows"]) inferredWindows += win["inferred"].get<bool>() ? 1 : 0;
    QCOMPARE(inferredWindows, 1);  // the accepted one
  }
  {
    auto w = makeFacadeWindow();
    QVERIFY(openAndWait(*w, project));
    FacadeDocument* doc = facadeWs(*w)->facadeDocument();
    QCOMPARE(doc->semantics().inferred.size(), saved.inferred.size());
    QVERIFY(doc->semantics().inferred == saved.inferred);
    int accepted = 0;
    for (const auto& iw : doc->semantics().inferred) {
      accepted += iw.accepted ? 1 : 0;
      if (iw.accepted) QVERIFY(iou(fl::semantics::boundingBox(iw.quad), hidden) >= 0.5);
    }
    QCOMPARE(accepted, 1);
    QCOMPARE(doc->semantics().wallPixels(), saved.wallPixels());
    QVERIFY(!w->isWindowModified());
  }
}

// Segment the wall (menu), paint and erase with the brush: pixel counts change by the stroke,
// each stroke is one undo step, undo restores the exact count, and the mask is saved.
void FacadeSemanticsTest::wallBrushStrokesOneUndoStep() {
  const QString project = tmp_.filePath(QStringLiteral("wall.facadelab"));
  int savedPixels = 0;
  {
    auto w = makeFacadeWindow();
    // The thesis's rectangle tokens: the strokes below are placed on their windows and wall
    // extent (the learned tokens find other windows on this synthetic facade).
    QVERIFY(openAndFind(*w, facade_, fl::lattice::TokenizerKind::Rectangles));
    auto* ws = facadeWs(*w);
    FacadeDocument* doc = ws->facadeDocument();
    triggerMenu(*w, QStringLiteral("segmentWall"));
    QVERIFY(jobSucceeded(*w));
    const fl::ui::FacadeSemantics& s = doc->semantics();
    QVERIFY(s.hasWall());
    QCOMPARE(s.wall_mask.size(), scene_.image.size());
    // Against the truth's wall (the mask is the visible plain wall).
    cv::Mat inter, uni;
    cv::bitwise_and(s.wall_mask, scene_.wall_mask, inter);
    cv::bitwise_or(s.wall_mask, scene_.wall_mask, uni);
    const double wallIou = double(cv::countNonZero(inter)) / std::max(1, cv::countNonZero(uni));
    qInfo("wall IoU vs truth %.3f, extent %dx%d", wallIou, s.extent.width, s.extent.height);
    QVERIFY2(wallIou >= 0.8, qPrintable(QString::number(wallIou)));
    QVERIFY(!s.extent.empty());
    QVERIFY(!ws->overlay()->wallImage().isNull());
    chooseTool(ws, QStringLiteral("wallBrush"));
    auto* radius = ws->panel()->findChild<QSpinBox*>(QStringLiteral("wallBrushRadius"));
    QVERIFY(radius);
    radius->setValue(10);
    QCOMPARE(static_cast<fl::ui::WallBrushTool*>(ws->tool(QStringLiteral("wallBrush")))->radius(), 10);
    // Erase across a wall strip: right-drag over the extent's top band.
    const cv::Rect e = doc->semantics().extent;
    const int n0 = doc->semantics().wallPixels();
    const int steps0 = doc->undoStack()->count();
    const QPointF a(e.x + 0.1 * e.width, e.y + 15), b(e.x + 0.9 * e.width, e.y + 15);
    dragScene(ws->view(), a, b, 12, Qt::RightButton);
    const int n1 = doc->semantics().wallPixels();
    QCOMPARE(doc->undoStack()->count(), steps0 + 1);  // twelve dabs, one step
    QVERIFY2(n1 < n0 - 500, qPrintable(QStringLiteral("%1 -> %2").arg(n0).arg(n1)));
    for (double t = 0.15; t < 0.9; t += 0.1)
      QCOMPARE(int(doc->semantics().wall_mask.at<uchar>(cvRound(a.y()), cvRound(a.x() + t * (b.x() - a.x())))), 0);
    // Paint a block over a window: the count grows.
    const auto& win = doc->lattice().windows.front();
    dragScene(ws->view(), qcentre(win.quad) - QPointF(8, 0), qcentre(win.quad) + QPointF(8, 0), 6);
    ws->overlay()->setBrushCursor(qcentre(win.quad) + QPointF(8, 0), 10);
    shot(w.get(), "wall_brush");
    const int n2 = doc->semantics().wallPixels();
    QCOMPARE(doc->undoStack()->count(), steps0 + 2);
    QVERIFY(n2 > n1 + 200);
    QCOMPARE(doc->semantics().wall_edits, 2);
    doc->undoStack()->undo();
    QCOMPARE(doc->semantics().wallPixels(), n1);
    doc->undoStack()->undo();
    QCOMPARE(doc->semantics().wallPixels(), n0);
    doc->undoStack()->redo();
    QCOMPARE(doc->semantics().wallPixels(), n1);
    // Show wall off hides the layer.
    auto* show = ws->panel()->findChild<QCheckBox*>(QStringLiteral("showWallCheck"));
    QVERIFY(show && show->isChecked());
    show->click();
    QVERIFY(!doc->showWall());
    QVERIFY(w->saveProjectAs(project));
    savedPixels = doc->semantics().wallPixels();
  }
  auto w = makeFacadeWindow();
  QVERIFY(openAndWait(*w, project));
  FacadeDocument* doc = facadeWs(*w)->facadeDocument();
  QCOMPARE(doc->semantics().wallPixels(), savedPixels);
  QCOMPARE(doc->semantics().wall_edits, 1);
}

// Scrub the occluded facade (panel button, method from the combo), swipe before/after, export:
// the exported texture exists, its sidecar names the lattice, and it differs from the input
// where the occluders were (and much less elsewhere).
void FacadeSemanticsTest::scrubPreviewSwipeAndExport() {
  auto [w, ws, doc] = findWindowsIn(occluded_);
  QVERIFY(doc);
  QVERIFY(!ws->action(QStringLiteral("exportClean"))->isEnabled());
  auto* method = ws->panel()->scrubMethod();
  method->setCurrentText(QStringLiteral("pca"));
  QCOMPARE(doc->semantics().scrub_method, std::string("pca"));
  method->setCurrentText(QStringLiteral("ppca"));  // merged with the previous: one step
  QCOMPARE(doc->semantics().scrub_method, std::string("ppca"));
  clickPanel(ws, QStringLiteral("scrub"));
  QVERIFY(jobSucceeded(*w, 120000));
  const fl::ui::FacadeSemantics& s = doc->semantics();
  QVERIFY(!s.clean.empty());
  QCOMPARE(s.clean.size(), occScene_.image.size());
  QVERIFY(doc->showClean());
  // The swipe slider moves the before/after line.
  QSlider* swipe = ws->panel()->swipeSlider();
  swipe->setValue(30);
  QCOMPARE(doc->swipe(), 0.3);
  shot(w.get(), "scrub_swipe");
  const QString out = tmp_.filePath(QStringLiteral("export/clean.png"));
  QDir().mkpath(QFileInfo(out).path());
  QVERIFY(ws->action(QStringLiteral("exportClean"))->isEnabled());
  QVERIFY(ws->exportClean(out));
  const cv::Mat clean = cv::imread(out.toStdString(), cv::IMREAD_COLOR);
  QVERIFY(!clean.empty());
  QFile side(tmp_.filePath(QStringLiteral("export/clean.json")));  // the sidecar: name.json, as the Sequence's
  QVERIFY(side.open(QIODevice::ReadOnly));
  const auto j = nlohmann::json::parse(side.readAll().toStdString());
  QVERIFY(j["lattice"].is_object() && j["lattice"]["windows"].size() == doc->lattice().windows.size());
  QCOMPARE(j["scrub"]["method"].get<std::string>(), std::string("ppca"));
  // Mean absolute change under the occluders (inside the tiled facade) vs on unoccluded pixels.
  cv::Mat diff;
  cv::absdiff(clean, occScene_.image, diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  cv::Mat occ = occScene_.occluder_mask.clone();
  cv::Mat free;
  cv::bitwise_not(occ, free);
  const double underOcc = cv::mean(grey, occ)[0], elsewhere = cv::mean(grey, free)[0];
  qInfo("scrub export: mean |clean - input| %.1f under the occluders, %.1f elsewhere; %.1f %% outliers", underOcc,
        elsewhere, 100 * s.outlier_fraction);
  QVERIFY2(underOcc > 3 * elsewhere && underOcc > 8, qPrintable(QStringLiteral("%1 vs %2").arg(underOcc).arg(elsewhere)));
  // Bad export paths are refused with a message, nothing written.
  QVERIFY(!ws->exportClean(tmp_.filePath(QStringLiteral("clean.bmp"))));
  QVERIFY(!QFile::exists(tmp_.filePath(QStringLiteral("clean.bmp"))));
  // Undo drops the preview.
  doc->undoStack()->undo();
  QVERIFY(doc->semantics().clean.empty());
  QVERIFY(!doc->showClean());
  QVERIFY(!ws->action(QStringLiteral("exportClean"))->isEnabled());
}

// The scrubbed texture is part of the project: scrub, save, open the project in a new window:
// the same texture pixel for pixel (and its outlier mask and numbers), shown again, exportable,
// without scrubbing again.
void FacadeSemanticsTest::scrubbedTextureSurvivesReopen() {
  const QString project = tmp_.filePath(QStringLiteral("scrubbed.facadelab"));
  fl::ui::FacadeSemantics saved;
  {
    auto w = makeFacadeWindow();
    QVERIFY(openAndFind(*w, occluded_));
    auto* ws = facadeWs(*w);
    clickPanel(ws, QStringLiteral("scrub"));
    QVERIFY(jobSucceeded(*w, 120000));
    saved = ws->facadeDocument()->semantics();
    QVERIFY(!saved.clean.empty() && !saved.outliers.empty());
    QVERIFY(w->saveProjectAs(project));
  }
  auto w = makeFacadeWindow();
  QVERIFY(openAndWait(*w, project));
  QVERIFY(!w->jobRunner()->isBusy());
  auto* ws = facadeWs(*w);
  const fl::ui::FacadeSemantics& s = ws->facadeDocument()->semantics();
  QVERIFY(!s.clean.empty());
  QCOMPARE(s.clean.size(), saved.clean.size());
  QCOMPARE(s.clean.type(), saved.clean.type());
  const double diff = cv::norm(s.clean, saved.clean, cv::NORM_INF);
  const double outDiff = cv::norm(s.outliers, saved.outliers, cv::NORM_INF);
  qInfo("reopened scrub: %dx%d texture, max |reopened - saved| %.0f (outliers %.0f), %d tiles, %d replaced",
        s.clean.cols, s.clean.rows, diff, outDiff, s.tiles, s.replaced_tiles);
  QCOMPARE(diff, 0.0);
  QCOMPARE(outDiff, 0.0);
  QCOMPARE(s.tiles, saved.tiles);
  QCOMPARE(s.replaced_tiles, saved.replaced_tiles);
  QCOMPARE(s.outlier_fraction, saved.outlier_fraction);
  QVERIFY(!w->isWindowModified());
  QVERIFY(ws->action(QStringLiteral("exportClean"))->isEnabled());
  QVERIFY(ws->exportClean(tmp_.filePath(QStringLiteral("reopened_clean.png"))));
  const cv::Mat exported = cv::imread(tmp_.filePath(QStringLiteral("reopened_clean.png")).toStdString(), cv::IMREAD_COLOR);
  QCOMPARE(cv::norm(exported, saved.clean, cv::NORM_INF), 0.0);
  ws->facadeDocument()->setShowClean(true, 0.5);
  QApplication::processEvents();
  shot(w.get(), "scrub_reopened");
}

// Drag a patch around one window with the NCC Patch tool: the NCC tokenizer runs on it (§5.4).
void FacadeSemanticsTest::nccPatchRunsNccTokenizer() {
  auto w = makeFacadeWindow();
  QVERIFY(openImageAndWait(*w, facade_));
  auto* ws = facadeWs(*w);
  FacadeDocument* doc = ws->facadeDocument();
  const fl::lattice::TokenizerKind before = doc->options().lattice.tokenizer;  // learned when the model is installed
  ws->view()->fitToWindow();
  QApplication::processEvents();
  chooseTool(ws, QStringLiteral("nccPatch"));
  const auto& tw = scene_.windows[5];  // a window of the truth
  const cv::Rect2d r = fl::semantics::boundingBox(tw.corners);
  dragScene(ws->view(), QPointF(r.x - 3, r.y - 3), QPointF(r.x + r.width + 3, r.y + r.height + 3), 5);
  QVERIFY(doc->options().lattice.tokenizer == fl::lattice::TokenizerKind::Ncc);
  QVERIFY(std::abs(doc->options().lattice.ncc.patch.width - (r.width + 6)) <= 2);
  QVERIFY(jobSucceeded(*w));
  const EditableLattice& l = doc->lattice();
  QVERIFY(l.kind == fl::lattice::TokenKind::Point);
  // A token near every truth window (NCC peaks of one window find the others).
  int found = 0;
  for (const auto& t : scene_.windows) {
    const cv::Rect2d tr = fl::semantics::boundingBox(t.corners);
    const cv::Point2d c(tr.x + tr.width / 2, tr.y + tr.height / 2);
    for (const auto& tok : l.base_tokens)
      if (cv::norm(tok.center - c) < 0.25 * tr.width) {
        ++found;
        break;
      }
  }
  qInfo("NCC patch: %zu tokens, %d of %zu truth windows found, %zu windows in the lattice", l.base_tokens.size(), found,
        scene_.windows.size(), l.windows.size());
  QVERIFY(found >= static_cast<int>(scene_.windows.size()) - 1);
  QVERIFY(l.windows.size() >= 8);
  shot(w.get(), "ncc_patch");
  // Undo: the option change and the lattice are separate steps.
  doc->undoStack()->undo();
  QVERIFY(doc->lattice().empty());
  doc->undoStack()->undo();
  QVERIFY(doc->options().lattice.tokenizer == before);
}

// Find Bricks on a synthetic running-bond wall: the grid's period is the truth's within 1 px.
void FacadeSemanticsTest::brickGridOverlay() {
  auto w = makeFacadeWindow();
  QVERIFY(openImageAndWait(*w, bricks_));
  auto* ws = facadeWs(*w);
  FacadeDocument* doc = ws->facadeDocument();
  triggerMenu(*w, QStringLiteral("findBricks"));
  QVERIFY(jobSucceeded(*w));
  QVERIFY(doc->semantics().bricks.has_value());
  const auto& b = *doc->semantics().bricks;
  qInfo("bricks: h %.3f (truth %.3f), width %.3f (truth %.3f), %zu rows", b.h, wall_.row_pitch, 2 * b.w,
        wall_.brick_pitch, b.rows.size());
  QVERIFY(std::abs(b.h - wall_.row_pitch) < 1.0);
  QVERIFY(std::abs(2 * b.w - wall_.brick_pitch) < 1.0);
  auto* show = ws->panel()->findChild<QCheckBox*>(QStringLiteral("showBricksCheck"));
  QVERIFY(show && show->isChecked() && doc->showBricks());
  shot(w.get(), "brick_grid");
  show->click();
  QVERIFY(!doc->showBricks());
  doc->undoStack()->undo();
  QVERIFY(!doc->semantics().bricks.has_value());
}

// Find Bricks on a brick facade (windows, roof, ground floor: §5.2's "more than one large
// region of texture"): after Find Windows it measures the image without the windows, after
// Segment Wall on the wall; both give the rendered brick module within 1 px.
void FacadeSemanticsTest::bricksOfAFacadeOnItsWall() {
  fl::synth::FacadeSceneOptions o;
  o.seed = 3;
  const fl::synth::FacadeScene scene = fl::synth::generateFacadeScene(o);
  QCOMPARE(QString::fromStdString(scene.wall_style), QStringLiteral("brick"));
  const QString path = tmp_.filePath(QStringLiteral("brick_facade.png"));
  QVERIFY(cv::imwrite(path.toStdString(), scene.image));
  const double scale = scene.rectify(0, 0);  // frontal: image -> texture is a scale + shift
  const double h = scene.brick_module.height / scale, width = scene.brick_module.width / scale;
  auto [w, ws, doc] = findWindowsIn(path);
  QVERIFY(doc);
  QVERIFY(doc->lattice().windows.size() >= 10);
  triggerMenu(*w, QStringLiteral("findBricks"));
  QVERIFY(jobSucceeded(*w));
  QVERIFY(doc->semantics().bricks.has_value());
  const auto windowsOut = *doc->semantics().bricks;
  qInfo("facade bricks without the %zu windows: h %.3f (truth %.3f), width %.3f (truth %.3f), %zu rows",
        doc->lattice().windows.size(), windowsOut.h, h, 2 * windowsOut.w, width, windowsOut.rows.size());
  QVERIFY(windowsOut.masked);
  QVERIFY(std::abs(windowsOut.h - h) < 1.0);
  QVERIFY(std::abs(2 * windowsOut.w - width) < 1.0);
  triggerMenu(*w, QStringLiteral("segmentWall"));
  QVERIFY(w->waitForJobs(60000));
  QVERIFY(doc->semantics().hasWall());
  triggerMenu(*w, QStringLiteral("findBricks"));
  QVERIFY(w->waitForJobs(60000));
  const auto onWall = *doc->semantics().bricks;
  qInfo("facade bricks on the segmented wall (%d px): h %.3f, width %.3f, %zu rows", onWall.wall_pixels, onWall.h,
        2 * onWall.w, onWall.rows.size());
  QVERIFY(onWall.masked);
  QVERIFY(std::abs(onWall.h - h) < 1.0);
  QVERIFY(std::abs(2 * onWall.w - width) < 1.0);
  shot(w.get(), "brick_facade_wall");
  // The rows' wall spans (split by the windows) survive the project file.
  const auto reread = fl::ui::FacadeSemantics::fromJson(doc->semantics().toJson(), "t", scene.image.size());
  QVERIFY(reread.bricks.has_value());
  QCOMPARE(reread.bricks->rows.size(), onWall.rows.size());
  std::size_t spans = 0, spansRead = 0;
  for (std::size_t i = 0; i < onWall.rows.size(); ++i) {
    spans += onWall.rows[i].spans.size();
    spansRead += reread.bricks->rows[i].spans.size();
  }
  QCOMPARE(spansRead, spans);
  QVERIFY(spans > onWall.rows.size());  // window floors split their rows
  // One undo step per Find Bricks.
  doc->undoStack()->undo();
  QCOMPARE(doc->semantics().bricks->rows.size(), windowsOut.rows.size());
}

// Rectify with the 4-point tool on the perspective facade's building corners: the rectified
// windows are axis-aligned; Find Windows then works on the rectified image; auto rectification
// from the menu replaces it; both are undoable and saved.
void FacadeSemanticsTest::rectifyFourPointsAndAuto() {
  const QString project = tmp_.filePath(QStringLiteral("rectify.facadelab"));
  {
    auto w = makeFacadeWindow();
    openPerspectiveForRectify(*w);
    if (QTest::currentTestFailed()) return;
    auto* ws = facadeWs(*w);
    FacadeDocument* doc = ws->facadeDocument();
    const std::array<cv::Point2d, 4> corners = perspectiveOuterCorners();
    for (std::size_t k = 0; k < 3; ++k) click(ws->view(), QPointF(corners[k].x, corners[k].y));
    QVERIFY(!doc->semantics().rectification);  // three of four
    click(ws->view(), QPointF(corners[3].x, corners[3].y));
    QVERIFY(doc->semantics().rectification.has_value());
    QCOMPARE(QString::fromStdString(doc->semantics().rectification->method), QStringLiteral("manual"));
    // Every truth window is axis-aligned under it (the view maps clicks to image pixels
    // to within a pixel).
    double worst = 0;
    for (const auto& win : perspScene_.windows)
      worst = std::max(worst, fl::geometry::maxAxisDeviationDeg(doc->semantics().rectification->H, win.corners));
    qInfo("manual rectification: worst window-edge deviation %.2f deg", worst);
    QVERIFY2(worst < 1.5, qPrintable(QString::number(worst)));
    triggerMenu(*w, QStringLiteral("findWindows"));
    QVERIFY(jobSucceeded(*w));
    // Windows found on the rectified image, in image coordinates: most truth windows matched.
    int matched = 0;
    for (const auto& t : perspScene_.windows)
      for (const auto& win : doc->lattice().windows)
        if (iou(fl::semantics::boundingBox(win.quad), fl::semantics::boundingBox(t.corners)) >= 0.5) {
          ++matched;
          break;
        }
    qInfo("rectified lattice: %d of %zu truth windows at IoU >= 0.5", matched, perspScene_.windows.size());
    QVERIFY(matched >= 9);
    shot(w.get(), "rectified_lattice");
    QVERIFY(w->saveProjectAs(project));
    // Automatic rectification (a job), then undo back to the manual one.
    triggerMenu(*w, QStringLiteral("rectifyAuto"));
    QVERIFY(jobSucceeded(*w));
    QCOMPARE(QString::fromStdString(doc->semantics().rectification->method), QStringLiteral("auto"));
    double worstAuto = 0;
    for (const auto& win : perspScene_.windows)
      worstAuto = std::max(worstAuto, fl::geometry::maxAxisDeviationDeg(doc->semantics().rectification->H, win.corners));
    qInfo("auto rectification: worst window-edge deviation %.2f deg", worstAuto);
    QVERIFY(worstAuto < 3.0);
    doc->undoStack()->undo();
    QCOMPARE(QString::fromStdString(doc->semantics().rectification->method), QStringLiteral("manual"));
    triggerMenu(*w, QStringLiteral("clearRectification"));
    QVERIFY(!doc->semantics().rectification);
    doc->undoStack()->undo();
    QVERIFY(doc->semantics().rectification.has_value());
  }
  auto w = makeFacadeWindow();
  QVERIFY(openAndWait(*w, project));
  FacadeDocument* doc = facadeWs(*w)->facadeDocument();
  QVERIFY(doc->semantics().rectification.has_value());
  QCOMPARE(QString::fromStdString(doc->semantics().rectification->method), QStringLiteral("manual"));
}

// With a rectification (4 clicks on the perspective facade's corners), Segment Wall and
// Complete Lattice run on the rectified image: the mask (mapped back) matches the true wall, the
// extent is a rectangle of the rectified image, and a window taken out of the lattice comes back
// as a perspective quad on the true window's corners.
void FacadeSemanticsTest::rectifiedSegmentAndComplete() {
  const QString project = tmp_.filePath(QStringLiteral("rectified_semantics.facadelab"));
  fl::ui::FacadeSemantics saved;
  {
    auto w = makeFacadeWindow();
    openPerspectiveForRectify(*w);
    if (QTest::currentTestFailed()) return;
    auto* ws = facadeWs(*w);
    FacadeDocument* doc = ws->facadeDocument();
    for (const auto& p : perspectiveOuterCorners()) click(ws->view(), QPointF(p.x, p.y));
    QVERIFY(doc->semantics().rectification.has_value());
    triggerMenu(*w, QStringLiteral("findWindows"));
    QVERIFY(jobSucceeded(*w));
    QVERIFY(doc->lattice().windows.size() >= 8);
    // Segment Wall on the rectified image.
    triggerMenu(*w, QStringLiteral("segmentWall"));
    QVERIFY(jobSucceeded(*w));
    const auto& s = doc->semantics();
    QCOMPARE(s.wall_mask.size(), perspScene_.image.size());
    QVERIFY(!s.extent_rectified.empty());
    const cv::Mat truth = perspScene_.wall_mask != 0, mask = s.wall_mask != 0;
    const double wallIou = cv::countNonZero(truth & mask) / std::max(1.0, double(cv::countNonZero(truth | mask)));
    // The extent (a rectangle of the rectified image) holds every true window's rectified box.
    const cv::Matx33d H = s.rectification->H;
    int inside = 0;
    for (const auto& t : perspScene_.windows) {
      std::array<cv::Point2d, 4> m;
      for (std::size_t c = 0; c < 4; ++c) m[c] = fl::geometry::mapPoint(H, t.corners[c]);
      const cv::Rect2d b = fl::semantics::boundingBox(m);
      inside += (cv::Rect2d(s.extent_rectified) & b).area() >= 0.9 * b.area();
    }
    qInfo("rectified segmentation: wall IoU %.3f, extent %d,%d %dx%d (rectified), %d of %zu windows inside", wallIou,
          s.extent_rectified.x, s.extent_rectified.y, s.extent_rectified.width, s.extent_rectified.height, inside,
          perspScene_.windows.size());
    QVERIFY2(wallIou >= 0.9, qPrintable(QString::number(wallIou)));
    QCOMPARE(inside, static_cast<int>(perspScene_.windows.size()));
    shot(w.get(), "rectified_wall");
    // Complete Lattice on the rectified image, a window taken out first.
    const cv::Rect2d hidden = hideInnerWindow(*w);
    QVERIFY(hidden.area() > 0);
    clickPanel(ws, QStringLiteral("complete"));
    QVERIFY(jobSucceeded(*w));
    const auto& inf = doc->semantics().inferred;
    qInfo("rectified completion: %zu lattice windows, %zu inferred, %d outside the extent, %d plain wall",
          doc->lattice().windows.size(), inf.size(), doc->semantics().completion_rejected_extent,
          doc->semantics().completion_rejected_wall);
    QVERIFY2(!inf.empty(), "the hidden window is inferred");
    // The true window under the hidden box, and the best inferred quad's corner error against it.
    const fl::synth::WindowQuad* tw = nullptr;
    for (const auto& t : perspScene_.windows)
      if (iou(fl::semantics::boundingBox(t.corners), hidden) >= 0.5) tw = &t;
    QVERIFY(tw);
    double best = 0, corner = 1e9;
    int onTruth = 0;
    for (const auto& iw : inf) {
      const double v = iou(fl::semantics::boundingBox(iw.quad), fl::semantics::boundingBox(tw->corners));
      double e = 0;
      for (std::size_t c = 0; c < 4; ++c) e = std::max(e, cv::norm(iw.quad[c] - tw->corners[c]));
      if (v > best) best = v, corner = e;
      for (const auto& t : perspScene_.windows)
        if (iou(fl::semantics::boundingBox(iw.quad), fl::semantics::boundingBox(t.corners)) >= 0.5) {
          ++onTruth;
          break;
        }
    }
    qInfo("rectified completion: %zu inferred (%d on a true window), IoU with the hidden window %.3f, worst corner "
          "%.1f px",
          inf.size(), onTruth, best, corner);
    QVERIFY2(best >= 0.5, qPrintable(QString::number(best)));
    QCOMPARE(onTruth, static_cast<int>(inf.size()));  // nothing hallucinated
    // A quad, not an axis-aligned box: its corners follow the perspective window's.
    QVERIFY2(corner < 0.2 * fl::semantics::boundingBox(tw->corners).height, qPrintable(QString::number(corner)));
    shot(w.get(), "rectified_complete");
    QVERIFY(w->saveProjectAs(project));
    saved = doc->semantics();
  }
  auto w = makeFacadeWindow();
  QVERIFY(openAndWait(*w, project));
  const auto& s = facadeWs(*w)->facadeDocument()->semantics();
  QCOMPARE(s.extent_rectified, saved.extent_rectified);
  QVERIFY(s.inferred == saved.inferred);
}

// Damaged project sections and refused actions: clear messages naming what and where, nothing
// applied, the rest of the project still opens.
void FacadeSemanticsTest::badSemanticsReportedClearly() {
  auto expectError = [](const nlohmann::json& j, const char* needle) {
    try {
      (void)fl::ui::FacadeSemantics::fromJson(j, "corrections.facade.semantics", cv::Size(800, 600));
    } catch (const fl::Error& e) {
      const std::string m = e.what();
      if (m.find(needle) == std::string::npos) qWarning("message: %s", m.c_str());
      return m.find(needle) != std::string::npos;
    }
    return false;
  };
  QVERIFY(expectError({{"wall", {{"mask_png_base64", "bm90IGEgcG5n"}}}}, "wall.mask_png_base64"));
  QVERIFY(expectError({{"completion", {{"mode", "adaptive"}, {"inferred", {{{"quad", {{0, 0}, {0, 1}}}}}}}}},
                      "inferred[0].quad"));
  QVERIFY(expectError({{"completion", {{"mode", "sideways"}}}}, "completion.mode"));
  QVERIFY(expectError({{"rectification", {{"H", {1, 0, 0, 0, 1, 0, 0, 0}}}}}, "rectification.H"));
  QVERIFY(expectError({{"bricks", {{"h", -1}, {"w", 3}}}}, "bricks"));
  // A mask of another image's size is refused by name.
  {
    fl::ui::FacadeSemantics s;
    s.wall_mask = cv::Mat(10, 12, CV_8U, cv::Scalar(255));
    QVERIFY(expectError(s.toJson(), "the mask is 12x10"));
  }
  // In the editor: actions that need a lattice report what is missing; nothing changes.
  auto w = makeFacadeWindow();
  QVERIFY(openImageAndWait(*w, facade_));
  auto* ws = facadeWs(*w);
  QVERIFY(!ws->action(QStringLiteral("scrub"))->isEnabled());
  QVERIFY(!ws->scrub());
  QVERIFY(w->lastError().contains(QStringLiteral("at least 2")));
  QVERIFY(!ws->completeLattice());
  QVERIFY(!ws->segmentWall());
  QVERIFY(!ws->exportClean(tmp_.filePath(QStringLiteral("none.png"))));
  QVERIFY(!QFile::exists(tmp_.filePath(QStringLiteral("none.png"))));
  QCOMPARE(ws->facadeDocument()->undoStack()->count(), 0);
  // The wall brush does nothing before a segmentation.
  chooseTool(ws, QStringLiteral("wallBrush"));
  dragScene(ws->view(), QPointF(100, 100), QPointF(200, 100), 4);
  QCOMPARE(ws->facadeDocument()->undoStack()->count(), 0);
  // Four clicks in a line are not a rectangle: refused with a message, no rectification.
  chooseTool(ws, QStringLiteral("rectify"));
  for (int i = 0; i < 4; ++i) click(ws->view(), QPointF(100 + 50 * i, 300));
  QVERIFY(!ws->facadeDocument()->semantics().rectification);
  QVERIFY(!w->lastError().isEmpty());
}

void FacadeSemanticsTest::wallPriorKeptForItsFrame() {
  // Segment Wall's learned wall likelihood is reused by Complete Lattice only in the frame it was
  // predicted in: the image without a rectification, the rectified image (extent_rectified set)
  // with one; anything else (another rectification, a reopened project) predicts it again.
  const cv::Size image(400, 300);
  fl::ui::FacadeSemantics s;
  QVERIFY(fl::ui::jobs::wallPriorFits(s, image).empty());
  fl::ui::jobs::WallOut w;
  w.mask = cv::Mat(image, CV_8U, cv::Scalar(255));
  w.extent = cv::Rect(0, 0, 400, 300);
  w.prior = cv::Mat(image, CV_32F, cv::Scalar(0.75));
  fl::ui::jobs::applyWall(s, w);
  QCOMPARE(fl::ui::jobs::wallPriorFits(s, image).size(), image);
  QVERIFY(fl::ui::jobs::wallPriorFits(s, cv::Size(300, 400)).empty());  // another image
  fl::geometry::Rectification r;
  r.size = cv::Size(350, 320);
  s.rectification = r;  // the prior is of the unrectified image: not this frame
  QVERIFY(fl::ui::jobs::wallPriorFits(s, image).empty());
  w.prior = cv::Mat(r.size, CV_32F, cv::Scalar(0.5));
  w.extent_rectified = cv::Rect(10, 10, 300, 280);
  fl::ui::jobs::applyWall(s, w);
  QCOMPARE(fl::ui::jobs::wallPriorFits(s, image).size(), r.size);
  s.wall_prior = cv::Mat(image, CV_8U, cv::Scalar(1));  // not a likelihood map
  QVERIFY(fl::ui::jobs::wallPriorFits(s, image).empty());
  // Not saved: a reopened project has none (the job predicts it again from the photo).
  fl::ui::jobs::applyWall(s, w);
  const auto back = fl::ui::FacadeSemantics::fromJson(s.toJson(), "test", image);
  QVERIFY(back.wall_prior.empty());
}

QTEST_MAIN(FacadeSemanticsTest)
#include "facade_semantics_test.moc"
