#pragma once
// Semantics tools of the Facade workspace (ch. 6; and the NCC patch and manual
// rectification of ch. 5): accept/reject inferred windows (§6.1), the wall-mask brush (§6.3),
// the NCC tokenizer's patch (§5.4) and the manual 4-point rectification (§5.3.1). Every edit is
// one command; a brush stroke is one undo step however many dabs it has.
#include <vector>

#include <QPointF>

#include "ui/tools/tool.h"

namespace fl::ui {

// Left click on an inferred window accepts it (again: back to pending), right click rejects it
// (it is removed; undo brings it back).
class InferredTool : public FacadeTool {
  Q_OBJECT

 public:
  InferredTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
};

// Left drag paints wall, right drag (or Shift) erases; [ and ] change the radius.
class WallBrushTool : public FacadeTool {
  Q_OBJECT

 public:
  WallBrushTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void deactivate() override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  void mouseReleased(const QPointF& pos, Qt::MouseButton button) override;
  bool keyPressed(QKeyEvent* event) override;
  int radius() const { return radius_; }
  void setRadius(int r);

 private:
  int radius_ = 8;
  int serial_ = 0;
  bool stroking_ = false, erase_ = false;
  QPointF last_;
};

// Drag a rectangle around one repeated element: it becomes the NCC tokenizer's patch (an
// undoable option change) and Find Windows runs with the NCC tokenizer (§5.4).
class PatchTool : public RectangleTool {
  Q_OBJECT

 public:
  PatchTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;

 Q_SIGNALS:
  void patchChosen();

 protected:
  void rectangleDrawn(const QRectF& r) override;
};

// Click the facade's four corners (TL, BL, BR, TR); the fourth click sets the manual
// rectification (one undo step). Escape or right click restarts.
class RectifyTool : public FacadeTool {
  Q_OBJECT

 public:
  RectifyTool(FacadeDocument* doc, FacadeOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void deactivate() override;
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  bool keyPressed(QKeyEvent* event) override;

 private:
  std::vector<QPointF> points_;
};

}  // namespace fl::ui
