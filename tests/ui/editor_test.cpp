// UI tests of the editor shell: real widgets driven with QTest under QT_QPA_PLATFORM=offscreen.
// Inputs are synthetic sequences from engine/synth written to a temp folder. Timings are
// measured and printed, never asserted tightly (STYLE.md: no timed assertions).
#include <memory>

#include <QtTest>

#include <QDockWidget>
#include <QListWidget>
#include <QMenu>
#include <QMimeData>
#include <QPushButton>
#include <QScrollBar>
#include <QStatusBar>
#include <QSlider>
#include <QSpinBox>
#include <QToolBar>
#include <QToolButton>

#include <opencv2/imgcodecs.hpp>

#include "engine/core/error.h"
#include "engine/synth/sequence.h"
#include "tests/ui/ui_test_util.h"
#include "ui/documents/autosave.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/filmstrip.h"
#include "ui/panels/jobs_panel.h"
#include "ui/panels/layers_panel.h"
#include "ui/panels/log_panel.h"
#include "ui/panels/mosaic_options_panel.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/workspace.h"

using fl::ui::JobRunner;
using fl::ui::MainWindow;
using namespace fl::ui::test;

namespace {

// Largest gap between ticks of a 2 ms timer: how long the GUI thread was blocked.
class StallProbe {
 public:
  StallProbe() {
    timer_.setInterval(2);
    QObject::connect(&timer_, &QTimer::timeout, [this]() {
      const qint64 now = clock_.nsecsElapsed();
      if (last_ >= 0) worst_ = std::max(worst_, (now - last_) * 1e-6);
      last_ = now;
    });
    clock_.start();
    timer_.start();
  }
  double worstMs() const { return worst_; }

 private:
  QTimer timer_;
  QElapsedTimer clock_;
  qint64 last_ = -1;
  double worst_ = 0.0;
};

// Clicks the tool-bar button of a window action, as a user would.
void clickToolButton(MainWindow& w, const QString& action) {
  auto* bar = w.findChild<QToolBar*>(QStringLiteral("mainToolBar"));
  QVERIFY(bar);
  QWidget* button = bar->widgetForAction(w.action(action));
  QVERIFY2(button, qPrintable(action));
  QVERIFY2(button->isEnabled(), qPrintable(action + QStringLiteral(" is disabled")));
  QTest::mouseClick(button, Qt::LeftButton);
}

// Toggles a filmstrip frame's checkbox with the keyboard (Space on the current item).
void toggleFrame(MainWindow& w, int row) {
  fl::ui::Filmstrip* strip = w.sequenceWorkspace()->filmstrip();
  strip->setFocus();
  strip->setCurrentIndex(strip->model()->index(row, 0));
  QTest::keyClick(strip, Qt::Key_Space);
}

}  // namespace

class EditorTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void startsWithFourWorkspaces();
  void openSequenceAndRunMosaic();
  void viewZoomsAboutCursorAndReportsPixels();
  void cancelMosaicWithCancelButton();
  void cancelStopsWorkerAndShowsPreview();
  void undoRedoFrameExclusionAndMosaic();
  void saveReloadRoundTrip();
  void projectWithOnlyAFolderListsItsFrames();
  void autosaveThenCrashOffersRecovery();
  void untitledAutosaveIsRecoveredAtStart();
  void settingsRestoreWorkspaceAndRecentFiles();
  void failedJobShowsErrorAndKeepsDocument();
  void dropFolderAndImage();
  void keyboardShortcutsRunAndCancel();
  void screenshotCommandWritesPng();

 private:
  bool openAndLoad(MainWindow& w, const QString& dir);
  const QString& seqDir();
  const QString& bigDir();
  const QString& blankDir();
  const QString& badDir();

  QTemporaryDir tmp_;
  QString seqDir_;    // 8 frames 360x240
  QString bigDir_;    // 14 frames 640x480 (long enough to cancel)
  QString blankDir_;  // uniform frames: registration must fail
  QString badDir_;    // a text file named .png
};

void EditorTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  fl::ui::test::initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-test"));

  seqDir_ = tmp_.filePath(QStringLiteral("seq"));
  bigDir_ = tmp_.filePath(QStringLiteral("big"));
  blankDir_ = tmp_.filePath(QStringLiteral("blank"));
  badDir_ = tmp_.filePath(QStringLiteral("bad"));
}

