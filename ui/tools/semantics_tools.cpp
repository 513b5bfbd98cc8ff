#include "ui/tools/semantics_tools.h"

#include <algorithm>

#include <QKeyEvent>
#include <QPolygonF>
#include <QUndoStack>

#include "engine/core/error.h"
#include "ui/commands/facade_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/views/facade_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

namespace {
cv::Point2d cvp(const QPointF& p) { return {p.x(), p.y()}; }
}  // namespace

// --- InferredTool ----------------------------------------------------------------------------

InferredTool::InferredTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("inferred"), tr("Accept/Reject Inferred"), QStringLiteral("I"), doc, overlay, view,
                 parent) {}

QString InferredTool::statusTip() const {
  return tr("Inferred windows (red, §6.1): click to accept (again: pending), right-click to reject");
}

void InferredTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  const FacadeSemantics& s = doc_->semantics();
  const int i = s.inferredAt(cvp(pos));
  if (i < 0) return;
  const bool reject = button == Qt::RightButton || (mods & Qt::AltModifier);
  if (reject) {
    doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, withInferredRejected(s, i), tr("Reject inferred window")));
    overlay_->setHoverInferred(-1);
  } else {
    const bool acc = !s.inferred[static_cast<std::size_t>(i)].accepted;
    doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, withInferredAccepted(s, i, acc),
                                                       acc ? tr("Accept inferred window") : tr("Unaccept inferred window")));
  }
}

void InferredTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)buttons;
  overlay_->setHoverInferred(doc_->semantics().inferredAt(cvp(pos)));
}

// --- WallBrushTool ---------------------------------------------------------------------------

WallBrushTool::WallBrushTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("wallBrush"), tr("Wall Brush"), QStringLiteral("B"), doc, overlay, view, parent) {}

QString WallBrushTool::statusTip() const {
  return tr("Wall mask (§6.3): drag to paint wall, right-drag or Shift+drag to erase; [ and ] change the radius "
            "(%1 px)")
      .arg(radius_);
}

void WallBrushTool::deactivate() {
  stroking_ = false;
  FacadeTool::deactivate();
}

void WallBrushTool::setRadius(int r) {
  radius_ = std::clamp(r, 1, 200);
  overlay_->setBrushCursor(overlay_->brushCentre(), radius_);
}

void WallBrushTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  const FacadeSemantics& s = doc_->semantics();
  if (!s.hasWall()) return;  // nothing to correct before Facade ▸ Segment Wall
  stroking_ = true;
  erase_ = button == Qt::RightButton || (mods & Qt::ShiftModifier);
  ++serial_;
  last_ = pos;
  FacadeSemantics n = withWallStroke(s, cvp(pos), cvp(pos), radius_, erase_);
  ++n.wall_edits;  // one per stroke
  doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(n), erase_ ? tr("Erase wall") : tr("Paint wall"),
                                                     QStringLiteral("wall-%1").arg(serial_)));
}

void WallBrushTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  overlay_->setBrushCursor(pos, radius_);
  if (!stroking_ || !(buttons & (Qt::LeftButton | Qt::RightButton))) return;
  if (QLineF(pos, last_).length() < 0.5) return;
  FacadeSemantics n = withWallStroke(doc_->semantics(), cvp(last_), cvp(pos), radius_, erase_);
  last_ = pos;
  // Same merge key as the press: the whole stroke is one undo step.
  doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(n), erase_ ? tr("Erase wall") : tr("Paint wall"),
                                                     QStringLiteral("wall-%1").arg(serial_)));
}

void WallBrushTool::mouseReleased(const QPointF& pos, Qt::MouseButton button) {
  (void)pos;
  (void)button;
  stroking_ = false;
}

bool WallBrushTool::keyPressed(QKeyEvent* event) {
  if (event->key() == Qt::Key_BracketLeft) {
    setRadius(radius_ * 4 / 5);
    return true;
  }
  if (event->key() == Qt::Key_BracketRight) {
    setRadius(std::max(radius_ + 1, radius_ * 5 / 4));
    return true;
  }
  return false;
}

// --- PatchTool -------------------------------------------------------------------------------

PatchTool::PatchTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : RectangleTool(QStringLiteral("nccPatch"), tr("NCC Patch"), QStringLiteral("P"), doc, overlay, view, parent) {}

QString PatchTool::statusTip() const {
  return tr("Drag a rectangle around one repeated element: the lattice is found from its NCC peaks (§5.4)");
}

void PatchTool::rectangleDrawn(const QRectF& drawn) {
  const QImage img = doc_->imagePixels();
  const QRect r = drawn.toAlignedRect().intersected(img.rect());
  if (r.width() < 4 || r.height() < 4) return;  // a click, not a patch
  FacadeOptions o = doc_->options();
  o.lattice.tokenizer = fl::lattice::TokenizerKind::Ncc;
  o.lattice.ncc.patch = cv::Rect(r.x(), r.y(), r.width(), r.height());
  try {
    o.Check();
  } catch (const fl::Error&) {
    return;
  }
  doc_->undoStack()->push(new SetFacadeOptionsCommand(doc_, std::move(o), tr("Choose NCC patch")));
  Q_EMIT patchChosen();
}

// --- RectifyTool -----------------------------------------------------------------------------

RectifyTool::RectifyTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent)
    : FacadeTool(QStringLiteral("rectify"), tr("Rectify (4 points)"), QStringLiteral("R"), doc, overlay, view,
                 parent) {}

QString RectifyTool::statusTip() const {
  return tr("Click four corners of a rectangle on the facade: top-left, bottom-left, bottom-right, top-right "
            "(%1 of 4); Esc restarts")
      .arg(points_.size());
}

void RectifyTool::deactivate() {
  points_.clear();
  overlay_->setRectifyPoints({});
  FacadeTool::deactivate();
}

void RectifyTool::mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) {
  (void)mods;
  if (button == Qt::RightButton) {
    points_.clear();
    overlay_->setRectifyPoints({});
    return;
  }
  if (button != Qt::LeftButton) return;
  points_.push_back(pos);
  overlay_->setRectifyPoints(QPolygonF(QList<QPointF>(points_.begin(), points_.end())));
  if (points_.size() < 4) return;
  std::array<cv::Point2d, 4> c;
  for (std::size_t i = 0; i < 4; ++i) c[i] = cvp(points_[i]);
  points_.clear();
  overlay_->setRectifyPoints({});
  const QImage img = doc_->imagePixels();
  FacadeSemantics s = doc_->semantics();
  try {
    s.rectification = fl::geometry::rectificationFromCorners(cv::Size(img.width(), img.height()), c);
  } catch (const fl::Error& e) {
    Q_EMIT doc_->problem(tr("Rectify"), QString::fromStdString(e.what()));
    return;
  }
  s.rectify_corners = c;
  s.extent_rectified = {};  // of another rectification (the image extent stays)
  doc_->undoStack()->push(new ChangeSemanticsCommand(doc_, std::move(s), tr("Rectify from 4 points")));
}

void RectifyTool::mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) {
  (void)buttons;
  if (points_.empty()) return;
  QList<QPointF> p(points_.begin(), points_.end());
  p << pos;
  overlay_->setRectifyPoints(QPolygonF(p));
}

bool RectifyTool::keyPressed(QKeyEvent* event) {
  if (event->key() != Qt::Key_Escape) return false;
  points_.clear();
  overlay_->setRectifyPoints({});
  return true;
}

}  // namespace fl::ui
