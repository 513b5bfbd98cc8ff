// UI tests of the Sequence workspace's clean step (ch. 4, editor part): real widgets driven
// with QTest under QT_QPA_PLATFORM=offscreen, on small synthetic sequences with ground truth
// (engine/synth). Each test function runs in its own process (ctest), so each makes its own
// inputs. Timings are printed, never asserted.
#include <cmath>
#include <memory>

#include <QtTest>

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QJsonArray>
#include <QJsonDocument>
#include <QJsonObject>
#include <QLabel>
#include <QListWidget>
#include <QPlainTextEdit>
#include <QPushButton>
#include <QSlider>
#include <QSpinBox>
#include <QStandardItemModel>
#include <QStatusBar>
#include <QToolButton>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/image_metrics.h"
#include "engine/synth/sequence.h"
#include "tests/ui/ui_test_util.h"
#include "ui/commands/clean_commands.h"
#include "ui/documents/autosave.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/filmstrip.h"
#include "ui/panels/mad_histogram.h"
#include "ui/panels/jobs_panel.h"
#include "ui/panels/layers_panel.h"
#include "ui/panels/log_panel.h"
#include "ui/tools/mask_brush.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/sequence_workspace.h"

using fl::ui::JobRunner;
using fl::ui::MainWindow;
using fl::ui::SequenceWorkspace;
using namespace fl::ui::test;

namespace {

// This test checks the GUI delivers the engine's result on the shared small sequence.
fl::synth::SequenceOptions synthOptions() { return smallOccludedSequence(); }


// A mosaic image moved into the synthetic truth's mosaic coordinates (integer shift).
cv::Mat toTruth(const cv::Mat& m, const cv::Point2d& shift, cv::Size size) {
  cv::Mat out;
  const cv::Matx23d T(1, 0, std::round(shift.x), 0, 1, std::round(shift.y));
  cv::warpAffine(m, out, T, size, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return out;
}

QPoint viewPoint(fl::ui::ImageView* view, const QPointF& scene) { return view->mapFromScene(scene); }

}  // namespace

class SequenceCleanTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void cleanRunsWithProgressPreviewAndBeatsMedian();
  void cleanCancelThenRunAgain();
  void maskBrushStrokeIsOneUndoStepAndFeedsClean();
  void cleanOptionsPanelChecksAndUndoes();
  void exportWritesTextureAndSidecarAtomically();
  void maskEditAndOptionsSurviveSaveAndRecovery();
  void cleanRefusesBadInput();
  void madHistogramThresholdEditsOmega();
  void likelihoodLayersShowTheEngineOutput();
  void rerunFromStage1KeepsPaintedOmega();

 private:
  const QString& seqDir();
  bool openAndLoad(MainWindow& w);
  bool runCleanAndWait(MainWindow& w);

  QTemporaryDir tmp_;
  QString seqDir_;
  fl::synth::SyntheticSequence truth_;
};

void SequenceCleanTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  fl::ui::test::initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-sequence-test"));
  seqDir_ = tmp_.filePath(QStringLiteral("seq"));
}

const QString& SequenceCleanTest::seqDir() {
  if (!QDir(seqDir_).exists()) {
    truth_ = fl::synth::generateSequence(synthOptions());
    writeFrames(seqDir_, truth_);
  }
  return seqDir_;
}

bool SequenceCleanTest::openAndLoad(MainWindow& w) {
  if (!w.openPath(seqDir())) return false;
  if (!w.waitForJobs(60000)) return false;
  return w.session()->sequence()->isLoaded();
}

// The faster classifier for the tests that need a clean result but do not measure it.
namespace {
void useFastClassifier(MainWindow& w) {
  w.sequenceWorkspace()->cleanPanel()->appearance()->setCurrentText(QStringLiteral("fb-knn"));
}
}  // namespace

bool SequenceCleanTest::runCleanAndWait(MainWindow& w) {
  return w.sequenceWorkspace()->runClean() && jobSucceeded(w, 120000);
}

