#include "ui/workspaces/aerial_workspace.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>

#include <QAction>
#include <QCheckBox>
#include <QComboBox>
#include <QCoreApplication>
#include <QSpinBox>
#include <QDoubleSpinBox>
#include <QFileDialog>
#include <QFileInfo>
#include <QLabel>
#include <QMenu>
#include <QMenuBar>
#include <QMouseEvent>
#include <QPushButton>
#include <QScrollArea>
#include <QScrollBar>
#include <QSlider>
#include <QVBoxLayout>

#include "engine/aerial/export.h"
#include "engine/aerial/goodness.h"
#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/core/error.h"
#include "engine/geometry/polygon.h"
#include "engine/io/gpx.h"
#include "engine/io/image_io.h"
#include "ui/commands/aerial_commands.h"
#include "ui/documents/aerial_document.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/aerial_panel.h"
#include "ui/tools/footprint_tools.h"
#include "ui/tools/tool.h"
#include "ui/views/aerial_overlay.h"
#include "ui/views/image_convert.h"
#include "ui/views/image_view.h"

namespace fl::ui {


namespace {
// Runs `f` (a load or an export: throws E on bad input or a failed write); when it throws, the
// reason goes to `fail` (which tells the user) and the result is false.
template <class E, class F, class Fail>
bool succeeded(F&& f, Fail&& fail) {
  try {
    f();
  } catch (const E& e) {
    fail(QString::fromUtf8(e.what()));
    return false;
  }
  return true;
}

// A GeoJSON export: RFC 7946 lon/lat through the map's georeference `g`; without one the metres
// stay as they are, and the log says so.
void writeGeoJson(nlohmann::json j, const std::optional<fl::aerial::AerialMap>& g, const QString& file,
                  WorkspaceHost* host) {
  if (!aerial::geoJsonToWgs84(j, g ? &*g : nullptr, std::string(), file.toStdString()) && host)
    host->logInfo(QCoreApplication::translate("fl::ui::AerialWorkspace",
                                              "the map is not georeferenced: %1 is in map metres, not lon/lat")
                      .arg(file));
  aerial::writeJsonFile(file.toStdString(), j);
}

struct LoadedMap {
  QImage image;
  double scaleX = 1.0, scaleY = 1.0;  // file pixels per image pixel (decimated large rasters)
};
constexpr int kHeatMapMaxPixels = 40000;  // as facadelab-cli plan: a few seconds at 360 rays
constexpr int kPlayIntervalMs = 40;          // 25 frames/s
constexpr double kPlaySeconds = 12.0;        // the whole tour plays in 12 s, whatever its length

// Position at arc length d along a polyline (clamped to its ends).
cv::Point2d alongPolyline(const std::vector<cv::Point2d>& line, double d) {
  if (line.empty()) return {};
  for (std::size_t k = 1; k < line.size(); ++k) {
    const double len = cv::norm(line[k] - line[k - 1]);
    if (d <= len) return len > 0 ? line[k - 1] + (d / len) * (line[k] - line[k - 1]) : line[k];
    d -= len;
  }
  return line.back();
}
double polylineLength(const std::vector<cv::Point2d>& line) {
  double l = 0.0;
  for (std::size_t k = 1; k < line.size(); ++k) l += cv::norm(line[k] - line[k - 1]);
  return l;
}
}  // namespace

AerialWorkspace::AerialWorkspace(AerialDocument* doc, QWidget* parent)
    : Workspace(QStringLiteral("aerial"), tr("Aerial"), QIcon(QStringLiteral(":/icons/aerial.svg")),
                doc, parent),
      doc_(doc),
      overlay_(new AerialOverlay(doc)),
      panel_(new AerialPanel(doc, this)),
      feed_(std::make_shared<ParticleFeed>()) {
  view_->setPlaceholderText(
      tr("Aerial workspace\n\nAerial ▸ Open Map… (an orthophoto with a world file or a GeoTIFF),\n"
         "then Load Footprints…, click a building and Plan Views;\nLoad GPS Track… and Correct "
         "Track to snap it to the road."));
  view_->scene()->addItem(overlay_);
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->addWidget(view_);
  // The panel is taller than a small window: scroll it rather than grow the window.
  auto* scroll = new QScrollArea(this);
  scroll->setObjectName(QStringLiteral("aerialOptions"));
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  scroll->setWidget(panel_);
  setOptionsWidget(scroll);
  scroll->hide();
  view_->viewport()->setMouseTracking(true);
  // The map's tools (footprint_tools.h): editing by default, drawing while Draw Footprint is on.
  tools_ = ToolController::of(view_);
  editTool_ = new FootprintEditTool(doc, overlay_, view_, this);
  drawTool_ = new DrawFootprintTool(doc, overlay_, view_, this);
  connect(editTool_, &FootprintEditTool::refused, this, &AerialWorkspace::error);
  connect(drawTool_, &DrawFootprintTool::closeRequested, this, [this]() { finishDraft(); });
  tools_->setTool(editTool_);

  for (auto sig : {&AerialDocument::footprintsChanged, &AerialDocument::roadsChanged,
                   &AerialDocument::planChanged, &AerialDocument::trackChanged,
                   &AerialDocument::traceChanged, &AerialDocument::georefChanged})
    connect(doc, sig, this, [this]() {
      overlay_->refresh();
      updateActions();
    });
  connect(doc, &AerialDocument::selectionChanged, this, [this]() {
    overlay_->refresh();
    updateActions();
  });
  connect(panel_, &AerialPanel::planRequested, this, &AerialWorkspace::planViews);
  connect(panel_, &AerialPanel::traceRequested, this, &AerialWorkspace::correctTrack);
  playTimer_.setInterval(kPlayIntervalMs);
  connect(&playTimer_, &QTimer::timeout, this, &AerialWorkspace::playbackTick);
  connect(panel_->playButton(), &QPushButton::toggled, this, &AerialWorkspace::setPlaying);
  connect(panel_->playSlider(), &QSlider::valueChanged, this, [this](int v) {
    if (!syncingSlider_) setPlaybackDistance(playbackLength() * v / AerialPanel::kPlaySteps);
  });
  for (auto sig : {&AerialDocument::planChanged, &AerialDocument::footprintsChanged})
    connect(doc, sig, this, [this]() {
      if (!doc_->plan()) setPlaying(false);
      setPlaybackDistance(playDist_);  // re-clamp and re-cast on the new plan/footprints
    });
  connect(panel_->drawButton(), &QPushButton::toggled, this, &AerialWorkspace::setDrawing);
  particleTimer_.setInterval(100);
  connect(&particleTimer_, &QTimer::timeout, this, &AerialWorkspace::pollParticles);
  // Live tracer controls (the trace job blocks between iterations while paused; never the GUI).
  connect(panel_->tracePauseButton(), &QPushButton::clicked, this, [this]() {
    if (control_ && tracing_) control_->pause();
    updateTraceControls();
  });
  connect(panel_->traceResumeButton(), &QPushButton::clicked, this, [this]() {
    if (control_ && tracing_) control_->resume();
    updateTraceControls();
  });
  connect(panel_->traceStepFixButton(), &QPushButton::clicked, this, [this]() {
    if (control_ && tracing_) control_->stepEpoch();
    updateTraceControls();
  });
  connect(panel_->traceStepNButton(), &QPushButton::clicked, this, [this]() {
    if (control_ && tracing_) control_->step(panel_->traceStepCount()->value());
    updateTraceControls();
  });
  connect(panel_->traceCancelButton(), &QPushButton::clicked, this, [this]() {
    if (tracing_ && runner()) runner()->cancel();
  });
  connect(panel_->particleColour(), &QComboBox::currentIndexChanged, this, [this](int i) {
    overlay_->setParticleColour(i == 1 ? AerialOverlay::ParticleColour::Weight
                                       : AerialOverlay::ParticleColour::Mode);
  });
}

bool AerialWorkspace::tracerPaused() const { return tracing_ && control_ && control_->blocked(); }

void AerialWorkspace::updateTraceControls() {
  panel_->setTraceControls(tracing_, tracing_ && control_ && control_->pausedRequested());
}

JobRunner* AerialWorkspace::runner() const { return host() ? host()->jobRunner() : nullptr; }

void AerialWorkspace::error(const QString& title, const QString& message) {
  if (host()) host()->reportError(title, message);
}

void AerialWorkspace::addMenus(QMenuBar* bar) {
  QMenu* m = bar->addMenu(tr("&Aerial"));
  m->setObjectName(QStringLiteral("aerialMenu"));
  auto act = [this, m](const char* name, const QString& text, const QKeySequence& key = {}) {
    QAction* a = m->addAction(text);
    a->setObjectName(QString::fromLatin1(name));
    if (!key.isEmpty()) a->setShortcut(key);
    return a;
  };
  const QString geoJson = tr("GeoJSON (*.geojson *.json);;All files (*)");
  addOpenFileAction(m, this, "aerialOpenMap", tr("Open &Map…"), tr("Open aerial map"),
                    tr("Maps (*.tif *.tiff *.png *.jpg *.jpeg);;All files (*)"), [this](const QString& f) { openMap(f); });
  addOpenFileAction(m, this, "aerialLoadFootprints", tr("Load &Footprints…"), tr("Load footprints"), geoJson,
                    [this](const QString& f) { loadFootprints(f); });
  addOpenFileAction(m, this, "aerialLoadRoads", tr("Load &Roads…"), tr("Load road centrelines"), geoJson,
                    [this](const QString& f) { loadRoads(f); });
  addOpenFileAction(m, this, "aerialLoadGps", tr("Load &GPS Track…"), tr("Load GPS track"),
                    tr("GPS tracks (*.gpx *.csv *.txt);;All files (*)"), [this](const QString& f) { loadGpsTrack(f); });
  drawAct_ = act("aerialDrawFootprint", tr("&Draw Footprint"), QKeySequence(Qt::CTRL | Qt::Key_D));
  drawAct_->setCheckable(true);
  connect(drawAct_, &QAction::toggled, this, &AerialWorkspace::setDrawing);
  m->addSeparator();
  planAct_ = act("aerialPlan", tr("&Plan Views"), QKeySequence(Qt::CTRL | Qt::Key_P));
  connect(planAct_, &QAction::triggered, this, &AerialWorkspace::planViews);
  traceAct_ = act("aerialTrace", tr("&Correct Track"), QKeySequence(Qt::CTRL | Qt::Key_T));
  connect(traceAct_, &QAction::triggered, this, &AerialWorkspace::correctTrack);
  m->addSeparator();
  exportPlanAct_ = act("aerialExportPlan", tr("Export Plan (GeoJSON)…"));
  connect(exportPlanAct_, &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export plan"), QStringLiteral("plan.geojson"), tr("GeoJSON (*.geojson)"));
    if (!f.isEmpty()) exportPlan(f);
  });
  exportTourAct_ = act("aerialExportTour", tr("Export Tour (GPX)…"));
  connect(exportTourAct_, &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export tour"), QStringLiteral("tour.gpx"), tr("GPX (*.gpx)"));
    if (!f.isEmpty()) exportTourGpx(f);
  });
  exportTrackAct_ = act("aerialExportTrack", tr("Export Corrected Track…"));
  connect(exportTrackAct_, &QAction::triggered, this, [this]() {
    const QString f = chooseSaveFile(this, tr("Export corrected track"), QStringLiteral("traced.gpx"), tr("GPX (*.gpx);;GeoJSON (*.geojson)"));
    if (!f.isEmpty()) exportTrack(f);
  });
  if (QMenu* ex = host() ? host()->menu(QStringLiteral("export")) : nullptr) {
    ex->addSection(tr("Aerial"));
    ex->addActions({exportPlanAct_, exportTourAct_, exportTrackAct_});
  }
  // A job's result lands while the runner is still busy (its command is pushed first), so the
  // document's change signals see a busy runner: the actions follow the runner's end too, or
  // Plan Views and Correct Track stayed greyed after the first plan.
  if (JobRunner* r = runner()) connect(r, &JobRunner::busyChanged, this, &AerialWorkspace::updateActions);
  updateActions();
}

