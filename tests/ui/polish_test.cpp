// UI tests of the walk-through's small bugs (offscreen): each would have failed before its fix.
//  - fileMenuHasNoTwinEntries: File held two identical "Export Clean Texture…" items (the
//    Sequence's mosaic and the Facade's scrubbed texture).
//  - mergeIdsAreDistinct: two kinds of undo command used merge id 1101.
//  - thresholdDragIsFineAndSurvivesClean: the MAD histogram's label went back to the automatic
//    threshold after Clean (which had used the edited Ω); the mosaic's red Ω stayed drawn over
//    the edited one; a 60 px drag moved the threshold from 3.0 to 13.6.
//  - openMapDropsThePreviousMapsState: after Aerial ▸ Open Map of another place the options
//    still listed the old footprints and GPS fixes, the old plan stayed exportable, and Correct
//    Track was greyed without a reason.
//  - hiddenWorkspaceFitsWhenFirstShown: a workspace not visible when the project opened showed
//    its image at 4 % zoom until F was pressed.
#include <memory>
#include <set>
#include <string>

#include <QtTest>

#include <QComboBox>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QUndoStack>

#include <opencv2/imgcodecs.hpp>

#include "tests/ui/ui_test_util.h"
#include "ui/commands/aerial_commands.h"
#include "ui/commands/clean_commands.h"
#include "ui/commands/facade_commands.h"
#include "ui/commands/model_commands.h"
#include "ui/commands/sequence_commands.h"
#include "ui/documents/aerial_document.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/aerial_panel.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/mad_histogram.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/workspace.h"

using fl::ui::JobRunner;
using fl::ui::MainWindow;
using namespace fl::ui::test;

namespace {

QString plain(QString text) { return text.remove(QLatin1Char('&')); }

// How much of the viewport the scene's bounding rectangle covers along its tighter axis (1 =
// fitted, 0.04 = the 4 % zoom of a fit done while hidden).
double fitFraction(fl::ui::ImageView* view) {
  const QRect vp = view->viewport()->rect();
  const QRectF drawn = view->mapFromScene(view->sceneRect()).boundingRect();
  return std::max(drawn.width() / vp.width(), drawn.height() / vp.height());
}

}  // namespace

class PolishTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() {
    QVERIFY(tmp_.isValid());
    initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-polish-test"));
  }

  void fileMenuHasNoTwinEntries() {
    auto w = makeWindow();
    for (QAction* top : w->menuBar()->actions()) {
      if (!top->menu()) continue;
      std::set<QString> seen;
      for (QAction* a : top->menu()->actions()) {
        if (a->isSeparator() || a->text().isEmpty()) continue;
        const QString t = plain(a->text());
        QVERIFY2(seen.insert(t).second, qPrintable(QStringLiteral("%1 ▸ %2 twice").arg(plain(top->text()), t)));
      }
    }
  }

  void mergeIdsAreDistinct() {
    const std::set<int> ids = {fl::ui::kSetMosaicOptionsId,
                               fl::ui::kSetCleanOptionsId,
                               fl::ui::kSetAerialOptionsId,
                               fl::ui::kMoveTextureCornersId,
                               fl::ui::FacadeValue<fl::ui::FacadeLattice>::kId,
                               fl::ui::FacadeValue<fl::ui::FacadeGrammar>::kId,
                               fl::ui::FacadeValue<fl::ui::FacadeOptions>::kId,
                               fl::ui::FacadeValue<fl::ui::FacadeSemantics>::kId};
    QCOMPARE(ids.size(), std::size_t(8));
    QVERIFY(ids.count(-1) == 0);  // -1 means "never merges" to QUndoStack
  }

  void thresholdDragIsFineAndSurvivesClean() {
    const QString seq = tmp_.filePath(QStringLiteral("seq"));
    writeSynthSequence(seq, 8, 240, 160, 5);
    auto w = makeWindow();
    QVERIFY(w->openPath(seq));
    QVERIFY(w->waitForJobs(60000));
    QVERIFY(w->runMosaic());
    QVERIFY(w->waitForJobs(60000));
    QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Succeeded);
    fl::ui::SequenceWorkspace* ws = w->sequenceWorkspace();
    fl::ui::SequenceDocument* doc = w->session()->sequence();
    fl::ui::MadHistogram* hist = ws->madHistogram();
    QVERIFY(hist->hasData());
    const double automatic = doc->mosaic()->result.mad_threshold;
    QCOMPARE(hist->threshold(), automatic);

    // A 60 px drag is a fine adjustment, not a jump to 4.5x the threshold.
    const int x0 = hist->xOf(automatic), y = hist->height() / 2;
    QTest::mousePress(hist, Qt::LeftButton, {}, QPoint(x0, y));
    QTest::mouseMove(hist, QPoint(x0 + 30, y));
    QTest::mouseRelease(hist, Qt::LeftButton, {}, QPoint(x0 + 60, y));
    const double dragged = hist->threshold();
    qInfo("histogram %d px wide: a 60 px drag moved the threshold %.2f -> %.2f", hist->width(), automatic, dragged);
    QVERIFY(dragged > automatic);
    QVERIFY2(dragged - automatic < automatic, "a 60 px drag more than doubled the threshold");
    QVERIFY(doc->hasMaskEdit());
    QCOMPARE(doc->maskEditThreshold(), dragged);
    // The edited Ω replaces the red MAD mask on the image.
    QVERIFY(doc->layer(QStringLiteral("omega")) && doc->layer(QStringLiteral("omega"))->visible);
    QVERIFY(!doc->layer(QStringLiteral("mask")) || !doc->layer(QStringLiteral("mask"))->visible);

    // Clean re-runs the mosaic and uses the edited Ω: the label keeps the edited threshold.
    ws->cleanPanel()->appearance()->setCurrentText(QStringLiteral("fb-knn"));
    QVERIFY(ws->runClean());
    QVERIFY(w->waitForJobs(120000));
    QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Succeeded);
    QVERIFY(doc->clean() && doc->clean()->usedMaskEdit);
    QCOMPARE(hist->threshold(), dragged);
    shot(hist, "polish-threshold-after-clean");
    QVERIFY(!doc->layer(QStringLiteral("mask")) || !doc->layer(QStringLiteral("mask"))->visible);

    // Undoing the threshold edit (back past the clean result) shows the automatic one again.
    while (doc->hasMaskEdit() && doc->undoStack()->canUndo()) doc->undoStack()->undo();
    QVERIFY(!doc->hasMaskEdit());
    QCOMPARE(hist->threshold(), doc->mosaic()->result.mad_threshold);
  }

  void openMapDropsThePreviousMapsState() {
    auto w = makeWindow();
    QVERIFY(w->openPath(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/sample.facadelab")));
    QVERIFY(w->waitForJobs(120000));
    auto* aerial = qobject_cast<fl::ui::AerialWorkspace*>(w->workspace(QStringLiteral("aerial")));
    QVERIFY(aerial);
    fl::ui::AerialDocument* doc = aerial->aerialDocument();
    QVERIFY(!doc->buildings().empty());
    QVERIFY(!doc->fixes().empty());
    QVERIFY(aerial->selectBuilding(QString::fromStdString(doc->buildings().front().id)));
    QVERIFY(aerial->planViews());
    QVERIFY(w->waitForJobs(120000));
    QVERIFY(doc->plan());
    QVERIFY(w->findChild<QAction*>(QStringLiteral("aerialExportPlan"))->isEnabled());

    // The same picture, georeferenced 200 km further east: nothing of the sample lies on it.
    const QString map = tmp_.filePath(QStringLiteral("elsewhere.png"));
    QVERIFY(QFile::copy(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/aerial/aerial.png"), map));
    QVERIFY(QFile::copy(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/aerial/aerial.prj"),
                        tmp_.filePath(QStringLiteral("elsewhere.prj"))));
    QFile world(tmp_.filePath(QStringLiteral("elsewhere.pgw")));
    QVERIFY(world.open(QIODevice::WriteOnly));
    world.write("1.0\n0.0\n0.0\n-1.0\n831000.5\n4522999.5\n");
    world.close();
    w->setWorkspace(QStringLiteral("aerial"));
    QVERIFY(aerial->openMap(map));
    QVERIFY(w->waitForJobs(60000));
    QVERIFY(doc->georef());
    QVERIFY(doc->buildings().empty());
    QVERIFY(doc->fixes().empty());
    QVERIFY(doc->gpsPath().empty());
    QVERIFY(!doc->plan());
    QVERIFY(!doc->trace());
    QVERIFY(!w->findChild<QAction*>(QStringLiteral("aerialExportPlan"))->isEnabled());
    QVERIFY(!w->findChild<QAction*>(QStringLiteral("aerialExportTour"))->isEnabled());
    QAction* trace = w->findChild<QAction*>(QStringLiteral("aerialTrace"));
    QVERIFY(trace);
    QVERIFY(!trace->isEnabled());
    QVERIFY2(trace->statusTip().contains(QStringLiteral("GPS")), qPrintable(trace->statusTip()));
    shot(w.get(), "polish-open-map-elsewhere");
    for (QLabel* l : aerial->panel()->findChildren<QLabel*>()) {
      QVERIFY2(!l->text().contains(QStringLiteral("GPS: ")), qPrintable(l->text()));
      QVERIFY2(!l->text().contains(QStringLiteral("Plan of")), qPrintable(l->text()));
      QVERIFY2(!l->text().contains(QStringLiteral("footprint(s)")), qPrintable(l->text()));
    }
    // The map that does show the sample keeps its data: reopening the sample map keeps none of
    // the removed data, but opening it with the footprints loaded keeps them.
    QVERIFY(aerial->loadFootprints(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/aerial/footprints.geojson")));
    const std::size_t n = doc->buildings().size();
    QVERIFY(aerial->openMap(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/aerial/aerial.png")));
    QVERIFY(w->waitForJobs(60000));
    QCOMPARE(doc->buildings().size(), n);
  }

  void hiddenWorkspaceFitsWhenFirstShown() {
    auto w = makeWindow();
    w->setWorkspace(QStringLiteral("sequence"));
    QVERIFY(w->openPath(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/sample.facadelab")));
    QVERIFY(w->waitForJobs(120000));
    for (const char* id : {"facade", "aerial"}) {
      w->setWorkspace(QString::fromLatin1(id));
      fl::ui::ImageView* view = w->currentWorkspace()->view();
      QTRY_VERIFY_WITH_TIMEOUT(view->isVisible(), 2000);
      QTest::qWait(50);  // the layout of the newly shown page
      const double f = fitFraction(view);
      qInfo("%s: the image covers %.0f %% of the view (zoom %.0f %%)", id, 100 * f, 100 * view->zoom());
      shot(w.get(), id == std::string("facade") ? "polish-facade-first-shown" : "polish-aerial-first-shown");
      QVERIFY2(f > 0.9, qPrintable(QStringLiteral("%1 opened at %2 % of the view").arg(QString::fromLatin1(id)).arg(100 * f)));
    }
  }

 private:
  QTemporaryDir tmp_;
};

QTEST_MAIN(PolishTest)
#include "polish_test.moc"