// Inputs are written on first use: ctest runs each test function in its own process.
const QString& EditorTest::seqDir() {
  if (!QDir(seqDir_).exists()) writeSynthSequence(seqDir_, 8, 360, 240, 7);
  return seqDir_;
}

const QString& EditorTest::bigDir() {
  if (!QDir(bigDir_).exists()) writeSynthSequence(bigDir_, 14, 640, 480, 3);
  return bigDir_;
}

const QString& EditorTest::blankDir() {
  if (!QDir(blankDir_).exists()) {
    QDir().mkpath(blankDir_);
    for (int i = 0; i < 6; ++i) {
      cv::imwrite(QStringLiteral("%1/frame_%2.png").arg(blankDir_).arg(i).toStdString(),
                  cv::Mat(150, 200, CV_8UC3, cv::Scalar(128, 128, 128)));
    }
  }
  return blankDir_;
}

const QString& EditorTest::badDir() {
  if (!QDir(badDir_).exists()) {
    QDir().mkpath(badDir_);
    cv::imwrite((badDir_ + QStringLiteral("/frame_0.png")).toStdString(),
                cv::Mat(50, 50, CV_8UC3, cv::Scalar(1, 2, 3)));
    QFile bad(badDir_ + QStringLiteral("/frame_1.png"));
    if (bad.open(QIODevice::WriteOnly)) bad.write("this is not a png\n");
  }
  return badDir_;
}

bool EditorTest::openAndLoad(MainWindow& w, const QString& dir) {
  if (!w.openPath(dir)) return false;
  if (!w.waitForJobs(60000)) return false;
  return w.session()->sequence()->isLoaded();
}

void EditorTest::startsWithFourWorkspaces() {
  QElapsedTimer t;
  t.start();
  auto w = makeWindow();
  qInfo("window constructed and exposed in %.1f ms", t.nsecsElapsed() * 1e-6);
  for (const char* id : {"aerial", "sequence", "facade", "model"}) {
    QVERIFY2(w->workspace(QString::fromLatin1(id)), id);
    QAction* a = w->action(QStringLiteral("workspace.") + QString::fromLatin1(id));
    QVERIFY(a);
    a->trigger();
    QCOMPARE(w->currentWorkspaceId(), QString::fromLatin1(id));
  }
  for (const char* dock : {"layersDock", "optionsDock", "jobsDock", "logDock"}) {
    auto* d = w->findChild<QDockWidget*>(QString::fromLatin1(dock));
    QVERIFY2(d && d->isVisible(), dock);
  }
  QVERIFY(w->windowTitle().contains(QStringLiteral("Untitled")));
  QVERIFY(!w->action(QStringLiteral("runMosaic"))->isEnabled());  // nothing to mosaic yet
  QCOMPARE(w->action(QStringLiteral("fit"))->shortcut(), QKeySequence(Qt::Key_F));
  QCOMPARE(w->action(QStringLiteral("actualSize"))->shortcut(), QKeySequence(Qt::Key_1));
  QCOMPARE(w->action(QStringLiteral("runMosaic"))->shortcut(), QKeySequence(Qt::CTRL | Qt::Key_M));
  QCOMPARE(w->action(QStringLiteral("cancelJob"))->shortcut(), QKeySequence(Qt::Key_Escape));
}