void AerialWorkspace::updateActions() {
  const bool idle = !runner() || !runner()->isBusy();
  if (planAct_) planAct_->setEnabled(idle && doc_->selectedBuilding() >= 0);
  if (traceAct_) {
    traceAct_->setEnabled(idle && !doc_->fixes().empty());
    // A greyed Correct Track says why (the menu shows the status tip in the status bar).
    const QString why = !doc_->gpsError().isEmpty() ? doc_->gpsError()
                        : doc_->fixes().empty()    ? tr("load a GPS track (Aerial ▸ Load GPS Track…) first")
                                                   : QString();
    traceAct_->setStatusTip(why.isEmpty() ? tr("Correct the GPS track with the road-following particle filter (§3.2)")
                                          : tr("Correct Track: %1").arg(why));
    traceAct_->setToolTip(traceAct_->statusTip());
  }
  if (exportPlanAct_) exportPlanAct_->setEnabled(doc_->plan() != nullptr);
  if (exportTourAct_) exportTourAct_->setEnabled(doc_->plan() != nullptr && doc_->georef());
  if (exportTrackAct_) exportTrackAct_->setEnabled(doc_->trace() != nullptr);
}

bool AerialWorkspace::openMap(const QString& file) {
  const QFileInfo fi(file);
  if (!fi.isFile()) {
    error(tr("Cannot open map"), tr("%1: no such file").arg(file));
    return false;
  }
  JobRunner* r = runner();
  if (!r || r->isBusy()) {
    error(tr("Cannot open map"), tr("another job is running"));
    return false;
  }
  const QStringList removed = doc_->openMap(fi.absoluteFilePath().toStdString());  // reads the georeference
  if (!removed.isEmpty() && host())
    host()->logInfo(tr("opened %1: removed %2 of the previous map").arg(fi.fileName(), removed.join(tr(", "))));
  if (!doc_->georef()) error(tr("Map not georeferenced"), doc_->georefError());
  return startMapLoad();
}

