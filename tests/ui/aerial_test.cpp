// UI tests of the Aerial workspace: real widgets driven with QTest (offscreen) on a synthetic
// aerial map with ground truth (engine/synth/aerial). Assertions are measured outcomes (bucket
// coverage of the plan, traced error to the true track vs the raw GPS), never timings.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>

#include <QtTest>

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QLabel>
#include <QPushButton>
#include <QSlider>
#include <QSpinBox>

#include <nlohmann/json.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/road_tracer.h"
#include "engine/geometry/polygon.h"
#include "engine/io/gpx.h"
#include "engine/io/project.h"
#include "engine/synth/aerial.h"
#include "tests/ui/ui_test_util.h"
#include "ui/documents/aerial_document.h"
#include "ui/documents/autosave.h"
#include "ui/documents/project_session.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/aerial_panel.h"
#include "ui/views/aerial_overlay.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"

using fl::ui::AerialDocument;
using fl::ui::AerialWorkspace;
using fl::ui::MainWindow;

namespace {

struct Fixture {
  std::unique_ptr<MainWindow> window;
  AerialWorkspace* ws = nullptr;
  AerialDocument* doc = nullptr;
};

Fixture makeWindow() {
  Fixture f;
  f.window = fl::ui::test::makeWindow();
  f.window->setWorkspace(QStringLiteral("aerial"));
  f.ws = qobject_cast<AerialWorkspace*>(f.window->workspace(QStringLiteral("aerial")));
  f.doc = f.ws ? f.ws->aerialDocument() : nullptr;
  return f;
}

// Clicks the view where world point `w` (map metres) is drawn.
void clickWorld(AerialWorkspace* ws, const cv::Point2d& w, Qt::MouseButton b = Qt::LeftButton) {
  const QPoint p = ws->view()->mapFromScene(ws->aerialDocument()->worldToScene(w));
  QTest::mouseClick(ws->view()->viewport(), b, {}, p);
}

cv::Point2d centroid(const fl::geometry::Polygon& poly) {
  cv::Point2d c;
  for (const auto& p : poly.points) c += p;
  return c * (1.0 / static_cast<double>(poly.points.size()));
}

}  // namespace

class AerialTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void planClickedBuilding();
  void traceCorrectsTrackWithLiveParticles();
  void footprintVertexEditUndo();
  void badInputsAreReported();
  void saveReloadKeepsPlanAndTraceAndExports();
  void routePlaybackMovesCameraAlongTour();
  void drawFootprintUndoAndBowTie();
  void tracerPauseStepResumeMatchesUninterrupted();
  void tracerCancelWhilePaused();
  void mapOffsetTracesLikeTheCli();

 private:
  const QString& synthDir();
  QString file(const char* name) { return synthDir() + QLatin1Char('/') + QLatin1String(name); }
  // Map + footprints (+ GPS) loaded into the workspace.
  void loadInputs(Fixture& f, bool gps);
  // A rectangular building clicked on and planned; returns its index.
  int planRectBuilding(Fixture& f);
  void trace(Fixture& f);
  // Export plan / tour / track and read them back.
  void checkExports(Fixture& f);

  QTemporaryDir tmp_;
  QString dir_;
};

void AerialTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  fl::ui::test::initUiTestEnvironment(tmp_, QStringLiteral("facadelab-ui-aerial-test"));
  // Shared by the test processes (ctest runs one per function): written once, then reused.
  dir_ = QDir::temp().filePath(QStringLiteral("facadelab-ui-aerial-synth-seed1-v1"));
}

const QString& AerialTest::synthDir() {
  if (!QFileInfo::exists(dir_ + QStringLiteral("/done"))) {
    fl::synth::AerialOptions o;  // 600 × 600 m at 1 m/px, GPS σ = 8 m, outliers, 20 s outage
    o.seed = 1;
    const fl::synth::AerialScene scene = fl::synth::generateAerial(o);
    // Written beside and renamed, so a reader never sees half a folder.
    const QString part = dir_ + QStringLiteral(".part%1").arg(QCoreApplication::applicationPid());
    fl::synth::writeAerial(scene, o, part.toStdString());
    QFile marker(part + QStringLiteral("/done"));
    if (marker.open(QIODevice::WriteOnly)) marker.close();
    QDir(dir_).removeRecursively();
    QDir().rename(part, dir_);
  }
  return dir_;
}

void AerialTest::loadInputs(Fixture& f, bool gps) {
  QVERIFY(f.ws && f.doc);
  QVERIFY(f.ws->openMap(file("aerial.png")));
  QVERIFY(f.window->waitForJobs(60000));
  QVERIFY(f.doc->hasImage());
  QVERIFY2(f.doc->georef().has_value(), qPrintable(f.doc->georefError()));
  QVERIFY(f.ws->loadFootprints(file("footprints.geojson")));
  QCOMPARE(f.doc->buildings().size(), std::size_t(18));
  QVERIFY(f.ws->loadRoads(file("roads.geojson")));
  if (gps) {
    QVERIFY(f.ws->loadGpsTrack(file("gps.gpx")));
    QVERIFY(f.doc->fixes().size() > 50);
  }
  f.ws->view()->fitToWindow();
  QApplication::processEvents();
}

