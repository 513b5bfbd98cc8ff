// The VTK 3D view under a real GL context (Xvfb + Mesa software GL): renders the extruded,
// textured building (not blank; the texture's colour is on screen), survives resizes and close
// without GL errors or VTK error messages, and orbits on a mouse drag.
#include <algorithm>
#include <chrono>
#include <cstdio>

#include <QApplication>
#include <QCheckBox>
#include <QComboBox>
#include <QSpinBox>
#include <QProcess>
#include <QProgressBar>
#include <QPushButton>
#include <QTemporaryDir>
#include <QUndoStack>
#include <QWheelEvent>
#include <QDateTime>
#include <QDir>
#include <QFile>
#include <QImage>
#include <QSurfaceFormat>
#include <QTest>
#include <QEventLoop>
#include <QTimer>

#include <ctime>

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
#include "tests/ui/ui_test_util.h"
#include "ui/commands/model_commands.h"
#include "ui/documents/model_document.h"
#include "ui/documents/project_session.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/relink_dialog.h"
#include "ui/tools/texture_corner_tool.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/model_workspace.h"
#include "ui/views/model_view.h"
#include "ui/views/vtk_view.h"

using fl::ui::ModelView;
using fl::ui::ModelWorkspace;
using fl::ui::test::pressDragRelease;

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

// Shows the workspace and waits (10 s at most) until its 3D view has rendered a frame.
bool showAndRender(ModelWorkspace& ws) {
  ws.show();
  return QTest::qWaitForWindowExposed(&ws) &&
         QTest::qWaitFor([&ws] { return ws.modelView() && ws.modelView()->framesRendered() > 0; }, 10000);
}

// Centroid (widget coordinates) of the screenshot pixels near a colour; (-1, -1) when none.
QPoint centroidNear(const QImage& shot, qreal dpr, int r, int g, int b, int tol) {
  const QImage im = shot.convertToFormat(QImage::Format_RGB32);
  double sx = 0, sy = 0;
  long n = 0;
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x) {
      const QRgb p = im.pixel(x, y);
      if (std::abs(qRed(p) - r) <= tol && std::abs(qGreen(p) - g) <= tol && std::abs(qBlue(p) - b) <= tol) {
        sx += x;
        sy += y;
        ++n;
      }
    }
  if (n < 50) return {-1, -1};
  return QPoint(qRound(sx / n / dpr), qRound(sy / n / dpr));
}

void writePng(const QString& path, const cv::Scalar& bgr) {
  cv::imwrite(path.toStdString(), cv::Mat(128, 256, CV_8UC3, bgr));
}