void SequenceCleanTest::cleanRunsWithProgressPreviewAndBeatsMedian() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  const int stackBefore = doc->undoStack()->count();

  // The Clean button in the Options dock, as a user would.
  auto* button = w->findChild<QToolButton*>(QStringLiteral("runCleanButton"));
  QVERIFY(button);
  QVERIFY(button->isEnabled());
  QSignalSpy progress(w->jobRunner(), &JobRunner::progressChanged);
  QSignalSpy previews(w->jobRunner(), &JobRunner::previewChanged);
  // Counts shown by the workspace, seen at each preview (its slot runs before this one): a
  // fast Stage 1/2 may show them only once, just before the result lands (JobRunner delivers a
  // job's last preview then), between two polls of the loop below.
  bool sawCounts = false;
  connect(w->jobRunner(), &JobRunner::previewChanged, ws, [&]() {
    sawCounts |= ws->cleanCounts()->isVisible() && ws->cleanCounts()->text().contains(QStringLiteral(" filled, "));
  });
  // Stage text and ETA, read at each progress signal too (the workspace's slot runs first): a
  // fast Stage 1 (tens of ms) can show its text between two 5 ms polls on a loaded machine.
  bool sawStage1Text = false, sawEta = false;
  const auto readStatus = [&]() {
    sawStage1Text |= ws->cleanStatus()->text().contains(QStringLiteral("stage 1"));
    sawEta |= ws->cleanStatus()->text().contains(QStringLiteral("ETA "));
  };
  connect(w->jobRunner(), &JobRunner::progressChanged, ws, readStatus);
  QElapsedTimer t;
  t.start();
  QTest::mouseClick(button, Qt::LeftButton);
  QVERIFY(w->jobRunner()->isBusy());
  QCOMPARE(w->jobRunner()->title(), QStringLiteral("Clean"));
  QVERIFY(doc->isLocked());
  QVERIFY(!ws->action(QStringLiteral("clean"))->isEnabled());  // one job at a time
  QVERIFY(!ws->cleanPanel()->isEnabled());                     // options locked while it runs
  // Live filling: a preview layer appears in the view while the job runs.
  bool sawPreviewLayer = false;
  while (w->jobRunner()->isBusy() && t.elapsed() < 120000) {
    QTest::qWait(5);
    sawCounts |= ws->cleanCounts()->isVisible() && ws->cleanCounts()->text().contains(QStringLiteral(" filled, "));
    sawPreviewLayer |= ws->view()->hasPreview();
    readStatus();
  }
  QVERIFY(w->waitForJobs(120000));
  const double seconds = t.nsecsElapsed() * 1e-9;
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Succeeded);
  QVERIFY2(progress.count() >= 3, qPrintable(QString::number(progress.count())));
  QStringList stages;
  for (const auto& args : progress) stages << args.at(1).toString();
  QVERIFY2(stages.contains(QStringLiteral("stage 1")), qPrintable(stages.join(QLatin1Char(','))));
  QVERIFY(previews.count() >= 1);
  QVERIFY(sawPreviewLayer);
  QVERIFY(sawStage1Text);
  QVERIFY(sawEta);
  QVERIFY(sawCounts);                      // live "N filled, M left" while Stage 1/2 ran
  QVERIFY(!ws->cleanCounts()->isVisible());  // gone with the job
  QVERIFY(!ws->view()->hasPreview());  // the preview goes when the result lands

  const auto clean = doc->clean();
  QVERIFY(clean);
  QCOMPARE(doc->undoStack()->count(), stackBefore + 1);  // the whole job is ONE step
  QCOMPARE(doc->undoStack()->undoText(), QStringLiteral("Clean"));
  for (const char* key : {"median", "mad", "mask", "omega", "stage1", "clean", "source"}) {
    const fl::ui::Layer* l = doc->layer(QString::fromLatin1(key));
    QVERIFY2(l, key);
    QCOMPARE(l->image.size(), QSize(clean->result.clean.cols, clean->result.clean.rows));
  }
  QVERIFY(doc->layer(QStringLiteral("clean"))->visible);
  const auto& r = clean->result;
  QVERIFY(r.omega_pixels > 0);
  QCOMPARE(r.omega_pixels, cv::countNonZero(r.omega));
  QVERIFY(r.stage1_pixels > 0);
  QVERIFY(!clean->usedMaskEdit);
  QVERIFY(ws->cleanStatus()->text().contains(QStringLiteral("done")));
  QVERIFY(w->findChild<QLabel*>(QStringLiteral("cleanResultInfo"))->text().contains(QString::number(r.omega_pixels)));

  // Quality on the ground truth: inside Ω, the clean texture beats the median mosaic.
  const cv::Point2d shift = truth_.offset - r.mosaic.offset;
  const cv::Mat omega = toTruth(r.omega, shift, truth_.mosaic_size) & (truth_.coverage > 0);
  QVERIFY(cv::countNonZero(omega) > 200);
  const double pc = fl::maskedPsnr(toTruth(r.clean, shift, truth_.mosaic_size), truth_.facade, omega);
  const double pm = fl::maskedPsnr(toTruth(r.mosaic.median, shift, truth_.mosaic_size), truth_.facade, omega);
  qInfo("clean through the GUI (8 frames 240x160): %.2f s wall, engine total %.0f ms (mosaic %.0f, "
        "learning %.0f, stage 1 %.0f, stage 2 %.0f), applied in %.1f ms; %lld progress events, "
        "%lld previews; |Ω| %d, stage 1 %d, stage 2 %d; PSNR in Ω: clean %.2f dB, median %.2f dB",
        seconds, r.total_ms, r.mosaic_ms, r.learning_ms, r.stage1_ms, r.stage2_ms,
        w->jobRunner()->lastApplyMs(), static_cast<long long>(progress.count()),
        static_cast<long long>(previews.count()), r.omega_pixels, r.stage1_pixels, r.stage2_pixels, pc, pm);
  QVERIFY2(pc > pm + 1.0, qPrintable(QStringLiteral("clean %1 dB vs median %2 dB").arg(pc).arg(pm)));

  // Source-frame map: legend shown; hovering a timeline-filled pixel names its frame.
  QVERIFY(ws->legend()->isVisible());
  QVERIFY(!ws->legend()->pixmap().isNull());
  QCOMPARE(clean->frameColors.size(), 8);
  doc->setLayerVisible(QStringLiteral("source"), true);
  cv::Point filled(-1, -1), spatial(-1, -1);
  for (int y = 0; y < r.source_frame.rows; ++y)
    for (int x = 0; x < r.source_frame.cols; ++x) {
      const int s = r.source_frame.at<int>(y, x);
      if (s >= 0 && filled.x < 0) filled = {x, y};
      if (s == -1 && spatial.x < 0) spatial = {x, y};
    }
  QVERIFY(filled.x >= 0);
  w->action(QStringLiteral("fit"))->trigger();
  const QPointF scene(filled.x + 0.5, filled.y + 0.5);
  QTest::mouseMove(ws->view()->viewport(), viewPoint(ws->view(), scene));
  const int k = r.source_frame.at<int>(filled.y, filled.x);
  const QString name = clean->frameNames[k];
  // The view maps through its zoom: ask what is under the mapped-back point.
  const QPointF back = ws->view()->mapToScene(viewPoint(ws->view(), scene));
  const QString expected = ws->sourceTextAt(back);
  QVERIFY2(expected.startsWith(QStringLiteral("from frame")), qPrintable(expected));
  QTRY_COMPARE(ws->lastSourceText(), expected);
  QVERIFY(w->statusBar()->currentMessage().contains(QStringLiteral("frame")));
  QVERIFY(ws->sourceTextAt(scene).contains(name));
  if (spatial.x >= 0) QVERIFY(ws->sourceTextAt(QPointF(spatial.x + 0.5, spatial.y + 0.5)).contains(QStringLiteral("Stage 2")));
  QCOMPARE(ws->sourceTextAt(QPointF(-5, -5)), QString());

  // Compare: left of the split the median, right of it the clean texture.
  auto* compare = w->findChild<QCheckBox*>(QStringLiteral("compareCheck"));
  QVERIFY(compare && compare->isEnabled());
  QTest::mouseClick(compare, Qt::LeftButton, {}, QPoint(6, compare->height() / 2));
  QVERIFY(compare->isChecked());
  ws->compareSlider()->setValue(500);
  const fl::ui::Layer* cmp = doc->layer(QStringLiteral("compare"));
  QVERIFY(cmp && cmp->visible);
  const int split = qRound(cmp->image.width() * 0.5);
  cv::Point left(-1, -1), right(-1, -1);
  for (int y = 0; y < r.clean.rows; ++y)
    for (int x = 0; x < r.clean.cols; ++x) {
      if (r.clean.at<cv::Vec3b>(y, x) == r.mosaic.median.at<cv::Vec3b>(y, x)) continue;
      if (x < split - 1 && left.x < 0) left = {x, y};
      if (x > split + 1 && right.x < 0) right = {x, y};
    }
  auto bgr = [](const cv::Mat& m, cv::Point p) {
    const cv::Vec3b v = m.at<cv::Vec3b>(p);
    return QColor(v[2], v[1], v[0]).rgb();
  };
  if (left.x >= 0) QCOMPARE(cmp->image.pixel(left.x, left.y), bgr(r.mosaic.median, left));
  if (right.x >= 0) QCOMPARE(cmp->image.pixel(right.x, right.y), bgr(r.clean, right));
  QVERIFY(left.x >= 0 || right.x >= 0);
  ws->compareSlider()->setValue(0);  // all clean
  if (left.x >= 0) QCOMPARE(doc->layer(QStringLiteral("compare"))->image.pixel(left.x, left.y), bgr(r.clean, left));
  QTest::mouseClick(compare, Qt::LeftButton, {}, QPoint(6, compare->height() / 2));
  QVERIFY(!doc->layer(QStringLiteral("compare")));

  // Undo takes the clean away (and the mosaic it brought), redo brings the same images back.
  const qint64 key = doc->layer(QStringLiteral("clean"))->image.cacheKey();
  w->action(QStringLiteral("undo"))->trigger();
  QVERIFY(!doc->clean());
  QVERIFY(!doc->layer(QStringLiteral("clean")));
  QVERIFY(!doc->layer(QStringLiteral("source")));
  QVERIFY(!ws->action(QStringLiteral("exportClean"))->isEnabled());
  w->action(QStringLiteral("redo"))->trigger();
  QVERIFY(doc->clean());
  QCOMPARE(doc->layer(QStringLiteral("clean"))->image.cacheKey(), key);
}

