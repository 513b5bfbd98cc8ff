#include "ui/tools/tool.h"

#include <QKeyEvent>
#include <QMouseEvent>

#include "ui/documents/facade_document.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

FacadeTool::FacadeTool(QString id, QString name, QString shortcut, FacadeDocument* doc,
                       FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : QObject(parent),
      doc_(doc),
      overlay_(overlay),
      view_(view),
      id_(std::move(id)),
      name_(std::move(name)),
      shortcut_(std::move(shortcut)) {
  setObjectName(id_ + QStringLiteral("Tool"));
}

void FacadeTool::deactivate() { overlay_->clearFeedback(); }

void FacadeTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)pos;
  (void)buttons;
}

void FacadeTool::mouseReleased(const QPointF& pos, Qt::MouseButton button) {
  (void)pos;
  (void)button;
}

bool FacadeTool::keyPressed(QKeyEvent* event) {
  (void)event;
  return false;
}

double FacadeTool::pickRadius() const { return 8.0 / std::max(1e-6, view_->zoom()); }

RectangleTool::RectangleTool(QString id, QString name, QString shortcut, FacadeDocument* doc,
                             FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(std::move(id), std::move(name), std::move(shortcut), doc, overlay, view, parent) {}

void RectangleTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button != Qt::LeftButton) return;
  dragging_ = true;
  start_ = pos;
  overlay_->setRubberBand(QRectF(pos, pos));
}

void RectangleTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  if (dragging_ && (buttons & Qt::LeftButton)) overlay_->setRubberBand(QRectF(start_, pos).normalized());
}

void RectangleTool::mouseReleased(const QPointF& pos, Qt::MouseButton button) {
  if (button != Qt::LeftButton || !dragging_) return;
  dragging_ = false;
  overlay_->setRubberBand({});
  rectangleDrawn(QRectF(start_, pos).normalized());
}

ToolController::ToolController(ImageView* view, FacadeDocument* doc, QObject* parent)
    : QObject(parent), view_(view), viewport_(view->viewport()), doc_(doc) {
  viewport_->installEventFilter(this);
  view_->installEventFilter(this);
}

void ToolController::setTool(FacadeTool* tool) {
  if (tool_ == tool) return;
  if (tool_) {
    tool_->deactivate();
    disconnect(tool_, &FacadeTool::feedback, this, &ToolController::feedback);
  }
  tool_ = tool;
  if (tool_) {
    connect(tool_, &FacadeTool::feedback, this, &ToolController::feedback);
    tool_->activate();
    view_->setDragMode(QGraphicsView::NoDrag);
    view_->viewport()->setCursor(tool_->cursor());
  } else {
    view_->setDragMode(QGraphicsView::ScrollHandDrag);
    view_->viewport()->unsetCursor();
  }
  Q_EMIT toolChanged(tool_);
}

bool ToolController::eventFilter(QObject* watched, QEvent* event) {
  // Only input events touch the view, and the viewport is compared by the pointer kept at
  // construction: the filter also sees the events Qt sends while the view is being destroyed
  // (~QWidget deleting the viewport), when view_ is no longer a QAbstractScrollArea and calling
  // view_->viewport() is undefined behaviour (UBSan report in the UI tests under sanitizers).
  const QEvent::Type type = event->type();
  if (!tool_ || (type != QEvent::KeyPress && type != QEvent::MouseButtonPress &&
                 type != QEvent::MouseButtonDblClick && type != QEvent::MouseMove &&
                 type != QEvent::MouseButtonRelease))
    return QObject::eventFilter(watched, event);
  if (watched == view_ && type == QEvent::KeyPress) {
    if (doc_->isLocked()) return false;
    return tool_->keyPressed(static_cast<QKeyEvent*>(event));
  }
  if (watched != viewport_) return QObject::eventFilter(watched, event);
  switch (event->type()) {
    case QEvent::MouseButtonPress:
    case QEvent::MouseButtonDblClick: {
      auto* e = static_cast<QMouseEvent*>(event);
      if (e->button() != Qt::LeftButton && e->button() != Qt::RightButton) return false;
      view_->setFocus();
      if (doc_->isLocked() || !doc_->hasImage()) return true;
      tool_->mousePressed(view_->mapToScene(e->position().toPoint()), e->button(), e->modifiers());
      return true;
    }
    case QEvent::MouseMove: {
      auto* e = static_cast<QMouseEvent*>(event);
      if (!doc_->isLocked()) tool_->mouseMoved(view_->mapToScene(e->position().toPoint()), e->buttons());
      return false;  // the view still reports the cursor position
    }
    case QEvent::MouseButtonRelease: {
      auto* e = static_cast<QMouseEvent*>(event);
      if (e->button() != Qt::LeftButton && e->button() != Qt::RightButton) return false;
      if (!doc_->isLocked()) tool_->mouseReleased(view_->mapToScene(e->position().toPoint()), e->button());
      return true;
    }
    default:
      return QObject::eventFilter(watched, event);
  }
}

}  // namespace fl::ui
