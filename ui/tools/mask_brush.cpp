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
    : AbstractTool(QStringLiteral("maskBrush"), tr("Ω Mask Brush"), QStringLiteral("Ctrl+B"), view, parent),
      viewRef_(view),
      doc_(doc) {
  connect(doc, &Document::lockedChanged, this, [this](bool locked) {
    if (locked && stroking_) end();  // a job starts: the stroke so far is one step
  });
}

// The controller holds the tool by QPointer: a brush that goes first leaves it with no tool.
MaskBrushTool::~MaskBrushTool() = default;

QString MaskBrushTool::statusTip() const {
  return tr("Paint to add to Ω (left button) or erase (right button); [ and ] change the radius");
}

void MaskBrushTool::setActive(bool active) {
  if (active_ == active || !viewRef_) return;
  ToolController* c = ToolController::of(viewRef_);
  if (active)
    c->setTool(this);
  else if (c->tool() == this)
    c->setTool(nullptr);
}

void MaskBrushTool::activate() {
  active_ = true;
  if (!cursor_) {
    cursor_ = new QGraphicsEllipseItem();
    QPen pen(QColor(255, 255, 255, 220));
    pen.setCosmetic(true);
    pen.setWidthF(1.5);
    cursor_->setPen(pen);
    cursor_->setZValue(2e6);
    cursor_->setVisible(false);
    viewRef_->scene()->addItem(cursor_);
  }
  Q_EMIT activeChanged(true);
}

void MaskBrushTool::deactivate() {
  if (stroking_) end();
  active_ = false;
  if (cursor_) cursor_->setVisible(false);
  Q_EMIT activeChanged(false);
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

bool MaskBrushTool::key(QKeyEvent* k) {
  if (!doc_) return false;
  if (k->key() == Qt::Key_BracketLeft || k->key() == Qt::Key_BracketRight) {
    const int step = std::max(1, radius_ / 5);
    setRadius(radius_ + (k->key() == Qt::Key_BracketRight ? step : -step));
    return true;
  }
  return false;
}

bool MaskBrushTool::press(const ToolEvent& e) {
  if (!doc_) return false;
  if (e.button != Qt::LeftButton && e.button != Qt::RightButton) return false;
  const bool other = e.button == Qt::RightButton;
  begin(e.scene, (mode_ == Mode::Erase) != other);
  return true;  // no panning, no context menu
}

bool MaskBrushTool::move(const ToolEvent& e) {
  if (!doc_) return false;
  updateCursor(e.scene);
  if (stroking_) extend(e.scene);
  return false;  // the view still reports the cursor position
}

bool MaskBrushTool::release(const ToolEvent& e) {
  (void)e;
  if (!doc_) return false;
  if (stroking_) end();
  return true;
}

bool MaskBrushTool::doubleClick(const ToolEvent& e) {
  (void)e;
  return false;  // the press before it started the dab; the view may use the double-click
}

void MaskBrushTool::leave() {
  if (cursor_) cursor_->setVisible(false);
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