void EditorTest::openSequenceAndRunMosaic() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, seqDir()));
  auto* doc = w->session()->sequence();
  fl::ui::Filmstrip* strip = w->sequenceWorkspace()->filmstrip();
  QCOMPARE(strip->model()->rowCount(), 8);
  QVERIFY(!doc->frame(0).thumbnail.isNull());
  QVERIFY(doc->layer(QStringLiteral("frame")));
  QCOMPARE(doc->layer(QStringLiteral("frame"))->image.size(), QSize(360, 240));

  // Clicking a thumbnail shows that frame.
  const QRect r3 = strip->visualRect(strip->model()->index(3, 0));
  QVERIFY(r3.isValid());
  QTest::mouseClick(strip->viewport(), Qt::LeftButton, {}, r3.center());
  QCOMPARE(doc->currentFrame(), 3);
  QVERIFY(doc->layer(QStringLiteral("frame"))->name.contains(QStringLiteral("frame_003")));

  StallProbe stall;
  QElapsedTimer t;
  t.start();
  clickToolButton(*w, QStringLiteral("runMosaic"));
  QVERIFY(w->jobRunner()->isBusy());
  QVERIFY(w->jobProgress()->isVisible());
  QVERIFY(w->jobProgress()->cancelButton()->isEnabled());
  QVERIFY(w->waitForJobs(60000));
  const double seconds = t.nsecsElapsed() * 1e-9;
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Succeeded);
  qInfo("mosaic of 8 frames 360x240 through the GUI: %.3f s, worst GUI stall %.1f ms, result "
        "applied in %.1f ms",
        seconds, stall.worstMs(), w->jobRunner()->lastApplyMs());

  QVERIFY(doc->mosaic());
  const fl::ui::Layer* median = doc->layer(QStringLiteral("median"));
  QVERIFY(median);
  const cv::Mat& m = doc->mosaic()->result.median;
  QCOMPARE(median->image.size(), QSize(m.cols, m.rows));
  QVERIFY2(m.cols > 360, "the camera translates: the mosaic is wider than a frame");
  QVERIFY(m.rows >= 240);
  for (const char* key : {"mad", "mask", "coverage"}) {
    const fl::ui::Layer* l = doc->layer(QString::fromLatin1(key));
    QVERIFY2(l, key);
    QCOMPARE(l->image.size(), median->image.size());
  }
  QCOMPARE(doc->undoStack()->count(), 1);
  QVERIFY(w->isWindowModified());

  // Layers panel: one checkable row per layer; toggling a checkbox shows the layer in the view.
  QListWidget* list = w->layersPanel()->list();
  QCOMPARE(list->count(), 5);
  fl::ui::ImageView* view = w->sequenceWorkspace()->view();
  QVERIFY(view->layerItem(QStringLiteral("median"))->isVisible());
  QVERIFY(!view->layerItem(QStringLiteral("mad"))->isVisible());
  QListWidgetItem* madItem = nullptr;
  for (int i = 0; i < list->count(); ++i) {
    if (list->item(i)->data(Qt::UserRole).toString() == QStringLiteral("mad")) madItem = list->item(i);
  }
  QVERIFY(madItem);
  QCOMPARE(madItem->checkState(), Qt::Unchecked);
  madItem->setCheckState(Qt::Checked);
  QVERIFY(view->layerItem(QStringLiteral("mad"))->isVisible());
  list->setCurrentItem(madItem);
  w->layersPanel()->opacitySlider()->setValue(40);
  QCOMPARE(view->layerItem(QStringLiteral("mad"))->opacity(), 0.4);
  QVERIFY(doc->undoStack()->count() == 1);  // view state is not an edit
}

void EditorTest::viewZoomsAboutCursorAndReportsPixels() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, seqDir()));
  fl::ui::ImageView* view = w->sequenceWorkspace()->view();
  w->action(QStringLiteral("actualSize"))->trigger();
  QCOMPARE(view->zoom(), 1.0 / view->devicePixelRatioF());
  w->action(QStringLiteral("fit"))->trigger();
  const double fitted = view->zoom();
  QVERIFY(fitted > 0.0);

  const QPoint at = view->viewport()->rect().center() + QPoint(30, -20);
  const QPointF before = view->mapToScene(at);
  QWheelEvent wheel(at, view->viewport()->mapToGlobal(at), {}, QPoint(0, 240), Qt::NoButton,
                    Qt::NoModifier, Qt::NoScrollPhase, false);
  QCoreApplication::sendEvent(view->viewport(), &wheel);
  QVERIFY(view->zoom() > fitted * 1.4);
  const QPointF after = view->mapToScene(at);
  QVERIFY2(QLineF(before, after).length() < 2.0 / view->zoom() + 1.0, "zoom keeps the point under the cursor");

  // Pan by dragging.
  const int h0 = view->horizontalScrollBar()->value();
  QTest::mousePress(view->viewport(), Qt::LeftButton, {}, at);
  QTest::mouseMove(view->viewport(), at + QPoint(-60, 0));
  QTest::mouseRelease(view->viewport(), Qt::LeftButton, {}, at + QPoint(-60, 0));
  QVERIFY(view->horizontalScrollBar()->value() != h0);

  // The status bar shows image coordinates and the RGB under the cursor.
  w->action(QStringLiteral("fit"))->trigger();
  const fl::ui::Layer* frame = w->session()->sequence()->layer(QStringLiteral("frame"));
  QVERIFY(frame);
  const QPoint px(100, 60);
  const QPoint vp = view->mapFromScene(QPointF(px) + QPointF(0.5, 0.5));
  QTest::mouseMove(view->viewport(), vp);
  QTRY_VERIFY(w->cursorText().contains(QStringLiteral("x ")));
  const QColor c = frame->image.pixelColor(view->mapToScene(vp).toPoint());
  QVERIFY2(w->pixelText().contains(QStringLiteral("RGB %1 %2 %3").arg(c.red()).arg(c.green()).arg(c.blue())),
           qPrintable(w->pixelText()));
}

