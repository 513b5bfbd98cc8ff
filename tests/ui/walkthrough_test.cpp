// UI tests of what a live walk-through (Xvfb, real mouse and keyboard through xdotool) tripped
// over, one test each; each fails on the behaviour seen (offscreen, synthetic inputs and the
// sample project):
//  - cleanResultIsNotCoveredByOmega: drag the Ω threshold, run Clean — the cyan "Ω (edited)"
//    stayed drawn over the clean result, so the inpainted region could not be seen.
//  - replayCountLineGoesWithTheReplay: a stopped Stage 1 replay still said "Replay: 529 of 529
//    Stage 1 patches" under the Clean button.
//  - aerialActionsComeBackAfterAPlan: after one Plan Views, Plan Views and Correct Track stayed
//    greyed (Ctrl+T did nothing) although no job ran: the plan landed while the runner was busy.
//  - resolveKeepsWhatFindWindowsFound: Find Windows (the learned window evidence) then Re-solve
//    with no edit at all: CMP b0010 went from 24 edges to none ("no lattice found"), after a few
//    hand edits from 15 windows to 6 with edges spanning floors. The re-solve scored under
//    another model (the thesis's, on the full image) than the discovery.
//  - facadeExportsAreNamedAfterTheImage: the Facade's Export Clean Texture proposed "clean.png"
//    in the folder where the Sequence's clean.png had just been written (accepting it replaced
//    the other export); the info text said "1 lattices".
// And what the same walk-through showed that was left open at first:
//  - omegaHistogramIsAboveTheFold: on a 1280 × 850 screen the Ω histogram (the threshold the
//    user drags after the mosaic) was below the fold of the Options dock (~320 px under the
//    layers), under a dozen rows of clean options; it could only be reached by scrolling.
//  - modeButtonHoverGoesWithThePointer: after Facade work the Facade mode button kept its hover
//    frame while Aerial was checked (the pointer's leave was lost): two buttons looked selected.
//  - reopeningTheImageKeepsHandEdits: opening the same image again silently dropped the
//    lattice with its hand edits.
#include <functional>
#include <memory>

#include <QtTest>

#include <QCursor>
#include <QFileDialog>
#include <QLabel>
#include <QScrollArea>
#include <QScrollBar>
#include <QTimer>
#include <QToolBar>

#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "tests/ui/facade_test_util.h"
#include "tests/ui/ui_test_util.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/aerial_document.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/log_panel.h"
#include "ui/panels/mad_histogram.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/facade_workspace.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/stage1_replay_player.h"

using fl::ui::JobRunner;
using fl::ui::MainWindow;
using namespace fl::ui::test;

namespace {

bool visible(const fl::ui::Document* doc, const char* key) {
  const fl::ui::Layer* l = doc->layer(QString::fromLatin1(key));
  return l && l->visible;
}

// The file a save dialog opened by `trigger` proposes (the dialog is then cancelled).
QString proposedFile(const std::function<void()>& trigger) {
  QString seen;
  QTimer::singleShot(200, [&seen] {
    auto* d = qobject_cast<QFileDialog*>(QApplication::activeModalWidget());
    if (!d) return;
    const QStringList files = d->selectedFiles();
    seen = files.isEmpty() ? QString() : files.front();
    d->reject();
  });
  trigger();
  return seen;
}

}  // namespace

class WalkthroughTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() {
    QVERIFY(tmp_.isValid());
    initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-walkthrough-test"));
  }

  void cleanResultIsNotCoveredByOmega() {
    auto w = makeWindow();
    const QString seq = openCleanedSequence(*w, /*dragThreshold=*/true);
    QVERIFY(!seq.isEmpty());
    fl::ui::SequenceDocument* doc = w->session()->sequence();
    QVERIFY(doc->clean() && doc->clean()->usedMaskEdit);
    QVERIFY(visible(doc, "clean"));
    QVERIFY2(!visible(doc, "omega"), "the edited Ω is drawn over the clean result");
    QVERIFY2(!visible(doc, "mask"), "the MAD mask is drawn over the clean result");
    // The layer list brings Ω back (view state, no undo step).
    const int undo = doc->undoStack()->count();
    doc->setLayerVisible(QStringLiteral("omega"), true);
    QVERIFY(visible(doc, "omega"));
    QCOMPARE(doc->undoStack()->count(), undo);
  }

  void replayCountLineGoesWithTheReplay() {
    auto w = makeWindow();
    QVERIFY(!openCleanedSequence(*w, false).isEmpty());
    fl::ui::SequenceWorkspace* ws = w->sequenceWorkspace();
    QAction* replay = ws->action(QStringLiteral("replayStage1"));
    QLabel* counts = ws->cleanCounts();
    QVERIFY(replay && replay->isEnabled() && counts);
    replay->trigger();
    QVERIFY(replay->isChecked());
    QTRY_VERIFY_WITH_TIMEOUT(counts->isVisible() && counts->text().startsWith(QStringLiteral("Replay:")), 5000);
    replay->trigger();  // stop
    QVERIFY(!replay->isChecked());
    QVERIFY2(!counts->isVisible(), qPrintable(QStringLiteral("still shown: ") + counts->text()));
    // At its last frame the replay (and its line) stay until stopped: started again, then stopped.
    replay->trigger();
    QTRY_VERIFY_WITH_TIMEOUT(!ws->stage1Replay()->isRunning(), 15000);
    QVERIFY(counts->isVisible());
    replay->trigger();
    QVERIFY(!counts->isVisible());
  }

  void aerialActionsComeBackAfterAPlan() {
    auto [w, aerial, doc] = openSampleAerial();
    QVERIFY(doc);
    QVERIFY(!doc->fixes().empty());
    QVERIFY(aerial->selectBuilding(QString::fromStdString(doc->buildings().front().id)));
    QAction* plan = w->findChild<QAction*>(QStringLiteral("aerialPlan"));
    QAction* trace = w->findChild<QAction*>(QStringLiteral("aerialTrace"));
    QVERIFY(plan && trace);
    QVERIFY(plan->isEnabled() && trace->isEnabled());
    plan->trigger();  // as the menu item / Ctrl+P does
    QVERIFY(w->jobRunner()->isBusy());
    QVERIFY(!plan->isEnabled() && !trace->isEnabled());  // greyed while the job runs
    QVERIFY(jobSucceeded(*w, 120000));
    QVERIFY(doc->plan());
    QVERIFY2(plan->isEnabled(), "Plan Views stayed greyed after the plan landed");
    QVERIFY2(trace->isEnabled(), qPrintable(QStringLiteral("Correct Track stayed greyed: ") + trace->statusTip()));
    trace->trigger();
    QVERIFY(jobSucceeded(*w, 180000));
    QVERIFY(doc->trace());
    QVERIFY(plan->isEnabled() && trace->isEnabled());
  }

  void resolveKeepsWhatFindWindowsFound() {
    const fl::synth::FacadeSceneOptions so{.width = 900, .height = 700, .rows = 4, .cols = 5, .occluders = 2, .seed = 4};
    const QString photo = tmp_.filePath(QStringLiteral("street.png"));
    QVERIFY(writeFacadePhoto(photo, so));
    auto [w, ws, doc] = findWindowsIn(photo);
    QVERIFY(doc);
    const fl::lattice::EditableLattice found = doc->lattice();
    QVERIFY2(found.learned_evidence, "the build tree's window model is the default tokenizer");
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(jobSucceeded(*w));
    const fl::lattice::EditableLattice& again = doc->lattice();
    qInfo("Find Windows: %zu edges, %zu windows; Re-solve without edits: %zu edges, %zu windows", found.edges.size(),
          found.windows.size(), again.edges.size(), again.windows.size());
    // Under the model Find Windows used (the learned evidence as unary, its γ and β): the
    // editor re-solved under the thesis's model on the full image, which on this image keeps
    // the lattice by luck (27 of 28 edges; engine test) and on CMP b0010 dropped every edge.
    QVERIFY(found.graph && again.graph);
    QVERIFY2(!again.graph->unary.empty(), "Re-solve ran without the window evidence Find Windows used");
    QCOMPARE(again.graph->options.gamma, found.graph->options.gamma);
    QCOMPARE(again.graph->options.beta, found.graph->options.beta);
    QVERIFY2(again.windows.size() >= found.windows.size(), "a Re-solve without edits lost windows");
    QVERIFY2(again.edges.size() * 10 >= found.edges.size() * 9, "a Re-solve without edits lost edges");
    // And after hand edits (a node added on a window, an edge pinned to it) the rest stays.
    const auto& win = found.windows.front();
    fl::lattice::Quad q = win.quad;
    for (auto& p : q) p += cv::Point2d(1.5, -1.0);  // a hand is a little off
    doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(doc, fl::lattice::withNodeAdded(doc->lattice(), q), "add"));
    const int added = doc->lattice().nodeCount() - 1;
    const fl::lattice::EditableLattice edited = doc->lattice();
    triggerMenu(*w, QStringLiteral("resolve"));
    QVERIFY(w->waitForJobs(60000));
    qInfo("after an added node: %zu -> %zu windows", edited.windows.size(), doc->lattice().windows.size());
    QVERIFY(doc->lattice().windows.size() + 1 >= edited.windows.size());
    QVERIFY(added < doc->lattice().nodeCount());
  }

  void omegaHistogramIsAboveTheFold() {
    const QString dir = tmp_.filePath(QStringLiteral("seq"));
    if (!QDir(dir).exists()) writeSynthSequence(dir, 8, 240, 160, 5);
    auto w = makeWindow(testOptions(), QSize(1280, 850));
    QVERIFY(openAndWait(*w, dir));
    QVERIFY(runMosaicAndWait(*w));
    QApplication::processEvents();
    auto* scroll = w->findChild<QScrollArea*>(QStringLiteral("sequenceOptions"));
    QVERIFY(scroll && scroll->isVisible());
    fl::ui::MadHistogram* hist = w->sequenceWorkspace()->madHistogram();
    const auto shown = [&] { return QRect(hist->mapTo(scroll->viewport(), QPoint(0, 0)), hist->size()); };
    const auto inSight = [&] { return shown().top() >= 0 && shown().bottom() < scroll->viewport()->height(); };
    QTRY_VERIFY_WITH_TIMEOUT(inSight(), 2000);
    qInfo("Ω histogram at y %d-%d of a %d px Options dock (scrolled %d px)", shown().top(), shown().bottom(),
          scroll->viewport()->height(), scroll->verticalScrollBar()->value());
    shot(w.get(), "walkthrough_options_1280x850");
  }

  void modeButtonHoverGoesWithThePointer() {
    auto w = makeWindow();
    auto* bar = w->findChild<QToolBar*>(QStringLiteral("modeBar"));
    QVERIFY(bar);
    QWidget* facade = bar->widgetForAction(w->findChild<QAction*>(QStringLiteral("workspace.facade")));
    QAction* aerial = w->findChild<QAction*>(QStringLiteral("workspace.aerial"));
    QVERIFY(facade && aerial);
    // The pointer is over the image view; the Facade button still thinks it is under it (its
    // leave was lost), as seen after Facade work.
    QCursor::setPos(w->mapToGlobal(w->rect().center()));
    facade->setAttribute(Qt::WA_UnderMouse, true);
    aerial->trigger();
    QVERIFY(aerial->isChecked());
    QVERIFY2(!facade->underMouse(), "the Facade mode button still draws its hover frame");
  }

  void reopeningTheImageKeepsHandEdits() {
    const QString photo = tmp_.filePath(QStringLiteral("reopen.png"));
    QVERIFY(writeFacadePhoto(photo, smallFacadeScene()));
    auto [w, ws, doc] = findWindowsIn(photo);
    QVERIFY(doc);
    fl::lattice::Quad q = doc->lattice().windows.front().quad;
    for (auto& p : q) p += cv::Point2d(30.0, 0.0);
    doc->undoStack()->push(new fl::ui::ChangeLatticeCommand(doc, fl::lattice::withNodeAdded(doc->lattice(), q), "add"));
    const fl::lattice::EditableLattice edited = doc->lattice();
    QVERIFY(!edited.constraints.empty());
    // File ▸ Open the same image again (without dialogs: the work is kept, the log says so).
    QVERIFY(w->openImage(photo));
    QVERIFY(w->waitForJobs(60000));
    QCOMPARE(doc->lattice().nodeCount(), edited.nodeCount());
    QCOMPARE(doc->lattice().constraints.added_nodes.size(), edited.constraints.added_nodes.size());
    QVERIFY2(w->logPanel()->toPlainText().contains(QStringLiteral("open already")),
             qPrintable(w->logPanel()->toPlainText().right(300)));
    // Another image still replaces it (asked first when there are dialogs).
    const QString other = tmp_.filePath(QStringLiteral("other.png"));
    QVERIFY(writeSynthFacade(other, plasterFacade(3, 4, 26.0)));
    QVERIFY(openImageAndWait(*w, other));
    QVERIFY(doc->lattice().empty());
    QVERIFY(doc->lattice().constraints.empty());
  }

  void facadeExportsAreNamedAfterTheImage() {
    fl::synth::FacadeOptions fo;
    fo.rows = 3;
    fo.cols = 4;
    fo.seed = 2;
    const QString photo = tmp_.filePath(QStringLiteral("street_42.png"));
    QVERIFY(writeSynthFacade(photo, fo));
    auto w = makeFacadeWindow();
    QVERIFY(openAndFind(*w, photo));
    fl::ui::FacadeWorkspace* ws = facadeWs(*w);
    // The Sequence's export went to this folder just before (the dialogs remember it).
    const QString out = tmp_.filePath(QStringLiteral("exports"));
    QVERIFY(QDir().mkpath(out));
    fl::ui::rememberFileDialogFolder(QDir(out).filePath(QStringLiteral("clean.png")));
    const QString lattice = proposedFile([&] { ws->action(QStringLiteral("exportLattice"))->trigger(); });
    QCOMPARE(QFileInfo(lattice).fileName(), QStringLiteral("street_42_lattice.json"));
    QCOMPARE(QFileInfo(lattice).absolutePath(), QFileInfo(out).absoluteFilePath());
    QCOMPARE(fl::ui::exportFileName(photo, QStringLiteral("clean.png")), QStringLiteral("street_42_clean.png"));
    QCOMPARE(fl::ui::exportFileName(tmp_.path(), QStringLiteral("clean.png")),
             QFileInfo(tmp_.path()).fileName() + QStringLiteral("_clean.png"));  // a frames folder
    QCOMPARE(fl::ui::exportFileName(QString(), QStringLiteral("clean.png")), QStringLiteral("clean.png"));
    // One lattice is "1 lattice" (the info text, and Find Windows' log line).
    const fl::lattice::EditableLattice& l = ws->facadeDocument()->lattice();
    QCOMPARE(l.lattices.size(), std::size_t(1));
    auto* info = ws->panel()->findChild<QLabel*>(QStringLiteral("facadeInfo"));
    QVERIFY(info);
    QVERIFY2(info->text().contains(QStringLiteral(" 1 lattice;")), qPrintable(info->text()));
    QVERIFY(w->logPanel()->toPlainText().contains(QStringLiteral(" 1 lattice;")));
  }

 private:
  // A synthetic sequence opened, mosaicked (the Ω threshold dragged 40 px right when asked, as
  // the walk-through did) and cleaned; its folder, empty on failure.
  QString openCleanedSequence(MainWindow& w, bool dragThreshold) {
    const QString dir = tmp_.filePath(QStringLiteral("seq"));
    if (!QDir(dir).exists()) writeSynthSequence(dir, 8, 240, 160, 5);
    if (!openAndWait(w, dir)) return {};
    fl::ui::SequenceWorkspace* ws = w.sequenceWorkspace();
    if (dragThreshold) {
      if (!runMosaicAndWait(w)) return {};
      fl::ui::MadHistogram* hist = ws->madHistogram();
      const int x0 = hist->xOf(hist->threshold()), y = hist->height() / 2;
      pressDragRelease(hist, QPoint(x0, y), QPoint(x0 + 40, y), 4);
      if (!w.session()->sequence()->hasMaskEdit()) return {};
    }
    ws->cleanPanel()->appearance()->setCurrentText(QStringLiteral("fb-knn"));
    if (!ws->runClean() || !jobSucceeded(w, 120000)) return {};
    return dir;
  }

  QTemporaryDir tmp_;
};

QTEST_MAIN(WalkthroughTest)
#include "walkthrough_test.moc"
