#pragma once
// The mask brush (Sequence workspace): paints into / erases from the target region Ω over the
// mosaic. An AbstractTool fed by the view's ToolController (ui/tools/tool.h): press
// starts a stroke, moves paint round dabs joined by thick lines, release ends it as ONE
// MaskStrokeCommand (the painted rectangle before/after). The edit is shown live in the
// "omega" layer. Left button paints in the current mode, right button in the other one;
// [ and ] change the radius. Refuses to paint while the document is locked by a job.
#include <QPointer>
#include <QPointF>

#include "ui/tools/tool.h"
#include "ui/views/image_view.h"

#include <opencv2/core/mat.hpp>

class QGraphicsEllipseItem;

namespace fl::ui {

class ImageView;
class SequenceDocument;

class MaskBrushTool : public AbstractTool {
  Q_OBJECT

 public:
  enum class Mode { Add, Erase };

  MaskBrushTool(ImageView* view, SequenceDocument* doc, QObject* parent = nullptr);
  ~MaskBrushTool() override;

  QString statusTip() const override;
  // On: the view's active tool (ToolController::of(view)); off: the view pans again.
  bool isActive() const { return active_; }
  int radius() const { return radius_; }
  Mode mode() const { return mode_; }
  bool isStroking() const { return stroking_; }

 public Q_SLOTS:
  void setActive(bool active);
  void setRadius(int radius);
  void setMode(fl::ui::MaskBrushTool::Mode mode);

 Q_SIGNALS:
  void activeChanged(bool active);
  void radiusChanged(int radius);
  void modeChanged(fl::ui::MaskBrushTool::Mode mode);
  void strokeFinished();

 protected:
  void activate() override;
  void deactivate() override;
  bool press(const ToolEvent& e) override;
  bool move(const ToolEvent& e) override;
  bool release(const ToolEvent& e) override;
  bool doubleClick(const ToolEvent& e) override;
  bool key(QKeyEvent* event) override;
  void leave() override;

 private:
  bool begin(const QPointF& scenePos, bool erase);
  void extend(const QPointF& scenePos);
  void end();
  void updateCursor(const QPointF& scenePos);

  QPointer<ImageView> viewRef_;  // a sibling: may die first when the workspace goes
  QPointer<SequenceDocument> doc_;
  QGraphicsEllipseItem* cursor_ = nullptr;
  bool active_ = false;
  bool stroking_ = false;
  bool strokeErase_ = false;
  bool createdEdit_ = false;
  int radius_ = 8;
  Mode mode_ = Mode::Add;
  cv::Mat before_;  // the whole mask at the stroke's start (the rectangle is cut on release)
  cv::Rect dirty_;
  cv::Point last_;
};

}  // namespace fl::ui