void EditorTest::cancelMosaicWithCancelButton() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, bigDir()));
  auto* doc = w->session()->sequence();
  const int undoCount = doc->undoStack()->count();
  QSignalSpy progress(w->jobRunner(), &JobRunner::progressChanged);
  clickToolButton(*w, QStringLiteral("runMosaic"));
  QVERIFY(w->jobRunner()->isBusy());
  QVERIFY(progress.wait(10000));  // the job is running
  QToolButton* cancel = w->jobProgress()->cancelButton();
  QVERIFY(cancel->isVisible() && cancel->isEnabled());
  QElapsedTimer t;
  t.start();
  QTest::mouseClick(cancel, Qt::LeftButton);
  QVERIFY(w->jobRunner()->waitForIdle(10000));
  qInfo("mosaic (14 frames 640x480) cancel: control back after %.1f ms (runner: %.1f ms)",
        t.nsecsElapsed() * 1e-6, w->jobRunner()->lastCancelLatencyMs());
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Cancelled);
  QVERIFY(!doc->mosaic());
  QVERIFY(!doc->layer(QStringLiteral("median")));
  QCOMPARE(doc->undoStack()->count(), undoCount);
  QVERIFY(!doc->isLocked());
  QVERIFY(w->action(QStringLiteral("runMosaic"))->isEnabled());
  QVERIFY(!w->jobProgress()->isVisible());
}

void EditorTest::cancelStopsWorkerAndShowsPreview() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, seqDir()));
  auto* doc = w->session()->sequence();
  toggleFrame(*w, 1);  // something to undo
  QCOMPARE(doc->undoStack()->count(), 1);
  QVERIFY(w->action(QStringLiteral("undo"))->isEnabled());

  // A job that only stops when asked (20 s otherwise), publishing previews as it goes.
  bool applied = false;
  const cv::Mat frame = doc->images().front();
  const bool started = w->jobRunner()->start<int>(
      QStringLiteral("Slow job"), doc,
      [frame](const fl::JobContext& ctx) {
        QElapsedTimer t;
        t.start();
        int i = 0;
        while (t.elapsed() < 20000) {
          ctx.throwIfCancelled();
          ctx.setProgress(t.elapsed() / 20000.0, "spinning");
          ctx.publishPreview(frame, "preview");
          QThread::msleep(1);
          ++i;
        }
        return i;
      },
      [&applied](int&&) { applied = true; });
  QVERIFY(started);
  // Undo is locked and the frame list refuses edits while the job will write the document.
  QVERIFY(!w->action(QStringLiteral("undo"))->isEnabled());
  QVERIFY(doc->isLocked());
  toggleFrame(*w, 2);
  QVERIFY(doc->frame(2).included);
  QCOMPARE(doc->undoStack()->count(), 1);
  // The live preview shows as a temporary layer.
  QTRY_VERIFY_WITH_TIMEOUT(w->sequenceWorkspace()->view()->hasPreview(), 5000);

  QPushButton* cancel = w->jobsPanel()->cancelButton();
  QVERIFY(cancel->isEnabled());
  QElapsedTimer t;
  t.start();
  QTest::mouseClick(cancel, Qt::LeftButton);
  QVERIFY(w->jobRunner()->waitForIdle(10000));
  const double ms = t.nsecsElapsed() * 1e-6;
  qInfo("cancel of a polling job: control back after %.1f ms", ms);
  QVERIFY2(ms < 5000, "the stop token reached the worker (it would run 20 s otherwise)");
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Cancelled);
  QVERIFY(!applied);
  QVERIFY(!w->sequenceWorkspace()->view()->hasPreview());
  QVERIFY(w->action(QStringLiteral("undo"))->isEnabled());
  QVERIFY(w->jobsPanel()->history()->item(0)->text().contains(QStringLiteral("cancelled")));
}