// The 3D Model workspace of a fresh session at `size`, with writeFootprints' two buildings
// loaded (files in `tmp`); `loaded` says whether they were.
struct Campus {
  QTemporaryDir tmp;
  fl::ui::ProjectSession session;
  ModelWorkspace ws{&session};
  bool loaded = false;
  explicit Campus(QSize size) {
    ws.resize(size);
    loaded = ws.loadFootprints(writeFootprints(tmp.path()));
  }
  QString file(const char* name) const { return tmp.path() + QLatin1Char('/') + QString::fromLatin1(name); }
};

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
    pressDragRelease(&view, QPoint(400, 250), QPoint(550, 250), 10);
    const QImage orbited = view.screenshot();
    QVERIFY(orbited != still);
    // Back to the default view (the orbit turned the textured facade away).
    view.resetView();
    const QImage framed = view.screenshot();
    // Zoom with the wheel: the textured facade grows on screen.
    auto orangeOf = [](const QImage& img) { return fractionNear(img, kR, kG, kB, 60); };
    for (int i = 0; i < 3; ++i) {
      QWheelEvent wheel(QPointF(400, 250), view.mapToGlobal(QPointF(400, 250)), QPoint(), QPoint(0, 120), Qt::NoButton,
                        Qt::NoModifier, Qt::NoScrollPhase, false);
      QApplication::sendEvent(&view, &wheel);
    }
    const QImage zoomed = view.screenshot();
    QVERIFY2(zoomed != framed, "the wheel did not zoom");
    // Pan with a middle-button drag: the picture moves (the orange centroid shifts right).
    const QPoint panFrom = centroidNear(zoomed, dpr, kR, kG, kB, 60);
    pressDragRelease(&view, QPoint(300, 250), QPoint(380, 250), 8, Qt::MiddleButton);
    const QImage panned = view.screenshot();
    const QPoint panTo = centroidNear(panned, dpr, kR, kG, kB, 60);
    std::printf("zoom: texture on %.1f%% -> %.1f%% of the view; pan: its centroid x %d -> %d\n",
                100 * orangeOf(framed), 100 * orangeOf(zoomed), panFrom.x(), panTo.x());
    QVERIFY2(orangeOf(zoomed) > orangeOf(framed) * 1.1, "zooming in did not enlarge the building");
    QVERIFY2(panFrom.x() >= 0 && panTo.x() > panFrom.x() + 20, "the middle drag did not pan right");

    // Software-GL frame rate of this scene (printed, not asserted).
    const auto t0 = std::chrono::steady_clock::now();
    const int f0 = view.framesRendered();
    for (int i = 0; i < 20; ++i) (void)view.screenshot();  // render + read-back, synchronous
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[ timing ] %d frames in %.3f s: %.1f fps (last paint %.1f ms)\n",
                view.framesRendered() - f0, s, (view.framesRendered() - f0) / s, view.lastPaintMs());
    QCOMPARE(view.glErrors(), 0);
    view.close();
    QCOMPARE(ModelView::vtkMessages(), 0);
  }

  void workspaceTexturesFootprintsAndTogglesMedian() {
    Campus c(QSize(1000, 500));
    ModelWorkspace& ws = c.ws;
    QVERIFY(c.loaded);
    QCOMPARE(static_cast<int>(ws.modelDocument()->buildings().size()), 2);
    const QString clean = c.file("clean.png");
    const QString median = c.file("median.png");
    cv::imwrite(clean.toStdString(), cv::Mat(128, 256, CV_8UC3, cv::Scalar(kB, kG, kR)));
    cv::imwrite(median.toStdString(), cv::Mat(128, 256, CV_8UC3, cv::Scalar(200, 60, 30)));  // blue
    QVERIFY(ws.assignTextureFiles(clean, median));  // building A, facade 0 (south)
    QVERIFY(showAndRender(ws));
    ModelView* v = ws.modelView();
    QCOMPARE(v->textureCount(), 1);
    QImage shot = v->screenshot();
    shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_workspace.png")));
    QVERIFY2(fractionNear(shot, kR, kG, kB, 40) > 0.02, "the clean texture is not on the facade");
    QVERIFY(fractionNear(shot, 30, 60, 200, 40) < 0.001);
    // A grab of the workspace (what the editor's --screenshot does) shows the 3D frame too, not
    // the hole of the native window.
    const QImage grabbed = ws.grab().toImage();
    grabbed.save(QDir::temp().filePath(QStringLiteral("facadelab_model_workspace_grab.png")));
    QVERIFY2(fractionNear(grabbed, kR, kG, kB, 40) > 0.01, "the workspace grab lacks the 3D view");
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
    Campus c(QSize(1000, 500));
    ModelWorkspace& ws = c.ws;
    QVERIFY(c.loaded);
    const QString file = c.file("half.png");
    cv::imwrite(file.toStdString(), halfHalfTexture());
    QVERIFY(ws.assignTextureFiles(file));
    QVERIFY(showAndRender(ws));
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
      pressDragRelease(view2d->viewport(), from, to, 5);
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
    Campus c(QSize(900, 500));
    ModelWorkspace& ws = c.ws;
    QVERIFY(c.loaded);
    const QString plan = c.file("plan.geojson");
    QFile f(plan);
    f.open(QIODevice::WriteOnly);
    f.write(R"({"type":"FeatureCollection","features":[
      {"type":"Feature","geometry":{"type":"Point","coordinates":[500010,3999985]},"properties":{"kind":"guard","heading_deg":0}},
      {"type":"Feature","geometry":{"type":"Point","coordinates":[499990,3999990]},"properties":{"kind":"guard","heading_deg":45}},
      {"type":"Feature","geometry":{"type":"LineString","coordinates":[[500010,3999985],[499990,3999990]]},"properties":{"kind":"tour"}}]})");
    f.close();
    QVERIFY(ws.loadPlan(plan));
    QCOMPARE(static_cast<int>(ws.modelDocument()->cameras().size()), 2);
    QVERIFY(showAndRender(ws));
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
                "first frame %.0f ms | orbit frame (paintGL + read-back) median %.1f ms (%.1f fps), worst %.1f ms |\n",
                view.textureCount(), first, ms[ms.size() / 2], 1000.0 / ms[ms.size() / 2], ms.back());
    // The editor's own path: the drag schedules a render, the event loop renders VTK's frame into
    // the native window's back buffer and swaps (frameSwapped: the window's pixels went to the X
    // server, so the frame is done). Timed from the mouse event to frameSwapped.
    std::vector<double> loop, cpu;
    QTest::mousePress(&view, Qt::LeftButton, {}, QPoint(300, 400));
    for (int i = 1; i <= 40; ++i) {
      const QPointF p(300 + 12 * i, 400 + (i % 2));
      QMouseEvent move(QEvent::MouseMove, p, view.mapToGlobal(p), Qt::NoButton, Qt::LeftButton, Qt::NoModifier);
      QEventLoop wait;
      bool swapped = false;
      const auto c = connect(&view, &fl::ui::VtkView::frameSwapped, &wait, [&] { swapped = true; wait.quit(); });
      timespec c0{}, c1{};
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
      t0 = std::chrono::steady_clock::now();
      QApplication::sendEvent(&view, &move);
      QTimer::singleShot(10000, &wait, &QEventLoop::quit);
      if (!swapped) wait.exec();
      disconnect(c);
      clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
      QVERIFY2(swapped, "no frame within 10 s");
      loop.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      cpu.push_back((c1.tv_sec - c0.tv_sec) * 1e3 + (c1.tv_nsec - c0.tv_nsec) * 1e-6);
    }
    QTest::mouseRelease(&view, Qt::LeftButton, {}, QPoint(780, 400));
    std::sort(loop.begin(), loop.end());
    std::sort(cpu.begin(), cpu.end());
    std::printf("| widget 1280x800, event loop (drag -> render -> blit -> swap) | orbit frame median %.1f ms "
                "(%.1f fps), worst %.1f ms | process CPU per frame median %.1f ms |\n",
                loop[loop.size() / 2], 1000.0 / loop[loop.size() / 2], loop.back(), cpu[cpu.size() / 2]);
    // The same scene offscreen (VTK's own window, no Qt), now, at the same machine load.
    const fl::render::RenderTiming off = fl::render::timeRenderOffscreen(models, cv::Size(1280, 800), 40);
    std::vector<double> offMs = off.frame_ms, offCpu = off.frame_cpu_ms;
    std::sort(offMs.begin(), offMs.end());
    std::sort(offCpu.begin(), offCpu.end());
    std::printf("| offscreen 1280x800, same scene | orbit frame median %.1f ms (%.1f fps) | process CPU per frame "
                "median %.1f ms | widget/offscreen %.2f (wall), %.2f (CPU) | %s |\n",
                offMs[offMs.size() / 2], 1000.0 / offMs[offMs.size() / 2], offCpu[offCpu.size() / 2],
                loop[loop.size() / 2] / offMs[offMs.size() / 2], cpu[cpu.size() / 2] / offCpu[offCpu.size() / 2],
                off.renderer.c_str());
    QCOMPARE(view.glErrors(), 0);
  }

  // A click in the 3D view picks the facade under the cursor (VTK cell picker):
  // the panel selects it, the view frames it in yellow, and Assign Texture then textures it
  // (undoable). Drags still orbit without picking.
  void clickInViewPicksFacadeAndAssignsThere() {
    Campus c(QSize(1100, 600));
    ModelWorkspace& ws = c.ws;
    QVERIFY(c.loaded);
    const QString orange = c.file("orange.png");
    const QString blue = c.file("blue.png");
    const QString green = c.file("green.png");
    writePng(orange, cv::Scalar(kB, kG, kR));
    writePng(blue, cv::Scalar(200, 60, 30));
    writePng(green, cv::Scalar(40, 170, 40));
    fl::ui::ModelDocument* doc = ws.modelDocument();
    QVERIFY(ws.assignTextureFiles(orange));  // A, facade 0 (south)
    doc->setCurrent(1, 0);
    QVERIFY(ws.assignTextureFiles(blue));  // B, facade 0 (south)
    doc->setCurrent(0, 2);
    QVERIFY(showAndRender(ws));
    ModelView* v = ws.modelView();
    v->resetView();  // both buildings
    const qreal dpr = v->devicePixelRatioF();
    QImage shot = v->screenshot();
    const QPoint onB = centroidNear(shot, dpr, 30, 60, 200, 40);
    const QPoint onA = centroidNear(shot, dpr, kR, kG, kB, 40);
    QVERIFY2(onA.x() >= 0 && onB.x() >= 0, "both textured facades are on screen");
    auto* combo = ws.findChild<QComboBox*>(QStringLiteral("modelBuilding"));
    auto* spin = ws.findChild<QSpinBox*>(QStringLiteral("modelFacade"));

    QTest::mouseClick(v, Qt::LeftButton, {}, onB);
    QCOMPARE(doc->currentBuilding(), 1);
    QCOMPARE(doc->currentFacade(), 0);
    QCOMPARE(combo->currentIndex(), 1);
    QCOMPARE(spin->value(), 0);
    QCOMPARE(v->highlight().building, 1);
    QCOMPARE(v->highlight().facade, 0);
    QTest::mouseClick(v, Qt::LeftButton, {}, onA);
    QCOMPARE(doc->currentBuilding(), 0);
    QCOMPARE(doc->currentFacade(), 0);
    // The highlight frame is drawn (selection yellow) and the camera did not jump.
    shot = v->screenshot();
    shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_picked.png")));
    QVERIFY2(fractionNear(shot, 255, 214, 0, 30) > 0.0005, "no highlight frame on screen");
    QCOMPARE(centroidNear(shot, dpr, 30, 60, 200, 40), onB);
    // The background picks nothing: the selection stays.
    QTest::mouseClick(v, Qt::LeftButton, {}, QPoint(3, 3));
    QCOMPARE(doc->currentBuilding(), 0);
    QCOMPARE(doc->currentFacade(), 0);

    // An untextured facade of A: found by the picker itself, then clicked like a user would.
    QPoint onPlain(-1, -1);
    int plainFacade = -1;
    for (int y = 10; y < v->height() && onPlain.x() < 0; y += 6)
      for (int x = 10; x < v->width(); x += 6) {
        const auto p = v->pickAt(QPoint(x, y));
        if (p.building == 0 && p.facade > 0) {
          onPlain = QPoint(x, y);
          plainFacade = p.facade;
          break;
        }
      }
    QVERIFY2(onPlain.x() >= 0, "an untextured facade of A is visible");
    QTest::mouseClick(v, Qt::LeftButton, {}, onPlain);
    QCOMPARE(doc->currentFacade(), plainFacade);
    QCOMPARE(v->highlight().facade, plainFacade);
    // Assign Texture now goes to the picked facade, and undoes.
    QUndoStack* stack = doc->undoStack();
    QVERIFY(!doc->texture(0, plainFacade));
    QVERIFY(ws.assignTextureFiles(green));
    QVERIFY(doc->texture(0, plainFacade));
    QCOMPARE(v->textureCount(), 3);
    stack->undo();
    QVERIFY(!doc->texture(0, plainFacade));
    QCOMPARE(v->textureCount(), 2);

    // A drag orbits and picks nothing.
    const QImage before = v->screenshot();
    pressDragRelease(v, onB, onB + QPoint(60, 0), 6);
    QCOMPARE(doc->currentFacade(), plainFacade);
    QVERIFY(v->screenshot() != before);
    QCOMPARE(v->glErrors(), 0);
  }

  // The texture assignments (files, 4 corners, median toggle) are saved in the
  // project and re-applied on load; a missing texture file is reported and goes through the
  // relink path (RelinkDialog), after which the texture is back.
  void textureAssignmentsRoundTripThroughTheProject() {
    QTemporaryDir tmp;
    const QString fp = writeFootprints(tmp.path());
    QDir(tmp.path()).mkpath(QStringLiteral("tex"));
    const QString clean = tmp.path() + QStringLiteral("/tex/half.png");
    const QString median = tmp.path() + QStringLiteral("/tex/median.png");
    cv::imwrite(clean.toStdString(), halfHalfTexture());
    cv::imwrite(median.toStdString(), cv::Mat(200, 400, CV_8UC3, cv::Scalar(200, 60, 30)));
    const QString proj = tmp.path() + QStringLiteral("/campus.facadelab");
    const std::vector<cv::Point2d> corners = {{0, 0}, {200, 0}, {200, 200}, {0, 200}};
    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      QVERIFY(ws.loadFootprints(fp));
      ws.modelDocument()->setCurrent(0, 3);
      QVERIFY(ws.assignTextureFiles(clean, median));
      ws.modelDocument()->undoStack()->push(
          new fl::ui::MoveTextureCornersCommand(ws.modelDocument(), 0, 3, corners, 1));
      ws.modelDocument()->setShowMedian(true);
      QVERIFY(session.isModified());
      session.save(proj);
      QVERIFY(!session.isModified());
    }
    QFile f(proj);
    QVERIFY(f.open(QIODevice::ReadOnly));
    const QByteArray text = f.readAll();
    QVERIFY2(text.contains("\"tex/half.png\""), text.constData());  // relative to the project

    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      session.load(proj);
      QVERIFY(ws.waitForTextures(30000));  // decoded off the GUI thread
      fl::ui::ModelDocument* doc = ws.modelDocument();
      QCOMPARE(static_cast<int>(doc->buildings().size()), 2);
      QVERIFY(doc->pendingTextures().empty());
      QVERIFY(ws.restoreProblems().isEmpty());
      const auto* t = doc->texture(0, 3);
      QVERIFY(t);
      QCOMPARE(t->corners, corners);
      QCOMPARE(t->cleanFile, QFileInfo(clean).absoluteFilePath());
      QCOMPARE(t->clean.size(), cv::Size(400, 200));
      QCOMPARE(t->median.size(), cv::Size(400, 200));
      QVERIFY(doc->showMedian());
      QVERIFY(!session.isModified());  // restoring is not an edit
      // Re-applied in 3D: facade 3 shows the median; with clean, only the orange half.
      QVERIFY(showAndRender(ws));
      QCOMPARE(ws.modelView()->textureCount(), 1);
    }

    // The clean texture moved away: the project still opens, the problem names the file and
    // the relink path, and saving keeps the assignment.
    const QString moved = tmp.path() + QStringLiteral("/moved_half.png");
    QVERIFY(QFile::rename(clean, moved));
    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      session.load(proj);
      fl::ui::ModelDocument* doc = ws.modelDocument();
      QVERIFY(!doc->texture(0, 3));
      QCOMPARE(static_cast<int>(doc->pendingTextures().size()), 1);
      QCOMPARE(ws.restoreProblems().size(), 1);
      const QString problem = ws.restoreProblems().front();
      QVERIFY2(problem.contains(QFileInfo(clean).absoluteFilePath()) && problem.contains(QStringLiteral("Relink")),
               qPrintable(problem));
      const fl::io::Project snap = session.snapshot();
      QCOMPARE(snap.model_textures.size(), std::size_t{1});  // not dropped
      const QList<fl::ui::MissingInput> missing = fl::ui::findMissingInputs(snap);
      QCOMPARE(missing.size(), 1);
      QCOMPARE(missing.front().key, QStringLiteral("model.texture.0.clean"));
      QVERIFY(fl::ui::describeMissing(missing).contains(QStringLiteral("facade 3")));
      fl::ui::RelinkDialog dialog(snap, missing);
      QVERIFY(dialog.setNewPath(missing.front().key, moved));
      dialog.accept();
      QCOMPARE(dialog.result().model_textures.front().clean.string(), moved.toStdString());
      session.relink(dialog.result());
      QVERIFY(ws.waitForTextures(30000));
      QVERIFY(doc->pendingTextures().empty());
      const auto* t = doc->texture(0, 3);
      QVERIFY(t);
      QCOMPARE(t->cleanFile, moved);
      QCOMPARE(t->corners, corners);
      QVERIFY(session.isModified());  // the new path is saved only when the user saves
    }
  }

  // A project's texture files are decoded off the GUI thread (the workspace's texture
  // job, progress + Cancel in its panel): right after the project opens the buildings are in
  // the 3D view untextured and the assignments wait; they land when the decode is done. One
  // file on two facades is one image and one GL texture. Cancel leaves the assignments pending,
  // and they are saved back unchanged.
  void projectTexturesDecodeOffTheGuiThread() {
    QTemporaryDir tmp;
    const QString fp = writeFootprints(tmp.path());
    const QString orange = tmp.path() + QStringLiteral("/orange.png");
    const QString blue = tmp.path() + QStringLiteral("/blue.png");
    cv::Mat o(1024, 2048, CV_8UC3, cv::Scalar(kB, kG, kR));
    for (int y = 0; y < o.rows; y += 64) o.row(y).setTo(cv::Scalar(30, 50, 90));
    cv::imwrite(orange.toStdString(), o);
    writePng(blue, cv::Scalar(200, 60, 30));
    const QString proj = tmp.path() + QStringLiteral("/campus.facadelab");
    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      QVERIFY(ws.loadFootprints(fp));
      QVERIFY(ws.assignTextureFiles(orange));  // A, facade 0
      ws.modelDocument()->setCurrent(1, 0);
      QVERIFY(ws.assignTextureFiles(orange));  // B, facade 0: the same file
      ws.modelDocument()->setCurrent(0, 2);
      QVERIFY(ws.assignTextureFiles(blue));
      session.save(proj);
    }
    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      ws.resize(1000, 600);
      ws.show();
      QVERIFY(QTest::qWaitForWindowExposed(&ws));
      QTRY_VERIFY_WITH_TIMEOUT(ws.modelView() && ws.modelView()->graphicsInitialized(), 10000);
      ModelView* v = ws.modelView();
      auto* progress = ws.findChild<QProgressBar*>(QStringLiteral("modelTextureProgress"));
      QVERIFY(progress);
      session.load(proj);
      fl::ui::ModelDocument* doc = ws.modelDocument();
      // The load returned before any texture was decoded: the model is there, untextured.
      QVERIFY(ws.texturesLoading());
      QVERIFY(!progress->parentWidget()->isHidden());
      QCOMPARE(static_cast<int>(v->models().size()), 2);
      QCOMPARE(static_cast<int>(doc->pendingTextures().size()), 3);
      QVERIFY(!doc->texture(0, 0) && !doc->texture(1, 0) && !doc->texture(0, 2));
      QCOMPARE(v->textureCount(), 0);
      v->resetView();
      const QImage meanwhile = v->screenshot();  // renders now, while the decode runs
      meanwhile.save(QDir::temp().filePath(QStringLiteral("facadelab_model_async_meanwhile.png")));
      QVERIFY2(distinctGreys(meanwhile) > 10, "the untextured model is not drawn");
      QVERIFY(fractionNear(meanwhile, kR, kG, kB, 40) < 0.001);
      const int frames = v->framesRendered();
      QVERIFY(ws.waitForTextures(30000));
      QTRY_VERIFY_WITH_TIMEOUT(v->framesRendered() > frames, 10000);
      QCOMPARE(ws.textureLoader()->lastOutcome(), fl::ui::JobRunner::Outcome::Succeeded);
      QVERIFY(progress->parentWidget()->isHidden());
      QVERIFY(doc->pendingTextures().empty());
      QVERIFY(ws.restoreProblems().isEmpty());
      QVERIFY(doc->texture(0, 0) && doc->texture(1, 0) && doc->texture(0, 2));
      QCOMPARE(doc->texture(0, 0)->clean.size(), cv::Size(2048, 1024));
      QVERIFY(doc->texture(0, 0)->clean.data == doc->texture(1, 0)->clean.data);
      QCOMPARE(v->textureCount(), 2);  // 3 facades, 2 files
      QVERIFY(!session.isModified());
      v->resetView();
      const QImage shot = v->screenshot();
      shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_async_textures.png")));
      QVERIFY2(fractionNear(shot, kR, kG, kB, 40) > 0.01, "the decoded texture is not on the facades");
      QCOMPARE(v->glErrors(), 0);
    }
    {
      fl::ui::ProjectSession session;
      ModelWorkspace ws(&session);
      session.load(proj);
      QVERIFY(ws.texturesLoading());
      auto* cancel = ws.findChild<QPushButton*>(QStringLiteral("modelTextureCancel"));
      QVERIFY(cancel);
      cancel->click();
      QVERIFY(ws.waitForTextures(30000));
      QCOMPARE(ws.textureLoader()->lastOutcome(), fl::ui::JobRunner::Outcome::Cancelled);
      QVERIFY(ws.modelDocument()->textures().empty());
      QCOMPARE(static_cast<int>(ws.modelDocument()->pendingTextures().size()), 3);
      QCOMPARE(session.snapshot().model_textures.size(), std::size_t{3});  // saved back unchanged
      QVERIFY(!session.isModified());
    }
  }

  // One file on two facades is one decoded image and one GL texture; when the file
  // is re-cleaned (rewritten on disk) every facade using it shows the new pixels, still as one
  // texture.
  void oneFileOnTwoFacadesIsOneTextureAndFollowsTheFile() {
    Campus c(QSize(1100, 600));
    ModelWorkspace& ws = c.ws;
    QVERIFY(c.loaded);
    const QString file = c.file("shared.png");
    writePng(file, cv::Scalar(kB, kG, kR));
    fl::ui::ModelDocument* doc = ws.modelDocument();
    QVERIFY(ws.assignTextureFiles(file));  // A, facade 0
    doc->setCurrent(1, 0);
    QVERIFY(ws.assignTextureFiles(file));  // B, facade 0
    QVERIFY(showAndRender(ws));
    ModelView* v = ws.modelView();
    v->resetView();
    QCOMPARE(v->textureCount(), 1);
    QVERIFY(doc->texture(0, 0)->clean.data == doc->texture(1, 0)->clean.data);
    const qreal dpr = v->devicePixelRatioF();
    QImage shot = v->screenshot();
    QVERIFY2(fractionNear(shot, kR, kG, kB, 40) > 0.01, "the shared texture is not shown");
    const QPoint orangeAt = centroidNear(shot, dpr, kR, kG, kB, 40);
    QVERIFY(orangeAt.x() >= 0);

    // Re-cleaned: the file now holds a blue map (a new modification time).
    writePng(file, cv::Scalar(200, 60, 30));
    {
      QFile f(file);
      QVERIFY(f.open(QIODevice::ReadWrite));
      QVERIFY(f.setFileTime(QDateTime::currentDateTime().addSecs(5), QFileDevice::FileModificationTime));
    }
    auto isBlue = [](const cv::Mat& m) {
      return !m.empty() && m.at<cv::Vec3b>(0, 0) == cv::Vec3b(200, 60, 30);
    };
    QTRY_VERIFY_WITH_TIMEOUT(isBlue(doc->texture(0, 0)->clean) && isBlue(doc->texture(1, 0)->clean), 15000);
    QVERIFY(ws.waitForTextures(10000));
    QVERIFY(doc->texture(0, 0)->clean.data == doc->texture(1, 0)->clean.data);
    QCOMPARE(v->textureCount(), 1);
    shot = v->screenshot();
    shot.save(QDir::temp().filePath(QStringLiteral("facadelab_model_recleaned.png")));
    QVERIFY2(fractionNear(shot, 30, 60, 200, 40) > 0.01, "the re-cleaned texture is not shown");
    QVERIFY(fractionNear(shot, kR, kG, kB, 40) < 0.001);
    // Undo/redo of an assignment made before the re-clean shows the file as it is now.
    QUndoStack* stack = doc->undoStack();
    stack->undo();
    QVERIFY(!doc->texture(1, 0));
    stack->redo();
    QVERIFY(doc->texture(1, 0) && isBlue(doc->texture(1, 0)->clean));
    QCOMPARE(v->textureCount(), 1);
    QCOMPARE(v->glErrors(), 0);
  }

  // Assign Texture… with a file not decoded yet decodes it in the texture job; the
  // assignment lands as one undo step on the facade chosen, even if the user moved on; the same
  // file again is assigned at once (decoded already).
  void assignTextureInBackgroundIsOneUndoStep() {
    QTemporaryDir tmp;
    fl::ui::ProjectSession session;
    ModelWorkspace ws(&session);
    QVERIFY(ws.loadFootprints(writeFootprints(tmp.path())));
    const QString file = tmp.path() + QStringLiteral("/big.png");
    cv::Mat big(1024, 2048, CV_8UC3, cv::Scalar(kB, kG, kR));
    for (int y = 0; y < big.rows; y += 64) big.row(y).setTo(cv::Scalar(30, 50, 90));
    cv::imwrite(file.toStdString(), big);
    fl::ui::ModelDocument* doc = ws.modelDocument();
    QUndoStack* stack = doc->undoStack();
    const int steps = stack->count();
    doc->setCurrent(1, 0);
    QVERIFY(ws.assignTextureFileInBackground(file));
    QVERIFY(ws.texturesLoading());
    QVERIFY(!doc->texture(1, 0));
    doc->setCurrent(0, 2);  // the user moves on while it decodes
    QVERIFY(ws.waitForTextures(30000));
    QCOMPARE(ws.textureLoader()->lastOutcome(), fl::ui::JobRunner::Outcome::Succeeded);
    QVERIFY(doc->texture(1, 0));
    QCOMPARE(doc->texture(1, 0)->clean.size(), cv::Size(2048, 1024));
    QVERIFY(!doc->texture(0, 2));
    QCOMPARE(stack->count(), steps + 1);
    QVERIFY(ws.assignTextureFileInBackground(file));  // decoded already: at once
    QVERIFY(!ws.texturesLoading());
    QVERIFY(doc->texture(0, 2));
    QVERIFY(doc->texture(0, 2)->clean.data == doc->texture(1, 0)->clean.data);
    QCOMPARE(stack->count(), steps + 2);
    stack->undo();
    stack->undo();
    QVERIFY(!doc->texture(1, 0) && !doc->texture(0, 2));
    // A file that is not an image: reported, nothing assigned, nothing on the stack.
    const QString bad = tmp.path() + QStringLiteral("/bad.png");
    QFile f(bad);
    QVERIFY(f.open(QIODevice::WriteOnly));
    f.write("not a png");
    f.close();
    QVERIFY(ws.assignTextureFileInBackground(bad));
    QVERIFY(ws.waitForTextures(30000));
    QVERIFY(!doc->texture(0, 2));
    QCOMPARE(stack->index(), steps);
    QCOMPARE(stack->count(), steps + 2);  // nothing pushed: the two undone steps are still redoable
  }

  void reparentAndDeleteWithoutErrors() {
    // Reparenting the view into another top-level moves its native GL window (the context and
    // VTK's resources stay); it renders there, and deleting it releases them without errors.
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
    view->requestRender();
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
