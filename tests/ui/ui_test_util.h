#pragma once
// Helpers shared by the UI tests (QTest on real widgets): the test-mode application set-up, the
// editor window, mouse events sent as a user's mouse sends them, screenshots for a person to look
// at, and synthetic inputs written to disk. The Facade workspace's own helpers are in
// facade_test_util.h.
#include <cstdint>
#include <memory>
#include <utility>

#include <QtTest>

#include <QTemporaryDir>

#include <opencv2/imgcodecs.hpp>

#include "engine/synth/facade.h"
#include "engine/synth/facade_scene.h"
#include "engine/synth/sequence.h"
#include "ui/documents/autosave.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"

namespace fl::ui::test {

// The set-up of every UI test process: test mode (QStandardPaths), settings in `tmp`, and the
// application's name (its app-data folder, where the autosaves go); the untitled project's
// autosave of an earlier run is removed unless `removeUntitledAutosave` is false.
inline void initUiTestEnvironment(const QTemporaryDir& tmp, const QString& applicationName,
                                  bool removeUntitledAutosave = true) {
  QStandardPaths::setTestModeEnabled(true);
  QSettings::setDefaultFormat(QSettings::IniFormat);
  QSettings::setPath(QSettings::IniFormat, QSettings::UserScope, tmp.filePath(QStringLiteral("settings")));
  QCoreApplication::setOrganizationName(QStringLiteral("facadelab-test"));
  QCoreApplication::setApplicationName(applicationName);
  if (removeUntitledAutosave) QFile::remove(Autosaver::autosavePathFor({}));
}

// No modal dialogs, no recovery prompt, no autosave while a test runs, no saved window layout.
inline MainWindowOptions testOptions() {
  MainWindowOptions o;
  o.interactive = false;
  o.recovery = RecoveryPolicy::Ignore;
  o.autosaveIntervalMs = 10 * 60 * 1000;
  o.restoreSettings = false;
  return o;
}

// testOptions(), with the autosave recovery prompt answered "Recover".
inline MainWindowOptions recoveringOptions() {
  MainWindowOptions o = testOptions();
  o.recovery = RecoveryPolicy::Accept;
  return o;
}

// The editor's main window, shown at `size` and exposed.
inline std::unique_ptr<MainWindow> makeWindow(MainWindowOptions o = testOptions(),
                                              QSize size = QSize(1280, 800)) {
  auto w = std::make_unique<MainWindow>(o);
  w->resize(size);
  w->show();
  if (!QTest::qWaitForWindowExposed(w.get())) qWarning("window not exposed");
  return w;
}

// A mouse event with an explicit button state, sent to `target` (a view's viewport) as a user's
// mouse would.
inline void mouse(QWidget* target, QEvent::Type type, QPoint pos, Qt::MouseButton button,
                  Qt::MouseButtons buttons, Qt::KeyboardModifiers mods = Qt::NoModifier) {
  QMouseEvent e(type, QPointF(pos), target->mapToGlobal(QPointF(pos)), button, buttons, mods);
  QApplication::sendEvent(target, &e);
}

// A click on the image view where scene point `scenePos` is drawn: move there, press, release
// (with `mods` held throughout: Ctrl+click, Ctrl+right-click).
inline void click(ImageView* view, QPointF scenePos, Qt::MouseButton b = Qt::LeftButton,
                  Qt::KeyboardModifiers mods = Qt::NoModifier) {
  const QPoint p = view->mapFromScene(scenePos);
  mouse(view->viewport(), QEvent::MouseMove, p, Qt::NoButton, Qt::NoButton, mods);
  mouse(view->viewport(), QEvent::MouseButtonPress, p, b, b, mods);
  mouse(view->viewport(), QEvent::MouseButtonRelease, p, b, Qt::NoButton, mods);
}

// A left drag on the image view from `from` by `delta` view pixels in `steps` moves.
inline void drag(ImageView* view, QPoint from, QPoint delta, int steps = 5,
                 Qt::KeyboardModifiers mods = Qt::NoModifier) {
  QWidget* vp = view->viewport();
  mouse(vp, QEvent::MouseMove, from, Qt::NoButton, Qt::NoButton, mods);
  mouse(vp, QEvent::MouseButtonPress, from, Qt::LeftButton, Qt::LeftButton, mods);
  for (int i = 1; i <= steps; ++i)
    mouse(vp, QEvent::MouseMove, from + delta * i / steps, Qt::NoButton, Qt::LeftButton, mods);
  mouse(vp, QEvent::MouseButtonRelease, from + delta, Qt::LeftButton, Qt::NoButton, mods);
}

// A drag on the image view in scene coordinates from `a` to `b` in `steps` moves with `btn` held.
inline void dragScene(ImageView* view, QPointF a, QPointF b, int steps, Qt::MouseButton btn = Qt::LeftButton) {
  QWidget* vp = view->viewport();
  const QPoint pa = view->mapFromScene(a);
  mouse(vp, QEvent::MouseMove, pa, Qt::NoButton, Qt::NoButton);
  mouse(vp, QEvent::MouseButtonPress, pa, btn, btn);
  for (int i = 1; i <= steps; ++i)
    mouse(vp, QEvent::MouseMove, view->mapFromScene(a + (b - a) * i / steps), Qt::NoButton, btn);
  mouse(vp, QEvent::MouseButtonRelease, view->mapFromScene(b), btn, Qt::NoButton);
}

// A drag on any widget (the 3D view, a viewport): QTest's press at `from`, `steps` moves with
// `button` held on the straight line to `to`, QTest's release at `to`.
inline void pressDragRelease(QWidget* target, QPoint from, QPoint to, int steps,
                             Qt::MouseButton button = Qt::LeftButton) {
  QTest::mousePress(target, button, {}, from);
  for (int i = 1; i <= steps; ++i) {
    const QPoint p = from + (to - from) * i / steps;
    QMouseEvent move(QEvent::MouseMove, QPointF(p), target->mapToGlobal(QPointF(p)), Qt::NoButton, button,
                     Qt::NoModifier);
    QApplication::sendEvent(target, &move);
  }
  QTest::mouseRelease(target, button, {}, to);
}

// FACADELAB_SHOT_DIR=DIR: the tests also save screenshots of a widget at telling moments (a live
// Re-solve mid-run, a brush stroke) as DIR/NAME.png, for a person to look at. Nothing is asserted
// on them.
inline void shot(QWidget* w, const char* name) {
  const QByteArray dir = qgetenv("FACADELAB_SHOT_DIR");
  if (dir.isEmpty()) return;
  w->grab().save(QString::fromUtf8(dir) + QLatin1Char('/') + QString::fromLatin1(name) + QStringLiteral(".png"));
}

// Opens `path` (a project, a folder or list of frames, an image: MainWindow::openPath) and waits
// for what it loads in the background.
inline bool openAndWait(MainWindow& w, const QString& path, int ms = 60000) {
  return w.openPath(path) && w.waitForJobs(ms);
}

// Opens `image` in the Facade workspace and waits for it.
inline bool openImageAndWait(MainWindow& w, const QString& image) {
  return w.openImage(image) && w.waitForJobs(60000);
}

// Waits for the running job(s); true when the last one succeeded.
inline bool jobSucceeded(MainWindow& w, int ms = 60000) {
  return w.waitForJobs(ms) && w.jobRunner()->lastOutcome() == JobRunner::Outcome::Succeeded;
}

// Runs Sequence ▸ Run Mosaic on the open frames; true when it succeeded.
inline bool runMosaicAndWait(MainWindow& w, int ms = 60000) { return w.runMosaic() && jobSucceeded(w, ms); }

inline AerialWorkspace* aerialWs(MainWindow& w) {
  return qobject_cast<AerialWorkspace*>(w.workspace(QStringLiteral("aerial")));
}

// Opens samples/sample.facadelab (the demo project: a sequence, a map with footprints and a GPS
// track, a 3D campus) and waits for what it loads in the background.
inline bool openSampleProject(MainWindow& w) {
  return w.openPath(QStringLiteral(FACADELAB_SOURCE_DIR "/samples/sample.facadelab")) && w.waitForJobs(120000);
}

// The Aerial tests' start: the editor with the sample project open. On failure `doc` is null.
struct SampleAerial {
  std::unique_ptr<MainWindow> w;
  AerialWorkspace* aerial = nullptr;
  AerialDocument* doc = nullptr;
};
inline SampleAerial openSampleAerial() {
  SampleAerial s{makeWindow(), nullptr, nullptr};
  if (!openSampleProject(*s.w)) return s;
  s.aerial = aerialWs(*s.w);
  if (s.aerial) s.doc = s.aerial->aerialDocument();
  return s;
}

// The frames of a synthetic sequence as PNGs in `dir` (created).
inline void writeFrames(const QString& dir, const fl::synth::SyntheticSequence& seq) {
  QDir().mkpath(dir);
  for (const auto& f : seq.frames)
    cv::imwrite((dir + QLatin1Char('/') + QString::fromStdString(f.name)).toStdString(), f.image);
}

// A synthetic sequence (engine/synth) of `frames` frames, `width` × `height`, written to `dir`.
inline void writeSynthSequence(const QString& dir, int frames, int width, int height, std::uint64_t seed) {
  writeFrames(dir, fl::synth::generateSequence({.frames = frames, .width = width, .height = height, .seed = seed}));
}

// The Sequence tests' sequence: 8 frames of 240 × 160 with 4 occluders, seed 5 (seeds 3 and 11
// beat the median as well since Stage 1's robust λ: engine test CleanJob.BeatsMedianOnSeveralSeeds).
inline fl::synth::SequenceOptions smallOccludedSequence() {
  return {.frames = 8, .width = 240, .height = 160, .occluders = 4, .seed = 5};
}

// A facade texture of `rows` × `cols` windows on plaster at `ppm` pixels per metre, seed 3
// (engine/synth/facade.h): the Facade tests' frontal, unoccluded input.
inline fl::synth::FacadeOptions plasterFacade(int rows, int cols, double ppm) {
  return {.rows = rows, .cols = cols, .pixels_per_metre = ppm, .wall = "plaster", .seed = 3};
}

// The facade texture of `o` written as an 8-bit PNG (and kept in `truth` when given); false when
// it could not be written.
inline bool writeSynthFacade(const QString& path, const fl::synth::FacadeOptions& o,
                             fl::synth::FacadeTexture* truth = nullptr) {
  fl::synth::FacadeTexture f = fl::synth::generateFacade(o);
  cv::Mat img;
  f.image.convertTo(img, CV_8UC3);
  if (truth) *truth = std::move(f);
  return cv::imwrite(path.toStdString(), img);
}

// The Facade tests' photograph: 800 × 600, 3 × 4 windows, seed 4 (frontal, no occluders).
inline fl::synth::FacadeSceneOptions smallFacadeScene() {
  return {.width = 800, .height = 600, .rows = 3, .cols = 4, .seed = 4};
}

// The facade photograph of `o` (engine/synth/facade_scene.h) written as PNG (and kept in `scene`
// when given); false when it could not be written.
inline bool writeFacadePhoto(const QString& path, const fl::synth::FacadeSceneOptions& o,
                             fl::synth::FacadeScene* scene = nullptr) {
  fl::synth::FacadeScene s = fl::synth::generateFacadeScene(o);
  const bool written = cv::imwrite(path.toStdString(), s.image);
  if (scene) *scene = std::move(s);
  return written;
}

}  // namespace fl::ui::test