void SequenceCleanTest::cleanCancelThenRunAgain() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  const int stackBefore = doc->undoStack()->count();
  QSignalSpy progress(w->jobRunner(), &JobRunner::progressChanged);
  // Ctrl+Shift+C through the menu bar's shortcut.
  QTest::keyClick(w.get(), Qt::Key_C, Qt::ControlModifier | Qt::ShiftModifier);
  QVERIFY(w->jobRunner()->isBusy());
  QTRY_VERIFY_WITH_TIMEOUT(progress.count() >= 1, 20000);
  QPushButton* cancel = w->jobsPanel()->cancelButton();
  QVERIFY(cancel->isEnabled());
  QTest::mouseClick(cancel, Qt::LeftButton);
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Cancelled);
  qInfo("clean cancelled: stopped %.1f ms after Cancel", w->jobRunner()->lastCancelLatencyMs());
  QVERIFY(!doc->clean());
  QVERIFY(!doc->layer(QStringLiteral("clean")));
  QCOMPARE(doc->undoStack()->count(), stackBefore);  // nothing applied
  QVERIFY(!doc->isLocked());
  QVERIFY(ws->cleanStatus()->text().contains(QStringLiteral("cancelled")));
  QVERIFY(!ws->view()->hasPreview());

  QVERIFY(ws->action(QStringLiteral("clean"))->isEnabled());
  useFastClassifier(*w);
  QVERIFY(runCleanAndWait(*w));
  QVERIFY(doc->clean());
  QCOMPARE(doc->undoStack()->count(), stackBefore + 2);  // the options edit + the clean
}

