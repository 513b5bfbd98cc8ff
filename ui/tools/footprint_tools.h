#pragma once
// The Aerial workspace's tools (AbstractTools fed by the map view's ToolController, tool.h):
//  - FootprintEditTool (the default): a click selects the footprint under the cursor, a drag on
//    a handle of the selected footprint moves that vertex as one undo step (a move that would
//    make the footprint self-intersect is refused); every other drag pans the map.
//  - DrawFootprintTool (Aerial ▸ Draw Footprint): left clicks add vertices of a new footprint;
//    a click on the first vertex or a double-click closes it (the workspace then checks it and
//    adds it as one undo step, AerialWorkspace::finishDraft).
#include <vector>

#include <opencv2/core.hpp>

#include "ui/tools/tool.h"

namespace fl::ui {

class AerialDocument;
class AerialOverlay;

class FootprintEditTool : public AbstractTool {
  Q_OBJECT

 public:
  FootprintEditTool(AerialDocument* doc, AerialOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  bool sharesTheView() const override { return true; }

 Q_SIGNALS:
  // A vertex move that was not applied, and why.
  void refused(const QString& title, const QString& message);

 protected:
  bool press(const ToolEvent& e) override;
  bool move(const ToolEvent& e) override;
  bool release(const ToolEvent& e) override;
  bool doubleClick(const ToolEvent& e) override;

 private:
  int vertexNear(const QPointF& viewPos) const;

  AerialDocument* doc_;
  AerialOverlay* overlay_;
  QPointF pressPos_;
  bool pressed_ = false;
  int dragVertex_ = -1;
  cv::Point2d dragFrom_;
};

class DrawFootprintTool : public AbstractTool {
  Q_OBJECT

 public:
  DrawFootprintTool(AerialDocument* doc, AerialOverlay* overlay, ImageView* view, QObject* parent = nullptr);
  QString statusTip() const override;
  void deactivate() override;

  const std::vector<cv::Point2d>& draft() const { return draft_; }
  // The draft so far, emptied (the caller closes it).
  std::vector<cv::Point2d> takeDraft();
  // Adds a vertex (map metres) as a click would; closing when `world` is the first vertex of a
  // draft of >= 3 (closeRequested).
  void addVertex(const cv::Point2d& world);

 Q_SIGNALS:
  // The user closed the draft (first vertex clicked again, or a double-click).
  void closeRequested();

 protected:
  bool press(const ToolEvent& e) override;
  bool move(const ToolEvent& e) override;
  bool release(const ToolEvent& e) override;
  bool doubleClick(const ToolEvent& e) override;

 private:
  bool nearView(const cv::Point2d& world, const QPointF& viewPos, double tolerance) const;

  AerialDocument* doc_;
  AerialOverlay* overlay_;
  std::vector<cv::Point2d> draft_;
  QPointF pressPos_;
  bool pressed_ = false;
};

}  // namespace fl::ui
