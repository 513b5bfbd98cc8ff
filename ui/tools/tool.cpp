#include "ui/tools/tool.h"

#include <QKeyEvent>
#include <QMouseEvent>

#include "ui/documents/facade_document.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

// --- AbstractTool ----------------------------------------------------------------------------

AbstractTool::AbstractTool(QString id, QString name, QString shortcut, ImageView* view, QObject* parent)
    : QObject(parent), view_(view), id_(std::move(id)), name_(std::move(name)), shortcut_(std::move(shortcut)) {
  setObjectName(id_ + QStringLiteral("Tool"));
}

bool AbstractTool::press(const ToolEvent& e) {
  (void)e;
  return false;
}

bool AbstractTool::move(const ToolEvent& e) {
  (void)e;
  return false;
}

bool AbstractTool::release(const ToolEvent& e) {
  (void)e;
  return false;
}

bool AbstractTool::key(QKeyEvent* event) {
  (void)event;
  return false;
}

// --- FacadeTool ------------------------------------------------------------------------------

FacadeTool::FacadeTool(QString id, QString name, QString shortcut, FacadeDocument* doc, FacadeOverlay* overlay,
                       ImageView* view, QObject* parent)
    : AbstractTool(std::move(id), std::move(name), std::move(shortcut), view, parent), doc_(doc), overlay_(overlay) {}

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

bool FacadeTool::press(const ToolEvent& e) {
  if (e.button != Qt::LeftButton && e.button != Qt::RightButton) return false;
  view_->setFocus();
  if (doc_->isLocked() || !doc_->hasImage()) return true;
  mousePressed(e.scene, e.button, e.modifiers);
  return true;
}

bool FacadeTool::move(const ToolEvent& e) {
  if (!doc_->isLocked()) mouseMoved(e.scene, e.buttons);
  return false;  // the view still reports the cursor position
}

bool FacadeTool::release(const ToolEvent& e) {
  if (e.button != Qt::LeftButton && e.button != Qt::RightButton) return false;
  if (!doc_->isLocked()) mouseReleased(e.scene, e.button);
  return true;
}

bool FacadeTool::key(QKeyEvent* event) { return !doc_->isLocked() && keyPressed(event); }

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

// --- ToolController --------------------------------------------------------------------------

ToolController::ToolController(ImageView* view) : QObject(view), view_(view), viewport_(view->viewport()) {
  setObjectName(QStringLiteral("toolController"));
  viewport_->installEventFilter(this);
  view_->installEventFilter(this);
}

ToolController* ToolController::of(ImageView* view) {
  if (auto* c = view->findChild<ToolController*>(QStringLiteral("toolController"), Qt::FindDirectChildrenOnly))
    return c;
  return new ToolController(view);
}

void ToolController::setTool(AbstractTool* tool) {
  if (tool_ == tool) return;
  const bool hadTool = tool_ != nullptr;
  if (tool_) {
    tool_->deactivate();
    disconnect(tool_, &AbstractTool::feedback, this, &ToolController::feedback);
  }
  tool_ = tool;
  if (tool_) {
    connect(tool_, &AbstractTool::feedback, this, &ToolController::feedback);
    if (!hadTool) dragModeBefore_ = view_->dragMode();
    if (!tool_->sharesTheView()) {
      view_->setDragMode(QGraphicsView::NoDrag);
      view_->viewport()->setCursor(tool_->cursor());
    }
    tool_->activate();
  } else {
    view_->setDragMode(static_cast<QGraphicsView::DragMode>(dragModeBefore_));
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
                 type != QEvent::MouseButtonRelease && type != QEvent::Leave))
    return QObject::eventFilter(watched, event);
  if (watched == view_ && type == QEvent::KeyPress) return tool_->key(static_cast<QKeyEvent*>(event));
  if (watched != viewport_) return QObject::eventFilter(watched, event);
  if (type == QEvent::Leave) {
    tool_->leave();
    return false;
  }
  if (type == QEvent::KeyPress) return false;
  auto* m = static_cast<QMouseEvent*>(event);
  ToolEvent e;
  e.view = m->position();
  e.scene = view_->mapToScene(m->position().toPoint());
  e.button = m->button();
  e.buttons = m->buttons();
  e.modifiers = m->modifiers();
  switch (type) {
    case QEvent::MouseButtonPress: return tool_->press(e);
    case QEvent::MouseButtonDblClick: return tool_->doubleClick(e);
    case QEvent::MouseMove: return tool_->move(e);
    case QEvent::MouseButtonRelease: return tool_->release(e);
    default: return false;
  }
}

}  // namespace fl::ui