int AerialTest::planRectBuilding(Fixture& f) {
  // The first rectangular building (its centroid is inside it).
  int target = -1;
  for (std::size_t i = 0; i < f.doc->buildings().size() && target < 0; ++i)
    if (f.doc->buildings()[i].footprint.points.size() == 4) target = static_cast<int>(i);
  if (target < 0) return -1;
  clickWorld(f.ws, centroid(f.doc->buildings()[static_cast<std::size_t>(target)].footprint));
  if (f.doc->selectedBuilding() != target) return -2;
  QPushButton* plan = f.ws->panel()->planButton();
  if (!plan->isEnabled()) return -3;
  QTest::mouseClick(plan, Qt::LeftButton);
  if (!f.window->waitForJobs(60000)) return -4;
  return target;
}

void AerialTest::trace(Fixture& f) {
  QPushButton* b = f.ws->panel()->traceButton();
  QVERIFY(b->isEnabled());
  QTest::mouseClick(b, Qt::LeftButton);
  QVERIFY(f.window->jobRunner()->isBusy());
  QVERIFY(f.window->waitForJobs(120000));
  QCOMPARE(f.window->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Succeeded);
}

void AerialTest::planClickedBuilding() {
  Fixture f = makeWindow();
  loadInputs(f, false);
  // A click on empty ground selects nothing.
  clickWorld(f.ws, f.doc->georef()->pixelToWorld({2, 2}));
  QCOMPARE(f.doc->selectedBuilding(), -1);
  QVERIFY(!f.ws->panel()->planButton()->isEnabled());
  const int target = planRectBuilding(f);
  QVERIFY2(target >= 0, qPrintable(QString::number(target)));
  QCOMPARE(f.window->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Succeeded);
  const auto plan = f.doc->plan();
  QVERIFY(plan);
  QCOMPARE(plan->plan.building, target);
  // §3.1: every perimeter bucket of the footprint reaches its goodness threshold.
  QVERIFY2(plan->plan.fraction_covered >= 0.99, qPrintable(QString::number(plan->plan.fraction_covered)));
  QVERIFY(!plan->plan.guards.empty());
  // The MST tour is within 1.3× the 2-opt tour, and both are shown in the panel.
  QVERIFY(plan->plan.tour.length <= 1.3 * plan->plan.tour_2opt.length + 1e-6);
  const QString info = f.ws->panel()->planInfo()->text();
  QVERIFY2(info.contains(QString::number(plan->plan.tour_2opt.length, 'f', 1)), qPrintable(info));
  QVERIFY(info.contains(QString::number(plan->plan.tour.length, 'f', 1)));
  // The smoothed tour never enters a building.
  const fl::aerial::Scene scene(f.doc->buildings());
  for (const auto& p : plan->plan.tour.smoothed) QCOMPARE(scene.buildingAt(p), -1);
  // The goodness heat map layer is there, drawn in the map's pixels around the building.
  const fl::ui::Layer* heat = f.doc->layer(QStringLiteral("goodness"));
  QVERIFY(heat);
  QVERIFY(!heat->image.isNull());
  const QPointF c = f.doc->worldToScene(centroid(f.doc->buildings()[static_cast<std::size_t>(target)].footprint));
  QVERIFY(heat->transform.mapRect(QRectF(heat->image.rect())).contains(c));
  QVERIFY(f.ws->view()->layerItem(QStringLiteral("goodness")));
  // One undo step: undo removes the plan and its layer, redo brings both back.
  f.doc->undoStack()->undo();
  QVERIFY(!f.doc->plan());
  QVERIFY(!f.doc->layer(QStringLiteral("goodness")));
  f.doc->undoStack()->redo();
  QCOMPARE(f.doc->plan(), plan);
  QVERIFY(f.doc->layer(QStringLiteral("goodness")));
}

void AerialTest::traceCorrectsTrackWithLiveParticles() {
  Fixture f = makeWindow();
  loadInputs(f, true);
  trace(f);
  const auto t = f.doc->trace();
  QVERIFY(t);
  QVERIFY(t->points.size() >= f.doc->fixes().size());
  // The live cloud was shown while the job ran, and is gone afterwards.
  QVERIFY2(f.ws->particleFramesShown() > 0, "no particle preview reached the view");
  QCOMPARE(f.ws->overlay()->particleCount(), std::size_t(0));
  // Measured truth: the corrected track is closer to the true track than the raw GPS.
  const auto truthTracks = fl::io::readGpx(file("truth_track.gpx").toStdString());
  std::vector<cv::Point2d> truth, corrected, raw;
  for (const auto& s : truthTracks.front().segments)
    for (const auto& p : s) truth.push_back(f.doc->georef()->gpsToMap(p.lat, p.lon));
  for (const auto& p : t->points)
    if (p.has_fix) corrected.push_back(p.position);
  for (const auto& x : f.doc->fixes()) raw.push_back(x.position);
  const double eTrace = fl::aerial::meanDistanceToPolyline(corrected, truth);
  const double eGps = fl::aerial::meanDistanceToPolyline(raw, truth);
  qInfo("trace error to the true track %.2f m, raw GPS %.2f m", eTrace, eGps);
  QVERIFY2(eTrace < 0.6 * eGps, qPrintable(QStringLiteral("%1 vs %2").arg(eTrace).arg(eGps)));
  QVERIFY(f.ws->panel()->traceInfo()->text().contains(QStringLiteral("mean shift")));
  // Undo removes the correction as one step.
  f.doc->undoStack()->undo();
  QVERIFY(!f.doc->trace());
}

