// UI tests of the editor's workflows beyond single edits (offscreen, synthetic inputs from
// engine/synth; each function runs in its own process):
//  - findLikeThisBringsBackAMissedRow: a row the lattice does not hold; the user draws one of its
//    windows with "Windows Like This" -> the row's windows join the lattice, the user's pinned
//    edge stays, and it is ONE undo step (undo restores the lattice as it was).
//    (withLatticeAdded itself, on hand-made lattices: tests/engine/lattice/edits_test.cpp.)
//  - latticeListAndLogCountTheSameWindows: the lattice list said "#1 — 60 nodes" while the log
//    said "50 windows" (CMP b0001): both now say "#1: N windows (of M nodes)" with the same N.
//  - replayStage1BuildsTheSourceMapPatchByPatch: after Clean, Sequence ▸ Replay Stage 1 shows the
//    source-frame map growing patch by patch; its last frame is the map on every Stage 1 pixel;
//    stopping removes the layer; no undo step.
//  - editorChapter6MatchesTheCliFacadeJob: the editor's Find Windows -> Segment Wall -> Complete
//    and the engine's facade job (what `facadelab-cli facade` runs) on the same photo give the
//    same windows, wall mask and inferred windows.
//  - everyWorkspaceUsesOneToolModel: the Facade tools, the Ω brush, the 3D texture corners and
//    the Aerial footprint tools are AbstractTools of their view's one ToolController.
//  - aerialEvidenceSelectorSetsTheTracer: the Aerial panel's road evidence (the §3.2.2 bank or
//    the learned net) is the tracer's option, one undo step, saved with the project.
#include <algorithm>
#include <cmath>
#include <memory>
#include <set>

#include <QtTest>

#include <QCheckBox>
#include <QComboBox>
#include <QListWidget>
#include <QPlainTextEdit>
#include <QUndoStack>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/lattice/model.h"
#include "engine/lattice/token.h"
#include "engine/pipeline/clean_job.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/wall_evidence.h"
#include "engine/synth/facade.h"
#include "engine/synth/sequence.h"
#include "tests/ui/facade_test_util.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "engine/lattice/edits.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/log_panel.h"
#include "ui/documents/aerial_document.h"
#include "ui/panels/aerial_panel.h"
#include "ui/tools/footprint_tools.h"
#include "ui/tools/mask_brush.h"
#include "ui/tools/texture_corner_tool.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/facade_jobs.h"
#include "ui/workspaces/model_workspace.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/stage1_replay_player.h"

using fl::ui::FacadeDocument;
using fl::lattice::EditableLattice;
using fl::ui::JobRunner;
using fl::ui::MainWindow;
namespace lat = fl::lattice;
using namespace fl::ui::test;

namespace {

// `l` without the tokens `drop` (and every edge touching them): the lattice a tokenizer that
// missed them would have given. Constraints must be empty (a fresh Find Windows).
EditableLattice withoutTokens(const EditableLattice& l, const std::set<int>& drop) {
  EditableLattice out = l;
  std::vector<int> id(l.base_tokens.size(), -1);
  out.base_tokens.clear();
  for (std::size_t k = 0; k < l.base_tokens.size(); ++k)
    if (!drop.count(static_cast<int>(k))) {
      id[k] = static_cast<int>(out.base_tokens.size());
      out.base_tokens.push_back(l.base_tokens[k]);
    }
  out.edges.clear();
  for (const auto& e : l.edges) {
    const int a = id[static_cast<std::size_t>(e.from)], b = id[static_cast<std::size_t>(e.to)];
    if (a >= 0 && b >= 0) out.edges.push_back({a, b, e.dir});
  }
  out.graph.reset();
  out.selected = 0;
  out.refresh();
  return out;
}

cv::Point2d centreOf(const cv::Rect2d& r) { return {r.x + r.width / 2, r.y + r.height / 2}; }
cv::Point2d centreOf(const lat::Window& w) { return (w.quad[0] + w.quad[2]) * 0.5; }

// The windows of `l` (its selected lattice) near each truth rectangle (centre within a quarter
// of its width).
int windowsOn(const EditableLattice& l, const std::vector<cv::Rect2d>& truth) {
  int n = 0;
  for (const auto& t : truth)
    for (const auto& w : l.windows)
      if (cv::norm(centreOf(w) - centreOf(t)) < 0.25 * t.width) {
        ++n;
        break;
      }
  return n;
}

double iou(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni == 0 ? 1.0 : static_cast<double>(inter) / uni;
}

double boxIou(const std::array<cv::Point2d, 4>& a, const std::array<cv::Point2d, 4>& b) {
  const cv::Rect2d ra = cv::boundingRect(std::vector<cv::Point2f>(a.begin(), a.end()));
  const cv::Rect2d rb = cv::boundingRect(std::vector<cv::Point2f>(b.begin(), b.end()));
  const double inter = (ra & rb).area();
  return inter / (ra.area() + rb.area() - inter);
}

}  // namespace

class WorkflowTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() {
    QVERIFY(tmp_.isValid());
    initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-workflow-test"));
    facade_ = tmp_.filePath(QStringLiteral("facade.png"));
    QVERIFY(writeSynthFacade(facade_, plasterFacade(4, 5, 24.0), &truth_));
  }

  void findLikeThisBringsBackAMissedRow() {
    auto [w, ws, doc] = findWindowsIn(facade_);
    QVERIFY(doc);
    const EditableLattice found = doc->lattice();
    const lat::TokenizerKind tokenizer = doc->options().lattice.tokenizer;
    QVERIFY(found.constraints.empty());
    // The top row of the truth; the tokens on it are taken out (a tokenizer that missed it).
    std::vector<cv::Rect2d> topRow, others;
    for (const auto& t : truth_.windows) (t.row == 0 ? topRow : others).push_back(t.rect);
    std::set<int> onTop;
    for (int k = 0; k < static_cast<int>(found.base_tokens.size()); ++k)
      for (const auto& t : topRow) {
        const cv::Point2d c = found.base_tokens[static_cast<std::size_t>(k)].center;
        if (c.x > t.x - 4 && c.x < t.br().x + 4 && c.y > t.y - 4 && c.y < t.br().y + 4) onTop.insert(k);
      }
    doc->undoStack()->push(
        new fl::ui::ChangeLatticeCommand(doc, withoutTokens(found, onTop), QStringLiteral("a row missed")));
    const int othersBefore = windowsOn(doc->lattice(), others);
    QCOMPARE(windowsOn(doc->lattice(), topRow), 0);
    QVERIFY2(othersBefore >= static_cast<int>(others.size()) - 2, qPrintable(QString::number(othersBefore)));
    // The user pins one edge of the lattice first (Add Edge on two linked windows).
    const lat::EdgeRef pin = doc->lattice().edges.front();
    const QPointF pinA = centre(doc->lattice(), pin.from), pinB = centre(doc->lattice(), pin.to);
    chooseTool(ws, QStringLiteral("addEdge"));
    click(ws->view(), pinA);
    click(ws->view(), pinB);
    QCOMPARE(doc->lattice().constraints.pinned.size(), std::size_t(1));
    const EditableLattice before = doc->lattice();
    const int undoBefore = doc->undoStack()->count();
    shot(w.get(), "like_before");

    // Windows Like This: a drag around the second window of the missed row.
    chooseTool(ws, QStringLiteral("likeThis"));
    QVERIFY(!ws->toolHint().isEmpty());
    const cv::Rect2d r = topRow[1];
    dragScene(ws->view(), QPointF(r.x - 2, r.y - 2), QPointF(r.br().x + 2, r.br().y + 2), 5);
    QVERIFY(jobSucceeded(*w));
    shot(w.get(), "like_after");
    const EditableLattice& after = doc->lattice();
    const int topAfter = windowsOn(after, topRow), othersAfter = windowsOn(after, others);
    qInfo("Windows Like This: top row %d of %zu windows (was 0), other rows %d (was %d); %zu -> %zu windows",
          topAfter, topRow.size(), othersAfter, othersBefore, before.windows.size(), after.windows.size());
    QVERIFY2(topAfter >= static_cast<int>(topRow.size()) - 1, "the missed row appears");
    QVERIFY2(othersAfter >= othersBefore, "no window of the lattice is lost");
    QCOMPARE(doc->undoStack()->count(), undoBefore + 1);
    // The pinned edge is still pinned and present (ids may have moved: compare by centres).
    QCOMPARE(after.constraints.pinned.size(), std::size_t(1));
    const lat::EdgeRef p = after.constraints.pinned.front();
    QVERIFY(cv::norm(after.nodes[static_cast<std::size_t>(p.from)].center - cv::Point2d(pinA.x(), pinA.y())) < 1e-6);
    QVERIFY(cv::norm(after.nodes[static_cast<std::size_t>(p.to)].center - cv::Point2d(pinB.x(), pinB.y())) < 1e-6);
    QVERIFY(after.hasEdge(p));
    // The user's tokenizer choice is untouched (this was one NCC run, not an option change).
    QVERIFY(doc->options().lattice.tokenizer == tokenizer);
    QVERIFY(w->logPanel()->toPlainText().contains(QStringLiteral("Find Windows Like This:")));
    // One undo step back to the lattice as it was.
    doc->undoStack()->undo();
    QCOMPARE(doc->lattice().windows.size(), before.windows.size());
    QCOMPARE(doc->lattice().base_tokens.size(), before.base_tokens.size());
    QVERIFY(doc->lattice().constraints.pinned == before.constraints.pinned);
    // A click is no box: the tool says so and nothing runs.
    chooseTool(ws, QStringLiteral("likeThis"));
    const int n = doc->undoStack()->count();
    click(ws->view(), QPointF(r.x + r.width / 2, r.y + r.height / 2));
    QApplication::processEvents();
    QVERIFY(!w->jobRunner()->isBusy());
    QCOMPARE(doc->undoStack()->count(), n);
  }

  void latticeListAndLogCountTheSameWindows() {
    auto w = makeFacadeWindow();
    QVERIFY(openAndFind(*w, facade_));
    auto* ws = facadeWs(*w);
    const EditableLattice& l = ws->facadeDocument()->lattice();
    QVERIFY(!l.lattices.empty());
    auto* list = ws->panel()->findChild<QListWidget*>(QStringLiteral("latticeList"));
    QVERIFY(list);
    QCOMPARE(list->count(), static_cast<int>(l.lattices.size()));
    const QString item = list->item(l.selected)->text();
    const QString count = QStringLiteral("#%1: %2 windows").arg(l.selected + 1).arg(l.windows.size());
    QVERIFY2(item.startsWith(count), qPrintable(item + QStringLiteral(" vs ") + count));
    if (static_cast<int>(l.lattices[static_cast<std::size_t>(l.selected)].nodes.size()) != static_cast<int>(l.windows.size()))
      QVERIFY2(item.contains(QStringLiteral("(of %1 nodes)").arg(l.lattices[static_cast<std::size_t>(l.selected)].nodes.size())),
               qPrintable(item));
    const QString log = w->logPanel()->toPlainText();
    QVERIFY2(log.contains(QStringLiteral("shown ") + count), qPrintable(log.right(400)));
    // The panel's summary says the same.
    const auto windows = fl::lattice::windowsPerLattice(l);
    QCOMPARE(windows[static_cast<std::size_t>(l.selected)], static_cast<int>(l.windows.size()));
    qInfo("list: %s", qPrintable(item));
  }

  void replayStage1BuildsTheSourceMapPatchByPatch() {
    const QString dir = tmp_.filePath(QStringLiteral("seq"));
    writeFrames(dir, fl::synth::generateSequence(smallOccludedSequence()));
    auto w = makeWindow();
    QVERIFY(openAndWait(*w, dir));
    fl::ui::SequenceWorkspace* ws = w->sequenceWorkspace();
    QAction* replay = ws->action(QStringLiteral("replayStage1"));
    QVERIFY(replay);
    QVERIFY(!replay->isEnabled());  // no Clean yet
    ws->cleanPanel()->appearance()->setCurrentText(QStringLiteral("fb-knn"));
    QVERIFY(ws->runClean());
    QVERIFY(jobSucceeded(*w, 120000));
    fl::ui::SequenceDocument* seq = w->session()->sequence();
    QVERIFY(replay->isEnabled());
    const int undo = seq->undoStack()->count();
    fl::ui::Stage1ReplayPlayer* player = ws->stage1Replay();
    std::vector<int> steps;
    connect(player, &fl::ui::Stage1ReplayPlayer::stepped, this, [&](int s, int) { steps.push_back(s); });
    replay->trigger();
    QVERIFY(replay->isChecked());
    QVERIFY(player->isRunning());
    QVERIFY(player->steps() > 10);
    const QString key = QString::fromLatin1(fl::ui::Stage1ReplayPlayer::kLayerKey);
    QVERIFY(seq->layer(key));
    // It plays on its own (a timer), patch by patch, to the end.
    QTRY_VERIFY_WITH_TIMEOUT(!player->isRunning(), 20000);
    QVERIFY(steps.size() >= 10);
    QVERIFY(std::is_sorted(steps.begin(), steps.end()));
    QCOMPARE(steps.front(), 0);
    QCOMPARE(steps.back(), player->steps());
    shot(w.get(), "replay_end");
    // The last frame: every Stage 1 pixel in its source frame's colour.
    const auto& r = seq->clean()->result;
    const cv::Mat colours = fl::pipeline::sourceFrameVisualization(r.source_frame, static_cast<int>(seq->clean()->frameNames.size()));
    const QImage shown = seq->layer(key)->image.convertToFormat(QImage::Format_RGB888);
    int stage1 = 0, same = 0;
    for (int y = 0; y < r.source_frame.rows; y += 3)
      for (int x = 0; x < r.source_frame.cols; x += 3) {
        if (r.source_frame.at<int>(y, x) < 0) continue;
        ++stage1;
        const cv::Vec3b c = colours.at<cv::Vec3b>(y, x);
        const QRgb q = shown.pixel(x, y);
        if (qRed(q) == c[2] && qGreen(q) == c[1] && qBlue(q) == c[0]) ++same;
      }
    qInfo("replay: %d patches, %zu frames shown; last frame matches the source map on %d of %d sampled Stage 1 px",
          player->steps(), steps.size(), same, stage1);
    QVERIFY(stage1 > 0);
    QVERIFY(same >= 0.9 * stage1);  // the newest patches' white outlines cover the rest
    // The order is the engine's: one replay step per copying patch, step k's pixels inside patch k.
    double maxStep = -1;
    cv::minMaxLoc(r.stage1_step, nullptr, &maxStep);
    QCOMPARE(player->steps(), static_cast<int>(maxStep) + 1);
    const auto& plan = player->plan();
    for (int y = 0; y < r.stage1_step.rows; y += 3)
      for (int x = 0; x < r.stage1_step.cols; x += 3) {
        const int k = r.stage1_step.at<int>(y, x);
        if (k >= 0) QVERIFY(plan.patches[static_cast<std::size_t>(k)].contains({x, y}));
      }
    // The replay is view state: no undo step; unchecking removes the layer.
    QCOMPARE(seq->undoStack()->count(), undo);
    QVERIFY(replay->isChecked());
    replay->trigger();
    QVERIFY(!replay->isChecked());
    QVERIFY(!seq->layer(key));
    // Started again and stopped halfway: the layer goes with the stop.
    replay->trigger();
    QTRY_VERIFY_WITH_TIMEOUT(player->step() > 0, 5000);
    replay->trigger();
    QVERIFY(!player->isRunning());
    QVERIFY(!seq->layer(key));
  }

  void editorChapter6MatchesTheCliFacadeJob() {
    // The editor: Find Windows, Segment Wall, Complete Lattice (menu actions).
    auto [w, ws, doc] = findWindowsIn(facade_);
    QVERIFY(doc);
    triggerMenu(*w, QStringLiteral("segmentWall"));
    QVERIFY(jobSucceeded(*w, 120000));
    triggerMenu(*w, QStringLiteral("complete"));
    QVERIFY(jobSucceeded(*w, 120000));
    // The CLI: `facadelab-cli facade IMG` runs the engine facade job with the shipped window
    // and wall models and the default options (app/cli/facade_cmd.cpp computeFacade).
    fl::pipeline::FacadeJobInput in;
    in.image = cv::imread(facade_.toStdString(), cv::IMREAD_COLOR);
    const auto wallPath = fl::semantics::defaultWallModelPath();
    if (!wallPath.empty())
      in.wall_evidence = std::make_shared<const fl::semantics::WallEvidence>(fl::semantics::WallEvidence::load(wallPath));
    fl::pipeline::FacadeJobOptions o;
    o.parse = o.scrub = false;  // not compared here
    o.lattice.window_model = fl::ui::jobs::defaultWindowModel(nullptr);
    if (o.lattice.window_model) o.lattice.tokenizer = lat::TokenizerKind::Learned;
    QVERIFY(doc->options().lattice.tokenizer == o.lattice.tokenizer);
    const fl::pipeline::FacadeJobResult cli = fl::pipeline::runFacadeJob(in, o);
    // Windows: the same ones (IoU >= 0.9 each way).
    const auto& ew = doc->lattice().windows;
    auto matched = [](const std::vector<std::array<cv::Point2d, 4>>& a, const std::vector<std::array<cv::Point2d, 4>>& b) {
      int n = 0;
      for (const auto& q : a)
        for (const auto& p : b)
          if (boxIou(q, p) >= 0.9) {
            ++n;
            break;
          }
      return n;
    };
    std::vector<std::array<cv::Point2d, 4>> editorWindows;
    for (const auto& x : ew) editorWindows.push_back(x.quad);
    qInfo("windows: editor %zu, CLI job %zu; matched %d / %d", editorWindows.size(), cli.windows.size(),
          matched(editorWindows, cli.windows), matched(cli.windows, editorWindows));
    QCOMPARE(editorWindows.size(), cli.windows.size());
    QCOMPARE(matched(editorWindows, cli.windows), static_cast<int>(editorWindows.size()));
    // Wall mask: the same pixels (IoU >= 0.98).
    const fl::ui::FacadeSemantics& s = doc->semantics();
    QVERIFY(s.hasWall());
    QCOMPARE(s.wall_mask.size(), cli.wall_mask.size());
    const double wallIou = iou(s.wall_mask > 0, cli.wall_mask > 0);
    // The wall net's map of Segment Wall is kept in the semantics and is the one Complete
    // Lattice checked its inferred windows against (not predicted a second time).
    qInfo("wall prior: editor %dx%d, CLI job %dx%d", s.wall_prior.cols, s.wall_prior.rows, cli.wall_prior.cols,
          cli.wall_prior.rows);
    QCOMPARE(s.wall_prior.empty(), cli.wall_prior.empty());
    if (!cli.wall_prior.empty()) {
      QCOMPARE(s.wall_prior.size(), cli.wall_prior.size());
      QVERIFY(cv::norm(s.wall_prior, cli.wall_prior, cv::NORM_INF) < 1e-5);
    }
    // Inferred windows (§6.1): the same count and places.
    std::vector<std::array<cv::Point2d, 4>> cliInferred, editorInferred;
    for (std::size_t k = 0; k < cli.all_windows.size(); ++k)
      if (cli.all_source[k] < 0) cliInferred.push_back(cli.all_windows[k]);
    for (const auto& x : s.inferred) editorInferred.push_back(x.quad);
    qInfo("wall IoU editor vs CLI %.4f; inferred: editor %zu, CLI %zu, matched %d", wallIou, editorInferred.size(),
          cliInferred.size(), matched(editorInferred, cliInferred));
    QVERIFY(wallIou >= 0.98);
    QCOMPARE(editorInferred.size(), cliInferred.size());
    QCOMPARE(matched(editorInferred, cliInferred), static_cast<int>(editorInferred.size()));
  }

  void everyWorkspaceUsesOneToolModel() {
    auto w = makeWindow();
    QVERIFY(openSampleProject(*w));
    using fl::ui::ToolController;
    // Facade: the chosen tool is the controller's; Pan is none.
    auto* facade = facadeWs(*w);
    w->setWorkspace(QStringLiteral("facade"));
    QCOMPARE(facade->toolController(), ToolController::of(facade->view()));
    chooseTool(facade, QStringLiteral("addNode"));
    QVERIFY(ToolController::of(facade->view())->tool() == facade->tool(QStringLiteral("addNode")));
    chooseTool(facade, QStringLiteral("pan"));
    QVERIFY(!ToolController::of(facade->view())->tool());
    QCOMPARE(facade->view()->dragMode(), QGraphicsView::ScrollHandDrag);
    // Sequence: the Ω brush on is the view's tool (the view stops panning), off gives it back.
    fl::ui::SequenceWorkspace* seq = w->sequenceWorkspace();
    const auto dragBefore = seq->view()->dragMode();
    seq->maskBrush()->setActive(true);
    QVERIFY(ToolController::of(seq->view())->tool() == seq->maskBrush());
    QCOMPARE(seq->view()->dragMode(), QGraphicsView::NoDrag);
    seq->maskBrush()->setActive(false);
    QVERIFY(!ToolController::of(seq->view())->tool());
    QCOMPARE(seq->view()->dragMode(), dragBefore);
    // 3D Model: the texture's corner handles, sharing the view (its hand drag stays).
    auto* model = qobject_cast<fl::ui::ModelWorkspace*>(w->workspace(QStringLiteral("model")));
    QVERIFY(model);
    auto* corners = qobject_cast<fl::ui::TextureCornerTool*>(ToolController::of(model->view())->tool());
    QVERIFY(corners);
    QVERIFY(corners->sharesTheView());
    // Aerial: editing by default, Draw Footprint while drawing; both through the controller.
    auto* aerial = aerialWs(*w);
    QVERIFY(aerial);
    QVERIFY(qobject_cast<fl::ui::FootprintEditTool*>(ToolController::of(aerial->view())->tool()));
    aerial->setDrawing(true);
    QVERIFY(qobject_cast<fl::ui::DrawFootprintTool*>(ToolController::of(aerial->view())->tool()));
    QVERIFY(aerial->isDrawing());
    aerial->setDrawing(false);
    QVERIFY(qobject_cast<fl::ui::FootprintEditTool*>(ToolController::of(aerial->view())->tool()));
    QVERIFY(!aerial->isDrawing());
  }

  void aerialEvidenceSelectorSetsTheTracer() {
    auto [w, aerial, doc] = openSampleAerial();
    QVERIFY(doc);
    QComboBox* evidence = aerial->panel()->evidence();
    QVERIFY(evidence);
    QCOMPARE(evidence->count(), 2);
    QCOMPARE(evidence->itemData(0).toString(), QStringLiteral("gabor"));
    QCOMPARE(evidence->itemData(1).toString(), QStringLiteral("learned"));
    QVERIFY(doc->tracerOptions().evidence == fl::aerial::RoadEvidence::Gabor);  // the thesis's default
    auto* m1 = aerial->panel()->findChild<QCheckBox*>(QStringLiteral("aerialModelDark"));
    QVERIFY(m1);
    QVERIFY(m1->isEnabled());
    const int undo = doc->undoStack()->count();
    evidence->setCurrentIndex(1);  // the source tree ships resources/models/roads.onnx
    QVERIFY(doc->tracerOptions().evidence == fl::aerial::RoadEvidence::Learned);
    QCOMPARE(doc->undoStack()->count(), undo + 1);
    QVERIFY(!m1->isEnabled());  // M1/M2 are the bank's road models
    // Saved with the project and read back.
    fl::io::Project project;
    doc->writeTo(project);
    fl::ui::AerialDocument reloaded;
    reloaded.readFrom(project);
    QVERIFY(reloaded.tracerOptions().evidence == fl::aerial::RoadEvidence::Learned);
    doc->undoStack()->undo();
    QVERIFY(doc->tracerOptions().evidence == fl::aerial::RoadEvidence::Gabor);
    QCOMPARE(evidence->currentIndex(), 0);
  }

 private:
  QTemporaryDir tmp_;
  QString facade_;
  fl::synth::FacadeTexture truth_;
};

QTEST_MAIN(WorkflowTest)
#include "workflow_test.moc"