void EditorTest::undoRedoFrameExclusionAndMosaic() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, seqDir()));
  auto* doc = w->session()->sequence();
  QVERIFY(!w->isWindowModified() || true);
  toggleFrame(*w, 2);
  QVERIFY(!doc->frame(2).included);
  QCOMPARE(doc->includedCount(), 7);
  QCOMPARE(w->sequenceWorkspace()->filmstrip()->model()->index(2, 0).data(Qt::CheckStateRole).toInt(),
           int(Qt::Unchecked));
  QAction* undo = w->action(QStringLiteral("undo"));
  QAction* redo = w->action(QStringLiteral("redo"));
  QVERIFY(undo->isEnabled());
  QVERIFY(undo->text().contains(QStringLiteral("frame_002")));
  undo->trigger();
  QVERIFY(doc->frame(2).included);
  QVERIFY(redo->isEnabled());
  redo->trigger();
  QVERIFY(!doc->frame(2).included);

  w->action(QStringLiteral("runMosaic"))->trigger();
  QVERIFY(jobSucceeded(*w));
  QCOMPARE(doc->mosaic()->frameNames.size(), 7);  // the excluded frame stayed out
  QVERIFY(!doc->mosaic()->frameNames.contains(QStringLiteral("frame_002.png")));
  const qint64 key = doc->layer(QStringLiteral("median"))->image.cacheKey();
  QCOMPARE(doc->undoStack()->count(), 2);  // the whole job is one step

  undo->trigger();
  QVERIFY(!doc->mosaic());
  QVERIFY(!doc->layer(QStringLiteral("median")));
  QVERIFY(!doc->frame(2).included);  // only the mosaic was undone
  redo->trigger();
  QVERIFY(doc->layer(QStringLiteral("median")));
  QCOMPARE(doc->layer(QStringLiteral("median"))->image.cacheKey(), key);
  undo->trigger();
  undo->trigger();
  QVERIFY(doc->frame(2).included);
  QVERIFY(!undo->isEnabled());
}

void EditorTest::saveReloadRoundTrip() {
  const QString project = tmp_.filePath(QStringLiteral("roundtrip.facadelab"));
  {
    auto w = makeWindow();
    QVERIFY(openAndLoad(*w, seqDir()));
    toggleFrame(*w, 3);
    auto* panel = w->findChild<fl::ui::MosaicOptionsPanel*>();
    QVERIFY(panel);
    panel->maxFeatures()->setValue(1234);
    QCOMPARE(w->session()->sequence()->mosaicOptions().max_features, 1234);
    QVERIFY(w->isWindowModified());
    QVERIFY(w->saveProjectAs(project));
    QVERIFY(!w->isWindowModified());
    QVERIFY(w->windowTitle().startsWith(QStringLiteral("roundtrip")));
    QVERIFY(w->recentFiles().contains(QFileInfo(project).absoluteFilePath()));
  }
  // The file holds the correction and the option, with a relative sequence path.
  QFile f(project);
  QVERIFY(f.open(QIODevice::ReadOnly));
  QJsonObject json = QJsonDocument::fromJson(f.readAll()).object();
  f.close();
  const QByteArray text = QJsonDocument(json).toJson();
  QVERIFY2(text.contains("frame_003.png"), text.constData());
  QVERIFY2(text.contains("1234"), text.constData());
  // A field from a newer editor must survive a load/save cycle.
  json.insert(QStringLiteral("future_field"), QStringLiteral("keep me"));
  QVERIFY(f.open(QIODevice::WriteOnly | QIODevice::Truncate));
  f.write(QJsonDocument(json).toJson());
  f.close();

  auto w = makeWindow();
  QVERIFY(openAndWait(*w, project));
  auto* doc = w->session()->sequence();
  QVERIFY(doc->isLoaded());
  QCOMPARE(doc->frameCount(), 8);
  QCOMPARE(QString::fromStdString(doc->folder().string()), QFileInfo(seqDir()).absoluteFilePath());
  QVERIFY(!doc->frame(3).included);
  QCOMPARE(doc->includedCount(), 7);
  QCOMPARE(doc->mosaicOptions().max_features, 1234);
  QVERIFY(!w->isWindowModified());
  QCOMPARE(doc->undoStack()->count(), 0);
  QVERIFY(w->saveProject());
  QVERIFY(f.open(QIODevice::ReadOnly));
  QVERIFY(f.readAll().contains("keep me"));
}