bool AerialWorkspace::startMapLoad() {
  JobRunner* r = runner();
  const std::filesystem::path path = doc_->imagePath();
  if (!r || r->isBusy() || path.empty()) return false;
  QPointer<AerialDocument> target(doc_);
  return r->start<LoadedMap>(
      tr("Load map"), doc_,
      [path](const fl::JobContext& ctx) {
        ctx.setProgress(0.0, "reading " + path.filename().string());
        // Through GDAL: GeoTIFFs too, large rasters decimated via their overviews.
        aerial::AerialMap map;
        try {
          map = aerial::loadAerialMap(path);
        } catch (const fl::InputError&) {
          // Not georeferenced (already reported): still show the picture.
          return LoadedMap{toQImage(fl::io::loadImage(path))};
        }
        LoadedMap out{toQImage(map.image)};
        const aerial::AerialMap info = aerial::readAerialMapInfo(path);
        out.scaleX = static_cast<double>(info.size.width) / std::max(1, map.image.cols);
        out.scaleY = static_cast<double>(info.size.height) / std::max(1, map.image.rows);
        return out;
      },
      [this, target, path](LoadedMap&& m) {
        if (!target || target->imagePath() != path) return;
        target->setPixels(m.image);
        if (m.scaleX != 1.0 || m.scaleY != 1.0) {  // drawn over the file's full pixel frame
          fl::ui::Layer l = *target->layer(QStringLiteral("image"));
          l.transform = QTransform::fromScale(m.scaleX, m.scaleY);
          target->setLayer(l);
        }
        view_->fitToWindow();
      });
}