void SequenceCleanTest::maskBrushStrokeIsOneUndoStepAndFeedsClean() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  QVERIFY(!ws->action(QStringLiteral("maskBrush"))->isEnabled());  // no Ω before a mosaic
  QVERIFY(runMosaicAndWait(*w));
  const cv::Mat mad = doc->mosaic()->result.mask.clone();
  QVERIFY(!doc->hasMaskEdit());
  QCOMPARE(cv::norm(doc->effectiveOmega(), mad, cv::NORM_INF), 0.0);

  // Turn the brush on with its button; radius from the spin box.
  auto* brushButton = w->findChild<QToolButton*>(QStringLiteral("maskBrushButton"));
  QVERIFY(brushButton && brushButton->isEnabled());
  QTest::mouseClick(brushButton, Qt::LeftButton);
  QVERIFY(ws->maskBrush()->isActive());
  QVERIFY(!doc->layer(QStringLiteral("omega")));  // no edit yet: Ω is the MAD mask layer
  QVERIFY(doc->layer(QStringLiteral("mask"))->visible);
  ws->brushRadius()->setValue(5);
  QCOMPARE(ws->maskBrush()->radius(), 5);

  // A stroke across a part of the mosaic where Ω is empty (the sky at the top).
  fl::ui::ImageView* view = ws->view();
  w->action(QStringLiteral("fit"))->trigger();
  const int y = 12;
  int x0 = -1;
  for (int x = 20; x < mad.cols - 60 && x0 < 0; ++x) {
    if (cv::countNonZero(mad(cv::Rect(x - 8, y - 8, 60, 17))) == 0 &&
        doc->mosaic()->result.coverage.at<uchar>(y, x) > 0)
      x0 = x;
  }
  QVERIFY2(x0 >= 0, "a stretch of mosaic outside Ω");
  const int before = cv::countNonZero(mad);
  const int stack = doc->undoStack()->count();
  QTest::mousePress(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(x0, y)));
  for (int i = 1; i <= 8; ++i) QTest::mouseMove(view->viewport(), viewPoint(view, QPointF(x0 + 5 * i, y)));
  // Live: the document already holds the painted pixels while the button is down.
  QVERIFY(ws->maskBrush()->isStroking());
  QVERIFY(doc->hasMaskEdit());
  QCOMPARE(doc->maskEdit().at<uchar>(y, x0 + 20), uchar(255));
  {
    const QPointF mapped = view->mapToScene(viewPoint(view, QPointF(x0 + 20, y)));
    QVERIFY(doc->layer(QStringLiteral("omega"))->visible);
    const QImage& overlay = doc->layer(QStringLiteral("omega"))->image;
    QVERIFY(qAlpha(overlay.pixel(int(mapped.x()), int(mapped.y()))) > 0);  // shown live
  }
  QTest::mouseRelease(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(x0 + 40, y)));
  QVERIFY(!ws->maskBrush()->isStroking());
  QCOMPARE(doc->undoStack()->count(), stack + 1);  // one stroke = one step
  QCOMPARE(doc->undoStack()->undoText(), QStringLiteral("Paint Ω"));
  const cv::Mat afterPaint = doc->maskEdit().clone();
  const int painted = cv::countNonZero(afterPaint) - before;
  QVERIFY2(painted > 100, qPrintable(QString::number(painted)));
  cv::Mat outside;
  cv::bitwise_and(afterPaint, ~mad, outside);
  QCOMPARE(cv::countNonZero(outside), painted);  // only added pixels changed

  // Undo restores the exact previous Ω (here: no edit, the MAD mask); redo the exact stroke.
  w->action(QStringLiteral("undo"))->trigger();
  QVERIFY(!doc->hasMaskEdit());
  QVERIFY(!doc->layer(QStringLiteral("omega")));
  QCOMPARE(cv::norm(doc->effectiveOmega(), mad, cv::NORM_INF), 0.0);
  w->action(QStringLiteral("redo"))->trigger();
  QCOMPARE(cv::norm(doc->maskEdit(), afterPaint, cv::NORM_INF), 0.0);

  // Right button erases (the other mode); undo gives back exactly the painted mask.
  QTest::mousePress(view->viewport(), Qt::RightButton, {}, viewPoint(view, QPointF(x0 + 10, y)));
  QTest::mouseMove(view->viewport(), viewPoint(view, QPointF(x0 + 20, y)));
  QTest::mouseRelease(view->viewport(), Qt::RightButton, {}, viewPoint(view, QPointF(x0 + 20, y)));
  QCOMPARE(doc->undoStack()->undoText(), QStringLiteral("Erase from Ω"));
  QCOMPARE(doc->maskEdit().at<uchar>(y, x0 + 15), uchar(0));
  QVERIFY(cv::countNonZero(doc->maskEdit()) < cv::countNonZero(afterPaint));
  w->action(QStringLiteral("undo"))->trigger();
  QCOMPARE(cv::norm(doc->maskEdit(), afterPaint, cv::NORM_INF), 0.0);
  // [ and ] change the radius while the brush is active.
  view->setFocus();
  QTest::keyClick(view, Qt::Key_BracketRight);
  QCOMPARE(ws->brushRadius()->value(), 6);

  // Clean uses the edited Ω: the job's Ω is exactly the painted mask.
  useFastClassifier(*w);
  QVERIFY(runCleanAndWait(*w));
  QVERIFY(!ws->maskBrush()->isActive());  // Clean turns the brush off
  const auto clean = doc->clean();
  QVERIFY(clean && clean->usedMaskEdit);
  QCOMPARE(clean->result.omega.size(), afterPaint.size());
  QCOMPARE(cv::norm(clean->result.omega, afterPaint, cv::NORM_INF), 0.0);
  // The painted sky pixels were filled from the timeline or spatially, not left as median.
  QVERIFY(clean->result.source_frame.at<int>(y, x0 + 20) != -3);

  // Reset Ω is one undoable step back to the MAD mask.
  auto* reset = w->findChild<QPushButton*>(QStringLiteral("maskReset"));
  QVERIFY(reset && reset->isEnabled());
  QTest::mouseClick(reset, Qt::LeftButton);
  QVERIFY(!doc->hasMaskEdit());
  w->action(QStringLiteral("undo"))->trigger();
  QCOMPARE(cv::norm(doc->maskEdit(), afterPaint, cv::NORM_INF), 0.0);
}

void SequenceCleanTest::cleanOptionsPanelChecksAndUndoes() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  auto* doc = w->session()->sequence();
  fl::ui::CleanOptionsPanel* panel = w->sequenceWorkspace()->cleanPanel();
  QCOMPARE(panel->appearance()->currentText(), QStringLiteral("fb-svm"));
  QCOMPARE(panel->patch()->value(), 11);
  QCOMPARE(panel->stage2Patch()->value(), 21);
  QCOMPARE(panel->tauMotion()->value(), 0.1);
  QCOMPARE(panel->tMotion()->value(), 0.85);
  const int stack = doc->undoStack()->count();

  panel->appearance()->setCurrentText(QStringLiteral("pca-knn"));
  QCOMPARE(doc->cleanOptions().appearance, std::string("pca-knn"));
  // Spin box steps keep the patch odd; a typed even value is refused by Check().
  panel->patch()->setFocus();
  QTest::keyClick(panel->patch(), Qt::Key_Up);
  QCOMPARE(doc->cleanOptions().patch, 13);
  panel->patch()->setValue(12);
  QVERIFY(!panel->errorLabel()->isHidden());
  QVERIFY2(panel->errorLabel()->text().contains(QStringLiteral("patch")), qPrintable(panel->errorLabel()->text()));
  QCOMPARE(doc->cleanOptions().patch, 13);  // the last valid value stays
  panel->patch()->setValue(15);
  QVERIFY(panel->errorLabel()->isHidden());
  panel->seed()->setValue(42);
  QCOMPARE(doc->cleanOptions().seed, std::uint64_t(42));
  // Successive edits merge into one undo step that restores the defaults.
  QCOMPARE(doc->undoStack()->count(), stack + 1);
  w->action(QStringLiteral("undo"))->trigger();
  QCOMPARE(doc->cleanOptions().appearance, std::string("fb-svm"));
  QCOMPARE(doc->cleanOptions().patch, 11);
  QCOMPARE(doc->cleanOptions().seed, std::uint64_t(0));
  QCOMPARE(panel->appearance()->currentText(), QStringLiteral("fb-svm"));
  QCOMPARE(panel->patch()->value(), 11);
}