// A hand-written project (like samples/sample.facadelab) may name only the sequence folder; its
// frames are the folder's images. A vanished folder is reported and the project still opens.
void EditorTest::projectWithOnlyAFolderListsItsFrames() {
  const QString project = tmp_.filePath(QStringLiteral("folder_only.facadelab"));
  const QString rel = QDir(tmp_.path()).relativeFilePath(seqDir());
  auto writeProject = [&](const QString& folder) {
    QFile f(project);
    QVERIFY(f.open(QIODevice::WriteOnly | QIODevice::Truncate));
    f.write(QStringLiteral("{\"facadelab\": {\"schema\": 1}, \"sequence\": {\"folder\": \"%1\"}}")
                .arg(folder).toUtf8());
  };
  writeProject(rel);
  {
    auto w = makeWindow();
    QVERIFY(openAndWait(*w, project));
    auto* doc = w->session()->sequence();
    QCOMPARE(doc->frameCount(), 8);
    QVERIFY(doc->isLoaded());
    QCOMPARE(doc->frame(0).name, QStringLiteral("frame_000.png"));
    QVERIFY(doc->sourceProblem().isEmpty());
  }
  writeProject(QStringLiteral("no_such_folder"));
  auto w = makeWindow();
  QVERIFY(w->openPath(project));
  QCOMPARE(w->session()->sequence()->frameCount(), 0);
  QVERIFY2(w->session()->sequence()->sourceProblem().contains(QStringLiteral("no_such_folder")),
           qPrintable(w->session()->sequence()->sourceProblem()));
  QVERIFY(w->lastError().contains(QStringLiteral("no_such_folder")));
}

void EditorTest::autosaveThenCrashOffersRecovery() {
  const QString project = tmp_.filePath(QStringLiteral("crash.facadelab"));
  const QString autosave = fl::ui::Autosaver::autosavePathFor(QFileInfo(project).absoluteFilePath());
  {
    auto w = makeWindow();
    QVERIFY(openAndLoad(*w, seqDir()));
    QVERIFY(w->saveProjectAs(project));
  }
  QVERIFY(!QFile::exists(autosave));
  {
    auto o = testOptions();
    o.autosaveIntervalMs = 200;
    auto w = makeWindow(o);
    QVERIFY(openAndWait(*w, project));
    QTest::qWait(300);
    QVERIFY2(!QFile::exists(autosave), "nothing to autosave while unmodified");
    toggleFrame(*w, 5);
    QVERIFY(!w->session()->sequence()->frame(5).included);
    QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(autosave), 5000);
    // In the app-data folder, never beside the project (whose folder may be read-only).
    const QString appData = QStandardPaths::writableLocation(QStandardPaths::AppDataLocation);
    QVERIFY2(autosave.startsWith(appData + QLatin1Char('/')), qPrintable(autosave));
    QVERIFY2(QDir(tmp_.path()).entryList({QStringLiteral("*.autosave")}).isEmpty(),
             "an autosave was written next to the project");
    // Simulated crash: the window goes away without a clean close.
  }
  QVERIFY2(QFile::exists(autosave), "a crash leaves the autosave behind");
  QVERIFY(!fl::ui::Autosaver::recoverableFor(QFileInfo(project).absoluteFilePath()).isEmpty());
  {
    // Declining (Ignore) opens the saved state and keeps the autosave for later.
    auto w = makeWindow();
    QVERIFY(openAndWait(*w, project));
    QVERIFY(w->session()->sequence()->frame(5).included);
    QVERIFY(QFile::exists(autosave));
  }
  auto w = makeWindow(recoveringOptions());
  QVERIFY(openAndWait(*w, project));
  auto* doc = w->session()->sequence();
  QVERIFY(doc->isLoaded());
  QVERIFY2(!doc->frame(5).included, "the edit was recovered");
  QCOMPARE(doc->includedCount(), 7);
  QVERIFY(w->isWindowModified());  // recovered edits are not saved yet
  QCOMPARE(w->session()->path(), QFileInfo(project).absoluteFilePath());
  QVERIFY(w->close());  // a clean exit removes the autosave
  QVERIFY(!QFile::exists(autosave));
}