bool AerialWorkspace::loadFootprints(const QString& file) {
  if (!succeeded<fl::Error>([&] { doc_->loadFootprints(file.toStdString()); },
                           [this](const QString& why) { error(tr("Cannot load footprints"), why); }))
    return false;
  if (host()) host()->logInfo(tr("loaded %1 footprints from %2").arg(doc_->buildings().size()).arg(file));
  if (!doc_->hasImage()) view_->fitToWindow();
  return true;
}

bool AerialWorkspace::loadRoads(const QString& file) {
  return succeeded<fl::Error>([&] { doc_->loadRoads(file.toStdString()); },
                              [this](const QString& why) { error(tr("Cannot load roads"), why); });
}

bool AerialWorkspace::loadGpsTrack(const QString& file) {
  if (!succeeded<fl::Error>([&] { doc_->loadGpsTrack(file.toStdString()); },
                           [this](const QString& why) { error(tr("Cannot load GPS track"), why); }))
    return false;
  if (!doc_->gpsError().isEmpty()) {
    error(tr("GPS track not placed"), doc_->gpsError());
    return false;
  }
  if (host()) host()->logInfo(tr("loaded %1 GPS fixes from %2").arg(doc_->fixes().size()).arg(file));
  return true;
}

bool AerialWorkspace::selectBuilding(const QString& id) {
  const auto& bs = doc_->buildings();
  for (std::size_t i = 0; i < bs.size(); ++i)
    if (QString::fromStdString(bs[i].id) == id) {
      doc_->selectBuilding(static_cast<int>(i));
      return true;
    }
  error(tr("No such building"), tr("no footprint with id \"%1\"").arg(id));
  return false;
}