void SequenceCleanTest::exportWritesTextureAndSidecarAtomically() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  // Nothing to export before a clean.
  QVERIFY(!ws->action(QStringLiteral("exportClean"))->isEnabled());
  const QString out = tmp_.filePath(QStringLiteral("out"));
  QDir().mkpath(out);
  QVERIFY(!ws->exportClean(out + QStringLiteral("/early.png")));
  QVERIFY(w->lastError().contains(QStringLiteral("Clean first")));
  QVERIFY(!QFile::exists(out + QStringLiteral("/early.png")));

  useFastClassifier(*w);
  QVERIFY(runCleanAndWait(*w));
  const auto clean = doc->clean();
  QVERIFY(ws->action(QStringLiteral("exportClean"))->isEnabled());
  const QString png = out + QStringLiteral("/texture.png");
  QVERIFY(ws->exportClean(png));
  QVERIFY(jobSucceeded(*w, 30000));
  const cv::Mat read = cv::imread(png.toStdString(), cv::IMREAD_COLOR);
  QCOMPARE(read.size(), clean->result.clean.size());
  QCOMPARE(cv::norm(read, clean->result.clean, cv::NORM_INF), 0.0);  // lossless
  QFile side(out + QStringLiteral("/texture.json"));
  QVERIFY(side.open(QIODevice::ReadOnly));
  const QJsonObject j = QJsonDocument::fromJson(side.readAll()).object();
  QCOMPARE(j.value(QStringLiteral("image")).toString(), QStringLiteral("texture.png"));
  QCOMPARE(j.value(QStringLiteral("frames")).toArray().size(), 8);
  QCOMPARE(j.value(QStringLiteral("frames")).toArray().at(0).toObject().value(QStringLiteral("H")).toArray().size(), 9);
  QCOMPARE(j.value(QStringLiteral("counts")).toObject().value(QStringLiteral("omega_pixels")).toInt(),
           clean->result.omega_pixels);
  QCOMPARE(j.value(QStringLiteral("options")).toObject().value(QStringLiteral("appearance")).toString(),
           QStringLiteral("fb-knn"));
  QCOMPARE(j.value(QStringLiteral("mask_edited")).toBool(), false);
  // TIFF too.
  QVERIFY(ws->exportClean(out + QStringLiteral("/texture.tif")));
  QVERIFY(w->waitForJobs(30000));
  QCOMPARE(cv::norm(cv::imread((out + QStringLiteral("/texture.tif")).toStdString(), cv::IMREAD_COLOR),
                    clean->result.clean, cv::NORM_INF), 0.0);

  // A bad file type is refused before anything is written.
  QVERIFY(!ws->exportClean(out + QStringLiteral("/texture.jpg")));
  QVERIFY(w->lastError().contains(QStringLiteral(".png")));
  // A "folder" that is a file: the job fails with a message, nothing is left behind.
  {
    QFile file(out + QStringLiteral("/plainfile"));
    QVERIFY(file.open(QIODevice::WriteOnly));
    file.write("x");
  }
  const QString missing = out + QStringLiteral("/plainfile/t.png");
  QVERIFY(ws->exportClean(missing));
  QVERIFY(w->waitForJobs(30000));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Failed);
  QVERIFY2(w->lastError().contains(QStringLiteral("t.png")), qPrintable(w->lastError()));
  QVERIFY(!QFile::exists(missing));
  // An existing export survives a failed one over it: the sidecar path is a folder here, so the
  // sidecar cannot be written; the old texture stays and no temporary file is left.
  const QByteArray oldPng = [&] { QFile f(png); f.open(QIODevice::ReadOnly); return f.readAll(); }();
  QVERIFY(QDir().mkpath(out + QStringLiteral("/blocked.json")));
  QFile::copy(png, out + QStringLiteral("/blocked.png"));
  QVERIFY(ws->exportClean(out + QStringLiteral("/blocked.png")));
  QVERIFY(w->waitForJobs(30000));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Failed);
  QFile kept(out + QStringLiteral("/blocked.png"));
  QVERIFY(kept.open(QIODevice::ReadOnly));
  QCOMPARE(kept.readAll(), oldPng);
  const QStringList left = QDir(out).entryList(QDir::Files | QDir::Hidden);
  for (const QString& f : left) QVERIFY2(!f.contains(QStringLiteral("tmp")), qPrintable(left.join(QLatin1Char(' '))));
  QCOMPARE(doc->clean(), clean);  // the document is untouched by exports
}

