#include "engine/aerial/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "engine/core/error.h"

namespace fl::aerial {

namespace {
double cross(const cv::Point2d& a, const cv::Point2d& b) { return a.x * b.y - a.y * b.x; }
}  // namespace

Scene::Scene(std::vector<Building> buildings, double cell) : buildings_(std::move(buildings)) {
  cell_ = cell > 0 ? cell : 4.0;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (auto& b : buildings_) {
    b.footprint = geometry::cleaned(b.footprint);
    if (geometry::signedArea(b.footprint) < 0)
      std::reverse(b.footprint.points.begin(), b.footprint.points.end());
    double bx0 = 1e300, by0 = 1e300, bx1 = -1e300, by1 = -1e300;
    for (const auto& p : b.footprint.points) {
      bx0 = std::min(bx0, p.x), by0 = std::min(by0, p.y);
      bx1 = std::max(bx1, p.x), by1 = std::max(by1, p.y);
    }
    boxes_.emplace_back(bx0, by0, bx1 - bx0, by1 - by0);
    x0 = std::min(x0, bx0), y0 = std::min(y0, by0), x1 = std::max(x1, bx1), y1 = std::max(y1, by1);
  }
  if (buildings_.empty()) {
    bounds_ = {};
    return;
  }
  bounds_ = {x0 - cell_, y0 - cell_, x1 - x0 + 2 * cell_, y1 - y0 + 2 * cell_};
  nx_ = std::max(1, static_cast<int>(std::ceil(bounds_.width / cell_)));
  ny_ = std::max(1, static_cast<int>(std::ceil(bounds_.height / cell_)));
  cells_.assign(static_cast<std::size_t>(nx_) * ny_, {});
  for (int bi = 0; bi < static_cast<int>(buildings_.size()); ++bi) {
    const auto& pts = buildings_[static_cast<std::size_t>(bi)].footprint.points;
    for (int ei = 0; ei < static_cast<int>(pts.size()); ++ei) {
      const int id = static_cast<int>(edges_.size());
      edges_.push_back({bi, ei});
      const cv::Point2d a = pts[static_cast<std::size_t>(ei)];
      const cv::Point2d b = pts[(static_cast<std::size_t>(ei) + 1) % pts.size()];
      // Conservative: every cell of the edge's bounding box (edges are short against cells).
      const int cx0 = std::clamp(static_cast<int>((std::min(a.x, b.x) - bounds_.x) / cell_), 0, nx_ - 1);
      const int cx1 = std::clamp(static_cast<int>((std::max(a.x, b.x) - bounds_.x) / cell_), 0, nx_ - 1);
      const int cy0 = std::clamp(static_cast<int>((std::min(a.y, b.y) - bounds_.y) / cell_), 0, ny_ - 1);
      const int cy1 = std::clamp(static_cast<int>((std::max(a.y, b.y) - bounds_.y) / cell_), 0, ny_ - 1);
      for (int cy = cy0; cy <= cy1; ++cy)
        for (int cx = cx0; cx <= cx1; ++cx) {
          // Skip box cells the edge does not come near (long diagonal edges).
          const cv::Point2d c0(bounds_.x + cx * cell_, bounds_.y + cy * cell_);
          const cv::Point2d mid = c0 + cv::Point2d(0.5 * cell_, 0.5 * cell_);
          const cv::Point2d ab = b - a;
          const double len = std::hypot(ab.x, ab.y);
          const double dist = std::abs(cross(ab, mid - a)) / std::max(len, 1e-12);
          if (dist > 0.75 * cell_) continue;  // > half-diagonal (0.707): cannot touch the cell
          cells_[static_cast<std::size_t>(cy) * nx_ + cx].push_back(id);
        }
    }
  }
}

int Scene::indexOf(const std::string& id) const {
  for (int i = 0; i < static_cast<int>(buildings_.size()); ++i)
    if (buildings_[static_cast<std::size_t>(i)].id == id) return i;
  return -1;
}

template <class F>
void Scene::visitCells(const cv::Point2d& a, const cv::Point2d& b, F&& f) const {
  if (cells_.empty()) return;
  // Clip the segment to the grid bounds (Liang–Barsky).
  const cv::Point2d d = b - a;
  double t0 = 0.0, t1 = 1.0;
  const double p[4] = {-d.x, d.x, -d.y, d.y};
  const double q[4] = {a.x - bounds_.x, bounds_.x + nx_ * cell_ - a.x, a.y - bounds_.y,
                       bounds_.y + ny_ * cell_ - a.y};
  for (int i = 0; i < 4; ++i) {
    if (std::abs(p[i]) < 1e-15) {
      if (q[i] < 0) return;
    } else {
      const double r = q[i] / p[i];
      if (p[i] < 0) t0 = std::max(t0, r);
      else t1 = std::min(t1, r);
    }
  }
  if (t0 > t1) return;
  const cv::Point2d s = a + t0 * d;
  int cx = std::clamp(static_cast<int>((s.x - bounds_.x) / cell_), 0, nx_ - 1);
  int cy = std::clamp(static_cast<int>((s.y - bounds_.y) / cell_), 0, ny_ - 1);
  const int stepX = d.x > 0 ? 1 : -1, stepY = d.y > 0 ? 1 : -1;
  const double inf = std::numeric_limits<double>::infinity();
  const double dtX = std::abs(d.x) > 1e-15 ? cell_ / std::abs(d.x) : inf;
  const double dtY = std::abs(d.y) > 1e-15 ? cell_ / std::abs(d.y) : inf;
  auto boundaryT = [&](int c, int step, double origin, double comp, double start) {
    if (std::abs(comp) <= 1e-15) return inf;
    const double edge = origin + (c + (step > 0 ? 1 : 0)) * cell_;
    return (edge - start) / comp;
  };
  double tMaxX = boundaryT(cx, stepX, bounds_.x, d.x, a.x);
  double tMaxY = boundaryT(cy, stepY, bounds_.y, d.y, a.y);
  while (true) {
    const double tExit = std::min({tMaxX, tMaxY, t1});
    if (f(cells_[static_cast<std::size_t>(cy) * nx_ + cx], tExit)) return;
    if (tExit >= t1) return;
    if (tMaxX < tMaxY) {
      cx += stepX;
      tMaxX += dtX;
    } else {
      cy += stepY;
      tMaxY += dtY;
    }
    if (cx < 0 || cy < 0 || cx >= nx_ || cy >= ny_) return;
  }
}

RayHit Scene::castRay(const cv::Point2d& origin, const cv::Point2d& dir, double maxDist) const {
  RayHit best;
  double bestT = maxDist;
  const cv::Point2d end = origin + maxDist * dir;
  visitCells(origin, end, [&](const std::vector<int>& cell, double tExit) {
    for (const int id : cell) {
      const EdgeRef& er = edges_[static_cast<std::size_t>(id)];
      const auto& pts = buildings_[static_cast<std::size_t>(er.building)].footprint.points;
      const cv::Point2d a = pts[static_cast<std::size_t>(er.edge)];
      const cv::Point2d b = pts[(static_cast<std::size_t>(er.edge) + 1) % pts.size()];
      const cv::Point2d e = b - a;
      const double den = cross(dir, e);
      if (std::abs(den) < 1e-14) continue;  // parallel: grazing, no hit
      const cv::Point2d w = a - origin;
      const double t = cross(w, e) / den;    // along the ray
      const double u = cross(w, dir) / den;  // along the edge
      if (t < 1e-9 || t >= bestT || u < 0.0 || u > 1.0) continue;
      bestT = t;
      best.building = er.building;
      best.edge = er.edge;
      best.distance = t;
      best.edgeParam = u;
      best.point = origin + t * dir;
      const double len = std::hypot(e.x, e.y);
      best.normal = cv::Point2d(e.y / len, -e.x / len);  // outward for CCW
    }
    return best.building >= 0 && bestT <= tExit * maxDist + 1e-9;
  });
  return best;
}

bool Scene::segmentBlocked(const cv::Point2d& a, const cv::Point2d& b) const {
  bool blocked = false;
  visitCells(a, b, [&](const std::vector<int>& cell, double) {
    for (const int id : cell) {
      const EdgeRef& er = edges_[static_cast<std::size_t>(id)];
      const auto& pts = buildings_[static_cast<std::size_t>(er.building)].footprint.points;
      const cv::Point2d c = pts[static_cast<std::size_t>(er.edge)];
      const cv::Point2d d = pts[(static_cast<std::size_t>(er.edge) + 1) % pts.size()];
      if (geometry::segmentsIntersect(a, b, c, d)) {
        blocked = true;
        return true;
      }
    }
    return false;
  });
  if (blocked) return true;
  // No edge crossed: the segment is wholly inside or outside; test its midpoint.
  return buildingAt(0.5 * (a + b)) >= 0;
}

int Scene::buildingAt(const cv::Point2d& p) const {
  for (int i = 0; i < static_cast<int>(buildings_.size()); ++i) {
    if (!boxes_[static_cast<std::size_t>(i)].contains(p)) continue;
    if (geometry::contains(buildings_[static_cast<std::size_t>(i)].footprint, p)) return i;
  }
  return -1;
}

double Scene::distanceToBuilding(const cv::Point2d& p, int bi) const {
  const auto& pts = buildings_[static_cast<std::size_t>(bi)].footprint.points;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const cv::Point2d a = pts[i], b = pts[(i + 1) % pts.size()];
    const cv::Point2d ab = b - a;
    const double l2 = ab.dot(ab);
    const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = a + t * ab;
    best = std::min(best, std::hypot(p.x - q.x, p.y - q.y));
  }
  return best;
}