bool AerialWorkspace::planViews() {
  JobRunner* r = runner();
  const int sel = doc_->selectedBuilding();
  if (!r || r->isBusy()) return false;
  if (sel < 0) {
    error(tr("Plan Views"), tr("select a building first (click its footprint)"));
    return false;
  }
  const std::vector<aerial::Building> buildings = doc_->buildings();
  const aerial::PlanOptions options = doc_->planOptions();
  const double mpp = doc_->metresPerPixel();
  QPointer<AerialDocument> target(doc_);
  const bool ok = r->startCommand<std::shared_ptr<const AerialPlan>>(
      tr("Plan Views"), doc_,
      [buildings, sel, options, mpp](const fl::JobContext& ctx) -> std::shared_ptr<const AerialPlan> {
        ctx.setProgress(0.0, "spatial index");
        const aerial::Scene scene(buildings);
        auto out = std::make_shared<AerialPlan>();
        out->view = options.view;
        out->plan = aerial::planBuilding(scene, sel, options, ctx.sub(0.0, 0.6));
        // Heat map (Fig. 3.2) around the building, coarsened to stay interactive.
        const cv::Rect2d b = scene.buildingBounds(sel);
        const double m = options.view.d_max;
        const cv::Rect2d area(b.x - m, b.y - m, b.width + 2 * m, b.height + 2 * m);
        double res = std::max(1.0, mpp);
        while ((area.width / res) * (area.height / res) > kHeatMapMaxPixels) res *= 1.25;
        ctx.setStage("goodness heat map");
        out->heat = aerial::goodnessHeatMap(scene, {sel}, area, res, options.view, ctx.sub(0.6, 1.0));
        return out;
      },
      [target](std::shared_ptr<const AerialPlan>&& p) -> QUndoCommand* {
        return new SetPlanCommand(target, std::move(p));
      });
  updateActions();
  return ok;
}

bool AerialWorkspace::correctTrack() {
  JobRunner* r = runner();
  if (!r || r->isBusy()) return false;
  if (doc_->fixes().empty()) {
    error(tr("Correct Track"), doc_->gpsError().isEmpty() ? tr("load a GPS track first")
                                                          : doc_->gpsError());
    return false;
  }
  const std::filesystem::path path = doc_->imagePath();
  const std::vector<aerial::TrackFix> fixes = doc_->fixes();
  const aerial::TracerOptions options = doc_->tracerOptions();
  auto feed = feed_;
  {
    std::lock_guard lock(feed->mutex);
    feed->path.clear();
    feed->fresh = false;
  }
  auto control = std::make_shared<aerial::TraceControl>();
  if (panel_->startPaused()->isChecked()) control->pause();  // stops after iteration 1
  QPointer<AerialDocument> target(doc_);
  const bool ok = r->startCommand<std::shared_ptr<const AerialTrace>>(
      tr("Correct Track"), doc_,
      [path, fixes, options, feed, control](const fl::JobContext& ctx) -> std::shared_ptr<const AerialTrace> {
        ctx.setProgress(0.0, "reading the map");
        // At the tracer's working resolution (§3.2.5: ~1 m/px), decimated through GDAL.
        const aerial::AerialMap map = aerial::loadTracerMap(path, options.working_resolution_m);
        // Every frame is copied (1000 particles: microseconds); the GUI polls the latest at
        // 10 Hz, and a paused trace's frame is always its last iteration.
        const aerial::ParticleObserver observer = [feed](const aerial::TraceFrame& f) {
          std::lock_guard lock(feed->mutex);
          const auto& ps = *f.particles;
          feed->points.resize(ps.size());
          feed->models.resize(ps.size());
          feed->weights.resize(ps.size());
          for (std::size_t i = 0; i < ps.size(); ++i) {
            feed->points[i] = {static_cast<float>(ps[i].x), static_cast<float>(ps[i].y)};
            feed->models[i] = static_cast<unsigned char>(ps[i].model);
            feed->weights[i] = static_cast<float>(ps[i].w);
          }
          if (f.step == 0) feed->path.clear();  // a new pass
          feed->path.push_back(f.estimate.position);
          LiveFrame& lf = feed->frame;
          lf.pass = f.pass;
          lf.passes = f.passes;
          lf.step = f.step;
          lf.steps = f.steps;
          lf.iteration = f.iteration;
          lf.has_fix = f.estimate.has_fix;
          lf.time_s = f.estimate.time_s;
          lf.ess = f.estimate.ess;
          lf.model = f.estimate.model;
          lf.particles = ps.size();
          feed->fresh = true;
        };
        const aerial::TraceResult res = aerial::traceRoad(map, fixes, options, ctx, observer, control.get());
        auto out = std::make_shared<AerialTrace>();
        out->points = res.points;
        out->iterations = res.iterations;
        out->seconds = res.seconds;
        out->iterations_per_second = res.iterationsPerSecond();
        out->resamplings = res.resamplings;
        return out;
      },
      [target](std::shared_ptr<const AerialTrace>&& t) -> QUndoCommand* {
        return new SetTraceCommand(target, std::move(t));
      });
  if (ok) {
    tracing_ = true;
    control_ = control;
    // Bring the live controls into view (the options scroll).
    if (auto* scroll = qobject_cast<QScrollArea*>(optionsWidget())) {
      scroll->ensureWidgetVisible(panel_->liveBox());
      scroll->horizontalScrollBar()->setValue(0);  // vertical only (the panel fits its width)
    }
    live_ = {};
    particleTimer_.start();
    connect(r, &JobRunner::finished, this, [this]() {
      tracing_ = false;
      particleTimer_.stop();
      {
        std::lock_guard lock(feed_->mutex);
        feed_->fresh = false;
        feed_->path.clear();
      }
      overlay_->setParticles({}, {});
      overlay_->setLiveEstimate({}, 1);
      updateTraceControls();
      updateActions();
    }, Qt::SingleShotConnection);
  }
  updateTraceControls();
  updateActions();
  return ok;
}

