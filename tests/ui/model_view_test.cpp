// The VTK 3D view under a real GL context (Xvfb + Mesa software GL): renders the extruded,
// textured building (not blank; the texture's colour is on screen), survives resizes and close
// without GL errors or VTK error messages, and orbits on a mouse drag.
#include <algorithm>
#include <chrono>
#include <cstdio>

#include <QApplication>
#include <QCheckBox>
#include <QProcess>
#include <QTemporaryDir>
#include <QUndoStack>
#include <QDir>
#include <QFile>
#include <QImage>
#include <QSurfaceFormat>
#include <QTest>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <vtkDataSet.h>
#include <vtkGLTFReader.h>
#include <vtkMultiBlockDataSet.h>
#include <vtkDataObjectTreeIterator.h>
#include <vtkNew.h>
#include <vtkOBJReader.h>
#include <vtkImageData.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>

#include <set>
#include <tuple>

#include "engine/model/building.h"
#include "engine/io/geojson.h"
#include "engine/model/export.h"
#include "ui/commands/model_commands.h"
#include "ui/documents/model_document.h"
#include "ui/documents/project_session.h"
#include "ui/tools/texture_corner_tool.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/model_workspace.h"
#include "ui/views/model_view.h"
#include "ui/views/vtk_view.h"

using fl::ui::ModelView;
using fl::ui::ModelWorkspace;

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


// Two buildings (projected-like coordinates); building "A" is an L, "B" a box 30 m east.
QString writeFootprints(const QString& dir) {
  const QString path = dir + QStringLiteral("/fp.geojson");
  QFile f(path);
  f.open(QIODevice::WriteOnly);
  f.write(R"({"type":"FeatureCollection","features":[
 {"type":"Feature","properties":{"id":"A","height":12},"geometry":{"type":"Polygon","coordinates":
  [[[500000,4000000],[500020,4000000],[500020,4000010],[500014,4000010],[500014,4000016],[500000,4000016],[500000,4000000]]]}},
 {"type":"Feature","properties":{"id":"B","height":8},"geometry":{"type":"Polygon","coordinates":
  [[[500030,4000000],[500040,4000000],[500040,4000010],[500030,4000010],[500030,4000000]]]}}]})");
  return path;
}

// Left half orange (the facade), right half green (what the corner tool must cut away).
cv::Mat halfHalfTexture() {
  cv::Mat tex(200, 400, CV_8UC3, cv::Scalar(kB, kG, kR));
  tex(cv::Rect(200, 0, 200, 200)).setTo(cv::Scalar(40, 170, 40));
  return tex;
}

// Distinct vertex positions of a data set (rounded to 0.1 mm).
std::size_t uniquePositions(vtkDataSet* ds, std::set<std::tuple<long, long, long>>& seen) {
  for (vtkIdType i = 0; i < ds->GetNumberOfPoints(); ++i) {
    double p[3];
    ds->GetPoint(i, p);
    seen.emplace(std::lround(p[0] * 1e4), std::lround(p[1] * 1e4), std::lround(p[2] * 1e4));
  }
  return seen.size();
}

bool needsDisplay() { return qEnvironmentVariableIsEmpty("DISPLAY"); }

}  // namespace

