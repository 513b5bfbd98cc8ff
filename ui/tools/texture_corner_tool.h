#pragma once
// The 4-point texture placement tool (3D Model workspace): four handles on the 2D texture mark the
// facade's corners (top-left, top-right, bottom-right, bottom-left). Dragging a handle pushes
// MoveTextureCornersCommands that merge into one undo step per drag; the document's change
// updates the 3D view live. An AbstractTool fed by the 2D view's ToolController (ui/tools/tool.h),
// always the active tool of that view: it takes the presses on its handles and leaves the view
// its hand drag everywhere else.
#include <array>

#include <QPointF>

#include "ui/tools/tool.h"

class QGraphicsEllipseItem;
class QGraphicsPolygonItem;
class QGraphicsSimpleTextItem;

namespace fl::ui {

class ImageView;
class ModelDocument;

class TextureCornerTool : public AbstractTool {
  Q_OBJECT
 public:
  TextureCornerTool(ModelDocument* doc, ImageView* view, QObject* parent = nullptr);
  ~TextureCornerTool() override;

  QString statusTip() const override;
  bool sharesTheView() const override { return true; }
  // Handle k's position (scene = texture pixels) while shown.
  QPointF handle(int k) const;
  bool isActive() const;
  // Grab radius, view pixels.
  static constexpr double kGrabPx = 12.0;

 protected:
  bool press(const ToolEvent& e) override;
  bool move(const ToolEvent& e) override;
  bool release(const ToolEvent& e) override;
  bool doubleClick(const ToolEvent& e) override;

 private:
  void sync();
  int hit(const QPointF& viewPos) const;

  ModelDocument* doc_;
  std::array<QGraphicsEllipseItem*, 4> handles_{};
  std::array<QGraphicsSimpleTextItem*, 4> labels_{};
  QGraphicsPolygonItem* outline_ = nullptr;
  int dragging_ = -1;
  int dragSerial_ = 0;
};

}  // namespace fl::ui
