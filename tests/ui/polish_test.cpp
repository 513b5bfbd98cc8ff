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
//  - modelTextureFollowsCleanWithoutUndoSteps, referenceFrameNumberingMatchesTheSidecar,
//    sidecarNamesFollowOneRule, saveDialogsRememberTheLastFolder,
//    droppingSeveralImagesOpensThemAsASequence, demoProjectOpensTheCleanResult,
//    exportSubmenuCollectsEveryExport, helpMenuHasDocsShortcutsAndAboutQt,
//    preferencesSetTheAutosaveInterval, toolInstructionAndWrongGestureFeedback,
//    progressEtaFromThePace: see each test.
#include <memory>
#include <set>
#include <string>

#include <QtTest>

#include <QComboBox>
#include <QDialog>
#include <QDir>
#include <QDragEnterEvent>
#include <QDropEvent>
#include <QFileDialog>
#include <QMimeData>
#include <QSpinBox>
#include <QStatusBar>
#include <QTableWidget>
#include <QToolBar>
#include <QTimer>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QUndoStack>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/ui/ui_test_util.h"
#include "ui/commands/aerial_commands.h"
#include "ui/commands/clean_commands.h"
#include "ui/commands/facade_commands.h"
#include "ui/commands/model_commands.h"
#include "ui/commands/sequence_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/aerial_document.h"
#include "ui/documents/model_document.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/file_dialogs.h"
#include "ui/main_window.h"
#include "ui/panels/aerial_panel.h"
#include "ui/panels/app_dialogs.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/jobs_panel.h"
#include "ui/panels/mad_histogram.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/facade_workspace.h"
#include "ui/workspaces/model_workspace.h"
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
                               fl::ui::FacadeValue<fl::lattice::EditableLattice>::kId,
                               fl::ui::FacadeValue<fl::grammar::EditableParse>::kId,
                               fl::ui::FacadeValue<fl::ui::FacadeOptions>::kId,
                               fl::ui::FacadeValue<fl::ui::FacadeSemantics>::kId};
    QCOMPARE(ids.size(), std::size_t(8));
    QVERIFY(ids.count(-1) == 0);  // -1 means "never merges" to QUndoStack
  }

  void thresholdDragIsFineAndSurvivesClean() {
    const QString seq = tmp_.filePath(QStringLiteral("seq"));
    writeSynthSequence(seq, 8, 240, 160, 5);
    auto w = makeWindow();
    QVERIFY(openAndWait(*w, seq));
    QVERIFY(runMosaicAndWait(*w));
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
    QVERIFY(jobSucceeded(*w, 120000));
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
    auto [w, aerial, doc] = openSampleAerial();
    QVERIFY(doc);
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
    QVERIFY(openSampleProject(*w));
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

  // After Mosaic then Clean the 3D layer said "Facade texture (median)" and the undo stack held
  // "Use Sequence Texture", which the user never clicked. The texture follows the Sequence's
  // latest result (the clean map once Clean ran), says so, and adds no undo step.
  void modelTextureFollowsCleanWithoutUndoSteps() {
    auto w = makeWindow();
    QVERIFY(openSampleProject(*w));
    auto* model = qobject_cast<fl::ui::ModelWorkspace*>(w->workspace(QStringLiteral("model")));
    QVERIFY(model);
    fl::ui::ModelDocument* mdoc = model->modelDocument();
    QVERIFY(!mdoc->buildings().empty());
    QVERIFY(runMosaicAndWait(*w, 120000));
    QCOMPARE(mdoc->undoStack()->count(), 0);
    const fl::ui::Layer* tex = mdoc->layer(QStringLiteral("texture"));
    QVERIFY(tex);
    QVERIFY2(tex->name.contains(QStringLiteral("median")) && tex->name.contains(QStringLiteral("Sequence")),
             qPrintable(tex->name));
    fl::ui::SequenceWorkspace* ws = w->sequenceWorkspace();
    QVERIFY(ws->runClean());
    QVERIFY(jobSucceeded(*w, 180000));
    tex = mdoc->layer(QStringLiteral("texture"));
    QVERIFY(tex);
    qInfo("3D texture layer after Clean: \"%s\"; model undo steps: %d", qPrintable(tex->name),
          static_cast<int>(mdoc->undoStack()->count()));
    QVERIFY2(tex->name.contains(QStringLiteral("clean")) && tex->name.contains(QStringLiteral("Sequence")),
             qPrintable(tex->name));
    QCOMPARE(mdoc->undoStack()->count(), 0);
    const fl::ui::FacadeTextureSource* src = mdoc->texture(mdoc->currentBuilding(), mdoc->currentFacade());
    QVERIFY(src && !src->clean.empty());
    const fl::ui::Layer* clean = w->session()->sequence()->layer(QStringLiteral("clean"));
    QVERIFY(clean);
    QCOMPARE(tex->image.size(), clean->image.size());
    QCOMPARE(tex->image.convertToFormat(QImage::Format_RGB888), clean->image.convertToFormat(QImage::Format_RGB888));
    // The user's own choice is one undo step.
    QVERIFY(model->assignSequenceTexture());
    QCOMPARE(mdoc->undoStack()->count(), 1);
  }

  // The Options said "reference frame 9" while the exported JSON said "reference": 8: one
  // numbering (from 0), with the file name.
  void referenceFrameNumberingMatchesTheSidecar() {
    const QString seq = tmp_.filePath(QStringLiteral("seqref"));
    writeSynthSequence(seq, 6, 200, 140, 7);
    auto w = makeWindow();
    QVERIFY(openAndWait(*w, seq));
    QVERIFY(w->runMosaic());
    QVERIFY(w->waitForJobs(60000));
    fl::ui::SequenceDocument* doc = w->session()->sequence();
    const auto& r = doc->mosaic()->result;
    QString info;
    for (QLabel* l : w->findChildren<QLabel*>())
      if (l->text().contains(QStringLiteral("reference frame"))) info = l->text();
    const QString name = QString::fromStdString(r.frames[static_cast<std::size_t>(r.reference)].name);
    qInfo("options: %s", qPrintable(info));
    QVERIFY2(info.contains(QStringLiteral("reference frame %1 (%2)").arg(r.reference).arg(name)), qPrintable(info));
    w->sequenceWorkspace()->cleanPanel()->appearance()->setCurrentText(QStringLiteral("fb-knn"));
    QVERIFY(w->sequenceWorkspace()->runClean());
    QVERIFY(w->waitForJobs(120000));
    const QString out = tmp_.filePath(QStringLiteral("refexport/seq_clean.png"));
    QVERIFY(QDir().mkpath(QFileInfo(out).path()));
    QVERIFY(w->sequenceWorkspace()->exportClean(out));
    QVERIFY(w->waitForJobs(60000));
    QFile side(fl::ui::sidecarPath(out));
    QVERIFY2(side.open(QIODevice::ReadOnly), qPrintable(side.fileName()));
    const auto j = nlohmann::json::parse(side.readAll().toStdString());
    QCOMPARE(j.at("reference").get<int>(), r.reference);
    QCOMPARE(QString::fromStdString(j.at("reference_file").get<std::string>()), name);
  }

  // The Sequence's export wrote seq_clean.json, the Facade's facade_clean.png.json: one rule.
  void sidecarNamesFollowOneRule() {
    QCOMPARE(fl::ui::sidecarPath(QStringLiteral("/a/b/seq_clean.png")), QStringLiteral("/a/b/seq_clean.json"));
    QCOMPARE(fl::ui::sidecarPath(QStringLiteral("/a/b/facade_clean.tif")), QStringLiteral("/a/b/facade_clean.json"));
  }

  // Save dialogs started in different folders (the frames' parent, the working directory) and
  // forgot the folder chosen last time.
  void saveDialogsRememberTheLastFolder() {
    const QString dirA = tmp_.filePath(QStringLiteral("dialogA"));
    QVERIFY(QDir().mkpath(dirA));
    auto w = makeWindow();
    QString seen;
    // Accept the dialog with a file in dirA, then open another save dialog and read its folder.
    auto answer = [&](const QString& file) {
      QTimer::singleShot(200, [&, file] {
        auto* d = qobject_cast<QFileDialog*>(QApplication::activeModalWidget());
        if (!d) return;
        seen = d->directory().absolutePath();
        if (file.isEmpty()) {
          d->reject();
        } else {
          d->selectFile(file);
          QMetaObject::invokeMethod(d, "accept");  // QFileDialog::accept is protected
        }
      });
    };
    answer(QDir(dirA).filePath(QStringLiteral("plan.geojson")));
    const QString f = fl::ui::chooseSaveFile(w.get(), QStringLiteral("Export plan"), QStringLiteral("plan.geojson"),
                                             QStringLiteral("GeoJSON (*.geojson)"));
    QCOMPARE(QFileInfo(f).absolutePath(), QFileInfo(dirA).absoluteFilePath());
    answer(QString());
    fl::ui::chooseSaveFile(w.get(), QStringLiteral("Export tour"), QStringLiteral("tour.gpx"), QStringLiteral("GPX (*.gpx)"));
    QCOMPARE(seen, QFileInfo(dirA).absoluteFilePath());
    // A fresh window (a new session) starts there too: the folder is a setting.
    auto w2 = makeWindow();
    answer(QString());
    fl::ui::chooseOpenFile(w2.get(), QStringLiteral("Open"), QStringLiteral("All files (*)"));
    QCOMPARE(seen, QFileInfo(dirA).absoluteFilePath());
  }

  // Dropping several images opened only the first: they are the frames of one sequence.
  void droppingSeveralImagesOpensThemAsASequence() {
    const QString seq = tmp_.filePath(QStringLiteral("dropped"));
    writeSynthSequence(seq, 5, 160, 120, 3);
    QStringList files;
    for (const QString& n : QDir(seq).entryList(QDir::Files, QDir::Name)) files << QDir(seq).filePath(n);
    QCOMPARE(files.size(), 5);
    auto w = makeWindow();
    w->setWorkspace(QStringLiteral("facade"));
    w->show();
    QVERIFY(QTest::qWaitForWindowExposed(w.get()));
    auto* mime = new QMimeData;
    QList<QUrl> urls;
    for (int i = 0; i < 3; ++i) urls << QUrl::fromLocalFile(files[i]);
    mime->setUrls(urls);
    const QPoint at = w->rect().center();
    QDragEnterEvent enter(at, Qt::CopyAction, mime, Qt::LeftButton, Qt::NoModifier);
    QApplication::sendEvent(w.get(), &enter);
    QVERIFY(enter.isAccepted());
    QDropEvent drop(at, Qt::CopyAction, mime, Qt::LeftButton, Qt::NoModifier);
    QApplication::sendEvent(w.get(), &drop);
    fl::ui::SequenceDocument* doc = w->session()->sequence();
    QTRY_COMPARE_WITH_TIMEOUT(doc->frameCount(), 5, 5000);  // opened after the drop returns
    QCOMPARE(w->currentWorkspaceId(), QStringLiteral("sequence"));
    QVERIFY(w->waitForJobs(60000));
    QCOMPARE(doc->includedCount(), 3);
    delete mime;
  }

  // The demo opened samples/sample.facadelab, a project that needs Clean again: it opens a
  // project on what `facadelab-cli clean` just wrote (scripts/demo.facadelab).
  void demoProjectOpensTheCleanResult() {
    const QDir root(tmp_.filePath(QStringLiteral("demo")));
    QVERIFY(QDir().mkpath(root.filePath(QStringLiteral("out/clean"))));
    QVERIFY(QDir().mkpath(root.filePath(QStringLiteral("out/mosaic"))));
    QVERIFY(QFile::link(QStringLiteral(FACADELAB_SOURCE_DIR "/samples"), root.filePath(QStringLiteral("samples"))));
    QVERIFY(QFile::copy(QStringLiteral(FACADELAB_SOURCE_DIR "/scripts/demo.facadelab"),
                        root.filePath(QStringLiteral("out/demo.facadelab"))));
    // Stand-ins for clean.png / median.png with the sample mosaic's kind of content.
    const cv::Mat clean(180, 240, CV_8UC3, cv::Scalar(90, 140, 200)), median(180, 240, CV_8UC3, cv::Scalar(60, 60, 60));
    QVERIFY(cv::imwrite(root.filePath(QStringLiteral("out/clean/clean.png")).toStdString(), clean));
    QVERIFY(cv::imwrite(root.filePath(QStringLiteral("out/mosaic/median.png")).toStdString(), median));
    auto w = makeWindow();
    QVERIFY(w->openPath(root.filePath(QStringLiteral("out/demo.facadelab"))));
    QVERIFY(w->waitForJobs(120000));
    QVERIFY2(w->lastError().isEmpty(), qPrintable(w->lastError()));
    w->setWorkspace(QStringLiteral("facade"));
    const fl::ui::Layer* image = w->session()->facade()->layer(QStringLiteral("image"));
    QVERIFY(image);
    QCOMPARE(image->image.size(), QSize(240, 180));
    auto* model = qobject_cast<fl::ui::ModelWorkspace*>(w->workspace(QStringLiteral("model")));
    QVERIFY(model->waitForTextures(30000));
    const fl::ui::FacadeTextureSource* t = model->modelDocument()->texture(0, 0);
    QVERIFY(t);
    QCOMPARE(QFileInfo(t->cleanFile).fileName(), QStringLiteral("clean.png"));
    QVERIFY(!t->median.empty());
    QVERIFY(w->session()->sequence()->hasSource());
  }

  // Exports lived in four menus (two under File, found by its translated title): File ▸
  // Export holds every one, under its workspace's name.
  void exportSubmenuCollectsEveryExport() {
    auto w = makeWindow();
    auto* ex = w->menuBar()->findChild<QMenu*>(QStringLiteral("exportMenu"));
    QVERIFY(ex);
    QStringList names, sections;
    for (QAction* a : ex->actions()) {
      if (a->isSeparator() && !a->text().isEmpty()) sections << a->text();
      else if (!a->isSeparator()) names << a->objectName();
    }
    qInfo("File ▸ Export: sections %s; %s", qPrintable(sections.join(QStringLiteral(", "))),
          qPrintable(names.join(QStringLiteral(", "))));
    for (const char* n : {"exportLattice", "exportGrammar", "exportClean", "aerialExportPlan", "aerialExportTour",
                          "aerialExportTrack", "model.export", "model.screenshot"})
      QVERIFY2(names.contains(QString::fromLatin1(n)), n);
    QCOMPARE(names.count(QStringLiteral("exportClean")), 2);  // the Sequence's and the Facade's
    for (const char* sct : {"Sequence", "Facade", "Aerial", "3D Model"})
      QVERIFY2(sections.contains(QString::fromLatin1(sct)), sct);
    std::set<QString> texts;
    for (QAction* a : ex->actions())
      if (!a->isSeparator()) QVERIFY2(texts.insert(plain(a->text())).second, qPrintable(a->text()));
  }

  // Help had only About: Documentation, Keyboard Shortcuts (from the live actions), About Qt.
  void helpMenuHasDocsShortcutsAndAboutQt() {
    auto w = makeWindow();
    auto* help = w->menuBar()->findChild<QMenu*>(QStringLiteral("helpMenu"));
    QVERIFY(help);
    QStringList names;
    for (QAction* a : help->actions()) names << a->objectName();
    for (const char* n : {"documentation", "shortcuts", "aboutQt"}) QVERIFY2(names.contains(QString::fromLatin1(n)), n);
    QAction* keys = w->findChild<QAction*>(QStringLiteral("shortcuts"));
    keys->trigger();
    auto* d = w->findChild<QDialog*>(QStringLiteral("shortcutsDialog"));
    QVERIFY(d);
    auto* table = d->findChild<QTableWidget*>(QStringLiteral("shortcutsTable"));
    QVERIFY(table && table->rowCount() > 10);
    bool mosaic = false, tool = false;
    for (int r = 0; r < table->rowCount(); ++r) {
      const QString name = table->item(r, 1)->text(), key = table->item(r, 2)->text();
      mosaic = mosaic || (name == QStringLiteral("Run Mosaic") && key == QKeySequence(Qt::CTRL | Qt::Key_M).toString(QKeySequence::NativeText));
      tool = tool || (name == QStringLiteral("Add Node") && key == QStringLiteral("N"));
    }
    shot(d, "polish-shortcuts");
    QVERIFY(mosaic);
    QVERIFY(tool);
    d->close();
  }

  // The autosave interval was an environment variable only: Edit ▸ Preferences….
  void preferencesSetTheAutosaveInterval() {
    auto w = makeWindow();
    QTimer::singleShot(200, [] {
      auto* d = qobject_cast<fl::ui::PreferencesDialog*>(QApplication::activeModalWidget());
      if (!d) return;
      d->autosaveMinutes()->setValue(7);
      d->accept();
    });
    w->findChild<QAction*>(QStringLiteral("preferences"))->trigger();
    QCOMPARE(w->autosaver()->interval(), 7 * 60 * 1000);
    QCOMPARE(fl::ui::Preferences::load().autosaveMinutes, 7);
    // A new window (a new session) starts with it unless the environment says otherwise.
    QCOMPARE(MainWindow::optionsFromEnvironment().autosaveIntervalMs, qEnvironmentVariableIsSet("FACADELAB_AUTOSAVE_MS")
                                                                          ? qEnvironmentVariableIntValue("FACADELAB_AUTOSAVE_MS")
                                                                          : 7 * 60 * 1000);
  }

  // After choosing Add Node a click silently did nothing (it needs a drag): the status bar
  // shows the active tool's instruction, and a wrong gesture says why nothing happened.
  void toolInstructionAndWrongGestureFeedback() {
    auto w = makeWindow();
    QVERIFY(openImageAndWait(*w, QStringLiteral(FACADELAB_SOURCE_DIR "/samples/facade/image.png")));
    auto* ws = qobject_cast<fl::ui::FacadeWorkspace*>(w->workspace(QStringLiteral("facade")));
    auto* hint = w->statusBar()->findChild<QLabel*>(QStringLiteral("toolHint"));
    QVERIFY(hint);
    QVERIFY2(hint->text().startsWith(QStringLiteral("Pan")), qPrintable(hint->text()));
    QWidget* b = ws->toolBar()->widgetForAction(ws->action(QStringLiteral("tool.addNode")));
    QTest::mouseClick(b, Qt::LeftButton);
    QVERIFY2(hint->text().contains(QStringLiteral("Drag a rectangle")), qPrintable(hint->text()));
    ws->view()->fitToWindow();
    click(ws->view(), QPointF(40, 40));  // a click, where a drag is needed
    QVERIFY2(w->statusBar()->currentMessage().contains(QStringLiteral("needs a drag")),
             qPrintable(w->statusBar()->currentMessage()));
    shot(w.get(), "polish-tool-feedback");
    // Another workspace: its own hint (none for the Aerial view's pan).
    w->setWorkspace(QStringLiteral("aerial"));
    QVERIFY(!hint->text().contains(QStringLiteral("Drag a rectangle")));
  }

  // Progress had no ETA: the time left from the pace so far, once enough is known.
  void progressEtaFromThePace() {
    QCOMPARE(fl::ui::etaText(10.0, 0.25), QStringLiteral("about 30 s left"));
    QCOMPARE(fl::ui::etaText(300.0, 0.5), QStringLiteral("about 5 min left"));
    QVERIFY(fl::ui::etaText(1.0, 0.5).isEmpty());    // too early to say
    QVERIFY(fl::ui::etaText(30.0, 0.01).isEmpty());  // too little done
    QVERIFY(fl::ui::etaText(30.0, -1.0).isEmpty());  // unknown fraction (cancelling)
    QVERIFY(fl::ui::etaText(30.0, 1.0).isEmpty());
  }

 private:
  QTemporaryDir tmp_;
};

QTEST_MAIN(PolishTest)
#include "polish_test.moc"