void AerialTest::footprintVertexEditUndo() {
  Fixture f = makeWindow();
  loadInputs(f, false);
  int target = -1;
  for (std::size_t i = 0; i < f.doc->buildings().size() && target < 0; ++i)
    if (f.doc->buildings()[i].footprint.points.size() == 4) target = static_cast<int>(i);
  QVERIFY(target >= 0);
  const auto before = f.doc->buildings()[static_cast<std::size_t>(target)].footprint.points;
  clickWorld(f.ws, centroid(f.doc->buildings()[static_cast<std::size_t>(target)].footprint));
  QCOMPARE(f.doc->selectedBuilding(), target);
  // Drag vertex 0 outward along the diagonal by 4 m.
  QWidget* vp = f.ws->view()->viewport();
  const cv::Point2d v0 = before[0];
  const cv::Point2d out = v0 + 4.0 * (v0 - centroid({before})) * (1.0 / cv::norm(v0 - centroid({before})));
  const QPoint a = f.ws->view()->mapFromScene(f.doc->worldToScene(v0));
  const QPoint b = f.ws->view()->mapFromScene(f.doc->worldToScene(out));
  fl::ui::test::pressDragRelease(vp, a, b, 1);
  const auto after = f.doc->buildings()[static_cast<std::size_t>(target)].footprint.points;
  const double px = f.doc->metresPerPixel() / f.ws->view()->zoom();
  QVERIFY2(cv::norm(after[0] - out) <= 1.5 * px + 1e-6, qPrintable(QString::number(cv::norm(after[0] - out))));
  QCOMPARE(after[1], before[1]);
  QCOMPARE(f.doc->undoStack()->count(), 1);
  f.doc->undoStack()->undo();
  QCOMPARE(f.doc->buildings()[static_cast<std::size_t>(target)].footprint.points[0], v0);
  // Dragging vertex 0 across the opposite edge would self-intersect: refused, nothing changes.
  const QPoint far = f.ws->view()->mapFromScene(f.doc->worldToScene(
      before[1] + (before[2] - before[1]) * 0.5 + (before[2] - before[3]) * 0.5));
  fl::ui::test::pressDragRelease(vp, a, far, 1);
  QCOMPARE(f.doc->buildings()[static_cast<std::size_t>(target)].footprint.points[0], v0);
  QVERIFY2(f.window->lastError().contains(QStringLiteral("self-intersect")), qPrintable(f.window->lastError()));
  QCOMPARE(f.doc->undoStack()->index(), 0);
}

void AerialTest::badInputsAreReported() {
  Fixture f = makeWindow();
  loadInputs(f, true);
  const std::size_t fixes = f.doc->fixes().size();
  const auto write = [this](const char* name, const char* text) {
    const QString p = tmp_.filePath(QLatin1String(name));
    QFile out(p);
    if (out.open(QIODevice::WriteOnly)) out.write(text);
    return p;
  };
  // Garbage CSV: the error names the file, the line and the value; the track is kept.
  const QString csv = write("bad.csv", "lat,lon,time\n43.0,-79.0,0\n43.0001,abc,1\n");
  QVERIFY(!f.ws->loadGpsTrack(csv));
  QVERIFY2(f.window->lastError().contains(QStringLiteral("bad.csv: line 3")), qPrintable(f.window->lastError()));
  QVERIFY(f.window->lastError().contains(QStringLiteral("abc")));
  QCOMPARE(f.doc->fixes().size(), fixes);
  // GPX whose time goes backwards.
  const QString gpx = write("back.gpx",
      "<?xml version=\"1.0\"?><gpx version=\"1.1\" creator=\"t\"><trk><trkseg>"
      "<trkpt lat=\"43.0\" lon=\"-79.0\"><time>2024-05-01T10:00:05Z</time></trkpt>"
      "<trkpt lat=\"43.0001\" lon=\"-79.0\"><time>2024-05-01T10:00:01Z</time></trkpt>"
      "</trkseg></trk></gpx>");
  QVERIFY(!f.ws->loadGpsTrack(gpx));
  QVERIFY2(f.window->lastError().contains(QStringLiteral("time goes backwards")), qPrintable(f.window->lastError()));
  QCOMPARE(f.doc->fixes().size(), fixes);
  // A self-intersecting footprint: the error names the feature; the footprints are kept.
  const QString fp = write("bowtie.geojson",
      "{\"type\":\"FeatureCollection\",\"features\":[{\"type\":\"Feature\",\"properties\":{\"id\":\"bow\","
      "\"height\":10},\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[0,0],[10,10],[10,0],[0,10],[0,0]]]}}]}");
  QVERIFY(!f.ws->loadFootprints(fp));
  QVERIFY2(f.window->lastError().contains(QStringLiteral("self-intersect")), qPrintable(f.window->lastError()));
  QCOMPARE(f.doc->buildings().size(), std::size_t(18));
  // A map without a world file: opened as a picture, with the reason it cannot be placed.
  const QString plain = tmp_.filePath(QStringLiteral("plain.png"));
  QVERIFY(QFile::copy(file("aerial.png"), plain));
  QVERIFY(f.ws->openMap(plain));
  QVERIFY(f.window->waitForJobs(60000));
  QVERIFY(!f.doc->georef());
  QVERIFY2(f.doc->georefError().contains(QStringLiteral("world file")), qPrintable(f.doc->georefError()));
  QVERIFY(f.doc->fixes().empty());
  QVERIFY(!f.ws->panel()->traceButton()->isEnabled());
  QVERIFY(f.ws->panel()->inputInfo()->text().contains(QStringLiteral("world file")));
}