void SequenceCleanTest::maskEditAndOptionsSurviveSaveAndRecovery() {
  const QString project = tmp_.filePath(QStringLiteral("mask.facadelab"));
  const QString autosave = fl::ui::Autosaver::autosavePathFor(QFileInfo(project).absoluteFilePath());
  cv::Mat painted;
  {
    auto w = makeWindow();
    QVERIFY(openAndLoad(*w));
    QVERIFY(runMosaicAndWait(*w));
    SequenceWorkspace* ws = w->sequenceWorkspace();
    auto* doc = w->session()->sequence();
    ws->cleanPanel()->appearance()->setCurrentText(QStringLiteral("ssd"));
    ws->cleanPanel()->tMotion()->setValue(0.7);
    ws->action(QStringLiteral("maskBrush"))->trigger();
    QVERIFY(ws->maskBrush()->isActive());
    fl::ui::ImageView* view = ws->view();
    const QSize s(doc->mosaic()->result.median.cols, doc->mosaic()->result.median.rows);
    QTest::mousePress(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(s.width() / 3, 10)));
    QTest::mouseMove(view->viewport(), viewPoint(view, QPointF(s.width() / 2, 12)));
    QTest::mouseRelease(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(s.width() / 2, 12)));
    QVERIFY(doc->hasMaskEdit());
    painted = doc->maskEdit().clone();
    QVERIFY(w->saveProjectAs(project));
  }
  // The project holds the options and the mask (lossless); a future field inside the clean
  // options survives a load/save cycle.
  QFile f(project);
  QVERIFY(f.open(QIODevice::ReadOnly));
  QJsonObject json = QJsonDocument::fromJson(f.readAll()).object();
  f.close();
  QJsonObject options = json.value(QStringLiteral("options")).toObject();
  QJsonObject cleanOpts = options.value(QStringLiteral("clean")).toObject();
  QCOMPARE(cleanOpts.value(QStringLiteral("appearance")).toString(), QStringLiteral("ssd"));
  cleanOpts.insert(QStringLiteral("future_knob"), 7);
  options.insert(QStringLiteral("clean"), cleanOpts);
  json.insert(QStringLiteral("options"), options);
  QVERIFY(json.value(QStringLiteral("corrections")).toObject().value(QStringLiteral("sequence")).toObject().contains(QStringLiteral("mask_edit")));
  QVERIFY(f.open(QIODevice::WriteOnly | QIODevice::Truncate));
  f.write(QJsonDocument(json).toJson());
  f.close();
  {
    auto o = testOptions();
    o.autosaveIntervalMs = 200;
    auto w = makeWindow(o);
    QVERIFY(openAndWait(*w, project));
    auto* doc = w->session()->sequence();
    QCOMPARE(doc->cleanOptions().appearance, std::string("ssd"));
    QCOMPARE(doc->cleanOptions().T_motion, 0.7);
    QCOMPARE(w->sequenceWorkspace()->cleanPanel()->appearance()->currentText(), QStringLiteral("ssd"));
    QVERIFY(doc->hasMaskEdit());
    QCOMPARE(cv::norm(doc->maskEdit(), painted, cv::NORM_INF), 0.0);
    QVERIFY(!w->isWindowModified());
    // Erase part of it, then "crash" after the autosave.
    QVERIFY(runMosaicAndWait(*w));
    SequenceWorkspace* ws = w->sequenceWorkspace();
    ws->maskBrush()->setMode(fl::ui::MaskBrushTool::Mode::Erase);
    ws->action(QStringLiteral("maskBrush"))->trigger();
    fl::ui::ImageView* view = ws->view();
    const QPointF p(painted.cols / 3 + 20, 10);
    // The mosaic above was autosaved already: wait for the save that holds the stroke.
    QSignalSpy saved(w->autosaver(), &fl::ui::Autosaver::autosaved);
    QTest::mousePress(view->viewport(), Qt::LeftButton, {}, viewPoint(view, p));
    QTest::mouseRelease(view->viewport(), Qt::LeftButton, {}, viewPoint(view, p));
    QVERIFY(cv::countNonZero(doc->maskEdit()) < cv::countNonZero(painted));
    painted = doc->maskEdit().clone();
    QTRY_VERIFY_WITH_TIMEOUT(saved.count() >= 1, 5000);
    QVERIFY(QFile::exists(autosave));
  }
  auto w = makeWindow(recoveringOptions());
  QVERIFY(openAndWait(*w, project));
  auto* doc = w->session()->sequence();
  QVERIFY(doc->hasMaskEdit());
  QCOMPARE(cv::norm(doc->maskEdit(), painted, cv::NORM_INF), 0.0);  // the recovered erase
  QCOMPARE(doc->cleanOptions().appearance, std::string("ssd"));
  QVERIFY(w->saveProject());
  QVERIFY(f.open(QIODevice::ReadOnly));
  QVERIFY(f.readAll().contains("future_knob"));
  f.close();
  QVERIFY(w->close());
}

void SequenceCleanTest::cleanRefusesBadInput() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  // Only 2 frames included: a clear message, no job.
  fl::ui::Filmstrip* strip = ws->filmstrip();
  for (int row = 2; row < doc->frameCount(); ++row) {
    strip->setFocus();
    strip->setCurrentIndex(strip->model()->index(row, 0));
    QTest::keyClick(strip, Qt::Key_Space);
  }
  QCOMPARE(doc->includedCount(), 2);
  QVERIFY(!ws->action(QStringLiteral("clean"))->isEnabled());
  QVERIFY(!ws->runClean());
  QVERIFY2(w->lastError().contains(QStringLiteral("at least 3 frames")), qPrintable(w->lastError()));
  QVERIFY(!w->jobRunner()->isBusy());
  for (int i = 0; i < doc->frameCount() - 2; ++i) w->action(QStringLiteral("undo"))->trigger();
  QCOMPARE(doc->includedCount(), doc->frameCount());

  // A mask edit that does not fit the mosaic (from another registration): refused with advice.
  QVERIFY(runMosaicAndWait(*w));
  doc->undoStack()->push(new fl::ui::SetMaskEditCommand(doc, cv::Mat(10, 10, CV_8U, cv::Scalar(255)),
                                                        QStringLiteral("test edit")));
  QVERIFY(!ws->runClean());
  QVERIFY2(w->lastError().contains(QStringLiteral("Reset")), qPrintable(w->lastError()));
  QVERIFY(!doc->clean());
}

