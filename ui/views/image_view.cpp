#include "ui/views/image_view.h"

#include <algorithm>
#include <cmath>

#include <QMouseEvent>
#include <QPainter>
#include <QScrollBar>
#include <QSet>
#include <QShowEvent>
#include <QTimer>
#include <QWheelEvent>

namespace fl::ui {
namespace {
constexpr double kMinZoom = 1.0 / 64.0;
constexpr double kMaxZoom = 64.0;
constexpr double kWheelStep = 1.25;  // per 120 units of wheel delta
}  // namespace

ImageView::ImageView(QWidget* parent) : QGraphicsView(parent), scene_(new QGraphicsScene(this)) {
  setScene(scene_);
  setDragMode(QGraphicsView::ScrollHandDrag);
  setTransformationAnchor(QGraphicsView::NoAnchor);
  setResizeAnchor(QGraphicsView::AnchorViewCenter);
  setMouseTracking(true);
  setRenderHint(QPainter::SmoothPixmapTransform, false);  // pixels stay pixels when zoomed in
  setBackgroundBrush(QColor(0x2b, 0x2d, 0x30));
  setFrameShape(QFrame::NoFrame);
  setViewportUpdateMode(QGraphicsView::SmartViewportUpdate);
  setFocusPolicy(Qt::StrongFocus);
}

void ImageView::setDocument(Document* doc) {
  if (doc_ == doc) return;
  if (doc_) disconnect(doc_, nullptr, this, nullptr);
  doc_ = doc;
  if (doc_) {
    connect(doc_, &Document::layersChanged, this, &ImageView::rebuild);
    connect(doc_, &Document::layerChanged, this, &ImageView::updateItem);
  }
  fitPending_ = true;
  rebuild();
}

void ImageView::setPlaceholderText(const QString& text) {
  placeholder_ = text;
  viewport()->update();
}

void ImageView::rebuild() {
  // Sync items with the layers; unchanged images keep their pixmaps (no re-upload).
  QSet<QString> keys;
  if (doc_) {
    for (const Layer& l : doc_->layers()) keys.insert(l.key);
  }
  for (auto it = items_.begin(); it != items_.end();) {
    if (!keys.contains(it.key())) {
      scene_->removeItem(it.value());
      delete it.value();
      it = items_.erase(it);
    } else {
      ++it;
    }
  }
  if (doc_) {
    for (const Layer& l : doc_->layers()) {
      if (!items_.contains(l.key)) {
        auto* item = new QGraphicsPixmapItem();
        item->setTransformationMode(Qt::FastTransformation);
        scene_->addItem(item);
        items_.insert(l.key, item);
      }
      updateItem(l.key);
    }
  }
  updateSceneRect();
  if (items_.isEmpty()) fitPending_ = true;  // the next content is fitted again
  if (fitPending_ && !items_.isEmpty()) {
    fitPending_ = false;
    fitToWindow();
  }
  viewport()->update();
}

void ImageView::updateItem(const QString& key) {
  QGraphicsPixmapItem* item = items_.value(key);
  const Layer* l = doc_ ? doc_->layer(key) : nullptr;
  if (!item || !l) return;
  if (item->data(0).toLongLong() != l->image.cacheKey()) {
    item->setPixmap(QPixmap::fromImage(l->image));
    item->setData(0, l->image.cacheKey());
  }
  item->setTransform(l->transform);
  item->setZValue(l->z);
  item->setVisible(l->visible);
  item->setOpacity(l->opacity);
  updateSceneRect();
}

void ImageView::updateSceneRect() {
  QRectF r;
  for (auto* item : std::as_const(items_)) r |= item->sceneBoundingRect();
  if (preview_ && preview_->isVisible()) r |= preview_->sceneBoundingRect();
  scene_->setSceneRect(r.isEmpty() ? QRectF(0, 0, 1, 1) : r);
}

double ImageView::zoom() const { return transform().m11(); }

void ImageView::setZoom(double z, const QPointF& viewAnchor) {
  fitOnShow_ = false;  // the user's zoom wins over a pending fit
  z = std::clamp(z, kMinZoom, kMaxZoom);
  const QPointF sceneAnchor = mapToScene(viewAnchor.toPoint());
  setTransform(QTransform::fromScale(z, z));
  // Keep the scene point under the anchor where it was.
  const QPointF moved = mapFromScene(sceneAnchor);
  const QPointF delta = moved - viewAnchor;
  horizontalScrollBar()->setValue(horizontalScrollBar()->value() + qRound(delta.x()));
  verticalScrollBar()->setValue(verticalScrollBar()->value() + qRound(delta.y()));
  Q_EMIT zoomChanged(z);
}

void ImageView::fitToWindow() {
  const QRectF r = scene_->sceneRect();
  if (r.width() <= 1 && r.height() <= 1) return;
  if (!isVisible()) fitOnShow_ = true;
  fitInView(r, Qt::KeepAspectRatio);
  Q_EMIT zoomChanged(zoom());
}

void ImageView::showEvent(QShowEvent* event) {
  QGraphicsView::showEvent(event);
  if (!fitOnShow_) return;
  fitToWindow();
  // The page of a workspace gets its final geometry from a layout request posted when it is
  // shown: fit once more after it (resizeEvent below also refits until then).
  QTimer::singleShot(0, this, [this]() {
    if (!fitOnShow_) return;
    fitOnShow_ = false;
    fitToWindow();
  });
}

void ImageView::actualSize() {
  // One image pixel per device pixel.
  const double z = 1.0 / devicePixelRatioF();
  fitOnShow_ = false;
  setTransform(QTransform::fromScale(z, z));
  Q_EMIT zoomChanged(z);
}

void ImageView::zoomIn() { setZoom(zoom() * kWheelStep, viewport()->rect().center()); }
void ImageView::zoomOut() { setZoom(zoom() / kWheelStep, viewport()->rect().center()); }

void ImageView::wheelEvent(QWheelEvent* event) {
  const double steps = event->angleDelta().y() / 120.0;
  if (steps == 0.0) {
    QGraphicsView::wheelEvent(event);
    return;
  }
  setZoom(zoom() * std::pow(kWheelStep, steps), event->position());
  event->accept();
}

void ImageView::mouseMoveEvent(QMouseEvent* event) {
  QGraphicsView::mouseMoveEvent(event);
  const QPointF scenePos = mapToScene(event->position().toPoint());
  // The topmost visible layer under the cursor gives the pixel value.
  QGraphicsPixmapItem* top = nullptr;
  QString topKey;
  for (auto it = items_.cbegin(); it != items_.cend(); ++it) {
    QGraphicsPixmapItem* item = it.value();
    if (!item->isVisible() || item->opacity() <= 0.0) continue;
    const QPointF p = item->mapFromScene(scenePos);
    if (!item->pixmap().rect().contains(p.toPoint())) continue;
    if (!top || item->zValue() > top->zValue()) {
      top = item;
      topKey = it.key();
    }
  }
  if (!top || !doc_) {
    Q_EMIT cursorMoved(scenePos, false, {}, {});
    return;
  }
  const Layer* l = doc_->layer(topKey);
  const QPoint p = top->mapFromScene(scenePos).toPoint();
  QColor c;
  if (l && l->image.rect().contains(p)) c = l->image.pixelColor(p);
  Q_EMIT cursorMoved(scenePos, true, c, l ? l->name : QString());
}

void ImageView::leaveEvent(QEvent* event) {
  QGraphicsView::leaveEvent(event);
  Q_EMIT cursorMoved({}, false, {}, {});
}

void ImageView::resizeEvent(QResizeEvent* event) {
  QGraphicsView::resizeEvent(event);
  if ((fitPending_ || (fitOnShow_ && isVisible())) && !items_.isEmpty()) {
    fitPending_ = false;
    fitToWindow();
  }
}

void ImageView::setPreview(const QImage& image, const QString& label) {
  if (!preview_) {
    preview_ = new QGraphicsPixmapItem();
    preview_->setZValue(1e6);
    scene_->addItem(preview_);
  }
  preview_->setPixmap(QPixmap::fromImage(image));
  preview_->setToolTip(label);
  preview_->setVisible(true);
  const bool wasEmpty = items_.isEmpty();
  updateSceneRect();
  if (wasEmpty) fitToWindow();
}

void ImageView::clearPreview() {
  if (!preview_) return;
  scene_->removeItem(preview_);
  delete preview_;
  preview_ = nullptr;
  updateSceneRect();
}

void ImageView::drawForeground(QPainter* painter, const QRectF& rect) {
  QGraphicsView::drawForeground(painter, rect);
  if (!items_.isEmpty() || hasPreview() || placeholder_.isEmpty()) return;
  painter->save();
  painter->resetTransform();
  painter->setPen(QColor(0xb0, 0xb4, 0xba));
  QFont f = font();
  f.setPointSizeF(f.pointSizeF() * 1.3);
  painter->setFont(f);
  painter->drawText(viewport()->rect().adjusted(24, 24, -24, -24),
                    Qt::AlignCenter | Qt::TextWordWrap, placeholder_);
  painter->restore();
}

}  // namespace fl::ui