void AerialTest::saveReloadKeepsPlanAndTraceAndExports() {
  const QString project = tmp_.filePath(QStringLiteral("aerial.facadelab"));
  double coverage = 0, tourLen = 0, shift = 0;
  std::string id;
  {
    Fixture f = makeWindow();
    loadInputs(f, true);
    // Change an option through its spin box: saved with the project (the map offset too).
    f.ws->panel()->grid()->setValue(4.0);
    QCOMPARE(f.doc->planOptions().grid, 4.0);
    auto* offsetN = f.ws->panel()->findChild<QDoubleSpinBox*>(QStringLiteral("aerialMapOffsetN"));
    QVERIFY(offsetN);
    offsetN->setValue(-1.5);
    QCOMPARE(f.doc->tracerOptions().map_offset_m.y, -1.5);
    QVERIFY(planRectBuilding(f) >= 0);
    trace(f);
    coverage = f.doc->plan()->plan.fraction_covered;
    tourLen = f.doc->plan()->plan.tour.length;
    shift = f.doc->trace()->meanShift();
    id = f.doc->buildings()[static_cast<std::size_t>(f.doc->selectedBuilding())].id;
    QVERIFY(f.window->saveProjectAs(project));
    checkExports(f);
  }
  Fixture g = makeWindow();
  QVERIFY(g.window->openPath(project));
  QVERIFY(g.window->waitForJobs(60000));
  QVERIFY(g.doc->hasImage());
  QCOMPARE(g.doc->buildings().size(), std::size_t(18));
  QVERIFY(g.doc->selectedBuilding() >= 0);
  QCOMPARE(g.doc->buildings()[static_cast<std::size_t>(g.doc->selectedBuilding())].id, id);
  QCOMPARE(g.doc->planOptions().grid, 4.0);
  QCOMPARE(g.ws->panel()->grid()->value(), 4.0);
  QCOMPARE(g.doc->tracerOptions().map_offset_m.y, -1.5);
  QCOMPARE(g.ws->panel()->findChild<QDoubleSpinBox*>(QStringLiteral("aerialMapOffsetN"))->value(), -1.5);
  QVERIFY(g.doc->plan());
  QCOMPARE(g.doc->plan()->plan.fraction_covered, coverage);
  QCOMPARE(g.doc->plan()->plan.tour.length, tourLen);
  QVERIFY(g.doc->trace());
  QVERIFY(std::abs(g.doc->trace()->meanShift() - shift) < 1e-9);
  QVERIFY(!g.doc->fixes().empty());
  QVERIFY(!g.window->session()->isModified());
}