void SequenceCleanTest::madHistogramThresholdEditsOmega() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  fl::ui::MadHistogram* hist = ws->madHistogram();
  QVERIFY(!hist->hasData());
  QVERIFY(runMosaicAndWait(*w));
  QVERIFY(hist->hasData());
  const auto& m = doc->mosaic()->result;
  QCOMPARE(hist->threshold(), m.mad_threshold);
  const cv::Mat mad = m.mask.clone();
  const int stack = doc->undoStack()->count();
  // Drag the threshold line to the right: a stricter threshold, a smaller Ω.
  const int x0 = hist->xOf(m.mad_threshold), x1 = hist->xOf(m.mad_threshold * 2.0);
  QVERIFY(x1 > x0);
  const int yMid = hist->height() / 2;
  QTest::mousePress(hist, Qt::LeftButton, {}, QPoint(x0, yMid));
  QTest::mouseMove(hist, QPoint((x0 + x1) / 2, yMid));
  QCOMPARE(doc->undoStack()->count(), stack);  // nothing until the release
  QTest::mouseRelease(hist, Qt::LeftButton, {}, QPoint(x1, yMid));
  QCOMPARE(doc->undoStack()->count(), stack + 1);
  QVERIFY(doc->undoStack()->undoText().startsWith(QStringLiteral("Ω threshold")));
  QVERIFY(doc->hasMaskEdit());
  const int before = cv::countNonZero(mad), after = cv::countNonZero(doc->maskEdit());
  qInfo("Ω at the mean MAD threshold %.1f: %d px; dragged to %.1f: %d px", m.mad_threshold, before,
        hist->threshold(), after);
  QVERIFY(after < before);
  QVERIFY(after > 0);
  QVERIFY(hist->countAbove(hist->threshold()) < hist->countAbove(m.mad_threshold));
  QVERIFY(doc->layer(QStringLiteral("omega")) && doc->layer(QStringLiteral("omega"))->visible);
  // Undo: back to exactly the MAD mask.
  w->action(QStringLiteral("undo"))->trigger();
  QVERIFY(!doc->hasMaskEdit());
  QCOMPARE(cv::norm(doc->effectiveOmega(), mad, cv::NORM_INF), 0.0);
}

QTEST_MAIN(SequenceCleanTest)
#include "sequence_clean_test.moc"

namespace {
// The layer list's row of `key`, or null.
QListWidgetItem* layerRow(MainWindow& w, const QString& key) {
  QListWidget* list = w.layersPanel()->list();
  for (int i = 0; i < list->count(); ++i)
    if (list->item(i)->data(Qt::UserRole).toString() == key) return list->item(i);
  return nullptr;
}
}  // namespace

// §4.2 / Fig. 4.11: B = p_motion · p_app, p_app and p_motion are layers in the layer list,
// B appears live while the job runs, and the layers are the engine's maps.
void SequenceCleanTest::likelihoodLayersShowTheEngineOutput() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  // The default FB+SVM: it tells the car from the facade (engine test LikelihoodMaps.*).
  QCOMPARE(ws->cleanPanel()->appearance()->currentText(), QStringLiteral("fb-svm"));
  auto* button = w->findChild<QToolButton*>(QStringLiteral("runCleanButton"));
  QTest::mouseClick(button, Qt::LeftButton);
  QVERIFY(w->jobRunner()->isBusy());
  bool sawLive = false, liveInList = false;
  QElapsedTimer t;
  t.start();
  while (w->jobRunner()->isBusy() && t.elapsed() < 120000) {
    QTest::qWait(5);
    if (const fl::ui::Layer* l = doc->layer(QStringLiteral("likelihood_live")); l && !l->image.isNull()) {
      sawLive = true;
      liveInList |= layerRow(*w, QStringLiteral("likelihood_live")) != nullptr;
    }
  }
  QVERIFY(jobSucceeded(*w, 120000));
  QVERIFY(sawLive);      // before Stage 1 ended, the B map was a layer
  QVERIFY(liveInList);
  QVERIFY(!doc->layer(QStringLiteral("likelihood_live")));  // replaced by the result's layers
  const auto clean = doc->clean();
  QVERIFY(clean);
  const auto& L = clean->result.likelihood;
  QVERIFY(!L.empty());
  const struct {
    const char* key;
    const cv::Mat* map;
  } layers[] = {{"likelihood", &L.building}, {"papp", &L.app}, {"pmotion", &L.motion}};
  for (const auto& k : layers) {
    const fl::ui::Layer* l = doc->layer(QString::fromLatin1(k.key));
    QVERIFY2(l, k.key);
    QVERIFY2(layerRow(*w, QString::fromLatin1(k.key)), k.key);  // in the layer list
    QCOMPARE(l->image.size(), QSize(clean->result.clean.cols, clean->result.clean.rows));
    // The layer's pixels are the engine map's Fig. 4.11 colours, everywhere.
    const cv::Mat vis = fl::inpaint::likelihoodVisualization(*k.map);
    int diff = 0;
    for (int y = 0; y < vis.rows; ++y)
      for (int x = 0; x < vis.cols; ++x) {
        const cv::Vec3b v = vis.at<cv::Vec3b>(y, x);
        if (QColor(l->image.pixel(x, y)).rgb() != QColor(v[2], v[1], v[0]).rgb()) ++diff;
      }
    QVERIFY2(diff == 0, qPrintable(QStringLiteral("%1: %2 pixels differ").arg(QLatin1String(k.key)).arg(diff)));
    double lo = 0, hi = 0;
    cv::minMaxLoc(*k.map, &lo, &hi, nullptr, nullptr, *k.map >= 0);
    QVERIFY2(hi - lo > 0.3, k.key);  // not a flat image
  }
  // The engine's B is p_motion · p_app and separates seen facade from never-seen pixels.
  QVERIFY(cv::norm(L.app.mul(L.motion), L.building, cv::NORM_INF, L.building >= 0) < 1e-4);
  const cv::Point2d shift = truth_.offset - clean->result.mosaic.offset;
  cv::Mat B;
  cv::warpAffine(L.building, B, cv::Matx23d(1, 0, std::round(shift.x), 0, 1, std::round(shift.y)),
                 truth_.mosaic_size, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar::all(-1));
  const cv::Mat always = (truth_.occlusion_count == truth_.coverage) & (truth_.coverage > 0) & (B >= 0);
  const cv::Mat never = (truth_.occlusion_count == 0) & (truth_.coverage > 0) & (B >= 0);
  QVERIFY(cv::countNonZero(always) > 1000 && cv::countNonZero(never) > 50);
  const double ba = cv::mean(B, always)[0], bn = cv::mean(B, never)[0];
  qInfo("likelihood layers: stride %d, %d centres, %d evaluations in %.0f ms; mean B always seen %.3f, "
        "never seen %.3f", L.stride, L.centres, L.evaluations, clean->result.likelihood_map_ms, ba, bn);
  QVERIFY2(ba > bn + 0.3, qPrintable(QStringLiteral("%1 vs %2").arg(ba).arg(bn)));

  // Shown from the layer list like any layer.
  QListWidgetItem* row = layerRow(*w, QStringLiteral("likelihood"));
  QCOMPARE(row->checkState(), Qt::Unchecked);
  row->setCheckState(Qt::Checked);
  QVERIFY(ws->view()->layerItem(QStringLiteral("likelihood"))->isVisible());
  w->grab().save(QDir::tempPath() + QStringLiteral("/shots-sequence-likelihood.png"));
}