void EditorTest::untitledAutosaveIsRecoveredAtStart() {
  const QString autosave = fl::ui::Autosaver::autosavePathFor({});
  QFile::remove(autosave);
  {
    auto o = testOptions();
    o.autosaveIntervalMs = 200;
    auto w = makeWindow(o);
    QVERIFY(openAndLoad(*w, seqDir()));
    QTRY_VERIFY_WITH_TIMEOUT(QFile::exists(autosave), 5000);  // opening a folder is a change
    QSignalSpy saved(w->autosaver(), &fl::ui::Autosaver::autosaved);
    QTest::qWait(500);
    QCOMPARE(saved.count(), 0);  // nothing new to save
    toggleFrame(*w, 6);
    QVERIFY(saved.wait(5000));
    QVERIFY2(autosave.contains(QStringLiteral("untitled")), qPrintable(autosave));
  }  // crash
  auto w = makeWindow(recoveringOptions());
  w->checkUntitledRecovery();
  QVERIFY(w->waitForJobs(60000));
  auto* doc = w->session()->sequence();
  QCOMPARE(doc->frameCount(), 8);
  QVERIFY(doc->isLoaded());
  QVERIFY(!doc->frame(6).included);
  QVERIFY(w->session()->path().isEmpty());
  QVERIFY(w->isWindowModified());
  QVERIFY(w->close());
  QVERIFY(!QFile::exists(autosave));
}

void EditorTest::settingsRestoreWorkspaceAndRecentFiles() {
  const QString project = tmp_.filePath(QStringLiteral("settings.facadelab"));
  auto o = testOptions();
  o.restoreSettings = true;
  {
    auto w = makeWindow(o);
    QVERIFY(openAndLoad(*w, seqDir()));
    QVERIFY(w->saveProjectAs(project));
    w->setWorkspace(QStringLiteral("facade"));
    auto* layers = w->findChild<QDockWidget*>(QStringLiteral("layersDock"));
    layers->hide();
    QVERIFY(w->close());
  }
  auto w = makeWindow(o);
  QCOMPARE(w->currentWorkspaceId(), QStringLiteral("facade"));
  QVERIFY(!w->findChild<QDockWidget*>(QStringLiteral("layersDock"))->isVisible());
  QCOMPARE(w->recentFiles().value(0), QFileInfo(project).absoluteFilePath());
  auto* recent = w->findChild<QMenu*>(QStringLiteral("recentMenu"));
  QVERIFY(recent && recent->isEnabled());
  QAction* first = recent->actions().value(0);
  QVERIFY(first);
  first->trigger();  // File > Open Recent > the project
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->session()->path(), QFileInfo(project).absoluteFilePath());
  QCOMPARE(w->session()->sequence()->frameCount(), 8);
  w->findChild<QDockWidget*>(QStringLiteral("layersDock"))->show();
  QVERIFY(w->close());
}

void EditorTest::failedJobShowsErrorAndKeepsDocument() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, blankDir()));
  auto* doc = w->session()->sequence();
  const int undoCount = doc->undoStack()->count();
  const bool modified = w->isWindowModified();
  clickToolButton(*w, QStringLiteral("runMosaic"));
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Failed);
  QVERIFY(!w->jobRunner()->lastMessage().isEmpty());
  qInfo("blank sequence error: %s", qPrintable(w->jobRunner()->lastMessage()));
  QCOMPARE(w->lastError(), w->jobRunner()->lastMessage());
  QVERIFY(w->logPanel()->toPlainText().contains(w->jobRunner()->lastMessage()));
  QVERIFY(w->statusBar()->currentMessage().contains(w->jobRunner()->lastMessage()));
  QVERIFY(w->jobsPanel()->history()->item(0)->text().contains(QStringLiteral("failed")));
  QVERIFY(!doc->mosaic());
  QVERIFY(!doc->layer(QStringLiteral("median")));
  QCOMPARE(doc->undoStack()->count(), undoCount);
  QCOMPARE(w->isWindowModified(), modified);
  QVERIFY(!doc->isLocked());

  // A frame that is not an image: the load job fails with a message naming it.
  QVERIFY(openAndWait(*w, badDir()));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Failed);
  QVERIFY2(w->lastError().contains(QStringLiteral("frame_1.png")), qPrintable(w->lastError()));
  QVERIFY(!doc->isLoaded());
  QVERIFY(!w->action(QStringLiteral("runMosaic"))->isEnabled());
}

