// Under a real X display (Xvfb + Mesa llvmpipe, the stack of VMs and remote desktops): what the
// X server shows of the editor's window is what its widgets paint, right after the start and
// after switching to the 3D Model workspace (whose native GL window once made the whole window
// be drawn into ~75 % of its width with vertical stripes, so clicks landed beside the controls,
// while --screenshot, which asks the widgets to paint, looked fine).
#include <algorithm>
#include <cmath>
#include <memory>

#include <QtTest>

#include <QApplication>
#include <QScreen>
#include <QToolBar>
#include <QWindow>
#include <QSurfaceFormat>

#include "tests/ui/ui_test_util.h"
#include "ui/main_window.h"
#include "ui/views/vtk_view.h"
#include "ui/workspaces/model_workspace.h"

using namespace fl::ui::test;

namespace {

// Mean absolute difference (0..255) of two images scaled to the same small size.
double meanDifference(const QImage& a, const QImage& b) {
  const QSize s(160, 100);
  const QImage x = a.scaled(s, Qt::IgnoreAspectRatio, Qt::SmoothTransformation).convertToFormat(QImage::Format_RGB32);
  const QImage y = b.scaled(s, Qt::IgnoreAspectRatio, Qt::SmoothTransformation).convertToFormat(QImage::Format_RGB32);
  double sum = 0;
  for (int r = 0; r < s.height(); ++r)
    for (int c = 0; c < s.width(); ++c) {
      const QRgb p = x.pixel(c, r), q = y.pixel(c, r);
      sum += std::abs(qRed(p) - qRed(q)) + std::abs(qGreen(p) - qGreen(q)) + std::abs(qBlue(p) - qBlue(q));
    }
  return sum / (3.0 * s.width() * s.height());
}

// The window as the X server has it on screen, and as its widgets paint it.
QImage onScreen(QWidget& w) {
  const QRect g = w.geometry();  // no window manager under Xvfb: the client area is the frame
  return w.screen()->grabWindow(0, g.x(), g.y(), g.width(), g.height()).toImage();
}

}  // namespace

class PolishGlTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase() {
    if (qEnvironmentVariableIsEmpty("DISPLAY")) QSKIP("needs an X display (xvfb-run)");
    QVERIFY(tmp_.isValid());
    initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-polish-gl-test"));
  }

  void windowOnScreenMatchesItsPaintingIn3D() {
    auto w = makeWindow();
    QTest::qWait(300);
    QApplication::processEvents();
    const QImage startScreen = onScreen(*w), startPaint = w->grab().toImage();
    shot(w.get(), "polish-gl-start");
    const double atStart = meanDifference(startScreen, startPaint);

    QVERIFY(openSampleProject(*w));
    w->setWorkspace(QStringLiteral("model"));
    for (auto* model : w->findChildren<fl::ui::ModelWorkspace*>()) QVERIFY(model->waitForTextures(60000));
    auto* vtk = w->findChild<fl::ui::VtkView*>();
    QVERIFY(vtk);
    QTRY_VERIFY_WITH_TIMEOUT(vtk->isVisible() && vtk->framesRendered() > 0, 20000);
    QTest::qWait(500);
    QApplication::processEvents();
    const QImage modelScreen = onScreen(*w), modelPaint = w->grab().toImage();
    const QByteArray dir = qgetenv("FACADELAB_SHOT_DIR");
    if (!dir.isEmpty()) {
      startScreen.save(QString::fromUtf8(dir) + QStringLiteral("/polish-gl-start-screen.png"));
      modelScreen.save(QString::fromUtf8(dir) + QStringLiteral("/polish-gl-model-screen.png"));
      modelPaint.save(QString::fromUtf8(dir) + QStringLiteral("/polish-gl-model-paint.png"));
    }
    const double inModel = meanDifference(modelScreen, modelPaint);
    qInfo("screen %dx%d, window %dx%d (dpr %.2f): on screen vs painted, mean |diff| %.1f at start, %.1f in 3D",
          modelScreen.width(), modelScreen.height(), w->width(), w->height(), w->devicePixelRatioF(), atStart,
          inModel);
    QCOMPARE(modelScreen.size(), modelPaint.size());
    QVERIFY2(atStart < 8.0, "the window on screen is not what its widgets paint (at start)");
    QVERIFY2(inModel < 8.0, "the window on screen is not what its widgets paint (3D Model workspace)");
  }

  // The squeeze itself, measured in sizes rather than pixels: after a real click on the mode
  // bar's "3D Model" button, the native GL window covers exactly the 3D view widget (same
  // size and position on screen), VTK's frame has the widget's device-pixel size, and the
  // top-level paints its whole size (the reported symptom: the window drawn into 75 % of
  // its width, e.g. 960 of 1280 px).
  void modelViewPaintsItsWholeWidget() {
    auto w = makeWindow();
    QVERIFY(openSampleProject(*w));
    auto* modeBar = w->findChild<QToolBar*>(QStringLiteral("modeBar"));
    QVERIFY(modeBar);
    QAction* model = w->findChild<QAction*>(QStringLiteral("workspace.model"));
    QVERIFY(model);
    QWidget* button = modeBar->widgetForAction(model);
    QVERIFY(button);
    QTest::mouseClick(button, Qt::LeftButton);
    QCOMPARE(w->currentWorkspaceId(), QStringLiteral("model"));
    auto* vtk = w->findChild<fl::ui::VtkView*>();
    QVERIFY(vtk);
    QTRY_VERIFY_WITH_TIMEOUT(vtk->isVisible() && vtk->framesRendered() > 0, 20000);
    QTest::qWait(300);
    QApplication::processEvents();
    // Only one workspace button is checked (the Model screenshot showed two selected).
    int checked = 0;
    for (QAction* a : modeBar->actions()) checked += a->isChecked();
    QCOMPARE(checked, 1);
    QVERIFY(model->isChecked());

    QWindow* gl = nullptr;
    for (QWindow* win : QGuiApplication::allWindows())
      if (win->parent() && win->surfaceType() == QSurface::OpenGLSurface && win->isVisible()) gl = win;
    QVERIFY2(gl, "the 3D view's native GL window");
    const double dpr = vtk->devicePixelRatioF();
    const QImage frame = vtk->screenshot();
    qInfo("window %dx%d; 3D view widget %dx%d at %d,%d; GL window %dx%d at %d,%d; VTK frame %dx%d (dpr %.2f)",
          w->width(), w->height(), vtk->width(), vtk->height(), vtk->mapToGlobal(QPoint()).x(),
          vtk->mapToGlobal(QPoint()).y(), gl->width(), gl->height(), gl->mapToGlobal(QPoint()).x(),
          gl->mapToGlobal(QPoint()).y(), frame.width(), frame.height(), dpr);
    QCOMPARE(gl->size(), vtk->size());
    QCOMPARE(gl->mapToGlobal(QPoint()), vtk->mapToGlobal(QPoint()));
    QVERIFY(std::abs(frame.width() - qRound(vtk->width() * dpr)) <= 1);
    QVERIFY(std::abs(frame.height() - qRound(vtk->height() * dpr)) <= 1);
    const QImage painted = w->grab().toImage();
    QCOMPARE(painted.size(), (QSizeF(w->size()) * dpr).toSize());
    // And on screen the 3D view's area shows VTK's frame (not a stretched or shifted copy).
    const QPoint g = vtk->mapToGlobal(QPoint());
    const QImage area = w->screen()->grabWindow(0, g.x(), g.y(), vtk->width(), vtk->height()).toImage();
    const double diff = meanDifference(area, frame);
    shot(w.get(), "polish-gl-model-clicked");
    qInfo("3D view on screen vs VTK's frame: mean |diff| %.1f", diff);
    QVERIFY2(diff < 12.0, "the 3D view's area on screen is not VTK's frame");
  }

 private:
  QTemporaryDir tmp_;
};

int main(int argc, char** argv) {
  // As the editor's main (app/editor_main.cpp): the same scale-factor policy and VTK's surface
  // format before the QApplication.
  QGuiApplication::setHighDpiScaleFactorRoundingPolicy(Qt::HighDpiScaleFactorRoundingPolicy::PassThrough);
  QSurfaceFormat::setDefaultFormat(fl::ui::VtkView::defaultFormat());
  QApplication app(argc, argv);
  PolishGlTest test;
  return QTest::qExec(&test, argc, argv);
}

#include "polish_gl_test.moc"