// Paint Ω, re-run from Stage 1: the painted pixels stay in Ω and are filled, the registration
// is the cached one (no matching / bundle adjustment / warping stage, same homographies).
void SequenceCleanTest::rerunFromStage1KeepsPaintedOmega() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w));
  SequenceWorkspace* ws = w->sequenceWorkspace();
  auto* doc = w->session()->sequence();
  useFastClassifier(*w);
  QComboBox* from = ws->rerunFrom();
  QVERIFY(from);
  const int stage1Index = from->findData(QStringLiteral("stage1"));
  QVERIFY(stage1Index > 0);
  auto* model = qobject_cast<QStandardItemModel*>(from->model());
  QVERIFY(model && !model->item(stage1Index)->isEnabled());  // nothing cached yet
  QVERIFY(runCleanAndWait(*w));
  QVERIFY(doc->cleanCache());
  QVERIFY(model->item(stage1Index)->isEnabled());
  const auto first = doc->clean();
  const cv::Mat omega0 = first->result.omega.clone();

  // Paint with the brush where Ω is empty and every frame saw the facade.
  QTest::mouseClick(w->findChild<QToolButton*>(QStringLiteral("maskBrushButton")), Qt::LeftButton);
  QVERIFY(ws->maskBrush()->isActive());
  ws->brushRadius()->setValue(5);
  fl::ui::ImageView* view = ws->view();
  w->action(QStringLiteral("fit"))->trigger();
  const cv::Point2d toTruthShift = truth_.offset - first->result.mosaic.offset;
  cv::Mat always = toTruth(((truth_.occlusion_count == truth_.coverage) & (truth_.coverage > 0)),
                           -toTruthShift, omega0.size());
  int x0 = -1, y0 = -1;
  for (int y = 20; y + 20 < omega0.rows && x0 < 0; y += 4)
    for (int x = 20; x + 70 < omega0.cols && x0 < 0; x += 2) {
      const cv::Rect r(x - 10, y - 10, 70, 21);
      if (cv::countNonZero(omega0(r)) == 0 && cv::countNonZero(always(r)) == r.area()) {
        x0 = x;
        y0 = y;
      }
    }
  QVERIFY2(x0 >= 0, "a stretch of seen facade outside Ω");
  QTest::mousePress(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(x0, y0)));
  for (int i = 1; i <= 8; ++i) QTest::mouseMove(view->viewport(), viewPoint(view, QPointF(x0 + 5 * i, y0)));
  QTest::mouseRelease(view->viewport(), Qt::LeftButton, {}, viewPoint(view, QPointF(x0 + 40, y0)));
  QVERIFY(doc->hasMaskEdit());
  const cv::Mat painted = doc->maskEdit() & ~omega0;
  const int n = cv::countNonZero(painted);
  QVERIFY2(n > 100, qPrintable(QString::number(n)));

  // Re-run from Stage 1 with the Run-from box and the Clean button.
  from->setCurrentIndex(stage1Index);
  auto* button = w->findChild<QToolButton*>(QStringLiteral("runCleanButton"));
  QVERIFY(button->text().contains(QStringLiteral("Stage 1")));
  QSignalSpy progress(w->jobRunner(), &JobRunner::progressChanged);
  QTest::mouseClick(button, Qt::LeftButton);
  QVERIFY(jobSucceeded(*w, 120000));
  QStringList stages;
  for (const auto& args : progress) stages << args.at(1).toString();
  stages.removeDuplicates();
  qInfo("re-run from Stage 1, stages: %s", qPrintable(stages.join(QStringLiteral(", "))));
  for (const char* s : {"matching", "refining", "bundle adjustment", "warping", "median", "learning"})
    QVERIFY2(!stages.contains(QString::fromLatin1(s)), s);
  QVERIFY(stages.contains(QStringLiteral("stage 1")));
  QVERIFY(w->logPanel()->toPlainText().contains(QStringLiteral("re-run from Stage 1: reusing the cached registration")));
  QVERIFY(ws->cleanStatus()->text().contains(QStringLiteral("reused: registration")));

  const auto second = doc->clean();
  QVERIFY(second && second != first);
  const auto& r = second->result;
  QVERIFY(r.started_from == fl::pipeline::CleanStage::Stage1);
  QVERIFY(second->usedMaskEdit);
  QCOMPARE(r.mosaic_ms, 0.0);
  for (std::size_t t = 0; t < r.mosaic.frames.size(); ++t)
    QCOMPARE(cv::norm(cv::Mat(r.mosaic.frames[t].to_mosaic), cv::Mat(first->result.mosaic.frames[t].to_mosaic)), 0.0);
  QCOMPARE(cv::countNonZero(painted & ~r.omega), 0);  // the painted pixels stayed in Ω
  const int fromFrames = cv::countNonZero(painted & (r.source_frame >= 0));
  const int median = cv::countNonZero(painted & (r.source_frame == fl::inpaint::kSourceMedian));
  qInfo("painted %d px: %d filled from the timeline, %d median", n, fromFrames, median);
  QCOMPARE(median, 0);
  QVERIFY(fromFrames >= n * 9 / 10);
  // Still one undo step; undo brings the first clean back, the painted Ω stays.
  w->action(QStringLiteral("undo"))->trigger();
  QCOMPARE(doc->clean(), first);
  QVERIFY(doc->hasMaskEdit());
}