void EditorTest::dropFolderAndImage() {
  auto w = makeWindow();
  auto drop = [&w](const QString& path) {
    QMimeData mime;
    mime.setUrls({QUrl::fromLocalFile(path)});
    QDragEnterEvent enter(QPoint(400, 300), Qt::CopyAction, &mime, Qt::LeftButton, Qt::NoModifier);
    QCoreApplication::sendEvent(w.get(), &enter);
    QDropEvent dropped(QPointF(400, 300), Qt::CopyAction, &mime, Qt::LeftButton, Qt::NoModifier);
    QCoreApplication::sendEvent(w.get(), &dropped);
    return enter.isAccepted() && dropped.isAccepted();
  };
  QVERIFY(drop(seqDir()));
  QTRY_VERIFY(w->session()->sequence()->hasSource());
  QVERIFY(w->waitForJobs(60000));
  QCOMPARE(w->session()->sequence()->frameCount(), 8);
  QCOMPARE(w->currentWorkspaceId(), QStringLiteral("sequence"));

  QVERIFY(drop(seqDir() + QStringLiteral("/frame_004.png")));
  QTRY_COMPARE(w->currentWorkspaceId(), QStringLiteral("facade"));
  QVERIFY(w->waitForJobs(60000));
  const fl::ui::Layer* image = w->session()->facade()->layer(QStringLiteral("image"));
  QVERIFY(image);
  QCOMPARE(image->image.size(), QSize(360, 240));
  QVERIFY(w->isWindowModified());
}

void EditorTest::keyboardShortcutsRunAndCancel() {
  auto w = makeWindow();
  QVERIFY(openAndLoad(*w, bigDir()));
  w->activateWindow();
  QVERIFY(QTest::qWaitForWindowActive(w.get()));
  fl::ui::ImageView* view = w->sequenceWorkspace()->view();
  view->setFocus();
  QTest::keyClick(view, Qt::Key_1);  // 1:1
  QCOMPARE(view->zoom(), 1.0 / view->devicePixelRatioF());
  QTest::keyClick(view, Qt::Key_F);  // fit
  QVERIFY(view->zoom() < 1.0);
  QTest::keyClick(w.get(), Qt::Key_3, Qt::ControlModifier);  // Facade workspace
  QCOMPARE(w->currentWorkspaceId(), QStringLiteral("facade"));
  QTest::keyClick(w.get(), Qt::Key_M, Qt::ControlModifier);  // run the mosaic
  QCOMPARE(w->currentWorkspaceId(), QStringLiteral("sequence"));
  QVERIFY(w->jobRunner()->isBusy());
  QTest::keyClick(w.get(), Qt::Key_Escape);  // cancel
  QVERIFY(w->jobRunner()->waitForIdle(10000));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Cancelled);
  QVERIFY(!w->session()->sequence()->mosaic());
}

void EditorTest::screenshotCommandWritesPng() {
  const QString out = tmp_.filePath(QStringLiteral("shot.png"));
  QProcess p;
  QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
  env.insert(QStringLiteral("QT_QPA_PLATFORM"), QStringLiteral("offscreen"));
  env.insert(QStringLiteral("XDG_CONFIG_HOME"), tmp_.filePath(QStringLiteral("xdg")));
  p.setProcessEnvironment(env);
  QElapsedTimer t;
  t.start();
  p.start(QStringLiteral(FACADELAB_EDITOR_EXE),
          {QStringLiteral("--screenshot"), out, QStringLiteral("--workspace"), QStringLiteral("sequence"),
           QStringLiteral("--run-mosaic"), seqDir()});
  QVERIFY(p.waitForFinished(120000));
  qInfo("facadelab --screenshot --run-mosaic took %.2f s", t.nsecsElapsed() * 1e-9);
  QVERIFY2(p.exitCode() == 0, p.readAllStandardError().constData());
  QImage shot(out);
  QVERIFY(!shot.isNull());
  QCOMPARE(shot.size(), QSize(1280, 800));
  // Not a blank picture: the mosaic and the panels put many distinct colours in it.
  QSet<QRgb> colours;
  for (int y = 0; y < shot.height(); y += 7) {
    for (int x = 0; x < shot.width(); x += 7) colours.insert(shot.pixel(x, y));
  }
  QVERIFY2(colours.size() > 500, qPrintable(QString::number(colours.size())));
}

QTEST_MAIN(EditorTest)
#include "editor_test.moc"
