#include "ui/documents/aerial_document.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/io/gps_csv.h"
#include "engine/io/project.h"

namespace fl::ui {

using nlohmann::json;

namespace {

json pointsJson(const std::vector<cv::Point2d>& pts) {
  json a = json::array();
  for (const auto& p : pts) a.push_back({p.x, p.y});
  return a;
}

std::vector<cv::Point2d> pointsFromJson(const json& j) {
  std::vector<cv::Point2d> out;
  if (!j.is_array()) return out;
  for (const auto& p : j)
    if (p.is_array() && p.size() >= 2 && p[0].is_number() && p[1].is_number())
      out.emplace_back(p[0].get<double>(), p[1].get<double>());
  return out;
}

json planOptionsJson(const aerial::PlanOptions& o) {
  return {{"fov_h_deg", o.view.fov_h_deg}, {"fov_v_deg", o.view.fov_v_deg},
          {"d_min", o.view.d_min},         {"d_max", o.view.d_max},
          {"rays", o.view.rays},           {"grid", o.grid},
          {"bucket", o.bucket},            {"bucket_threshold", o.bucket_threshold},
          {"method", o.method == aerial::PlanMethod::Greedy ? "greedy" : "particle"},
          {"seed", o.seed}};
}

aerial::PlanOptions planOptionsFromJson(const json& j) {
  aerial::PlanOptions o;
  if (!j.is_object()) return o;
  o.view.fov_h_deg = j.value("fov_h_deg", o.view.fov_h_deg);
  o.view.fov_v_deg = j.value("fov_v_deg", o.view.fov_v_deg);
  o.view.d_min = j.value("d_min", o.view.d_min);
  o.view.d_max = j.value("d_max", o.view.d_max);
  o.view.rays = j.value("rays", o.view.rays);
  o.grid = j.value("grid", o.grid);
  o.bucket = j.value("bucket", o.bucket);
  o.bucket_threshold = j.value("bucket_threshold", o.bucket_threshold);
  o.method = j.value("method", std::string("greedy")) == "particle" ? aerial::PlanMethod::Particle
                                                                     : aerial::PlanMethod::Greedy;
  o.seed = j.value("seed", o.seed);
  try {
    o.Check();
  } catch (const fl::Error&) {
    return aerial::PlanOptions();  // a hand-edited project with bad values: thesis defaults
  }
  return o;
}

json tracerOptionsJson(const aerial::TracerOptions& o) {
  return {{"particles", o.particles},
          {"dynamics", o.dynamics == aerial::Dynamics::Gps ? "gps" : "texture"},
          {"evidence", o.evidence == aerial::RoadEvidence::Learned ? "learned" : "gabor"},
          {"model_dark", o.model_dark},
          {"model_bright", o.model_bright},
          {"road_width_m", o.road_width_m},
          {"gps_sigma_m", o.gps_sigma_m},
          {"gps_dmax_m", o.gps_dmax_m},
          {"map_offset_m", {o.map_offset_m.x, o.map_offset_m.y}},
          {"seed", o.seed}};
}

aerial::TracerOptions tracerOptionsFromJson(const json& j) {
  aerial::TracerOptions o;
  if (!j.is_object()) return o;
  o.particles = j.value("particles", o.particles);
  o.dynamics = j.value("dynamics", std::string("texture")) == "gps" ? aerial::Dynamics::Gps
                                                                    : aerial::Dynamics::Texture;
  o.evidence = j.value("evidence", std::string("gabor")) == "learned" ? aerial::RoadEvidence::Learned
                                                                      : aerial::RoadEvidence::Gabor;
  o.model_dark = j.value("model_dark", o.model_dark);
  o.model_bright = j.value("model_bright", o.model_bright);
  o.road_width_m = j.value("road_width_m", o.road_width_m);
  o.gps_sigma_m = j.value("gps_sigma_m", o.gps_sigma_m);
  o.gps_dmax_m = j.value("gps_dmax_m", o.gps_dmax_m);
  o.seed = j.value("seed", o.seed);
  const json off = j.value("map_offset_m", json::array());
  if (off.is_array() && off.size() == 2 && off[0].is_number() && off[1].is_number())
    o.map_offset_m = {off[0].get<double>(), off[1].get<double>()};
  try {
    o.Check();
  } catch (const fl::Error&) {
    return aerial::TracerOptions();
  }
  return o;
}

json tourJson(const aerial::Tour& t) {
  return {{"order", t.order},
          {"path", pointsJson(t.path)},
          {"smoothed", pointsJson(t.smoothed)},
          {"length", t.length},
          {"smoothed_length", t.smoothed_length}};
}

aerial::Tour tourFromJson(const json& j) {
  aerial::Tour t;
  if (!j.is_object()) return t;
  t.order = j.value("order", std::vector<int>{});
  t.path = pointsFromJson(j.value("path", json::array()));
  t.smoothed = pointsFromJson(j.value("smoothed", json::array()));
  t.length = j.value("length", 0.0);
  t.smoothed_length = j.value("smoothed_length", 0.0);
  return t;
}

json planJson(const AerialPlan& p) {
  json guards = json::array();
  for (const auto& g : p.plan.guards)
    guards.push_back({{"x", g.position.x}, {"y", g.position.y}, {"heading_deg", g.heading_deg},
                      {"goodness", g.goodness}, {"window_goodness", g.window_goodness},
                      {"gain", g.gain}, {"pick", g.pick}});
  return {{"id", p.plan.id},
          {"guards", guards},
          {"buckets", p.plan.buckets},
          {"bucket_width", p.plan.bucket_width},
          {"threshold", p.plan.threshold},
          {"fraction_covered", p.plan.fraction_covered},
          {"reachable", std::vector<int>(p.plan.reachable.begin(), p.plan.reachable.end())},
          {"fraction_visible_covered", p.plan.fraction_visible_covered},
          {"blocked_length_m", p.plan.blocked_length_m},
          {"samples", p.plan.samples},
          {"tour", tourJson(p.plan.tour)},
          {"tour_2opt", tourJson(p.plan.tour_2opt)},
          {"view", {{"fov_h_deg", p.view.fov_h_deg}, {"d_max", p.view.d_max}}}};
}

std::shared_ptr<const AerialPlan> planFromJson(const json& j,
                                               const std::vector<aerial::Building>& buildings) {
  if (!j.is_object() || !j.contains("id")) return nullptr;
  auto p = std::make_shared<AerialPlan>();
  p->plan.id = j.value("id", std::string());
  for (std::size_t i = 0; i < buildings.size(); ++i)
    if (buildings[i].id == p->plan.id) p->plan.building = static_cast<int>(i);
  if (p->plan.building < 0) return nullptr;  // the footprints changed under the saved plan
  for (const auto& g : j.value("guards", json::array())) {
    aerial::Guard q;
    q.position = {g.value("x", 0.0), g.value("y", 0.0)};
    q.heading_deg = g.value("heading_deg", 0.0);
    q.goodness = g.value("goodness", 0.0);
    q.window_goodness = g.value("window_goodness", 0.0);
    q.gain = g.value("gain", 0.0);
    q.pick = g.value("pick", 0);
    p->plan.guards.push_back(q);
  }
  p->plan.buckets = j.value("buckets", std::vector<double>{});
  p->plan.bucket_width = j.value("bucket_width", 0.0);
  p->plan.threshold = j.value("threshold", 0.0);
  p->plan.fraction_covered = j.value("fraction_covered", 0.0);
  for (const int r : j.value("reachable", std::vector<int>{})) p->plan.reachable.push_back(r ? 1 : 0);
  if (p->plan.reachable.size() != p->plan.buckets.size()) p->plan.reachable.clear();
  p->plan.fraction_visible_covered = j.value("fraction_visible_covered", p->plan.fraction_covered);
  p->plan.blocked_length_m = j.value("blocked_length_m", 0.0);
  p->plan.samples = j.value("samples", 0);
  p->plan.tour = tourFromJson(j.value("tour", json::object()));
  p->plan.tour_2opt = tourFromJson(j.value("tour_2opt", json::object()));
  const json v = j.value("view", json::object());
  p->view.fov_h_deg = v.value("fov_h_deg", p->view.fov_h_deg);
  p->view.d_max = v.value("d_max", p->view.d_max);
  return p;
}

json traceJson(const AerialTrace& t) {
  json pts = json::array();
  for (const auto& p : t.points)
    pts.push_back({p.time_s, p.position.x, p.position.y, p.heading_deg, p.road_width_m, p.model,
                   p.ess, p.has_fix ? 1 : 0, p.gps.x, p.gps.y});
  return {{"points", pts},
          {"iterations", t.iterations},
          {"seconds", t.seconds},
          {"iterations_per_second", t.iterations_per_second},
          {"resamplings", t.resamplings}};
}

std::shared_ptr<const AerialTrace> traceFromJson(const json& j) {
  if (!j.is_object() || !j.contains("points")) return nullptr;
  auto t = std::make_shared<AerialTrace>();
  for (const auto& a : j["points"]) {
    if (!a.is_array() || a.size() < 10) continue;
    aerial::TracedPoint p;
    p.time_s = a[0].get<double>();
    p.position = {a[1].get<double>(), a[2].get<double>()};
    p.heading_deg = a[3].get<double>();
    p.road_width_m = a[4].get<double>();
    p.model = a[5].get<int>();
    p.ess = a[6].get<double>();
    p.has_fix = a[7].get<int>() != 0;
    p.gps = {a[8].get<double>(), a[9].get<double>()};
    t->points.push_back(p);
  }
  t->iterations = j.value("iterations", 0);
  t->seconds = j.value("seconds", 0.0);
  t->iterations_per_second = j.value("iterations_per_second", 0.0);
  t->resamplings = j.value("resamplings", 0);
  return t;
}

}  // namespace

double AerialTrace::meanShift() const {
  double s = 0.0;
  int n = 0;
  for (const auto& p : points)
    if (p.has_fix) s += std::hypot(p.position.x - p.gps.x, p.position.y - p.gps.y), ++n;
  return n ? s / n : 0.0;
}

double AerialTrace::fractionM1() const {
  if (points.empty()) return 0.0;
  return static_cast<double>(std::count_if(points.begin(), points.end(),
                                           [](const auto& p) { return p.model == 1; })) /
         static_cast<double>(points.size());
}

double AerialTrace::meanEss() const {
  double s = 0.0;
  for (const auto& p : points) s += p.ess;
  return points.empty() ? 0.0 : s / static_cast<double>(points.size());
}

AerialDocument::AerialDocument(QObject* parent) : ImageDocument(QStringLiteral("aerial"), parent) {
  // The window records a new map path through ImageDocument::setImage: read its georeference.
  connect(this, &Document::contentReset, this, &AerialDocument::updateGeoref);
}

void AerialDocument::updateGeoref() {
  if (path_ == georefPath_) return;
  georefPath_ = path_;
  georef_.reset();
  georefError_.clear();
  if (!path_.empty()) {
    try {
      georef_ = aerial::readAerialMapInfo(path_);
    } catch (const fl::Error& e) {
      georefError_ = QString::fromUtf8(e.what());
    }
  }
  updateFixes();
  Q_EMIT georefChanged();
}

QPointF AerialDocument::worldToScene(const cv::Point2d& w) const {
  if (!georef_) return {w.x, -w.y};
  const cv::Point2d px = georef_->worldToPixel(w);
  return {px.x + 0.5, px.y + 0.5};  // pixel centres are at +0.5 in the scene
}

cv::Point2d AerialDocument::sceneToWorld(const QPointF& s) const {
  if (!georef_) return {s.x(), -s.y()};
  return georef_->pixelToWorld({s.x() - 0.5, s.y() - 0.5});
}

double AerialDocument::metresPerPixel() const {
  return georef_ ? georef_->metresPerPixel() : 1.0;
}

void AerialDocument::loadFootprints(const std::filesystem::path& path) {
  fl::io::FeatureCollection fc = fl::io::readGeoJson(path);
  // Lon/lat footprints (RFC 7946 default, SpaceNet) into the map's metres.
  if (georef_) aerial::featuresToMapMetres(fc, *georef_, path.string());
  std::vector<aerial::Building> b = aerial::buildingsFromFeatures(fc, path.string(), defaultHeight_);
  if (b.empty()) throw fl::InputError(path.string(), "no polygon footprints in the file");
  // Counter-clockwise, as aerial::Scene keeps them (the perimeter buckets start at vertex 0).
  for (auto& x : b)
    if (fl::geometry::signedArea(x.footprint) < 0)
      std::reverse(x.footprint.points.begin(), x.footprint.points.end());
  footprintsPath_ = path;
  buildings_ = std::move(b);
  selected_ = -1;
  plan_.reset();
  undoStack()->clear();  // edits of the previous footprints do not apply to these
  Q_EMIT footprintsChanged();
  Q_EMIT selectionChanged(-1);
  Q_EMIT planChanged();
  Q_EMIT contentReset();
}

void AerialDocument::loadRoads(const std::filesystem::path& path) {
  fl::io::FeatureCollection fc = fl::io::readGeoJson(path);
  if (georef_) aerial::featuresToMapMetres(fc, *georef_, path.string());
  std::vector<std::vector<cv::Point2d>> r;
  for (const auto& f : fc.features)
    for (const auto& l : f.lines)
      if (l.size() >= 2) r.push_back(l);
  if (r.empty()) throw fl::InputError(path.string(), "no LineString road centrelines in the file");
  roadsPath_ = path;
  roads_ = std::move(r);
  Q_EMIT roadsChanged();
  Q_EMIT contentReset();
}

void AerialDocument::loadGpsTrack(const std::filesystem::path& path) {
  std::vector<fl::io::GpsTrack> t = fl::io::readGpsTrack(path);
  if (georef_) aerial::fixesFromGpx(t, *georef_, path.string());  // validate now: throws, no change
  gpsPath_ = path;
  gps_ = std::move(t);
  trace_.reset();
  updateFixes();
  Q_EMIT traceChanged();
  Q_EMIT contentReset();
}

QStringList AerialDocument::openMap(const std::filesystem::path& path) {
  setImage(path, {});  // contentReset -> updateGeoref -> updateFixes on the new map
  QStringList removed;
  // Inside the new map's pixel frame (any vertex): data of this place. Without a georeference
  // nothing can be placed, and nothing is judged.
  const auto inside = [this](const cv::Point2d& world) {
    const cv::Point2d px = georef_->worldToPixel(world);
    const cv::Size s = georef_->pixelSize();
    return px.x >= 0 && px.y >= 0 && px.x < s.width && px.y < s.height;
  };
  if (georef_) {
    const bool anyBuilding = std::any_of(buildings_.begin(), buildings_.end(), [&](const aerial::Building& b) {
      return std::any_of(b.footprint.points.begin(), b.footprint.points.end(), inside);
    });
    if (!buildings_.empty() && !anyBuilding) {
      removed << tr("%n footprint(s)", nullptr, static_cast<int>(buildings_.size()));
      buildings_.clear();
      footprintsPath_.clear();
      footprintsEdited_ = false;
      selected_ = -1;
    }
    const bool anyRoad = std::any_of(roads_.begin(), roads_.end(), [&](const std::vector<cv::Point2d>& r) {
      return std::any_of(r.begin(), r.end(), inside);
    });
    if (!roads_.empty() && !anyRoad) {
      removed << tr("%n road(s)", nullptr, static_cast<int>(roads_.size()));
      roads_.clear();
      roadsPath_.clear();
    }
    const bool anyFix =
        std::any_of(fixes_.begin(), fixes_.end(), [&](const aerial::TrackFix& f) { return inside(f.position); });
    if (!gps_.empty() && !anyFix) {
      removed << tr("the GPS track");
      gps_.clear();
      gpsPath_.clear();
      updateFixes();
    }
  }
  if (plan_) removed << tr("the view plan");
  if (trace_) removed << tr("the corrected track");
  plan_.reset();
  trace_.reset();
  undoStack()->clear();  // edits of the previous map's data are not undone onto this one
  Q_EMIT footprintsChanged();
  Q_EMIT roadsChanged();
  Q_EMIT selectionChanged(selected_);
  Q_EMIT planChanged();
  Q_EMIT trackChanged();
  Q_EMIT traceChanged();
  Q_EMIT contentReset();
  return removed;
}

void AerialDocument::updateFixes() {
  fixes_.clear();
  gpsError_.clear();
  if (!gps_.empty()) {
    if (!georef_) {
      gpsError_ = tr("the GPS track needs a georeferenced map to be placed on");
    } else {
      try {
        fixes_ = aerial::fixesFromGpx(gps_, *georef_, gpsPath_.string());
      } catch (const fl::Error& e) {
        gpsError_ = QString::fromUtf8(e.what());
      }
    }
  }
  Q_EMIT trackChanged();
}

void AerialDocument::selectBuilding(int index) {
  if (index < -1 || index >= static_cast<int>(buildings_.size())) index = -1;
  if (index == selected_) return;
  selected_ = index;
  Q_EMIT selectionChanged(index);
}

int AerialDocument::buildingAt(const cv::Point2d& w, double tolerance) const {
  int best = -1;
  double bestD = tolerance;
  for (std::size_t i = 0; i < buildings_.size(); ++i) {
    const auto& poly = buildings_[i].footprint;
    if (fl::geometry::contains(poly, w)) return static_cast<int>(i);
    const auto& pts = poly.points;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const cv::Point2d a = pts[k], b = pts[(k + 1) % pts.size()];
      const cv::Point2d ab = b - a;
      const double len2 = ab.dot(ab);
      const double t = len2 > 0 ? std::clamp((w - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
      const double d = cv::norm(w - (a + t * ab));
      if (d < bestD) bestD = d, best = static_cast<int>(i);
    }
  }
  return best;
}

void AerialDocument::setPlanOptions(const aerial::PlanOptions& o) {
  planOptions_ = o;
  Q_EMIT optionsChanged();
}

void AerialDocument::setTracerOptions(const aerial::TracerOptions& o) {
  tracerOptions_ = o;
  Q_EMIT optionsChanged();
}

void AerialDocument::setPlan(std::shared_ptr<const AerialPlan> plan) {
  plan_ = std::move(plan);
  if (plan_ && plan_->heat.goodness.empty() == false) {
    // Goodness heat map layer (Fig. 3.2c–e): Γ(q) from 0 (transparent) to its maximum (hot).
    const cv::Mat& g = plan_->heat.goodness;
    double maxV = 0.0;
    cv::minMaxLoc(g, nullptr, &maxV);
    QImage img(g.cols, g.rows, QImage::Format_ARGB32_Premultiplied);
    for (int y = 0; y < g.rows; ++y) {
      auto* line = reinterpret_cast<QRgb*>(img.scanLine(y));
      for (int x = 0; x < g.cols; ++x) {
        const double v = maxV > 0 ? g.at<float>(y, x) / maxV : 0.0;
        if (v <= 0.0) {
          line[x] = 0;
          continue;
        }
        // Blue → green → yellow → red ramp, alpha rising with goodness.
        const double r = std::clamp(2.0 * v - 0.5, 0.0, 1.0);
        const double gg = std::clamp(v < 0.75 ? 2.0 * v : 4.0 * (1.0 - v), 0.0, 1.0);
        const double b = std::clamp(1.0 - 2.0 * v, 0.0, 1.0);
        const double a = 0.35 + 0.5 * v;
        line[x] = qRgba(qRound(255 * r * a), qRound(255 * gg * a), qRound(255 * b * a),
                        qRound(255 * a));
      }
    }
    // Heat pixel corner (u, v) -> world (pixel centre at u + 0.5) -> scene.
    const auto& ht = plan_->heat.transform;
    const auto corner = [&](double u, double v) {
      return worldToScene(ht.pixelToWorld({u - 0.5, v - 0.5}));
    };
    const QPointF o = corner(0, 0), ex = corner(1, 0) - o, ey = corner(0, 1) - o;
    const QTransform t(ex.x(), ex.y(), ey.x(), ey.y(), o.x(), o.y());
    setLayer({QStringLiteral("goodness"), tr("Goodness Γ(q)"), img, t, 5, true, 1.0});
  } else {
    removeLayer(QStringLiteral("goodness"));
  }
  Q_EMIT planChanged();
}

void AerialDocument::setTrace(std::shared_ptr<const AerialTrace> trace) {
  trace_ = std::move(trace);
  Q_EMIT traceChanged();
}

void AerialDocument::setFootprintVertex(int building, int vertex, const cv::Point2d& p) {
  if (building < 0 || building >= static_cast<int>(buildings_.size())) return;
  auto& pts = buildings_[static_cast<std::size_t>(building)].footprint.points;
  if (vertex < 0 || vertex >= static_cast<int>(pts.size())) return;
  pts[static_cast<std::size_t>(vertex)] = p;
  footprintsEdited_ = true;
  Q_EMIT footprintsChanged();
}

void AerialDocument::insertBuilding(int index, const aerial::Building& b) {
  index = std::clamp(index, 0, static_cast<int>(buildings_.size()));
  buildings_.insert(buildings_.begin() + index, b);
  footprintsEdited_ = true;
  if (selected_ >= index) ++selected_;
  Q_EMIT footprintsChanged();
}

void AerialDocument::removeBuilding(int index) {
  if (index < 0 || index >= static_cast<int>(buildings_.size())) return;
  buildings_.erase(buildings_.begin() + index);
  footprintsEdited_ = true;
  if (selected_ == index)
    selected_ = -1;
  else if (selected_ > index)
    --selected_;
  Q_EMIT footprintsChanged();
  Q_EMIT selectionChanged(selected_);
}

std::string AerialDocument::unusedBuildingId(const std::string& stem) const {
  for (int k = 1;; ++k) {
    const std::string id = stem + "-" + std::to_string(k);
    if (std::none_of(buildings_.begin(), buildings_.end(), [&](const aerial::Building& b) { return b.id == id; }))
      return id;
  }
}

void AerialDocument::writeTo(fl::io::Project& project) const {
  project.aerial_image = path_;
  project.footprints = footprintsPath_;
  project.gps_track = gpsPath_;
  project.options["aerial_plan"] = planOptionsJson(planOptions_);
  project.options["aerial_trace"] = tracerOptionsJson(tracerOptions_);
  json c = json::object();
  if (selected_ >= 0) c["selected"] = buildings_[static_cast<std::size_t>(selected_)].id;
  if (!roadsPath_.empty()) c["roads"] = roadsPath_.string();
  c["default_height"] = defaultHeight_;
  if (footprintsEdited_) {
    json fp = json::array();
    for (const auto& b : buildings_)
      fp.push_back({{"id", b.id}, {"height", b.height}, {"points", pointsJson(b.footprint.points)}});
    c["footprints"] = fp;
  }
  if (plan_) c["plan"] = planJson(*plan_);
  if (trace_) c["trace"] = traceJson(*trace_);
  project.corrections["aerial"] = c;
}

void AerialDocument::readFrom(const fl::io::Project& project) {
  clear();
  planOptions_ = planOptionsFromJson(project.options.value("aerial_plan", json::object()));
  tracerOptions_ = tracerOptionsFromJson(project.options.value("aerial_trace", json::object()));
  const json c = project.corrections.value("aerial", json::object());
  defaultHeight_ = c.value("default_height", defaultHeight_);
  setImage(project.aerial_image, {});  // georeference read through contentReset
  // Inputs that no longer load are reported in the panel (the project still opens).
  QStringList problems;
  if (!project.footprints.empty()) {
    try {
      loadFootprints(project.footprints);
    } catch (const fl::Error& e) {
      problems << QString::fromUtf8(e.what());
    }
  }
  if (c.contains("footprints") && c["footprints"].is_array()) {
    std::vector<aerial::Building> edited;
    for (const auto& f : c["footprints"]) {
      aerial::Building b;
      b.id = f.value("id", std::string());
      b.height = f.value("height", defaultHeight_);
      b.footprint.points = pointsFromJson(f.value("points", json::array()));
      if (b.footprint.points.size() >= 3 && fl::geometry::isSimple(b.footprint)) edited.push_back(b);
    }
    if (!edited.empty()) {
      buildings_ = std::move(edited);
      footprintsEdited_ = true;
      Q_EMIT footprintsChanged();
    }
  }
  if (const auto r = c.find("roads"); r != c.end() && r->is_string()) {
    try {
      loadRoads(r->get<std::string>());
    } catch (const fl::Error& e) {
      problems << QString::fromUtf8(e.what());
    }
  }
  if (!project.gps_track.empty()) {
    try {
      loadGpsTrack(project.gps_track);
    } catch (const fl::Error& e) {
      problems << QString::fromUtf8(e.what());
    }
  }
  if (const auto s = c.find("selected"); s != c.end() && s->is_string()) {
    for (std::size_t i = 0; i < buildings_.size(); ++i)
      if (buildings_[i].id == s->get<std::string>()) selectBuilding(static_cast<int>(i));
  }
  if (c.contains("plan")) setPlan(planFromJson(c["plan"], buildings_));
  if (c.contains("trace")) setTrace(traceFromJson(c["trace"]));
  loadProblems_ = problems.join(QLatin1Char('\n'));
  Q_EMIT optionsChanged();
}

void AerialDocument::clear() {
  footprintsPath_.clear();
  roadsPath_.clear();
  gpsPath_.clear();
  buildings_.clear();
  roads_.clear();
  gps_.clear();
  fixes_.clear();
  gpsError_.clear();
  footprintsEdited_ = false;
  loadProblems_.clear();
  selected_ = -1;
  plan_.reset();
  trace_.reset();
  planOptions_ = {};
  tracerOptions_ = {};
  setImage({}, {});
  Q_EMIT footprintsChanged();
  Q_EMIT roadsChanged();
  Q_EMIT selectionChanged(-1);
  Q_EMIT planChanged();
  Q_EMIT trackChanged();
  Q_EMIT traceChanged();
  Q_EMIT optionsChanged();
}

}  // namespace fl::ui