std::vector<Building> buildingsFromFeatures(const io::FeatureCollection& fc,
                                            const std::string& where, double defaultHeight) {
  std::vector<Building> out;
  std::set<std::string> ids;
  for (std::size_t fi = 0; fi < fc.features.size(); ++fi) {
    const io::Feature& f = fc.features[fi];
    if (f.polygons.empty() && !f.lines.empty()) continue;  // roads and other line features
    const std::string name = "feature " + std::to_string(fi) +
                             (f.id.empty() ? std::string() : " (id " + f.id + ")");
    if (f.polygons.empty()) throw InputError(where, name + ": empty footprint (no polygon)");
    double h = f.height();
    if (!std::isfinite(h)) h = defaultHeight;
    if (!std::isfinite(h) || h <= 0)
      throw InputError(where, name + ": no positive properties.height (give --height)");
    for (std::size_t k = 0; k < f.polygons.size(); ++k) {
      const geometry::Polygon poly = geometry::cleaned(f.polygons[k]);
      if (poly.points.size() < 3)
        throw InputError(where, name + ": empty footprint (fewer than 3 distinct points)");
      bool collinear = true;
      for (std::size_t i = 2; i < poly.points.size() && collinear; ++i)
        collinear = std::abs(cross(poly.points[1] - poly.points[0],
                                   poly.points[i] - poly.points[0])) < 1e-9;
      if (collinear) throw InputError(where, name + ": empty footprint (zero area)");
      if (!f.valid || !geometry::isSimple(poly))
        throw InputError(where, name + ": footprint is self-intersecting");
      Building b;
      b.id = f.id.empty() ? std::to_string(fi) : f.id;
      if (f.polygons.size() > 1) b.id += "#" + std::to_string(k);
      if (!ids.insert(b.id).second) throw InputError(where, name + ": duplicate id " + b.id);
      b.footprint = poly;
      b.height = h;
      out.push_back(std::move(b));
    }
  }
  if (out.empty()) throw InputError(where, "no building footprints (Polygon features)");
  return out;
}

}  // namespace fl::aerial