void AerialWorkspace::pollParticles() {
  std::vector<cv::Point2f> pts;
  std::vector<unsigned char> models;
  std::vector<float> weights;
  std::vector<cv::Point2d> path;
  {
    std::lock_guard lock(feed_->mutex);
    if (!feed_->fresh) {
      updateTraceControls();
      if (tracerPaused() && !panel_->liveInfo()->text().contains(tr("paused")))
        panel_->liveInfo()->setText(panel_->liveInfo()->text() + tr(" · <b>paused</b>"));
      return;
    }
    feed_->fresh = false;
    pts = feed_->points;
    models = feed_->models;
    weights = feed_->weights;
    path = feed_->path;
    live_ = feed_->frame;
  }
  ++particleFrames_;
  const int model = live_.model;
  overlay_->setParticles(std::move(pts), std::move(models), std::move(weights));
  overlay_->setLiveEstimate(std::move(path), model);
  updateTraceControls();
  panel_->liveInfo()->setText(
      tr("%1 pass · step %2 / %3 (iteration %4) · t = %5 s%6 · ESS %7 · M%8%9")
          .arg(live_.pass == 0 ? tr("Forward") : tr("Backward"))
          .arg(live_.step + 1)
          .arg(live_.steps)
          .arg(live_.iteration)
          .arg(live_.time_s - (doc_->fixes().empty() ? 0.0 : doc_->fixes().front().time_s), 0, 'f', 0)
          .arg(live_.has_fix ? tr(" (fix)") : tr(" (outage)"))
          .arg(live_.ess, 0, 'f', 0)
          .arg(model)
          .arg(tracerPaused() ? tr(" · <b>paused</b>") : QString()));
}

bool AerialWorkspace::exportPlan(const QString& file) {
  if (!doc_->plan()) return false;
  const auto exportFailed = [this](const QString& why) { error(tr("Export failed"), why); };
  const auto writePlan = [&] {
    writeGeoJson(aerial::planGeoJson({doc_->plan()->plan}, std::string()), doc_->georef(), file, host());
  };
  if (!succeeded<std::exception>(writePlan, exportFailed)) return false;
  if (host()) host()->logInfo(tr("exported the plan to %1").arg(file));
  return true;
}

bool AerialWorkspace::exportTourGpx(const QString& file) {
  if (!doc_->plan() || !doc_->georef()) return false;
  const auto exportFailed = [this](const QString& why) { error(tr("Export failed"), why); };
  const auto writeTour = [&] {
    fl::io::writeGpx(file.toStdString(), {aerial::polylineGpx(doc_->plan()->plan.tour.smoothed, *doc_->georef(),
                                                              "tour " + doc_->plan()->plan.id)});
  };
  if (!succeeded<std::exception>(writeTour, exportFailed)) return false;
  if (host()) host()->logInfo(tr("exported the tour to %1").arg(file));
  return true;
}

bool AerialWorkspace::exportTrack(const QString& file) {
  if (!doc_->trace()) return false;
  const auto exportFailed = [this](const QString& why) { error(tr("Export failed"), why); };
  const auto writeTrack = [&] {
    if (file.endsWith(QStringLiteral(".geojson"), Qt::CaseInsensitive) ||
        file.endsWith(QStringLiteral(".json"), Qt::CaseInsensitive)) {
      writeGeoJson(aerial::traceGeoJson(doc_->trace()->points, std::string()), doc_->georef(), file, host());
    } else {
      if (!doc_->georef()) throw fl::InputError(file.toStdString(), "the map is not georeferenced");
      fl::io::writeGpx(file.toStdString(), {aerial::traceGpx(doc_->trace()->points, *doc_->georef())});
    }
  };
  if (!succeeded<std::exception>(writeTrack, exportFailed)) return false;
  if (host()) host()->logInfo(tr("exported the corrected track to %1").arg(file));
  return true;
}

double AerialWorkspace::playbackLength() const {
  const auto& p = doc_->plan();
  return p ? polylineLength(p->plan.tour.smoothed) : 0.0;
}