void AerialTest::checkExports(Fixture& f) {
  const QString plan = tmp_.filePath(QStringLiteral("out/plan.geojson"));
  QDir().mkpath(tmp_.filePath(QStringLiteral("out")));
  QVERIFY(f.ws->exportPlan(plan));
  std::ifstream in(plan.toStdString());
  const nlohmann::json j = nlohmann::json::parse(in);
  int guards = 0;
  for (const auto& feat : j["features"]) guards += feat["properties"]["kind"] == "guard" ? 1 : 0;
  QCOMPARE(guards, static_cast<int>(f.doc->plan()->plan.guards.size()));
  // RFC 7946: lon/lat and no crs member; the first guard comes back onto its map metres.
  QVERIFY(!j.contains("facadelab:crs") && !j.contains("crs"));
  for (const auto& feat : j["features"]) {
    if (feat["properties"]["kind"] != "guard" || feat["properties"]["tour_index"] != 0) continue;
    const auto& c = feat["geometry"]["coordinates"];
    const auto& plan0 = f.doc->plan()->plan;
    const cv::Point2d g0 = plan0.guards[static_cast<std::size_t>(plan0.tour.order[0])].position;
    QVERIFY(cv::norm(f.doc->georef()->gpsToMap(c[1].get<double>(), c[0].get<double>()) - g0) < 0.01);
  }
  // The tour as GPX in WGS84 comes back onto the same map metres.
  const QString tour = tmp_.filePath(QStringLiteral("out/tour.gpx"));
  QVERIFY(f.ws->exportTourGpx(tour));
  const auto trk = fl::io::readGpx(tour.toStdString());
  const auto& pts = trk.front().segments.front();
  QCOMPARE(pts.size(), f.doc->plan()->plan.tour.smoothed.size());
  const cv::Point2d back = f.doc->georef()->gpsToMap(pts.front().lat, pts.front().lon);
  QVERIFY(cv::norm(back - f.doc->plan()->plan.tour.smoothed.front()) < 0.01);
  const QString gpx = tmp_.filePath(QStringLiteral("out/traced.gpx"));
  QVERIFY(f.ws->exportTrack(gpx));
  QCOMPARE(fl::io::readGpx(gpx.toStdString()).front().pointCount(), f.doc->trace()->points.size());
  const QString geo = tmp_.filePath(QStringLiteral("out/traced.geojson"));
  QVERIFY(f.ws->exportTrack(geo));
  QVERIFY(QFileInfo(geo).size() > 100);
}

// Distance from p to a polyline.
static double distanceToPolyline(const std::vector<cv::Point2d>& line, const cv::Point2d& p) {
  double best = 1e300;
  for (std::size_t k = 1; k < line.size(); ++k) {
    const cv::Point2d a = line[k - 1], d = line[k] - a;
    const double l2 = d.dot(d);
    const double t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
    best = std::min(best, cv::norm(p - (a + t * d)));
  }
  return best;
}

void AerialTest::routePlaybackMovesCameraAlongTour() {
  Fixture f = makeWindow();
  loadInputs(f, false);
  QPushButton* play = f.ws->panel()->playButton();
  QVERIFY(!play->isEnabled());  // no plan, no tour to play
  const int target = planRectBuilding(f);
  QVERIFY2(target >= 0, qPrintable(QString::number(target)));
  const auto plan = f.doc->plan();
  QVERIFY(plan && plan->plan.tour.smoothed.size() >= 2);
  const auto& tour = plan->plan.tour.smoothed;
  QVERIFY(play->isEnabled());
  QCOMPARE(f.ws->playbackDistance(), 0.0);

  // Play: after a while the marker has moved along the smoothed tour (and is on it).
  QTest::mouseClick(play, Qt::LeftButton);
  QVERIFY(f.ws->isPlaying());
  QTRY_VERIFY_WITH_TIMEOUT(f.ws->playbackDistance() > 0.02 * f.ws->playbackLength(), 10000);
  const cv::Point2d moving = f.ws->playbackPosition();
  QVERIFY(cv::norm(moving - tour.front()) > 0.5);
  QVERIFY(distanceToPolyline(tour, moving) < 1e-6);
  QVERIFY(f.ws->panel()->playSlider()->value() > 0);

  // The overlay's ray fan is the θ-wide view at the marker: one ray per ray of the planner's
  // turn inside θ, each ending at its first building hit (or d_max), never passing through one.
  const auto& pb = f.ws->overlay()->playback();
  QVERIFY(pb.active);
  const int w = static_cast<int>(std::lround(plan->view.fov_h_deg / 360.0 * plan->view.rays));
  QCOMPARE(static_cast<int>(pb.rayEnds.size()), w);
  const fl::aerial::Scene scene(f.doc->buildings());
  int hits = 0;
  for (const auto& e : pb.rayEnds) {
    const double d = cv::norm(e - pb.position);
    QVERIFY(d <= plan->view.d_max + 1e-6);
    QVERIFY(!scene.segmentBlocked(pb.position, pb.position + 0.98 * (e - pb.position)));
    if (d < plan->view.d_max - 1e-6) ++hits;
  }
  QVERIFY(hits > 0);  // the camera looks at the building it planned for

  // Pause stops the marker.
  QTest::mouseClick(play, Qt::LeftButton);
  QVERIFY(!f.ws->isPlaying());
  const double paused = f.ws->playbackDistance();
  QTest::qWait(300);
  QCOMPARE(f.ws->playbackDistance(), paused);

  // The facade buckets light up as the camera passes the guards: the coverage shown is
  // nondecreasing along the tour, starts with the first guard's alone and ends as the plan's.
  {
    const std::size_t nb = plan->plan.buckets.size();
    std::vector<double> prev(nb, 0.0);
    int litBefore = -1, steps = 0, grew = 0;
    for (int v = 0; v <= fl::ui::AerialPanel::kPlaySteps; v += fl::ui::AerialPanel::kPlaySteps / 20) {
      f.ws->panel()->playSlider()->setValue(v);
      const auto& lit = f.ws->overlay()->playback().buckets;
      QCOMPARE(lit.size(), nb);
      int on = 0;
      for (std::size_t b = 0; b < nb; ++b) {
        QVERIFY(lit[b] >= prev[b] - 1e-12);
        on += lit[b] >= plan->plan.threshold - 1e-9 ? 1 : 0;
      }
      if (v == 0) {
        const auto& g0 = plan->plan.guards[static_cast<std::size_t>(plan->plan.tour.order.front())];
        double sum0 = 0.0, want = 0.0;
        for (const double x : lit) sum0 += x;
        for (const auto& d : g0.deposits) want += d.second;
        QVERIFY2(std::abs(sum0 - want) < 1e-9, qPrintable(QStringLiteral("%1 vs %2").arg(sum0).arg(want)));
      }
      grew += on > litBefore && litBefore >= 0 ? 1 : 0;
      litBefore = on;
      prev = lit;
      ++steps;
    }
    for (std::size_t b = 0; b < nb; ++b) QVERIFY(std::abs(prev[b] - plan->plan.buckets[b]) < 1e-9);
    QVERIFY(grew >= 1);  // more buckets covered later than at the start
    QVERIFY2(f.ws->panel()->playInfo()->text().contains(QStringLiteral("buckets covered so far")),
             qPrintable(f.ws->panel()->playInfo()->text()));
    qInfo("route preview: %d positions, covered buckets grew %d times, all %zu at the end", steps,
          grew, nb);
  }

  // The slider at its end puts the camera at the last tour point; at 0 at the first.
  f.ws->panel()->playSlider()->setValue(fl::ui::AerialPanel::kPlaySteps);
  QVERIFY(cv::norm(f.ws->playbackPosition() - tour.back()) < 1e-6);
  QVERIFY(cv::norm(f.ws->overlay()->playback().position - tour.back()) < 1e-6);
  f.ws->panel()->playSlider()->setValue(0);
  QVERIFY(cv::norm(f.ws->playbackPosition() - tour.front()) < 1e-6);

  // Undoing the plan hides the camera and disables playback.
  f.doc->undoStack()->undo();
  QVERIFY(!f.ws->overlay()->playback().active);
  QVERIFY(!play->isEnabled());
}

