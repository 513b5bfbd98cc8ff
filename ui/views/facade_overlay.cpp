#include "ui/views/facade_overlay.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <QPainter>
#include <QPainterPath>
#include <QStyleOptionGraphicsItem>

#include "ui/change_field.h"

namespace fl::ui {


namespace {

QPointF qp(const cv::Point2d& p) { return {p.x, p.y}; }

QPolygonF polygon(const Quad& q) { return QPolygonF({qp(q[0]), qp(q[1]), qp(q[2]), qp(q[3])}); }

QPen pen(const QColor& c, double width, Qt::PenStyle style = Qt::SolidLine) {
  QPen p(c, width, style);
  p.setCosmetic(true);
  p.setJoinStyle(Qt::MiterJoin);
  return p;
}

// Lattice colours (the best lattice first): distinct hues, readable over brick and glass.
QColor latticeColor(int i) {
  // (No orange, green or red: those mark edits, pinned and forbidden edges.)
  static const std::array<QColor, 6> palette = {QColor(0x3d, 0x8b, 0xff), QColor(0xd0, 0x6b, 0xff),
                                                QColor(0x2e, 0xe6, 0xd6), QColor(0xff, 0x7a, 0xc8),
                                                QColor(0x9a, 0xa8, 0xff), QColor(0xf0, 0xf0, 0x60)};
  return palette[static_cast<std::size_t>(i) % palette.size()];
}

const QColor kPinned(0x30, 0xd0, 0x50);
const QColor kForbidden(0xff, 0x40, 0x40);
const QColor kEdited(0xff, 0x9a, 0x1f);
const QColor kSplit(0xff, 0x3b, 0x3b);
const QColor kLocked(0xff, 0x9a, 0x1f);

}  // namespace

QTransform windowTransform(const Quad& q) {
  QTransform t;
  // squareToQuad maps (0,0), (1,0), (1,1), (0,1) to the polygon's points in order.
  QTransform::squareToQuad(QPolygonF({qp(q[0]), qp(q[3]), qp(q[2]), qp(q[1])}), t);
  return t;
}

FacadeOverlay::FacadeOverlay(FacadeDocument* doc) : doc_(doc) {
  setZValue(1000);  // over every image layer, under a job preview
  setAcceptedMouseButtons(Qt::NoButton);  // tools get the mouse through the view
  connect(doc, &FacadeDocument::latticeChanged, this, &FacadeOverlay::documentChanged);
  connect(doc, &FacadeDocument::grammarChanged, this, &FacadeOverlay::documentChanged);
  connect(doc, &FacadeDocument::viewStateChanged, this, [this]() { update(); });
  connect(doc, &FacadeDocument::semanticsChanged, this, &FacadeOverlay::semanticsChanged);
  connect(doc, &FacadeDocument::liveSolveChanged, this, [this]() { update(); });
  connect(doc, &Document::layersChanged, this, &FacadeOverlay::documentChanged);
  connect(doc, &Document::layerChanged, this, &FacadeOverlay::documentChanged);
  documentChanged();
  semanticsChanged();
}

void FacadeOverlay::semanticsChanged() {
  wallImage_ = QImage();
  cleanImage_ = QImage();
  if (doc_) {
    const FacadeSemantics& s = doc_->semantics();
    if (s.hasWall()) {
      // Wall tinted blue (as the CLI's wall overlay), the rest untouched.
      wallImage_ = QImage(s.wall_mask.cols, s.wall_mask.rows, QImage::Format_ARGB32_Premultiplied);
      const QRgb wall = qPremultiply(qRgba(0x20, 0x80, 0xff, 105));
      for (int y = 0; y < s.wall_mask.rows; ++y) {
        const uchar* m = s.wall_mask.ptr<uchar>(y);
        auto* o = reinterpret_cast<QRgb*>(wallImage_.scanLine(y));
        for (int x = 0; x < s.wall_mask.cols; ++x) o[x] = m[x] ? wall : 0u;
      }
    }
    if (!s.clean.empty() && s.clean.type() == CV_8UC3)
      cleanImage_ = QImage(s.clean.data, s.clean.cols, s.clean.rows, static_cast<qsizetype>(s.clean.step),
                           QImage::Format_BGR888)
                        .copy();
  }
  update();
}

void FacadeOverlay::documentChanged() {
  QRectF r;
  if (doc_) {
    const QImage img = doc_->imagePixels();
    if (!img.isNull()) r = QRectF(0, 0, img.width(), img.height());
    const auto& l = doc_->lattice();
    if (l.image_size.width > 0) r |= QRectF(0, 0, l.image_size.width, l.image_size.height);
    for (const auto& t : l.nodes) r |= polygon(t.quad).boundingRect();
    for (const auto& q : doc_->grammar().quads) r |= polygon(q).boundingRect();
  }
  r = r.adjusted(-20, -20, 20, 20);
  if (r != bounds_) {
    prepareGeometryChange();
    bounds_ = r;
  }
  update();
}

QRectF FacadeOverlay::boundingRect() const { return bounds_; }

void FacadeOverlay::paint(QPainter* p, const QStyleOptionGraphicsItem* option, QWidget* widget) {
  (void)option;
  (void)widget;
  if (!doc_) return;
  const lattice::EditableLattice& l = doc_->lattice();
  const grammar::EditableParse& g = doc_->grammar();
  p->setRenderHint(QPainter::Antialiasing, true);
  const double scale = std::max(1e-6, p->worldTransform().m11());
  const double px = 1.0 / scale;  // one screen pixel in image units
  const int n = l.nodeCount();

  // Which nodes are part of the lattice picture (the rest are plain tokens).
  std::vector<char> linked(static_cast<std::size_t>(n), 0);
  for (const auto& e : l.edges) {
    if (e.from < n) linked[static_cast<std::size_t>(e.from)] = 1;
    if (e.to < n) linked[static_cast<std::size_t>(e.to)] = 1;
  }
  const std::vector<int> comp = l.componentOf();

  // Tokens: thin grey outlines of every tokenizer hypothesis.
  if (doc_->showTokens()) {
    p->setPen(pen(QColor(200, 200, 200, 150), 1.0));
    p->setBrush(Qt::NoBrush);
    for (int i = 0; i < n; ++i)
      if (!l.isDeleted(i)) p->drawPolygon(polygon(l.nodes[static_cast<std::size_t>(i)].quad));
  }

  // Windows of the selected lattice: thick outlines in its colour.
  const QColor selColor = latticeColor(l.selected);
  p->setPen(pen(selColor, 3.0));
  for (const auto& w : l.windows) p->drawPolygon(polygon(w.quad));

  // Nodes: linked, added or edited nodes in their lattice's colour (white when in none).
  for (int i = 0; i < n; ++i) {
    const auto& t = l.nodes[static_cast<std::size_t>(i)];
    if (l.isDeleted(i)) continue;
    const bool edited = l.isAdded(i) || l.isEdited(i);
    const int c = comp[static_cast<std::size_t>(i)];
    // Nodes outside every lattice are clutter (tokens linked in pairs): shown with the tokens.
    if (c < 0 && !edited && i != doc_->selectedNode() && i != hoverNode_) continue;
    QColor col = c >= 0 ? latticeColor(c) : QColor(240, 240, 240);
    p->setPen(pen(edited ? kEdited : col, c == l.selected ? 1.5 : 1.0,
                  l.isAdded(i) ? Qt::DashLine : Qt::SolidLine));
    p->drawPolygon(polygon(t.quad));
    if (edited) {
      p->setBrush(kEdited);
      for (const auto& q : t.quad) p->drawEllipse(qp(q), 2.5 * px, 2.5 * px);
      p->setBrush(Qt::NoBrush);
    }
  }

  // Edges: centre to centre. Pinned solid green, forbidden red dashed, others in the lattice
  // colour (right = solid, up = dotted slightly thinner).
  auto centre = [&](int i) { return qp(l.nodes[static_cast<std::size_t>(i)].center); };
  // While Re-solve runs, its chain's MAP so far is drawn (cyan) instead of the edges.
  const auto& live = doc_->liveSolve();
  if (live) {
    p->setPen(pen(QColor(0x40, 0xf0, 0xff), 2.0));
    for (const auto& e : live->edges)
      if (e.from >= 0 && e.to >= 0 && e.from < n && e.to < n) p->drawLine(centre(e.from), centre(e.to));
  }
  for (const auto& e : live ? std::vector<lattice::EdgeRef>{} : l.edges) {
    if (e.from >= n || e.to >= n) continue;
    if (l.isPinned(e)) {
      p->setPen(pen(kPinned, 3.5));
    } else {
      const int c = comp[static_cast<std::size_t>(e.from)];
      QColor col = c >= 0 ? latticeColor(c) : QColor(255, 255, 255, 55);  // not in a lattice: faint
      if (c >= 0 && c != l.selected) col.setAlpha(120);
      p->setPen(pen(col, c == l.selected ? 2.0 : 1.0));
    }
    p->drawLine(centre(e.from), centre(e.to));
  }
  for (const auto& e : l.constraints.forbidden) {
    if (e.from >= n || e.to >= n) continue;
    p->setPen(pen(kForbidden, 2.5, Qt::DashLine));
    p->drawLine(centre(e.from), centre(e.to));
  }
  // Node centres of the selected lattice.
  p->setPen(Qt::NoPen);
  for (int i = 0; i < n; ++i) {
    if (!linked[static_cast<std::size_t>(i)] || l.isDeleted(i)) continue;
    const int c = comp[static_cast<std::size_t>(i)];
    if (c < 0) continue;
    p->setBrush(latticeColor(c));
    p->drawEllipse(centre(i), (c == l.selected ? 3.5 : 2.5) * px, (c == l.selected ? 3.5 : 2.5) * px);
  }
  p->setBrush(Qt::NoBrush);

  // Split grammar on every parsed window.
  if (!g.empty()) {
    std::vector<grammar::SplitGeometry> splits;
    std::vector<grammar::LeafGeometry> leaves;
    grammar::treeGeometry(g.tree, splits, leaves);
    for (const auto& q : g.quads) {
      const QTransform t = windowTransform(q);
      for (const auto& lf : leaves) {
        if (!g.isNoSplitLeaf(lf.path) && QString::fromStdString(lf.path) != hoverLeaf_) continue;
        const QPolygonF poly = t.map(QPolygonF(QRectF(lf.rect.x, lf.rect.y, lf.rect.width, lf.rect.height)));
        p->setPen(pen(QColor(0x30, 0xd0, 0x50), 1.0));
        p->setBrush(g.isNoSplitLeaf(lf.path) ? QBrush(QColor(0x30, 0xd0, 0x50, 160), Qt::BDiagPattern)
                                             : QBrush(QColor(0x30, 0xd0, 0x50, 50)));
        p->drawPolygon(poly);
      }
      p->setBrush(Qt::NoBrush);
      for (const auto& s : splits) {
        const bool vs = s.op == fl::grammar::SplitOp::VSplit;  // vsplit: horizontal bar
        const auto* sp = g.spread(s.path);
        const double sd = sp ? sp->ratio_sd : 0.0;
        const cv::Rect2d& r = s.region;
        // The spread: ratio +- sd as a translucent band across the region.
        if (sd > 0.0) {
          const QRectF band = vs ? QRectF(r.x, r.y + (s.ratio - sd) * r.height, r.width, 2 * sd * r.height)
                                 : QRectF(r.x + (s.ratio - sd) * r.width, r.y, 2 * sd * r.width, r.height);
          p->setPen(Qt::NoPen);
          p->setBrush(QColor(0xff, 0x40, 0xff, 70));
          p->drawPolygon(t.map(QPolygonF(band)));
          p->setBrush(Qt::NoBrush);
        }
        const QLineF axis = vs ? QLineF(r.x, r.y + s.ratio * r.height, r.x + r.width, r.y + s.ratio * r.height)
                               : QLineF(r.x + s.ratio * r.width, r.y, r.x + s.ratio * r.width, r.y + r.height);
        const bool hover = QString::fromStdString(s.path) == hoverSplit_;
        const QColor col = g.isFixed(s.path) ? kLocked : kSplit;
        // The bar itself (its thickness, translucent) and its axis, wider when hovered.
        QColor fill = col;
        fill.setAlpha(90);
        p->setPen(Qt::NoPen);
        p->setBrush(fill);
        p->drawPolygon(t.map(QPolygonF(QRectF(s.bar.x, s.bar.y, s.bar.width, s.bar.height))));
        p->setBrush(Qt::NoBrush);
        p->setPen(pen(col, hover ? 3.0 : 1.5));
        p->drawLine(t.map(axis));
      }
    }
  }

  // E_score of the selected node's candidate neighbours (Fig. 5.9a): a line to each candidate
  // in the direction it was proposed for, coloured from dark blue (weak) to yellow (strongest).
  const int selNode = doc_->selectedNode();
  if (l.graph && selNode >= 0 && selNode < l.graph->size() && selNode < n) {
    double top = 0.0;
    for (int d = 0; d < 2; ++d) {
      for (const auto& c : l.graph->out[static_cast<std::size_t>(d)][static_cast<std::size_t>(selNode)]) top = std::max(top, c.escore);
      for (const auto& c : l.graph->in[static_cast<std::size_t>(d)][static_cast<std::size_t>(selNode)]) top = std::max(top, c.escore);
    }
    auto heat = [](double t) {  // blue (weak) -> magenta -> yellow (strongest)
      t = std::clamp(t, 0.0, 1.0);
      return QColor::fromRgbF(0.25 + 0.75 * std::min(1.0, 2 * t), 0.3 + 0.6 * std::max(0.0, 2 * t - 1),
                              0.95 - 0.75 * t, 0.95);
    };
    for (int d = 0; d < 2; ++d) {
      auto draw = [&](int other, double e) {
        if (other < 0 || other >= n || top <= 0.0) return;
        const double t = std::sqrt(e / top);  // E_score is very skewed: sqrt spreads it
        p->setPen(pen(heat(t), 1.0 + 2.5 * t));
        p->drawLine(centre(selNode), centre(other));
        p->setPen(Qt::NoPen);
        p->setBrush(heat(t));
        p->drawEllipse(centre(other), (2.0 + 3.0 * t) * px, (2.0 + 3.0 * t) * px);
        p->setBrush(Qt::NoBrush);
      };
      for (const auto& c : l.graph->out[static_cast<std::size_t>(d)][static_cast<std::size_t>(selNode)]) draw(c.node, c.escore);
      for (const auto& c : l.graph->in[static_cast<std::size_t>(d)][static_cast<std::size_t>(selNode)]) {
        // in[d][k] holds m with k among m's candidates: its score is on m's list.
        double e = 0.0;
        for (const auto& cc : l.graph->out[static_cast<std::size_t>(d)][static_cast<std::size_t>(c.node)])
          if (cc.node == selNode) e = cc.escore;
        draw(c.node, e);
      }
    }
  }

  paintSemantics(p, px);

  // Tool feedback.
  if (hoverNode_ >= 0 && hoverNode_ < n) {
    p->setPen(pen(QColor(255, 255, 255), 2.5));
    p->drawPolygon(polygon(l.nodes[static_cast<std::size_t>(hoverNode_)].quad));
  }
  const int sel = doc_->selectedNode();
  if (sel >= 0 && sel < n) {
    p->setPen(pen(QColor(0xff, 0xf0, 0x40), 2.5));
    p->drawPolygon(polygon(l.nodes[static_cast<std::size_t>(sel)].quad));
  }
  if (edgeSource_ >= 0 && edgeSource_ < n) {
    p->setPen(pen(kPinned, 2.5, Qt::DotLine));
    p->drawPolygon(polygon(l.nodes[static_cast<std::size_t>(edgeSource_)].quad));
  }
  if (hoverCornerNode_ >= 0 && hoverCornerNode_ < n && hoverCorner_ >= 0) {
    p->setPen(pen(Qt::white, 1.5));
    p->setBrush(kEdited);
    p->drawEllipse(qp(l.nodes[static_cast<std::size_t>(hoverCornerNode_)].quad[static_cast<std::size_t>(hoverCorner_)]),
                   5 * px, 5 * px);
    p->setBrush(Qt::NoBrush);
  }
  if (hoverEdge_ && hoverEdge_->from < n && hoverEdge_->to < n) {
    p->setPen(pen(kForbidden, 4.0));
    p->drawLine(centre(hoverEdge_->from), centre(hoverEdge_->to));
  }
  if (!rubber_.isNull()) {
    p->setPen(pen(kEdited, 1.5, Qt::DashLine));
    p->drawRect(rubber_);
  }
}

// Layers of chapter 6 (and the brick grid of §5.2), under the tool feedback: the scrubbed texture
// left of the before/after swipe line, the wall mask and facade extent, the brick grid, the
// inferred windows (red, Fig. 6.1; dashed while pending, solid when accepted), the NCC patch and
// the manual rectification's corners.
void FacadeOverlay::paintSemantics(QPainter* p, double px) {
  const FacadeSemantics& s = doc_->semantics();
  if (doc_->showClean() && !cleanImage_.isNull()) {
    const double w = cleanImage_.width() * doc_->swipe();
    const QRectF r(0, 0, w, cleanImage_.height());
    if (s.rectification && cleanImage_.size() == QSize(s.rectification->size.width, s.rectification->size.height)) {
      // The scrubbed texture is rectified: drawn back through H^-1 (a projective QTransform).
      const cv::Matx33d Hi = s.rectification->H.inv();
      const QTransform t(Hi(0, 0), Hi(1, 0), Hi(2, 0), Hi(0, 1), Hi(1, 1), Hi(2, 1), Hi(0, 2), Hi(1, 2), Hi(2, 2));
      p->save();
      p->setTransform(t, true);
      p->drawImage(r, cleanImage_, r);
      p->restore();
    } else {
      p->drawImage(r, cleanImage_, r);
    }
    p->setPen(pen(QColor(255, 255, 255), 2.0));
    p->drawLine(QPointF(w, 0), QPointF(w, cleanImage_.height()));
  }
  if (doc_->showWall() && !wallImage_.isNull()) {
    p->drawImage(QPointF(0, 0), wallImage_);
    if (!s.extent_rectified.empty() && s.rectification) {
      // Segmented on the rectified image: the extent is a rectangle there, a quad here.
      const cv::Matx33d Hi = s.rectification->H.inv();
      const QTransform t(Hi(0, 0), Hi(1, 0), Hi(2, 0), Hi(0, 1), Hi(1, 1), Hi(2, 1), Hi(0, 2), Hi(1, 2), Hi(2, 2));
      const cv::Rect& e = s.extent_rectified;
      p->setPen(pen(QColor(0xff, 0xe0, 0x30), 2.0, Qt::DashLine));
      p->setBrush(Qt::NoBrush);
      p->drawPolygon(t.map(QPolygonF(QRectF(e.x, e.y, e.width, e.height))));
    } else if (!s.extent.empty()) {
      p->setPen(pen(QColor(0xff, 0xe0, 0x30), 2.0, Qt::DashLine));
      p->setBrush(Qt::NoBrush);
      p->drawRect(QRectF(s.extent.x, s.extent.y, s.extent.width, s.extent.height));
    }
  }
  if (doc_->showBricks() && s.bricks) {
    // Mortar lines (every row) and each row's vertical joints at its offset + k * 2w (§5.2).
    const auto& b = *s.bricks;
    const double W = doc_->imagePixels().width();
    // Yellow, not white: the grid lies on the (light) mortar it was recovered from.
    p->setPen(pen(QColor(0xff, 0xe0, 0x30, 220), 1.5));
    // Each row on the wall it was measured on (its spans; a project saved before spans existed
    // has none: the whole width).
    for (const auto& row : b.rows) {
      const std::vector<std::array<double, 2>> whole = {{0.0, W}};
      for (const auto& [a, c] : row.spans.empty() ? whole : row.spans) {
        const double x0 = std::clamp(a, 0.0, W), x1 = std::clamp(c, 0.0, W);
        p->drawLine(QPointF(x0, row.y0), QPointF(x1, row.y0));
        p->drawLine(QPointF(x0, row.y1), QPointF(x1, row.y1));
        for (double x : lattice::brickJoints(row, b.w, x0, x1)) p->drawLine(QPointF(x, row.y0), QPointF(x, row.y1));
      }
    }
  }
  for (std::size_t i = 0; i < s.inferred.size(); ++i) {
    const auto& w = s.inferred[i];
    const bool hover = static_cast<int>(i) == hoverInferred_;
    p->setPen(pen(QColor(0xff, 0x30, 0x30), hover ? 4.0 : 3.0, w.accepted ? Qt::SolidLine : Qt::DashLine));
    p->setBrush(hover ? QBrush(QColor(0xff, 0x30, 0x30, 60)) : QBrush(Qt::NoBrush));
    p->drawPolygon(polygon(w.quad));
  }
  p->setBrush(Qt::NoBrush);
  const auto& o = doc_->options().lattice;
  if (o.tokenizer == lattice::TokenizerKind::Ncc && !o.ncc.patch.empty()) {
    p->setPen(pen(QColor(0x30, 0xff, 0x90), 2.0));
    p->drawRect(QRectF(o.ncc.patch.x, o.ncc.patch.y, o.ncc.patch.width, o.ncc.patch.height));
  }
  if (s.rectification && s.rectification->method == "manual") {
    p->setPen(pen(QColor(0xff, 0x9a, 0x1f), 1.5, Qt::DotLine));
    p->drawPolygon(polygon(s.rectify_corners));
  }
  if (!rectifyPoints_.isEmpty()) {
    p->setPen(pen(QColor(0xff, 0x9a, 0x1f), 2.0));
    p->drawPolyline(rectifyPoints_);
    p->setBrush(QColor(0xff, 0x9a, 0x1f));
    for (const QPointF& q : rectifyPoints_) p->drawEllipse(q, 4 * px, 4 * px);
    p->setBrush(Qt::NoBrush);
  }
  if (brushRadius_ > 0) {
    p->setPen(pen(Qt::white, 1.5));
    p->drawEllipse(brushCentre_, brushRadius_, brushRadius_);
  }
}

void FacadeOverlay::setHoverInferred(int index) {
  if (changeField(hoverInferred_, index)) update();
}
void FacadeOverlay::setBrushCursor(const QPointF& centre, int radius) {
  bool changed = changeField(brushCentre_, centre);
  changed |= changeField(brushRadius_, radius);
  if (changed) update();
}
void FacadeOverlay::setRectifyPoints(const QPolygonF& points) {
  if (changeField(rectifyPoints_, points)) update();
}

void FacadeOverlay::setHoverNode(int node) {
  if (changeField(hoverNode_, node)) update();
}
void FacadeOverlay::setEdgeSource(int node) {
  if (changeField(edgeSource_, node)) update();
}
void FacadeOverlay::setHoverEdge(std::optional<lattice::EdgeRef> e) {
  if (changeField(hoverEdge_, e)) update();
}
void FacadeOverlay::setHoverCorner(int node, int corner) {
  bool changed = changeField(hoverCornerNode_, node);
  changed |= changeField(hoverCorner_, corner);
  if (changed) update();
}
void FacadeOverlay::setRubberBand(const QRectF& r) {
  if (changeField(rubber_, r)) update();
}
void FacadeOverlay::setHoverSplit(const QString& path) {
  if (changeField(hoverSplit_, path)) update();
}
void FacadeOverlay::setHoverLeaf(const QString& path) {
  if (changeField(hoverLeaf_, path)) update();
}
void FacadeOverlay::clearFeedback() {
  hoverNode_ = edgeSource_ = hoverCornerNode_ = hoverCorner_ = -1;
  hoverEdge_.reset();
  rubber_ = {};
  hoverSplit_.clear();
  hoverLeaf_.clear();
  hoverInferred_ = -1;
  brushRadius_ = 0;
  rectifyPoints_.clear();
  update();
}

}  // namespace fl::ui