cv::Point2d AerialWorkspace::playbackPosition() const {
  const auto& p = doc_->plan();
  return p ? alongPolyline(p->plan.tour.smoothed, playDist_) : cv::Point2d();
}

void AerialWorkspace::setPlaying(bool on) {
  on = on && playbackLength() > 0;
  if (on && playDist_ >= playbackLength()) playDist_ = 0.0;  // replay from the start
  if (on)
    playTimer_.start();
  else
    playTimer_.stop();
  if (panel_->playButton()->isChecked() != on) panel_->playButton()->setChecked(on);
  updatePlayback();
}

void AerialWorkspace::setPlaybackDistance(double metres) {
  playDist_ = std::clamp(metres, 0.0, playbackLength());
  updatePlayback();
}

void AerialWorkspace::playbackTick() {
  const double len = playbackLength();
  playDist_ = std::min(len, playDist_ + len * kPlayIntervalMs / (1000.0 * kPlaySeconds));
  if (playDist_ >= len) {
    setPlaying(false);  // stops at the last tour point
    return;
  }
  updatePlayback();
}

void AerialWorkspace::preparePlaybackGuards() const {
  const auto& pl = doc_->plan();
  if (pl && guardsFor_.lock() == pl) return;
  if (!pl && guardsFor_.expired() && playbackGuards_.empty()) return;
  guardsFor_ = pl;
  playbackGuards_.clear();
  if (!pl || pl->plan.building < 0 ||
      pl->plan.building >= static_cast<int>(doc_->buildings().size()) || pl->plan.buckets.empty())
    return;
  const auto& plan = pl->plan;
  const auto& line = plan.tour.smoothed;
  std::unique_ptr<aerial::Scene> scene;  // only for guards without deposits (a loaded project)
  double from = 0.0;
  for (const int gi : plan.tour.order) {
    const aerial::Guard& g = plan.guards[static_cast<std::size_t>(gi)];
    // Where the camera reaches the guard: the nearest point of the tour at or after the
    // previous guard's (the tour visits them in this order).
    double best = 1e300, at = from, acc = 0.0;
    for (std::size_t k = 1; k < line.size(); ++k) {
      const cv::Point2d a = line[k - 1], ab = line[k] - a;
      const double len = cv::norm(ab);
      if (acc + len >= from - 1e-9) {
        double t = len > 0 ? std::clamp((g.position - a).dot(ab) / (len * len), 0.0, 1.0) : 0.0;
        t = std::max(t, len > 0 ? std::clamp((from - acc) / len, 0.0, 1.0) : 0.0);
        const double d = cv::norm(a + t * ab - g.position);
        if (d < best - 1e-9) best = d, at = acc + t * len;
      }
      acc += len;
    }
    from = at;
    std::vector<std::pair<int, double>> dep = g.deposits;
    if (dep.empty()) {
      if (!scene) scene = std::make_unique<aerial::Scene>(doc_->buildings());
      dep = aerial::bucketDeposits(*scene, plan.building, g.position, pl->view,
                                static_cast<int>(plan.buckets.size()));
    }
    playbackGuards_.push_back({at, std::move(dep)});
  }
}

std::vector<double> AerialWorkspace::bucketsCoveredAt(double metres) const {
  preparePlaybackGuards();
  const auto& pl = doc_->plan();
  if (!pl) return {};
  std::vector<double> b(pl->plan.buckets.size(), 0.0);
  for (const auto& [at, dep] : playbackGuards_) {
    if (at > metres + 1e-6) continue;
    for (const auto& [k, v] : dep)
      if (k >= 0 && k < static_cast<int>(b.size())) b[static_cast<std::size_t>(k)] += v;
  }
  return b;
}

