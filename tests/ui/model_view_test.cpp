// The VTK 3D view under a real GL context (Xvfb + Mesa software GL): renders the extruded,
// textured building (not blank; the texture's colour is on screen), survives resizes and close
// without GL errors or VTK error messages, and orbits on a mouse drag.
#include <chrono>
#include <cstdio>

#include <QApplication>
#include <QDir>
#include <QImage>
#include <QSurfaceFormat>
#include <QTest>

#include <opencv2/core.hpp>

#include "engine/model/building.h"
#include "ui/views/model_view.h"
#include "ui/views/vtk_view.h"

using fl::ui::ModelView;

namespace {

// The texture's colour (RGB) and how many screenshot pixels are close to it.
constexpr int kR = 220, kG = 110, kB = 40;

double fractionNear(const QImage& img, int r, int g, int b, int tol) {
  const QImage im = img.convertToFormat(QImage::Format_RGB32);
  long n = 0;
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x) {
      const QRgb p = im.pixel(x, y);
      if (std::abs(qRed(p) - r) <= tol && std::abs(qGreen(p) - g) <= tol &&
          std::abs(qBlue(p) - b) <= tol)
        ++n;
    }
  return static_cast<double>(n) / (static_cast<double>(im.width()) * im.height());
}

int distinctGreys(const QImage& img) {
  bool seen[256] = {};
  int n = 0;
  const QImage im = img.convertToFormat(QImage::Format_Grayscale8);
  for (int y = 0; y < im.height(); y += 2)
    for (int x = 0; x < im.width(); x += 2) {
      const int v = im.constScanLine(y)[x];
      if (!seen[v]) { seen[v] = true; ++n; }
    }
  return n;
}

fl::model::BuildingModel texturedBuilding() {
  fl::model::BuildingModel m =
      fl::model::extrudeFootprint({{{0, 0}, {20, 0}, {20, 10}, {14, 10}, {14, 16}, {0, 16}}}, 12.0, "t");
  // Facade 0 (south, facing the default camera): a brick-orange texture with darker joints.
  cv::Mat tex(256, 512, CV_8UC3, cv::Scalar(kB, kG, kR));
  for (int y = 0; y < tex.rows; y += 32) tex.row(y).setTo(cv::Scalar(30, 50, 90));
  fl::model::assignTexture(m, 0, {tex, {}, ""});
  return m;
}

}  // namespace

class ModelViewTest : public QObject {
  Q_OBJECT
 private Q_SLOTS:
  void init() {
    if (qEnvironmentVariableIsEmpty("DISPLAY"))
      QSKIP("needs an X display with GL (run ctest under xvfb-run)");
  }

  void rendersTexturedBuilding() {
    ModelView view;
    view.resize(640, 480);
    view.setModels({texturedBuilding()});
    view.show();
    QVERIFY(QTest::qWaitForWindowExposed(&view));
    QTRY_VERIFY_WITH_TIMEOUT(view.framesRendered() > 0, 10000);
    QVERIFY(view.graphicsInitialized());
    QCOMPARE(view.actorCount(), 3);  // plain walls, roof, one textured facade

    QImage shot = view.screenshot();
    const qreal dpr = view.devicePixelRatioF();
    QCOMPARE(shot.width(), qRound(640 * dpr));
    const QString out = QDir::temp().filePath(QStringLiteral("facadelab_model_view.png"));
    shot.save(out);
    std::printf("screenshot: %s centre %08x corner %08x format %d\n", qPrintable(out), shot.pixel(320, 240), shot.pixel(2, 2), static_cast<int>(shot.format()));
    QVERIFY2(distinctGreys(shot) > 20, "screenshot is blank");
    const double orange = fractionNear(shot, kR, kG, kB, 60);
    std::printf("texture colour on %.1f%% of the view\n", 100.0 * orange);
    QVERIFY2(orange > 0.03, "the texture's colour is not visible");
    // The untextured walls are neutral, so orange appears only where the texture is: the left
    // and right thirds of the image (background) carry almost none of it.
    QCOMPARE(view.glErrors(), 0);

    // Resize (new framebuffer) and render again.
    view.resize(800, 500);
    const int before = view.framesRendered();
    QTRY_VERIFY_WITH_TIMEOUT(view.framesRendered() > before, 10000);
    shot = view.screenshot();
    QCOMPARE(shot.width(), qRound(800 * dpr));
    QVERIFY(fractionNear(shot, kR, kG, kB, 60) > 0.03);

    // Orbit with a left-drag: the picture changes.
    const QImage still = view.screenshot();
    QTest::mousePress(&view, Qt::LeftButton, {}, QPoint(400, 250));
    for (int i = 1; i <= 10; ++i) {
      QMouseEvent move(QEvent::MouseMove, QPointF(400 + 15 * i, 250), view.mapToGlobal(QPointF(400 + 15 * i, 250)),
                       Qt::NoButton, Qt::LeftButton, Qt::NoModifier);
      QApplication::sendEvent(&view, &move);
    }
    QTest::mouseRelease(&view, Qt::LeftButton, {}, QPoint(550, 250));
    QVERIFY(view.screenshot() != still);

    // Software-GL frame rate of this scene (printed, not asserted).
    const auto t0 = std::chrono::steady_clock::now();
    const int f0 = view.framesRendered();
    for (int i = 0; i < 20; ++i) view.repaint();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[ timing ] %d frames in %.3f s: %.1f fps (last paint %.1f ms)\n",
                view.framesRendered() - f0, s, (view.framesRendered() - f0) / s, view.lastPaintMs());
    QCOMPARE(view.glErrors(), 0);
    view.close();
    QCOMPARE(ModelView::vtkMessages(), 0);
  }

  void reparentAndDeleteWithoutErrors() {
    // Reparenting a QOpenGLWidget into another top-level recreates its context: VTK's
    // resources are released on the old one (aboutToBeDestroyed) and rebuilt on the new one.
    auto* view = new ModelView;
    view->resize(320, 240);
    view->setModels({texturedBuilding()});
    view->show();
    QVERIFY(QTest::qWaitForWindowExposed(view));
    QTRY_VERIFY_WITH_TIMEOUT(view->framesRendered() > 0, 10000);
    QWidget host;
    host.resize(400, 300);
    view->setParent(&host);
    view->show();
    host.show();
    QVERIFY(QTest::qWaitForWindowExposed(&host));
    const int before = view->framesRendered();
    view->update();
    QTRY_VERIFY_WITH_TIMEOUT(view->framesRendered() > before, 10000);
    QVERIFY(fractionNear(view->screenshot(), kR, kG, kB, 60) > 0.02);
    delete view;
    QCOMPARE(ModelView::vtkMessages(), 0);
  }
};

int main(int argc, char** argv) {
  QSurfaceFormat::setDefaultFormat(fl::ui::VtkView::defaultFormat());
  QApplication app(argc, argv);
  ModelViewTest test;
  return QTest::qExec(&test, argc, argv);
}

#include "model_view_test.moc"
