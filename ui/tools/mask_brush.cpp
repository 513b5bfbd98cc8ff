#include "ui/tools/mask_brush.h"

#include <algorithm>
#include <cmath>

#include <QGraphicsEllipseItem>
#include <QKeyEvent>
#include <QMouseEvent>
#include <QPen>

#include <opencv2/imgproc.hpp>

#include "ui/commands/clean_commands.h"
#include "ui/documents/sequence_document.h"
#include "ui/views/image_view.h"

namespace fl::ui {

MaskBrushTool::MaskBrushTool(ImageView* view, SequenceDocument* doc, QObject* parent)
    : QObject(parent), view_(view), doc_(doc) {
  view_->viewport()->installEventFilter(this);
  view_->installEventFilter(this);
  connect(doc, &Document::lockedChanged, this, [this](bool locked) {
    if (locked && stroking_) end();  // a job starts: the stroke so far is one step
  });
}

MaskBrushTool::~MaskBrushTool() {
  if (view_) {
    view_->viewport()->removeEventFilter(this);
    view_->removeEventFilter(this);
  }
}

void MaskBrushTool::setActive(bool active) {
  if (active_ == active) return;
  if (!active && stroking_) end();
  active_ = active;
  if (active) {
    dragModeBefore_ = view_->dragMode();
    view_->setDragMode(QGraphicsView::NoDrag);
    view_->viewport()->setCursor(Qt::CrossCursor);
    if (!cursor_) {
      cursor_ = new QGraphicsEllipseItem();
      QPen pen(QColor(255, 255, 255, 220));
      pen.setCosmetic(true);
      pen.setWidthF(1.5);
      cursor_->setPen(pen);
      cursor_->setZValue(2e6);
      cursor_->setVisible(false);
      view_->scene()->addItem(cursor_);
    }
  } else {
    view_->setDragMode(static_cast<QGraphicsView::DragMode>(dragModeBefore_));
    view_->viewport()->unsetCursor();
    if (cursor_) cursor_->setVisible(false);
  }
  Q_EMIT activeChanged(active_);
}

void MaskBrushTool::setRadius(int radius) {
  radius = std::clamp(radius, 1, 500);
  if (radius_ == radius) return;
  radius_ = radius;
  if (cursor_ && cursor_->isVisible()) updateCursor(cursor_->rect().center());
  Q_EMIT radiusChanged(radius_);
}

void MaskBrushTool::setMode(Mode mode) {
  if (mode_ == mode) return;
  mode_ = mode;
  Q_EMIT modeChanged(mode_);
}

void MaskBrushTool::updateCursor(const QPointF& p) {
  if (!cursor_) return;
  cursor_->setRect(QRectF(p.x() - radius_, p.y() - radius_, 2.0 * radius_, 2.0 * radius_));
  cursor_->setVisible(active_);
}

bool MaskBrushTool::eventFilter(QObject* watched, QEvent* event) {
  if (!active_ || !doc_ || !view_) return QObject::eventFilter(watched, event);
  if (watched == view_ && event->type() == QEvent::KeyPress) {
    auto* k = static_cast<QKeyEvent*>(event);
    if (k->key() == Qt::Key_BracketLeft || k->key() == Qt::Key_BracketRight) {
      const int step = std::max(1, radius_ / 5);
      setRadius(radius_ + (k->key() == Qt::Key_BracketRight ? step : -step));
      return true;
    }
    return false;
  }
  if (watched != view_->viewport()) return QObject::eventFilter(watched, event);
  switch (event->type()) {
    case QEvent::MouseButtonPress: {
      auto* m = static_cast<QMouseEvent*>(event);
      if (m->button() != Qt::LeftButton && m->button() != Qt::RightButton) return false;
      const bool other = m->button() == Qt::RightButton;
      const bool erase = (mode_ == Mode::Erase) != other;
      begin(view_->mapToScene(m->position().toPoint()), erase);
      return true;  // no panning, no context menu
    }
    case QEvent::MouseMove: {
      auto* m = static_cast<QMouseEvent*>(event);
      const QPointF p = view_->mapToScene(m->position().toPoint());
      updateCursor(p);
      if (stroking_) extend(p);
      return false;  // the view still reports the cursor position
    }
    case QEvent::MouseButtonRelease:
      if (stroking_) end();
      return true;
    case QEvent::Leave:
      if (cursor_) cursor_->setVisible(false);
      return false;
    default:
      return false;
  }
}

bool MaskBrushTool::begin(const QPointF& p, bool erase) {
  if (doc_->isLocked() || stroking_) return false;
  createdEdit_ = !doc_->hasMaskEdit();
  cv::Mat& mask = doc_->maskEditForPainting();
  if (mask.empty()) return false;  // no mosaic yet: nothing to edit
  before_ = createdEdit_ ? cv::Mat() : mask.clone();
  stroking_ = true;
  strokeErase_ = erase;
  dirty_ = {};
  last_ = cv::Point(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())));
  extend(p);
  return true;
}

void MaskBrushTool::extend(const QPointF& p) {
  cv::Mat& mask = doc_->maskEditForPainting();
  const cv::Point q(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())));
  const cv::Scalar value(strokeErase_ ? 0 : 255);
  // A thick segment from the last dab plus a disc: a continuous stroke at any mouse speed.
  cv::line(mask, last_, q, value, 2 * radius_ + 1, cv::LINE_8);
  cv::circle(mask, q, radius_, value, cv::FILLED, cv::LINE_8);
  cv::Rect r(std::min(last_.x, q.x) - radius_ - 1, std::min(last_.y, q.y) - radius_ - 1,
             std::abs(q.x - last_.x) + 2 * radius_ + 3, std::abs(q.y - last_.y) + 2 * radius_ + 3);
  r &= cv::Rect(0, 0, mask.cols, mask.rows);
  last_ = q;
  if (r.empty()) return;
  dirty_ = dirty_.empty() ? r : (dirty_ | r);
  doc_->maskEditPainted(r);
}

void MaskBrushTool::end() {
  stroking_ = false;
  if (!doc_) return;
  if (dirty_.empty()) {  // the whole stroke was outside the mosaic
    if (createdEdit_) doc_->setMaskEdit({});
    before_.release();
    return;
  }
  cv::Mat beforeRect = createdEdit_ ? cv::Mat() : before_(dirty_).clone();
  before_.release();
  doc_->undoStack()->push(new MaskStrokeCommand(doc_, dirty_, std::move(beforeRect), createdEdit_,
                                                strokeErase_));
  Q_EMIT strokeFinished();
}

}  // namespace fl::ui