void AerialWorkspace::updatePlayback() {
  const auto& pl = doc_->plan();
  const double len = playbackLength();
  AerialOverlay::Playback pb;
  if (pl && len > 0 && pl->plan.building >= 0 &&
      pl->plan.building < static_cast<int>(doc_->buildings().size())) {
    // The guard's view at this tour position (§3.1.2): Γ(q, r) for every ray of the turn, the
    // best θ-wide heading toward the planned building, and that window's rays as the fan. One
    // position costs `rays` ray casts against the spatial index: cheap enough for 25 Hz.
    const aerial::Scene scene(doc_->buildings());
    const aerial::ViewOptions& view = pl->view;
    pb.active = true;
    pb.position = alongPolyline(pl->plan.tour.smoothed, playDist_);
    const int n = view.rays;
    std::vector<aerial::RayGoodness> rays;
    std::vector<double> g;
    rays.reserve(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
      rays.push_back(aerial::rayGoodness(scene, pl->plan.building, pb.position, aerial::rayDirection(k, n), view));
      g.push_back(rays.back().total);
    }
    double windowGoodness = 0.0;
    pb.heading_deg = aerial::bestHeading(g, view, &windowGoodness);
    const int w = std::clamp(static_cast<int>(std::lround(view.fov_h_deg / 360.0 * n)), 1, n);
    const double centre = 90.0 - pb.heading_deg;  // math angle of the window centre, degrees
    const int start = static_cast<int>(std::lround(centre * n / 360.0 - 0.5 * (w - 1)));
    for (int i = 0; i < w; ++i) {
      const int k = ((start + i) % n + n) % n;
      const aerial::RayGoodness& r = rays[static_cast<std::size_t>(k)];
      pb.rayEnds.push_back(r.hit.building >= 0 ? r.hit.point
                                               : pb.position + view.d_max * aerial::rayDirection(k, n));
      pb.rayGoodness.push_back(r.total);
    }
    // The facade buckets light up as the camera passes the guards (coverage so far).
    pb.buckets = bucketsCoveredAt(playDist_);
    int met = 0;
    for (const double v : pb.buckets) met += v >= pl->plan.threshold - 1e-9 ? 1 : 0;
    panel_->playInfo()->setText(
        tr("%1 / %2 m along the tour · heading %3° · view Γ %4<br>%5 / %6 buckets covered so far (%7 %)")
            .arg(playDist_, 0, 'f', 1)
            .arg(len, 0, 'f', 1)
            .arg(pb.heading_deg, 0, 'f', 0)
            .arg(windowGoodness, 0, 'f', 2)
            .arg(met)
            .arg(pb.buckets.size())
            .arg(pb.buckets.empty() ? 0.0 : 100.0 * met / pb.buckets.size(), 0, 'f', 1));
  }
  overlay_->setPlayback(std::move(pb));
  syncingSlider_ = true;
  panel_->playSlider()->setValue(
      len > 0 ? static_cast<int>(std::lround(AerialPanel::kPlaySteps * playDist_ / len)) : 0);
  syncingSlider_ = false;
}

void AerialWorkspace::setDrawing(bool on) {
  if (on && doc_->isLocked()) on = false;
  drawTool_->takeDraft();  // a new draft either way
  tools_->setTool(on ? static_cast<AbstractTool*>(drawTool_) : editTool_);
  if (panel_->drawButton()->isChecked() != on) panel_->drawButton()->setChecked(on);
  if (drawAct_ && drawAct_->isChecked() != on) drawAct_->setChecked(on);
  view_->viewport()->setCursor(on ? Qt::CrossCursor : Qt::ArrowCursor);
}

bool AerialWorkspace::isDrawing() const { return tools_->tool() == drawTool_; }

const std::vector<cv::Point2d>& AerialWorkspace::draftVertices() const { return drawTool_->draft(); }

bool AerialWorkspace::finishDraft() {
  fl::geometry::Polygon poly = fl::geometry::cleaned({drawTool_->takeDraft()});
  if (doc_->isLocked()) {
    error(tr("Footprint not added"), tr("a job is running; draw the footprint again when it is done"));
    return false;
  }
  if (poly.points.size() < 3) {
    error(tr("Footprint not added"),
          tr("a footprint needs at least 3 vertices (%1 clicked)").arg(poly.points.size()));
    return false;
  }
  if (!fl::geometry::isSimple(poly)) {
    error(tr("Footprint not added"),
          tr("the drawn footprint self-intersects (two of its %1 edges cross); draw it again "
             "without crossing edges")
              .arg(poly.points.size()));
    return false;
  }
  if (fl::geometry::signedArea(poly) < 0) std::reverse(poly.points.begin(), poly.points.end());  // CCW
  aerial::Building b;
  b.id = doc_->unusedBuildingId("drawn");
  b.footprint = std::move(poly);
  b.height = panel_->drawHeight()->value();
  doc_->undoStack()->push(new AddFootprintCommand(doc_, b));
  if (host())
    host()->logInfo(tr("added footprint %1 (%2 m², h = %3 m)")
                        .arg(QString::fromStdString(b.id))
                        .arg(fl::geometry::signedArea(b.footprint), 0, 'f', 1)
                        .arg(b.height, 0, 'f', 1));
  return true;
}

void AerialWorkspace::addDraftVertex(const cv::Point2d& world) {
  if (!isDrawing()) setDrawing(true);
  drawTool_->addVertex(world);
}

}  // namespace fl::ui
