#include "ui/views/aerial_overlay.h"

#include <algorithm>
#include <cmath>

#include <QPainter>
#include <QPainterPath>
#include <QStyleOptionGraphicsItem>

#include "ui/documents/aerial_document.h"

namespace fl::ui {

namespace {
constexpr double kPi = 3.14159265358979323846;

QPen cosmetic(const QColor& c, double w, Qt::PenStyle style = Qt::SolidLine) {
  QPen p(c, w, style, Qt::RoundCap, Qt::RoundJoin);
  p.setCosmetic(true);
  return p;
}

// Coverage colour of a bucket: red (nothing) → yellow → green (threshold met).
QColor coverageColor(double v, double threshold) {
  const double f = threshold > 0 ? std::clamp(v / threshold, 0.0, 1.0) : 1.0;
  if (f >= 1.0) return QColor(40, 220, 70);
  return QColor::fromHsvF(static_cast<float>(0.16 * f), 0.95f, 1.0f);
}
}  // namespace

AerialOverlay::AerialOverlay(AerialDocument* doc) : doc_(doc) {
  setZValue(1000);  // over every layer (the heat map is z 5), under a job preview
  setAcceptedMouseButtons(Qt::NoButton);
  refresh();
}

QPointF AerialOverlay::s(const cv::Point2d& w) const { return doc_->worldToScene(w); }

QRectF AerialOverlay::boundingRect() const { return bounds_; }

void AerialOverlay::refresh() {
  prepareGeometryChange();
  QRectF r;
  const auto add = [&](const cv::Point2d& w) {
    const QPointF p = s(w);
    r |= QRectF(p, QSizeF(1e-3, 1e-3));
  };
  for (const auto& b : doc_->buildings())
    for (const auto& p : b.footprint.points) add(p);
  for (const auto& l : doc_->roads())
    for (const auto& p : l) add(p);
  for (const auto& f : doc_->fixes()) add(f.position);
  if (const auto& pl = doc_->plan()) {
    for (const auto& g : pl->plan.guards) {
      add(g.position + cv::Point2d(pl->view.d_max, pl->view.d_max));
      add(g.position - cv::Point2d(pl->view.d_max, pl->view.d_max));
    }
  }
  if (const auto& t = doc_->trace())
    for (const auto& p : t->points) add(p.position);
  for (const auto& p : particles_) add({p.x, p.y});
  for (const auto& p : livePath_) add(p);
  if (playback_.active)
    for (const auto& p : playback_.rayEnds) add(p);
  for (const auto& p : draft_) add(p);
  if (draftCursor_) add(*draftCursor_);
  bounds_ = r.adjusted(-20, -20, 20, 20);
  update();
}

void AerialOverlay::setParticles(std::vector<cv::Point2f> pts, std::vector<unsigned char> models,
                                 std::vector<float> weights) {
  particles_ = std::move(pts);
  particleModels_ = std::move(models);
  particleWeights_ = std::move(weights);
  refresh();
}

void AerialOverlay::setParticleColour(ParticleColour c) {
  particleColour_ = c;
  update();
}

void AerialOverlay::setLiveEstimate(std::vector<cv::Point2d> path, int model) {
  livePath_ = std::move(path);
  liveModel_ = model;
  update();
}

void AerialOverlay::setDrag(int building, int vertex, const cv::Point2d& p) {
  dragBuilding_ = building;
  dragVertex_ = vertex;
  dragPos_ = p;
  update();
}

void AerialOverlay::setPlayback(Playback p) {
  const bool grow = p.active && std::any_of(p.rayEnds.begin(), p.rayEnds.end(), [&](const cv::Point2d& w) {
    return !bounds_.contains(s(w));
  });
  playback_ = std::move(p);
  if (grow)
    refresh();
  else
    update();
}

void AerialOverlay::setDraft(std::vector<cv::Point2d> vertices, std::optional<cv::Point2d> cursor) {
  draft_ = std::move(vertices);
  draftCursor_ = cursor;
  refresh();
}

void AerialOverlay::paint(QPainter* painter, const QStyleOptionGraphicsItem* option, QWidget*) {
  painter->setRenderHint(QPainter::Antialiasing, true);
  const double lod = option->levelOfDetailFromTransform(painter->worldTransform());
  const double px = lod > 0 ? 1.0 / lod : 1.0;  // one device pixel in scene units
  const int sel = doc_->selectedBuilding();

  // Roads.
  if (vis_.roads) {
    painter->setPen(cosmetic(QColor(0, 200, 255, 160), 1.5, Qt::DashLine));
    for (const auto& l : doc_->roads()) {
      QPolygonF poly;
      for (const auto& p : l) poly << s(p);
      painter->drawPolyline(poly);
    }
  }

  // Footprints.
  if (vis_.footprints) {
    const auto& bs = doc_->buildings();
    for (int i = 0; i < static_cast<int>(bs.size()); ++i) {
      QPolygonF poly;
      const auto& pts = bs[static_cast<std::size_t>(i)].footprint.points;
      for (int k = 0; k < static_cast<int>(pts.size()); ++k)
        poly << s(i == dragBuilding_ && k == dragVertex_ ? dragPos_
                                                          : pts[static_cast<std::size_t>(k)]);
      if (i == sel) {
        painter->setPen(cosmetic(QColor(255, 255, 255), 2.5));
        painter->setBrush(QColor(255, 255, 255, 50));
      } else {
        painter->setPen(cosmetic(QColor(255, 210, 60, 220), 1.5));
        painter->setBrush(QColor(255, 210, 60, 30));
      }
      painter->drawPolygon(poly);
      if (i == sel) {  // vertex handles (drag to edit)
        painter->setPen(cosmetic(Qt::black, 1));
        painter->setBrush(Qt::white);
        for (const QPointF& q : poly) painter->drawRect(QRectF(q.x() - 3 * px, q.y() - 3 * px, 6 * px, 6 * px));
      }
    }
  }

  // Plan: cones, perimeter coverage, tours, guards.
  const auto& pl = doc_->plan();
  if (vis_.plan && pl && pl->plan.building >= 0 &&
      pl->plan.building < static_cast<int>(doc_->buildings().size())) {
    const auto& plan = pl->plan;
    const double half = pl->view.fov_h_deg / 2.0;
    const double range = pl->view.d_max;
    painter->setPen(cosmetic(QColor(120, 200, 255, 140), 1));
    painter->setBrush(QColor(120, 200, 255, 40));
    for (const auto& g : plan.guards) {
      // Heading is clockwise from north; world angle = 90° − heading (ccw from east).
      QPainterPath cone(s(g.position));
      const int steps = 16;
      for (int k = 0; k <= steps; ++k) {
        const double h = (g.heading_deg - half + 2.0 * half * k / steps) * kPi / 180.0;
        cone.lineTo(s(g.position + range * cv::Point2d(std::sin(h), std::cos(h))));
      }
      cone.closeSubpath();
      painter->drawPath(cone);
    }
    // Buckets along the perimeter (the walk planBuilding uses: equal widths from vertex 0).
    const auto& pts = doc_->buildings()[static_cast<std::size_t>(plan.building)].footprint.points;
    if (!plan.buckets.empty() && pts.size() >= 3) {
      std::vector<double> cum(1, 0.0);
      for (std::size_t k = 0; k < pts.size(); ++k)
        cum.push_back(cum.back() + cv::norm(pts[(k + 1) % pts.size()] - pts[k]));
      const double per = cum.back();
      const auto at = [&](double d) {
        d = std::clamp(d, 0.0, per);
        std::size_t k = static_cast<std::size_t>(
            std::upper_bound(cum.begin(), cum.end(), d) - cum.begin());
        k = std::clamp<std::size_t>(k, 1, pts.size()) - 1;
        const double len = cum[k + 1] - cum[k];
        const double t = len > 0 ? (d - cum[k]) / len : 0.0;
        return pts[k] + t * (pts[(k + 1) % pts.size()] - pts[k]);
      };
      const std::size_t n = plan.buckets.size();
      for (std::size_t b = 0; b < n; ++b) {
        const double d0 = per * b / n, d1 = per * (b + 1) / n;
        QPolygonF seg;
        seg << s(at(d0));
        for (std::size_t k = 1; k < pts.size(); ++k)
          if (cum[k] > d0 && cum[k] < d1) seg << s(pts[k]);
        seg << s(at(d1));
        // During route playback: what the guards passed so far have covered.
        const bool live = playback_.active && playback_.buckets.size() == n;
        // A wall nothing outside the buildings can see (shared with a neighbour, or blocked by
        // one): grey and dotted, not a planner miss.
        if (plan.reachable.size() == n && !plan.reachable[b])
          painter->setPen(cosmetic(QColor(150, 150, 150), 4, Qt::DotLine));
        else
          painter->setPen(cosmetic(coverageColor(live ? playback_.buckets[b] : plan.buckets[b], plan.threshold),
                                   5, Qt::SolidLine));
        painter->drawPolyline(seg);
      }
    }
    const auto drawLine = [&](const std::vector<cv::Point2d>& line, const QPen& pen) {
      QPolygonF poly;
      for (const auto& p : line) poly << s(p);
      painter->setPen(pen);
      painter->setBrush(Qt::NoBrush);
      painter->drawPolyline(poly);
    };
    drawLine(plan.tour.path, cosmetic(QColor(255, 255, 255, 170), 1.2, Qt::DashLine));
    drawLine(plan.tour.smoothed, cosmetic(QColor(255, 80, 200), 2.5));
    painter->setPen(cosmetic(Qt::black, 1));
    for (std::size_t i = 0; i < plan.guards.size(); ++i) {
      const auto& g = plan.guards[i];
      painter->setBrush(QColor(30, 140, 255));
      const QPointF c = s(g.position);
      painter->drawEllipse(c, 4.5 * px, 4.5 * px);
    }
  }

  // Route playback: the ray fan (red = no goodness, yellow → green = good), then the camera.
  if (vis_.plan && playback_.active) {
    const QPointF c = s(playback_.position);
    for (std::size_t k = 0; k < playback_.rayEnds.size(); ++k) {
      const double g = k < playback_.rayGoodness.size() ? playback_.rayGoodness[k] : 0.0;
      QColor col = g > 0 ? QColor::fromHsvF(static_cast<float>(0.08 + 0.25 * std::clamp(g, 0.0, 1.0)),
                                            0.9f, 1.0f)
                         : QColor(255, 60, 60);
      col.setAlpha(g > 0 ? 200 : 110);
      painter->setPen(cosmetic(col, 1));
      painter->drawLine(c, s(playback_.rayEnds[k]));
    }
    const double h = playback_.heading_deg * kPi / 180.0;
    const cv::Point2d dir(std::sin(h), std::cos(h));  // compass heading → map direction (y up)
    const QPointF tip = s(playback_.position + 14.0 * px * doc_->metresPerPixel() * dir);
    painter->setPen(cosmetic(Qt::black, 1.5));
    painter->drawLine(c, tip);
    painter->setBrush(QColor(255, 230, 0));
    painter->drawEllipse(c, 6.5 * px, 6.5 * px);
  }

  // The footprint being drawn: its edges, the rubber band to the cursor, vertex handles.
  if (!draft_.empty()) {
    QPolygonF poly;
    for (const auto& p : draft_) poly << s(p);
    painter->setBrush(Qt::NoBrush);
    painter->setPen(cosmetic(QColor(0, 255, 160), 2));
    painter->drawPolyline(poly);
    if (draftCursor_) {
      painter->setPen(cosmetic(QColor(0, 255, 160), 1.2, Qt::DashLine));
      painter->drawLine(poly.back(), s(*draftCursor_));
    }
    painter->setPen(cosmetic(Qt::black, 1));
    for (int k = 0; k < poly.size(); ++k) {
      painter->setBrush(k == 0 ? QColor(0, 255, 160) : QColor(Qt::white));  // click the first to close
      const double r = (k == 0 ? 5 : 3) * px;
      painter->drawRect(QRectF(poly[k].x() - r, poly[k].y() - r, 2 * r, 2 * r));
    }
  }

  // GPS: raw fixes and the corrected track.
  if (vis_.gps && !doc_->fixes().empty()) {
    QPolygonF raw;
    for (const auto& f : doc_->fixes()) raw << s(f.position);
    painter->setPen(cosmetic(QColor(255, 140, 0, 150), 1));
    painter->setBrush(Qt::NoBrush);
    painter->drawPolyline(raw);
    painter->setPen(Qt::NoPen);
    painter->setBrush(QColor(255, 140, 0, 200));
    for (const QPointF& q : raw) painter->drawEllipse(q, 2.2 * px, 2.2 * px);
  }
  if (vis_.trace && doc_->trace()) {
    const auto& pts = doc_->trace()->points;
    for (std::size_t i = 1; i < pts.size(); ++i) {
      const QColor c = pts[i].model == 1 ? QColor(40, 120, 255) : QColor(240, 40, 240);
      painter->setPen(cosmetic(c, 3));
      painter->drawLine(s(pts[i - 1].position), s(pts[i].position));
    }
  }
  if (!particles_.empty()) {
    painter->setPen(Qt::NoPen);
    const double n = static_cast<double>(particles_.size());
    for (std::size_t i = 0; i < particles_.size(); ++i) {
      QColor c;
      if (particleColour_ == ParticleColour::Weight && i < particleWeights_.size()) {
        // log10(w·N) in [-1, 1] → hue 0.66 (blue) … 0 (red).
        const double r = std::log10(std::max(1e-12, static_cast<double>(particleWeights_[i]) * n));
        const double u = std::clamp(0.5 * (r + 1.0), 0.0, 1.0);
        c = QColor::fromHsvF(static_cast<float>(0.66 * (1.0 - u)), 1.0f, 1.0f, 0.75f);
      } else {
        const bool m1 = i >= particleModels_.size() || particleModels_[i] == 1;
        c = m1 ? QColor(80, 255, 255, 150) : QColor(255, 120, 255, 150);
      }
      painter->setBrush(c);
      const QPointF q = s({particles_[i].x, particles_[i].y});
      painter->drawRect(QRectF(q.x() - px, q.y() - px, 2 * px, 2 * px));
    }
  }
  if (!livePath_.empty()) {
    QPolygonF poly;
    for (const auto& p : livePath_) poly << s(p);
    painter->setBrush(Qt::NoBrush);
    painter->setPen(cosmetic(QColor(255, 255, 255, 230), 2));
    painter->drawPolyline(poly);
    painter->setPen(cosmetic(liveModel_ == 1 ? QColor(40, 120, 255) : QColor(240, 40, 240), 3));
    painter->drawEllipse(poly.back(), 6 * px, 6 * px);
  }
}

}  // namespace fl::ui
