#pragma once
// Helpers shared by the UI tests (QTest on real widgets): the test-mode application set-up, the
// editor window, mouse events sent as a user's mouse sends them, screenshots for a person to look
// at, and synthetic inputs written to disk. The Facade workspace's own helpers are in
// facade_test_util.h.
#include <cstdint>
#include <memory>

#include <QtTest>

#include <QTemporaryDir>

#include <opencv2/imgcodecs.hpp>

#include "engine/synth/sequence.h"
#include "ui/documents/autosave.h"
#include "ui/main_window.h"
#include "ui/views/image_view.h"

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

// The frames of a synthetic sequence as PNGs in `dir` (created).
inline void writeFrames(const QString& dir, const fl::synth::SyntheticSequence& seq) {
  QDir().mkpath(dir);
  for (const auto& f : seq.frames)
    cv::imwrite((dir + QLatin1Char('/') + QString::fromStdString(f.name)).toStdString(), f.image);
}

// A synthetic sequence (engine/synth) of `frames` frames, `width` × `height`, written to `dir`.
inline void writeSynthSequence(const QString& dir, int frames, int width, int height, std::uint64_t seed) {
  fl::synth::SequenceOptions o;
  o.frames = frames;
  o.width = width;
  o.height = height;
  o.seed = seed;
  writeFrames(dir, fl::synth::generateSequence(o));
}

}  // namespace fl::ui::test
