#include "ui/panels/aerial_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QLabel>
#include <QHBoxLayout>
#include <QPushButton>
#include <QSlider>
#include <QSpinBox>
#include <QStandardItemModel>
#include <QVBoxLayout>

#include "engine/aerial/road_likelihood.h"
#include "engine/core/error.h"
#include "ui/commands/aerial_commands.h"
#include "ui/documents/aerial_document.h"
#include "ui/panels/panel_widgets.h"

namespace fl::ui {

namespace {
QDoubleSpinBox* dspin(QWidget* parent, double lo, double hi, double step, int decimals,
                      const QString& suffix, const QString& tip) {
  auto* s = new QDoubleSpinBox(parent);
  s->setRange(lo, hi);
  s->setSingleStep(step);
  s->setDecimals(decimals);
  s->setSuffix(suffix);
  s->setToolTip(tip);
  s->setKeyboardTracking(false);
  return s;
}
QSpinBox* ispin(QWidget* parent, int lo, int hi, const QString& tip) {
  auto* s = new QSpinBox(parent);
  s->setRange(lo, hi);
  s->setToolTip(tip);
  s->setKeyboardTracking(false);
  return s;
}
// "WGS 84 / UTM zone 17N" from WKT's PROJCS["..."] (or the text itself, e.g. "EPSG:32617").
QString crsName(const std::string& crs) {
  const QString s = QString::fromStdString(crs);
  const int q = s.indexOf(QLatin1Char('"'));
  if (q >= 0 && q < 16) {
    const int e = s.indexOf(QLatin1Char('"'), q + 1);
    if (e > q) return s.mid(q + 1, e - q - 1);
  }
  return s.left(40);
}
// Info lines the user can select (and copy: CRS names, file paths).
QLabel* info(QWidget* parent, const char* name) {
  QLabel* l = infoLabel(parent, name);
  l->setTextInteractionFlags(Qt::TextSelectableByMouse);
  return l;
}
}  // namespace

AerialPanel::AerialPanel(AerialDocument* doc, QWidget* parent) : QWidget(parent), doc_(doc) {
  setObjectName(QStringLiteral("aerialPanel"));
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(4, 4, 4, 4);
  inputInfo_ = info(this, "aerialInputInfo");
  layout->addWidget(inputInfo_);

  auto* planBox = new QGroupBox(tr("View planning (§3.1)"), this);
  auto* pf = new QFormLayout(planBox);
  fovH_ = dspin(planBox, 5, 360, 5, 0, tr("°"), tr("Horizontal field of view θ; incidence ≤ θ/2"));
  fovV_ = dspin(planBox, 5, 170, 5, 0, tr("°"), tr("Vertical field of view φ (framing h' = d·tan φ)"));
  dmin_ = dspin(planBox, 0, 500, 0.5, 1, tr(" m"), tr("Minimum viewing distance d_min"));
  dmax_ = dspin(planBox, 1, 1000, 5, 1, tr(" m"), tr("Maximum viewing distance d_max"));
  grid_ = dspin(planBox, 0.5, 100, 1, 1, tr(" m"), tr("One candidate position per grid × grid cell"));
  bucket_ = dspin(planBox, 0.1, 100, 0.5, 1, tr(" m"), tr("Perimeter bucket width"));
  threshold_ = dspin(planBox, 0.01, 100, 0.1, 2, QString(),
                     tr("Total goodness each bucket must reach (1 = one orthogonal well-framed ray)"));
  rays_ = ispin(planBox, 8, 3600, tr("Rays per viewing position (360 = one per degree)"));
  method_ = new QComboBox(planBox);
  method_->addItem(tr("Greedy + MST tour"), QStringLiteral("greedy"));
  method_->addItem(tr("Online particle planner"), QStringLiteral("particle"));
  seed_ = ispin(planBox, 0, 1000000, tr("Seed of the sample jitter: same seed, same plan"));
  dmax_->setObjectName(QStringLiteral("aerialDmax"));
  grid_->setObjectName(QStringLiteral("aerialGrid"));
  pf->addRow(tr("FOV horizontal"), fovH_);
  pf->addRow(tr("FOV vertical"), fovV_);
  pf->addRow(tr("d_min"), dmin_);
  pf->addRow(tr("d_max"), dmax_);
  pf->addRow(tr("Grid"), grid_);
  pf->addRow(tr("Rays"), rays_);
  pf->addRow(tr("Bucket"), bucket_);
  pf->addRow(tr("Threshold"), threshold_);
  pf->addRow(tr("Method"), method_);
  pf->addRow(tr("Seed"), seed_);
  plan_ = named(new QPushButton(tr("Plan Views"), planBox), "aerialPlanButton");
  pf->addRow(plan_);
  planInfo_ = info(planBox, "aerialPlanInfo");
  pf->addRow(planInfo_);
  layout->addWidget(planBox);

  auto* drawBox = new QGroupBox(tr("Footprints"), this);
  auto* df = new QFormLayout(drawBox);
  draw_ = named(new QPushButton(tr("Draw Footprint"), drawBox), "aerialDrawButton");
  draw_->setCheckable(true);
  draw_->setToolTip(tr("Click the vertices on the map; click the first vertex or double-click to close"));
  drawHeight_ = dspin(drawBox, 1, 500, 1, 1, tr(" m"), tr("Facade height h_B of the drawn footprint"));
  drawHeight_->setObjectName(QStringLiteral("aerialDrawHeight"));
  drawHeight_->setValue(doc->defaultHeight());
  df->addRow(draw_);
  df->addRow(tr("Height"), drawHeight_);
  layout->addWidget(drawBox);

  auto* playBox = new QGroupBox(tr("Route preview"), this);
  auto* pv = new QVBoxLayout(playBox);
  auto* row = new QHBoxLayout;
  play_ = named(new QPushButton(tr("Play"), playBox), "aerialPlayButton");
  play_->setCheckable(true);
  play_->setToolTip(tr("Move the camera along the smoothed tour; its view's rays are drawn"));
  playSlider_ = new QSlider(Qt::Horizontal, playBox);
  playSlider_->setObjectName(QStringLiteral("aerialPlaySlider"));
  playSlider_->setRange(0, kPlaySteps);
  playSlider_->setToolTip(tr("Scrub the camera along the smoothed tour"));
  row->addWidget(play_);
  row->addWidget(playSlider_, 1);
  pv->addLayout(row);
  playInfo_ = info(playBox, "aerialPlayInfo");
  pv->addWidget(playInfo_);
  connect(play_, &QPushButton::toggled, this,
          [this](bool on) { play_->setText(on ? tr("Pause") : tr("Play")); });
  layout->addWidget(playBox);

  auto* traceBox = new QGroupBox(tr("GPS correction (§3.2)"), this);
  auto* tf = new QFormLayout(traceBox);
  particles_ = ispin(traceBox, 10, 100000, tr("Particles (1000 in the thesis)"));
  particles_->setObjectName(QStringLiteral("aerialParticles"));
  dynamics_ = new QComboBox(traceBox);
  dynamics_->addItem(tr("Texture-driven"), QStringLiteral("texture"));
  dynamics_->addItem(tr("GPS-driven"), QStringLiteral("gps"));
  // The road evidence the particles are weighted with (engine RoadEvidence): the thesis's
  // Gabor/NCC bank (§3.2.2, M1/M2) or the learned P(road centreline) net, when installed.
  evidence_ = new QComboBox(traceBox);
  evidence_->setObjectName(QStringLiteral("aerialEvidence"));
  evidence_->addItem(tr("Gabor/NCC bank (§3.2.2)"), QStringLiteral("gabor"));
  evidence_->addItem(tr("Learned road net"), QStringLiteral("learned"));
  evidence_->setToolTip(tr("Road evidence of the tracer: the thesis's Gabor/NCC filter bank with the M1/M2 road "
                           "models, or the road centreline probability of the learned net (roads.onnx)"));
  if (fl::aerial::defaultRoadModel().empty()) {
    // Not installed: the choice is shown, with the reason, but cannot be made.
    if (auto* model = qobject_cast<QStandardItemModel*>(evidence_->model())) {
      model->item(1)->setEnabled(false);
      model->item(1)->setToolTip(tr("No road model installed (roads.onnx; $FACADELAB_ROAD_MODEL)"));
    }
  }
  m1_ = named(new QCheckBox(tr("M1 dark road"), traceBox), "aerialModelDark");
  m2_ = new QCheckBox(tr("M2 bright road"), traceBox);
  traceSeed_ = ispin(traceBox, 0, 1000000, tr("Seed: same seed, same track"));
  tf->addRow(tr("Particles"), particles_);
  tf->addRow(tr("Dynamics"), dynamics_);
  tf->addRow(tr("Evidence"), evidence_);
  tf->addRow(m1_);
  tf->addRow(m2_);
  tf->addRow(tr("Seed"), traceSeed_);
  // The map's registration offset: what `facadelab-cli trace --gps A B C ...` measures from many
  // tracks of this map (report.json map_offset_m); one track cannot tell it from its own bias.
  const QString offsetTip = tr("The map's registration offset, metres (map_offset_m of a trace over "
                               "several tracks of this map): the image is traced as if moved by this");
  mapOffsetE_ = named(dspin(traceBox, -1000, 1000, 0.5, 2, tr(" m E"), offsetTip), "aerialMapOffsetE");
  mapOffsetN_ = named(dspin(traceBox, -1000, 1000, 0.5, 2, tr(" m N"), offsetTip), "aerialMapOffsetN");
  auto* offsetRow = new QHBoxLayout();
  offsetRow->addWidget(mapOffsetE_);
  offsetRow->addWidget(mapOffsetN_);
  tf->addRow(tr("Map offset"), offsetRow);
  startPaused_ = named(new QCheckBox(tr("Start paused (step from the first fix)"), traceBox), "aerialTraceStartPaused");
  startPaused_->setToolTip(tr("Correct Track stops after the first particle-filter iteration"));
  tf->addRow(startPaused_);
  trace_ = named(new QPushButton(tr("Correct Track"), traceBox), "aerialTraceButton");
  tf->addRow(trace_);
  traceInfo_ = info(traceBox, "aerialTraceInfo");
  tf->addRow(traceInfo_);
  layout->addWidget(traceBox);

  // Live tracer controls: not part of the locked options (a trace runs while they are used).
  auto* liveBox = new QGroupBox(tr("Tracer (live particle cloud)"), this);
  liveBox->setObjectName(QStringLiteral("aerialTraceLive"));
  auto* lv = new QVBoxLayout(liveBox);
  auto button = [liveBox](const QString& text, const char* name, const QString& tip) {
    auto* b = new QPushButton(text, liveBox);
    b->setObjectName(QString::fromLatin1(name));
    b->setToolTip(tip);
    return b;
  };
  tracePause_ = button(tr("Pause"), "aerialTracePause", tr("Stop between two particle-filter iterations"));
  traceResume_ = button(tr("Resume"), "aerialTraceResume", tr("Run on to the end"));
  traceStepFix_ = button(tr("Step fix"), "aerialTraceStepFix",
                         tr("Run one GPS epoch: up to and including the next fix (outage steps too)"));
  traceStepN_ = button(tr("Step"), "aerialTraceStepN", tr("Run this many particle-filter iterations"));
  traceCancel_ = button(tr("Cancel"), "aerialTraceCancel", tr("Stop the trace; nothing is applied"));
  traceStepCount_ = ispin(liveBox, 1, 100000, tr("Iterations per Step"));
  traceStepCount_->setObjectName(QStringLiteral("aerialTraceStepCount"));
  traceStepCount_->setValue(10);
  traceStepCount_->setMaximumWidth(72);
  auto* r1 = new QHBoxLayout;
  r1->addWidget(tracePause_);
  r1->addWidget(traceResume_);
  r1->addWidget(traceCancel_);
  auto* r2 = new QHBoxLayout;
  r2->addWidget(traceStepFix_);
  r2->addWidget(traceStepN_);
  r2->addWidget(traceStepCount_);
  lv->addLayout(r1);
  lv->addLayout(r2);
  particleColour_ = new QComboBox(liveBox);
  particleColour_->setObjectName(QStringLiteral("aerialParticleColour"));
  particleColour_->setSizeAdjustPolicy(QComboBox::AdjustToMinimumContentsLengthWithIcon);
  particleColour_->setMinimumContentsLength(12);
  particleColour_->addItem(tr("Colour: mode (M1 cyan, M2 magenta)"), QStringLiteral("mode"));
  particleColour_->addItem(tr("Colour: weight (blue low, red high)"), QStringLiteral("weight"));
  lv->addWidget(particleColour_);
  liveInfo_ = info(liveBox, "aerialTraceLiveInfo");
  lv->addWidget(liveInfo_);
  layout->addWidget(liveBox);
  liveBox_ = liveBox;
  setTraceControls(false, false);
  lockable_ = {planBox, drawBox, playBox, traceBox};

  error_ = info(this, "aerialOptionsError");
  error_->setStyleSheet(QStringLiteral("color: #e05050"));
  layout->addWidget(error_);
  layout->addStretch(1);

  for (QDoubleSpinBox* s : {fovH_, fovV_, dmin_, dmax_, grid_, bucket_, threshold_, mapOffsetE_, mapOffsetN_})
    connect(s, &QDoubleSpinBox::valueChanged, this, &AerialPanel::store);
  for (QSpinBox* s : {rays_, seed_, particles_, traceSeed_})
    connect(s, &QSpinBox::valueChanged, this, &AerialPanel::store);
  for (QComboBox* c : {method_, dynamics_, evidence_})
    connect(c, &QComboBox::currentIndexChanged, this, &AerialPanel::store);
  for (QCheckBox* c : {m1_, m2_}) connect(c, &QCheckBox::toggled, this, &AerialPanel::store);
  connect(plan_, &QPushButton::clicked, this, &AerialPanel::planRequested);
  connect(trace_, &QPushButton::clicked, this, &AerialPanel::traceRequested);

  connect(doc, &AerialDocument::optionsChanged, this, &AerialPanel::load);
  for (auto sig : {&AerialDocument::planChanged, &AerialDocument::traceChanged,
                   &AerialDocument::footprintsChanged, &AerialDocument::trackChanged,
                   &AerialDocument::georefChanged})
    connect(doc, sig, this, &AerialPanel::updateInfo);
  connect(doc, &AerialDocument::selectionChanged, this, &AerialPanel::updateInfo);
  connect(doc, &Document::lockedChanged, this, [this](bool locked) {
    for (QWidget* w : lockable_) w->setEnabled(!locked);
  });
  load();
  updateInfo();
}

void AerialPanel::setTraceControls(bool running, bool paused) {
  tracePause_->setEnabled(running && !paused);
  traceResume_->setEnabled(running && paused);
  traceStepFix_->setEnabled(running);
  traceStepN_->setEnabled(running);
  traceCancel_->setEnabled(running);
  if (!running) liveInfo_->setText(tr("Correct Track shows the particle cloud here while it runs."));
}

void AerialPanel::load() {
  if (!doc_) return;
  loading_ = true;
  const auto& p = doc_->planOptions();
  fovH_->setValue(p.view.fov_h_deg);
  fovV_->setValue(p.view.fov_v_deg);
  dmin_->setValue(p.view.d_min);
  dmax_->setValue(p.view.d_max);
  grid_->setValue(p.grid);
  bucket_->setValue(p.bucket);
  threshold_->setValue(p.bucket_threshold);
  rays_->setValue(p.view.rays);
  method_->setCurrentIndex(p.method == fl::aerial::PlanMethod::Greedy ? 0 : 1);
  seed_->setValue(static_cast<int>(p.seed));
  const auto& t = doc_->tracerOptions();
  particles_->setValue(t.particles);
  dynamics_->setCurrentIndex(t.dynamics == fl::aerial::Dynamics::Texture ? 0 : 1);
  evidence_->setCurrentIndex(t.evidence == fl::aerial::RoadEvidence::Learned ? 1 : 0);
  m1_->setChecked(t.model_dark);
  m2_->setChecked(t.model_bright);
  // M1/M2 are the bank's road models: the learned net has none of its own to choose.
  m1_->setEnabled(t.evidence == fl::aerial::RoadEvidence::Gabor);
  m2_->setEnabled(t.evidence == fl::aerial::RoadEvidence::Gabor);
  traceSeed_->setValue(static_cast<int>(t.seed));
  mapOffsetE_->setValue(t.map_offset_m.x);
  mapOffsetN_->setValue(t.map_offset_m.y);
  loading_ = false;
}

void AerialPanel::store() {
  if (loading_ || !doc_) return;
  fl::aerial::PlanOptions p = doc_->planOptions();
  p.view.fov_h_deg = fovH_->value();
  p.view.fov_v_deg = fovV_->value();
  p.view.d_min = dmin_->value();
  p.view.d_max = dmax_->value();
  p.grid = grid_->value();
  p.bucket = bucket_->value();
  p.bucket_threshold = threshold_->value();
  p.view.rays = rays_->value();
  p.method = method_->currentIndex() == 0 ? fl::aerial::PlanMethod::Greedy
                                          : fl::aerial::PlanMethod::Particle;
  p.seed = static_cast<std::uint64_t>(seed_->value());
  fl::aerial::TracerOptions t = doc_->tracerOptions();
  t.particles = particles_->value();
  t.dynamics = dynamics_->currentIndex() == 0 ? fl::aerial::Dynamics::Texture
                                              : fl::aerial::Dynamics::Gps;
  t.evidence = evidence_->currentIndex() == 1 ? fl::aerial::RoadEvidence::Learned : fl::aerial::RoadEvidence::Gabor;
  t.model_dark = m1_->isChecked();
  t.model_bright = m2_->isChecked();
  t.seed = static_cast<std::uint64_t>(traceSeed_->value());
  t.map_offset_m = {mapOffsetE_->value(), mapOffsetN_->value()};
  try {
    p.Check();
    t.Check();
  } catch (const fl::Error& e) {
    error_->setText(QString::fromUtf8(e.what()));  // keep the last valid options
    return;
  }
  error_->clear();
  doc_->undoStack()->push(new SetAerialOptionsCommand(doc_, p, t));
}

void AerialPanel::updateInfo() {
  if (!doc_) return;
  QStringList in;
  if (doc_->imagePath().empty()) {
    in << tr("No map. Aerial ▸ Open Map… (PNG/JPEG + world file, or GeoTIFF).");
  } else {
    in << tr("<b>Map</b> %1").arg(QString::fromStdString(doc_->imagePath().filename().string()).toHtmlEscaped());
    if (doc_->georef())
      in << tr("%1 m/px%2").arg(doc_->metresPerPixel(), 0, 'g', 3)
                .arg(doc_->georef()->crs.empty() ? QString()
                                                 : tr(", %1").arg(crsName(doc_->georef()->crs).toHtmlEscaped()));
    else
      in << tr("<span style='color:#e05050'>%1</span>").arg(doc_->georefError().toHtmlEscaped());
  }
  in << (doc_->buildings().empty()
             ? tr("No footprints (Aerial ▸ Load Footprints…).")
             : tr("%n footprint(s); click one to select it", nullptr,
                  static_cast<int>(doc_->buildings().size())));
  if (!doc_->gpsPath().empty())
    in << (doc_->gpsError().isEmpty() ? tr("GPS: %1 fixes").arg(doc_->fixes().size())
                                      : tr("<span style='color:#e05050'>GPS: %1</span>")
                                            .arg(doc_->gpsError().toHtmlEscaped()));
  if (!doc_->loadProblems().isEmpty())
    in << tr("<span style='color:#e05050'>%1</span>").arg(doc_->loadProblems().toHtmlEscaped());
  inputInfo_->setText(in.join(QStringLiteral("<br>")));

  const int sel = doc_->selectedBuilding();
  QString pi;
  if (sel >= 0)
    pi = tr("Selected <b>%1</b> (h = %2 m)")
             .arg(QString::fromStdString(doc_->buildings()[static_cast<std::size_t>(sel)].id).toHtmlEscaped())
             .arg(doc_->buildings()[static_cast<std::size_t>(sel)].height, 0, 'f', 1);
  else
    pi = tr("No building selected.");
  if (const auto& p = doc_->plan()) {
    const auto& pl = p->plan;
    pi += tr("<br>Plan of <b>%1</b>: %2 guards, %3 % of %4 buckets covered "
             "(%8 % of the visible perimeter; %9 m shared or blocked, dotted grey)<br>"
             "Tour (MST) %5 m · 2-opt %6 m · smoothed %7 m")
              .arg(QString::fromStdString(pl.id).toHtmlEscaped())
              .arg(pl.guards.size())
              .arg(100.0 * pl.fraction_covered, 0, 'f', 1)
              .arg(pl.buckets.size())
              .arg(pl.tour.length, 0, 'f', 1)
              .arg(pl.tour_2opt.length, 0, 'f', 1)
              .arg(pl.tour.smoothed_length, 0, 'f', 1)
              .arg(100.0 * pl.fraction_visible_covered, 0, 'f', 1)
              .arg(pl.blocked_length_m, 0, 'f', 1);
  }
  planInfo_->setText(pi);
  plan_->setEnabled(sel >= 0);
  const bool tour = doc_->plan() && doc_->plan()->plan.tour.smoothed.size() >= 2;
  play_->setEnabled(tour);
  playSlider_->setEnabled(tour);
  if (!tour) {
    if (play_->isChecked()) play_->setChecked(false);
    playInfo_->setText(tr("Plan Views first: the camera then follows the smoothed tour."));
  }
  trace_->setEnabled(!doc_->fixes().empty());
  // Greyed, it says why (a GPS track outside this map has no fixes on it).
  trace_->setToolTip(!doc_->gpsError().isEmpty() ? tr("Correct Track: %1").arg(doc_->gpsError())
                     : doc_->fixes().empty()    ? tr("Correct Track needs a GPS track on this map: Aerial ▸ Load GPS Track…")
                                                : QString());
  if (const auto& t = doc_->trace()) {
    traceInfo_->setText(tr("%1 steps · mean shift from GPS %2 m<br>M1 %3 % · mean ESS %4<br>"
                           "%5 iterations/s")
                            .arg(t->points.size())
                            .arg(t->meanShift(), 0, 'f', 2)
                            .arg(100.0 * t->fractionM1(), 0, 'f', 0)
                            .arg(t->meanEss(), 0, 'f', 0)
                            .arg(t->iterations_per_second, 0, 'f', 0));
  } else {
    traceInfo_->setText(doc_->fixes().empty() ? tr("Load a GPS track (GPX/CSV).")
                                              : tr("Not corrected yet."));
  }
}

}  // namespace fl::ui