void AerialTest::drawFootprintUndoAndBowTie() {
  Fixture f = makeWindow();
  loadInputs(f, false);
  const std::size_t n0 = f.doc->buildings().size();
  // A 24 m square on open ground (no building edge or interior within it).
  const fl::aerial::Scene scene(f.doc->buildings());
  const double side = 24.0;
  const cv::Point2d c0 = f.doc->georef()->pixelToWorld({0, 0});
  const cv::Point2d c1 = f.doc->georef()->pixelToWorld({599, 599});
  const cv::Point2d lo(std::min(c0.x, c1.x), std::min(c0.y, c1.y)), hi(std::max(c0.x, c1.x), std::max(c0.y, c1.y));
  std::vector<cv::Point2d> sq;
  for (double y = lo.y + 40; y + side < hi.y - 40 && sq.empty(); y += 15)
    for (double x = lo.x + 40; x + side < hi.x - 40 && sq.empty(); x += 15) {
      const std::vector<cv::Point2d> c{{x, y}, {x + side, y}, {x + side, y + side}, {x, y + side}};
      bool free = scene.buildingAt({x + side / 2, y + side / 2}) < 0;
      for (int k = 0; k < 4 && free; ++k) free = !scene.segmentBlocked(c[k], c[(k + 1) % 4]);
      if (free) sq = c;
    }
  QVERIFY(!sq.empty());
  // Zoom in so that a view pixel is small against the square.
  f.ws->view()->fitInView(QRectF(f.doc->worldToScene(sq[3] + cv::Point2d(-30, 30)),
                                 f.doc->worldToScene(sq[1] + cv::Point2d(30, -30))), Qt::KeepAspectRatio);
  QApplication::processEvents();
  f.ws->panel()->drawHeight()->setValue(17.5);
  QTest::mouseClick(f.ws->panel()->drawButton(), Qt::LeftButton);
  QVERIFY(f.ws->isDrawing());
  QWidget* vp = f.ws->view()->viewport();
  const auto viewPt = [&](const cv::Point2d& w) { return f.ws->view()->mapFromScene(f.doc->worldToScene(w)); };
  std::vector<cv::Point2d> clicked;  // where the clicks land in map metres (pixel-rounded)
  for (const auto& p : sq) {
    QTest::mouseClick(vp, Qt::LeftButton, {}, viewPt(p));
    clicked.push_back(f.doc->sceneToWorld(f.ws->view()->mapToScene(viewPt(p))));
  }
  QCOMPARE(f.ws->draftVertices().size(), std::size_t(4));
  QCOMPARE(f.doc->buildings().size(), n0);  // not added before it is closed
  QTest::mouseClick(vp, Qt::LeftButton, {}, viewPt(sq[0]));  // click the first vertex: close
  QCOMPARE(f.doc->buildings().size(), n0 + 1);
  QVERIFY(f.ws->draftVertices().empty());
  const auto& added = f.doc->buildings().back();
  QCOMPARE(added.height, 17.5);
  QVERIFY(fl::geometry::signedArea(added.footprint) > 0);  // stored counter-clockwise
  const double area = fl::geometry::signedArea(added.footprint);
  QVERIFY(std::abs(area - std::abs(fl::geometry::signedArea({clicked}))) < 1e-6);
  const double px = f.doc->metresPerPixel() / f.ws->view()->zoom();  // metres per view pixel
  QVERIFY2(std::abs(area - side * side) <= 4 * side * px + 1e-6, qPrintable(QString::number(area)));
  QCOMPARE(f.doc->undoStack()->count(), 1);  // one undo step
  // Saved with the project like the loaded footprints.
  fl::io::Project project;
  f.doc->writeTo(project);
  const auto& saved = project.corrections["aerial"]["footprints"];
  QCOMPARE(saved.size(), n0 + 1);
  QCOMPARE(saved.back()["id"].get<std::string>(), added.id);
  QCOMPARE(saved.back()["height"].get<double>(), 17.5);
  AerialDocument reloaded;
  reloaded.readFrom(project);
  QCOMPARE(reloaded.buildings().size(), n0 + 1);
  QCOMPARE(reloaded.buildings().back().id, added.id);
  QVERIFY(std::abs(fl::geometry::signedArea(reloaded.buildings().back().footprint) - area) < 1e-6);
  clickWorld(f.ws, sq[0]);  // still drawing: a click is a vertex, not a selection
  QCOMPARE(f.ws->draftVertices().size(), std::size_t(1));
  QTest::mouseClick(f.ws->panel()->drawButton(), Qt::LeftButton);  // tool off drops the draft
  QVERIFY(!f.ws->isDrawing());
  QVERIFY(f.ws->draftVertices().empty());
  // Undo removes it, redo brings it back.
  f.doc->undoStack()->undo();
  QCOMPARE(f.doc->buildings().size(), n0);
  f.doc->undoStack()->redo();
  QCOMPARE(f.doc->buildings().size(), n0 + 1);
  f.doc->undoStack()->undo();

  // A bow-tie (closed by a double-click) is refused with a message; nothing is added.
  QTest::mouseClick(f.ws->panel()->drawButton(), Qt::LeftButton);
  for (const auto& p : {sq[0], sq[2], sq[1]}) QTest::mouseClick(vp, Qt::LeftButton, {}, viewPt(p));
  QTest::mouseDClick(vp, Qt::LeftButton, {}, viewPt(sq[3]));
  QCOMPARE(f.doc->buildings().size(), n0);
  QVERIFY2(f.window->lastError().contains(QStringLiteral("self-intersects")), qPrintable(f.window->lastError()));
  QVERIFY(f.ws->draftVertices().empty());
  QCOMPARE(f.doc->undoStack()->index(), 0);
}