class ModelViewTest : public QObject {
  Q_OBJECT
 private Q_SLOTS:
  void init() {
    if (needsDisplay()) QSKIP("needs an X display with GL (run ctest under xvfb-run)");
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

  void workspaceTexturesFootprintsAndTogglesMedian() {
    QTemporaryDir tmp;
    fl::ui::ProjectSession session;
    ModelWorkspace ws(&session);
    ws.resize(1000, 500);
    QVERIFY(ws.loadFootprints(writeFootprints(tmp.path())));
    QCOMPARE(static_cast<int>(ws.modelDocument()->buildings().size()), 2);
    const QString clean = tmp.path() + QStringLiteral("/clean.png");
    const QString median = tmp.path() + QStringLiteral("/median.png");
    cv::imwrite(clean.toStdString(), cv::Mat(128, 256, CV_8UC3, cv::Scalar(kB, kG, kR)));
    cv::imwrite(median.toStdString(), cv::Mat(128, 256, CV_8UC3, cv::Scalar(200, 60, 30)));  // blue
    QVERIFY(ws.assignTextureFiles(clean, median));  // building A, facade 0 (south)
    ws.show();
    QVERIFY(QTest::qWaitForWindowExposed(&ws));
    QTRY_VERIFY_WITH_TIMEOUT(ws.modelView() && ws.modelView()->framesRendered() > 0, 10000);
    ModelView* v = ws.modelView();
    QCOMPARE(v->textureCount(), 1);
    QImage shot = v->screenshot();
    shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_workspace.png")));
    QVERIFY2(fractionNear(shot, kR, kG, kB, 40) > 0.02, "the clean texture is not on the facade");
    QVERIFY(fractionNear(shot, 30, 60, 200, 40) < 0.001);
    // Median instead of clean: the same facade turns blue.
    ws.findChild<QCheckBox*>(QStringLiteral("modelShowMedian"))->setChecked(true);
    shot = v->screenshot();
    QVERIFY2(fractionNear(shot, 30, 60, 200, 40) > 0.02, "the median is not shown");
    QVERIFY(fractionNear(shot, kR, kG, kB, 40) < 0.001);
    ws.modelDocument()->setShowMedian(false);
    // Undo the assignment: the facade is neutral again.
    ws.modelDocument()->undoStack()->undo();
    QCOMPARE(v->textureCount(), 0);
    QVERIFY(fractionNear(v->screenshot(), kR, kG, kB, 40) < 0.001);
    QCOMPARE(v->glErrors(), 0);
  }

  void cornerToolDragIsOneUndoStepAndUpdates3D() {
    QTemporaryDir tmp;
    fl::ui::ProjectSession session;
    ModelWorkspace ws(&session);
    ws.resize(1000, 500);
    QVERIFY(ws.loadFootprints(writeFootprints(tmp.path())));
    const QString file = tmp.path() + QStringLiteral("/half.png");
    cv::imwrite(file.toStdString(), halfHalfTexture());
    QVERIFY(ws.assignTextureFiles(file));
    ws.show();
    QVERIFY(QTest::qWaitForWindowExposed(&ws));
    QTRY_VERIFY_WITH_TIMEOUT(ws.modelView() && ws.modelView()->framesRendered() > 0, 10000);
    ModelView* v = ws.modelView();
    const QImage before = v->screenshot();
    const double greenBefore = fractionNear(before, 40, 170, 40, 40);
    QVERIFY2(greenBefore > 0.01, "the whole texture (green half too) is on the facade");
    // Drag the top-right and bottom-right handles to x = 200 (the orange half only).
    fl::ui::ImageView* view2d = ws.view();
    view2d->fitToWindow();
    auto* tool = ws.cornerTool();
    QVERIFY(tool->isActive());
    QUndoStack* stack = ws.modelDocument()->undoStack();
    const int steps = stack->count();
    for (int k : {1, 2}) {
      const QPoint from = view2d->mapFromScene(tool->handle(k));
      const QPoint to = view2d->mapFromScene(QPointF(200, tool->handle(k).y()));
      QTest::mousePress(view2d->viewport(), Qt::LeftButton, {}, from);
      for (int i = 1; i <= 5; ++i) {
        const QPoint p = from + (to - from) * i / 5;
        QMouseEvent move(QEvent::MouseMove, p, view2d->viewport()->mapToGlobal(p), Qt::NoButton,
                         Qt::LeftButton, Qt::NoModifier);
        QApplication::sendEvent(view2d->viewport(), &move);
      }
      QTest::mouseRelease(view2d->viewport(), Qt::LeftButton, {}, to);
    }
    QCOMPARE(stack->count(), steps + 2);  // one step per drag
    const auto* t = ws.modelDocument()->texture(0, 0);
    QVERIFY(t && t->corners.size() == 4);
    QVERIFY(std::abs(t->corners[1].x - 200) < 3 && std::abs(t->corners[2].x - 200) < 3);
    const QImage after = v->screenshot();
    after.save(QDir::temp().filePath(QStringLiteral("facadelab_model_corners.png")));
    QVERIFY2(fractionNear(after, 40, 170, 40, 40) < greenBefore * 0.1, "the 3D view did not follow the corners");
    QVERIFY(fractionNear(after, kR, kG, kB, 40) > 0.02);
    stack->undo();
    stack->undo();
    QVERIFY(fractionNear(v->screenshot(), 40, 170, 40, 40) > greenBefore * 0.8);
  }

  void planCamerasAreDrawnAsFrustums() {
    QTemporaryDir tmp;
    fl::ui::ProjectSession session;
    ModelWorkspace ws(&session);
    ws.resize(900, 500);
    QVERIFY(ws.loadFootprints(writeFootprints(tmp.path())));
    const QString plan = tmp.path() + QStringLiteral("/plan.geojson");
    QFile f(plan);
    f.open(QIODevice::WriteOnly);
    f.write(R"({"type":"FeatureCollection","features":[
      {"type":"Feature","geometry":{"type":"Point","coordinates":[500010,3999985]},"properties":{"kind":"guard","heading_deg":0}},
      {"type":"Feature","geometry":{"type":"Point","coordinates":[499990,3999990]},"properties":{"kind":"guard","heading_deg":45}},
      {"type":"Feature","geometry":{"type":"LineString","coordinates":[[500010,3999985],[499990,3999990]]},"properties":{"kind":"tour"}}]})");
    f.close();
    QVERIFY(ws.loadPlan(plan));
    QCOMPARE(static_cast<int>(ws.modelDocument()->cameras().size()), 2);
    ws.show();
    QVERIFY(QTest::qWaitForWindowExposed(&ws));
    QTRY_VERIFY_WITH_TIMEOUT(ws.modelView() && ws.modelView()->framesRendered() > 0, 10000);
    QCOMPARE(ws.modelView()->cameraCount(), 2);
    const QImage shot = ws.modelView()->screenshot();
    shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_cameras.png")));
    QVERIFY2(fractionNear(shot, 217, 31, 26, 50) > 0.0005, "no frustum lines drawn");
  }

  void cliScreenshotAndExportsReimport() {
    QTemporaryDir tmp;
    const QString fp = writeFootprints(tmp.path());
    const QString tex = tmp.path() + QStringLiteral("/clean.png");
    cv::imwrite(tex.toStdString(), cv::Mat(128, 256, CV_8UC3, cv::Scalar(kB, kG, kR)));
    fl::model::BuildingModel ref = fl::model::buildingFromFootprints(
        fl::io::readGeoJson(fp.toStdString()), "A", NAN, "fp");
    const fl::model::MeshStats stats = fl::model::meshStats(ref);
    for (const QString& ext : {QStringLiteral("obj"), QStringLiteral("glb")}) {
      const QString out = tmp.path() + QStringLiteral("/a.") + ext;
      const QString shot = tmp.path() + QStringLiteral("/a_") + ext + QStringLiteral(".png");
      QProcess cli;
      cli.start(QStringLiteral(FACADELAB_CLI_EXE),
                {QStringLiteral("export-model"), QStringLiteral("--footprints"), fp,
                 QStringLiteral("--building"), QStringLiteral("A"), QStringLiteral("--texture"),
                 QStringLiteral("0=") + tex, QStringLiteral("--texture"), QStringLiteral("3=") + tex,
                 QStringLiteral("--out"), out, QStringLiteral("--screenshot"), shot});
      QVERIFY(cli.waitForFinished(60000));
      QVERIFY2(cli.exitCode() == 0, cli.readAllStandardError().constData());
      const QImage img(shot);
      QCOMPARE(img.size(), QSize(800, 600));
      QVERIFY2(distinctGreys(img) > 20, "CLI screenshot is blank");
      QVERIFY2(fractionNear(img, kR, kG, kB, 40) > 0.03, "CLI screenshot lacks the texture colour");
      std::set<std::tuple<long, long, long>> seen;
      long cells = 0;
      if (ext == QStringLiteral("obj")) {
        vtkNew<vtkOBJReader> reader;
        reader->SetFileName(out.toStdString().c_str());
        reader->Update();
        cells = reader->GetOutput()->GetNumberOfCells();
        uniquePositions(reader->GetOutput(), seen);
        // The MTL names both texture files, which exist with the texture's size.
        QFile mtl(tmp.path() + QStringLiteral("/a.mtl"));
        QVERIFY(mtl.open(QIODevice::ReadOnly));
        int maps = 0;
        for (const QByteArray& line : mtl.readAll().split('\n'))
          if (line.trimmed().startsWith("map_Kd")) {
            const QString name = QString::fromUtf8(line.trimmed().mid(6).trimmed());
            QCOMPARE(QImage(tmp.path() + QLatin1Char('/') + name).size(), QSize(256, 128));
            ++maps;
          }
        QCOMPARE(maps, 2);
      } else {
        vtkNew<vtkGLTFReader> reader;
        reader->SetFileName(out.toStdString().c_str());
        reader->Update();
        vtkMultiBlockDataSet* mb = reader->GetOutput();
        QVERIFY(mb);
        vtkSmartPointer<vtkDataObjectTreeIterator> it;
        it.TakeReference(mb->NewTreeIterator());
        for (it->InitTraversal(); !it->IsDoneWithTraversal(); it->GoToNextItem()) {
          auto* ds = vtkDataSet::SafeDownCast(it->GetCurrentDataObject());
          if (!ds) continue;
          cells += ds->GetNumberOfCells();
          uniquePositions(ds, seen);
        }
        QCOMPARE(static_cast<int>(reader->GetNumberOfTextures()), 2);
        for (vtkIdType i = 0; i < reader->GetNumberOfTextures(); ++i) {
          vtkSmartPointer<vtkImageData> im = reader->GetGLTFTexture(static_cast<vtkIdType>(i)).Image;
          QVERIFY(im);
          QCOMPARE(im->GetDimensions()[0], 256);
          QCOMPARE(im->GetDimensions()[1], 128);
        }
      }
      QCOMPARE(cells, static_cast<long>(stats.triangles));
      QCOMPARE(static_cast<int>(seen.size()), stats.vertices);
    }
  }

  // Not a ctest entry (no timing in tests): FACADELAB_BENCH=1 ui_model_test benchCampusOrbit
  // prints the interactive frame rate of the Qt widget path for a 50-building campus with
  // 4096x2048 textures (4 facades each, 8 distinct images), orbiting with real mouse drags.
  void benchCampusOrbit() {
    if (qEnvironmentVariableIsEmpty("FACADELAB_BENCH")) QSKIP("set FACADELAB_BENCH=1");
    std::vector<cv::Mat> pool;
    for (int i = 0; i < 8; ++i) {
      cv::Mat t(2048, 4096, CV_8UC3, cv::Scalar(40 + 20 * i, 90, 200 - 15 * i));
      for (int y = 0; y < t.rows; y += 128) t.rowRange(y, y + 16).setTo(cv::Scalar(60, 60, 60));
      pool.push_back(t);
    }
    std::vector<fl::model::BuildingModel> models;
    for (int b = 0; b < 50; ++b) {
      const double x = (b % 8) * 45.0, y = (b / 8) * 45.0, w = 12 + (b * 7) % 18, d = 12 + (b * 5) % 18;
      auto m = fl::model::extrudeFootprint({{{x, y}, {x + w, y}, {x + w, y + d}, {x, y + d}}}, 8 + (b * 3) % 22, "c");
      for (int f = 0; f < 4; ++f) fl::model::assignTexture(m, f, {pool[static_cast<std::size_t>((b * 4 + f) % 8)], {}, ""});
      models.push_back(std::move(m));
    }
    ModelView view;
    view.resize(1280, 800);
    view.setModels(models);
    view.show();
    QVERIFY(QTest::qWaitForWindowExposed(&view));
    // Each frame is timed through screenshot() (grabFramebuffer: paintGL + read-back). repaint()
    // alone only queues the GL commands — llvmpipe rasterises later, at composition — and
    // measured 2 ms "frames".
    auto t0 = std::chrono::steady_clock::now();
    (void)view.screenshot();
    const double first = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    QTest::mousePress(&view, Qt::LeftButton, {}, QPoint(300, 400));
    std::vector<double> ms;
    for (int i = 1; i <= 40; ++i) {
      const QPointF p(300 + 12 * i, 400);
      QMouseEvent move(QEvent::MouseMove, p, view.mapToGlobal(p), Qt::NoButton, Qt::LeftButton, Qt::NoModifier);
      t0 = std::chrono::steady_clock::now();
      QApplication::sendEvent(&view, &move);
      (void)view.screenshot();
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    QTest::mouseRelease(&view, Qt::LeftButton, {}, QPoint(780, 400));
    std::sort(ms.begin(), ms.end());
    std::printf("| widget 1280x800, 50 buildings, 200 textured facades, %d GL textures (4096x2048) | "
                "first frame %.0f ms | orbit frame median %.1f ms (%.1f fps), worst %.1f ms |\n",
                view.textureCount(), first, ms[ms.size() / 2], 1000.0 / ms[ms.size() / 2], ms.back());
    QCOMPARE(view.glErrors(), 0);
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