// The live tracer, driven with its real buttons: start paused, the cloud and the estimate are
// shown after iteration 1; Step N runs N iterations, Step fix one GPS epoch (ending on a fix),
// Pause/Resume; colour by weight; the GUI keeps serving events meanwhile. The trace that lands
// is exactly the uninterrupted engine run with the same seed.
void AerialTest::tracerPauseStepResumeMatchesUninterrupted() {
  Fixture f = makeWindow();
  loadInputs(f, true);
  fl::ui::AerialPanel* p = f.ws->panel();
  QVERIFY(!p->tracePauseButton()->isEnabled());  // nothing to pause yet
  p->startPaused()->setChecked(true);
  QTest::mouseClick(p->traceButton(), Qt::LeftButton);
  QVERIFY(f.window->jobRunner()->isBusy());
  QTRY_VERIFY_WITH_TIMEOUT(f.ws->tracerPaused() && f.ws->liveFrame().iteration == 1, 60000);
  QVERIFY(p->traceResumeButton()->isEnabled());
  QVERIFY(!p->tracePauseButton()->isEnabled());
  QVERIFY(p->traceStepNButton()->isEnabled());
  QVERIFY(p->traceCancelButton()->isEnabled());
  QCOMPARE(f.ws->overlay()->particleCount(), static_cast<std::size_t>(f.doc->tracerOptions().particles));
  QCOMPARE(f.ws->overlay()->liveEstimate().size(), std::size_t(1));
  QTest::qWait(250);  // paused means paused
  QCOMPARE(f.ws->liveFrame().iteration, 1);

  // Step N = 7.
  p->traceStepCount()->setValue(7);
  QTest::mouseClick(p->traceStepNButton(), Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(f.ws->tracerPaused() && f.ws->liveFrame().iteration == 8, 60000);
  QCOMPARE(f.ws->overlay()->liveEstimate().size(), std::size_t(8));
  QVERIFY(p->liveInfo()->text().contains(QStringLiteral("iteration 8")));
  // Step fix (one GPS epoch), a few times: each ends on an iteration with a fix.
  for (int e = 0; e < 3; ++e) {
    const int before = f.ws->liveFrame().iteration;
    QTest::mouseClick(p->traceStepFixButton(), Qt::LeftButton);
    QTRY_VERIFY_WITH_TIMEOUT(f.ws->tracerPaused() && f.ws->liveFrame().iteration > before, 60000);
    QVERIFY(f.ws->liveFrame().has_fix);
  }
  // Colour by weight.
  p->particleColour()->setCurrentIndex(1);
  QCOMPARE(f.ws->overlay()->particleColour(), fl::ui::AerialOverlay::ParticleColour::Weight);
  // Resume, pause again mid-run is allowed; then resume to the end.
  QTest::mouseClick(p->traceResumeButton(), Qt::LeftButton);
  QVERIFY(f.window->waitForJobs(120000));
  QCOMPARE(f.window->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Succeeded);
  QVERIFY(!p->traceStepNButton()->isEnabled());
  QCOMPARE(f.ws->overlay()->particleCount(), std::size_t(0));
  const auto t = f.doc->trace();
  QVERIFY(t);

  // The same trace without pausing, straight through the engine.
  const fl::aerial::AerialMap map =
      fl::aerial::loadTracerMap(f.doc->imagePath(), f.doc->tracerOptions().working_resolution_m);
  const fl::aerial::TraceResult plain =
      fl::aerial::traceRoad(map, f.doc->fixes(), f.doc->tracerOptions(), fl::JobContext());
  QCOMPARE(t->points.size(), plain.points.size());
  for (std::size_t i = 0; i < plain.points.size(); ++i) {
    QCOMPARE(t->points[i].position.x, plain.points[i].position.x);
    QCOMPARE(t->points[i].position.y, plain.points[i].position.y);
  }
  qInfo("stepped trace of %zu steps identical to the uninterrupted run", plain.points.size());
}

void AerialTest::tracerCancelWhilePaused() {
  Fixture f = makeWindow();
  loadInputs(f, true);
  fl::ui::AerialPanel* p = f.ws->panel();
  p->startPaused()->setChecked(true);
  QTest::mouseClick(p->traceButton(), Qt::LeftButton);
  QTRY_VERIFY_WITH_TIMEOUT(f.ws->tracerPaused(), 60000);
  QTest::mouseClick(p->traceCancelButton(), Qt::LeftButton);
  QVERIFY(f.window->waitForJobs(30000));
  QCOMPARE(f.window->jobRunner()->lastOutcome(), fl::ui::JobRunner::Outcome::Cancelled);
  QVERIFY(!f.doc->trace());
  QVERIFY(!f.ws->isTracing());
  QCOMPARE(f.ws->overlay()->particleCount(), std::size_t(0));
  // And a normal trace runs afterwards (not paused).
  p->startPaused()->setChecked(false);
  trace(f);
  QVERIFY(f.doc->trace());
}

// The map offset a trace over several tracks measures (trace --gps A B C: map_offset_m), set in
// the panel: Correct Track traces exactly as the engine does on the map moved by that offset —
// the same path as `trace --map-offset E N` — and not as on the map as it is.
void AerialTest::mapOffsetTracesLikeTheCli() {
  Fixture f = makeWindow();
  loadInputs(f, true);
  auto* e = f.ws->panel()->findChild<QDoubleSpinBox*>(QStringLiteral("aerialMapOffsetE"));
  auto* n = f.ws->panel()->findChild<QDoubleSpinBox*>(QStringLiteral("aerialMapOffsetN"));
  QVERIFY(e && n);
  e->setValue(2.5);
  n->setValue(-3.0);
  QCOMPARE(f.doc->tracerOptions().map_offset_m, cv::Point2d(2.5, -3.0));
  trace(f);
  const auto t = f.doc->trace();
  QVERIFY(t);
  fl::aerial::AerialMap map =
      fl::aerial::loadTracerMap(f.doc->imagePath(), f.doc->tracerOptions().working_resolution_m);
  fl::aerial::TracerOptions plainOptions = f.doc->tracerOptions();
  plainOptions.map_offset_m = {0, 0};
  const fl::aerial::TraceResult asIs = fl::aerial::traceRoad(map, f.doc->fixes(), plainOptions, fl::JobContext());
  map.transform.c += 2.5;
  map.transform.f -= 3.0;
  const fl::aerial::TraceResult moved = fl::aerial::traceRoad(map, f.doc->fixes(), plainOptions, fl::JobContext());
  QCOMPARE(t->points.size(), moved.points.size());
  double diff = 0;
  for (std::size_t i = 0; i < moved.points.size(); ++i) {
    QCOMPARE(t->points[i].position.x, moved.points[i].position.x);
    QCOMPARE(t->points[i].position.y, moved.points[i].position.y);
    diff += cv::norm(asIs.points[i].position - moved.points[i].position);
  }
  QVERIFY(diff / moved.points.size() > 0.5);  // the offset moved the trace
  qInfo("map offset (2.5 E, -3 N): the editor's trace equals the engine's on the moved map; %.2f m "
        "from the trace on the map as it is", diff / moved.points.size());
}

QTEST_MAIN(AerialTest)
#include "aerial_test.moc"
