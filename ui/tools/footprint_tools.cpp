#include "ui/tools/footprint_tools.h"

#include <cmath>

#include "engine/geometry/polygon.h"
#include "ui/commands/aerial_commands.h"
#include "ui/documents/aerial_document.h"
#include "ui/views/aerial_overlay.h"
#include "ui/views/image_view.h"

namespace fl::ui {

namespace {
double distance(const QPointF& a, const QPointF& b) { return std::hypot(a.x() - b.x(), a.y() - b.y()); }
}  // namespace

// --- FootprintEditTool -----------------------------------------------------------------------

FootprintEditTool::FootprintEditTool(AerialDocument* doc, AerialOverlay* overlay, ImageView* view, QObject* parent)
    : AbstractTool(QStringLiteral("footprintEdit"), tr("Select / Move Vertex"), QString(), view, parent),
      doc_(doc),
      overlay_(overlay) {}

QString FootprintEditTool::statusTip() const {
  return tr("Click a footprint to select it; drag a vertex of the selected one to move it; drag elsewhere to pan");
}

int FootprintEditTool::vertexNear(const QPointF& viewPos) const {
  const int sel = doc_->selectedBuilding();
  if (sel < 0) return -1;
  const auto& pts = doc_->buildings()[static_cast<std::size_t>(sel)].footprint.points;
  for (int k = 0; k < static_cast<int>(pts.size()); ++k)
    if (distance(view_->mapFromScene(doc_->worldToScene(pts[static_cast<std::size_t>(k)])), viewPos) <= 7.0) return k;
  return -1;
}

bool FootprintEditTool::press(const ToolEvent& e) {
  if (e.button != Qt::LeftButton) return false;
  const int sel = doc_->selectedBuilding();
  pressPos_ = e.view;
  pressed_ = true;
  dragVertex_ = doc_->isLocked() ? -1 : vertexNear(e.view);
  if (dragVertex_ < 0) return false;
  dragFrom_ = doc_->buildings()[static_cast<std::size_t>(sel)].footprint.points[static_cast<std::size_t>(dragVertex_)];
  overlay_->setDrag(sel, dragVertex_, dragFrom_);
  return true;  // no panning while dragging a vertex
}

bool FootprintEditTool::move(const ToolEvent& e) {
  if (dragVertex_ < 0) return false;
  overlay_->setDrag(doc_->selectedBuilding(), dragVertex_, doc_->sceneToWorld(e.scene));
  return true;
}

bool FootprintEditTool::release(const ToolEvent& e) {
  if (e.button != Qt::LeftButton || !pressed_) return false;
  pressed_ = false;
  const int sel = doc_->selectedBuilding();
  const cv::Point2d world = doc_->sceneToWorld(e.scene);
  if (dragVertex_ >= 0) {
    const int k = dragVertex_;
    dragVertex_ = -1;
    overlay_->setDrag(-1, -1, {});
    if (distance(e.view, pressPos_) < 2.0) return true;
    fl::geometry::Polygon moved = doc_->buildings()[static_cast<std::size_t>(sel)].footprint;
    moved.points[static_cast<std::size_t>(k)] = world;
    if (!fl::geometry::isSimple(moved)) {
      Q_EMIT refused(tr("Footprint not changed"),
                     tr("moving vertex %1 of %2 there would make the footprint self-intersect")
                         .arg(k)
                         .arg(QString::fromStdString(doc_->buildings()[static_cast<std::size_t>(sel)].id)));
      return true;
    }
    doc_->undoStack()->push(new MoveFootprintVertexCommand(doc_, sel, k, dragFrom_, world));
    return true;
  }
  if (distance(e.view, pressPos_) < 4.0) {
    // A click (not a pan): select the footprint under the cursor (or none).
    const double tol = 4.0 * doc_->metresPerPixel() / std::max(1e-9, view_->zoom());
    doc_->selectBuilding(doc_->buildingAt(world, tol));
  }
  return false;
}

bool FootprintEditTool::doubleClick(const ToolEvent& e) {
  (void)e;
  return false;
}

// --- DrawFootprintTool -----------------------------------------------------------------------

DrawFootprintTool::DrawFootprintTool(AerialDocument* doc, AerialOverlay* overlay, ImageView* view, QObject* parent)
    : AbstractTool(QStringLiteral("drawFootprint"), tr("Draw Footprint"), QStringLiteral("Ctrl+D"), view, parent),
      doc_(doc),
      overlay_(overlay) {}

QString DrawFootprintTool::statusTip() const {
  return tr("Click the footprint's corners; click the first one again or double-click to close it");
}

void DrawFootprintTool::deactivate() {
  draft_.clear();
  pressed_ = false;
  overlay_->setDraft({}, std::nullopt);
}

std::vector<cv::Point2d> DrawFootprintTool::takeDraft() {
  std::vector<cv::Point2d> d = std::move(draft_);
  draft_.clear();
  overlay_->setDraft({}, std::nullopt);
  return d;
}

void DrawFootprintTool::addVertex(const cv::Point2d& world) {
  if (draft_.size() >= 3 && cv::norm(world - draft_.front()) < 1e-9) {
    Q_EMIT closeRequested();
    return;
  }
  draft_.push_back(world);
  overlay_->setDraft(draft_, world);
}

bool DrawFootprintTool::nearView(const cv::Point2d& world, const QPointF& viewPos, double tolerance) const {
  return distance(view_->mapFromScene(doc_->worldToScene(world)), viewPos) <= tolerance;
}

// Clicks are vertices: no panning, no selection while drawing.
bool DrawFootprintTool::press(const ToolEvent& e) {
  if (e.button != Qt::LeftButton) return false;
  pressPos_ = e.view;
  pressed_ = true;
  return true;
}

bool DrawFootprintTool::move(const ToolEvent& e) {
  if (!draft_.empty()) overlay_->setDraft(draft_, doc_->sceneToWorld(e.scene));
  return false;
}

bool DrawFootprintTool::doubleClick(const ToolEvent& e) {
  if (e.button != Qt::LeftButton) return false;
  // The double-clicked point is the last vertex (once: the click before may have added it).
  pressed_ = false;
  const cv::Point2d world = doc_->sceneToWorld(e.scene);
  if (draft_.empty() || !nearView(draft_.back(), e.view, 2.0)) draft_.push_back(world);
  if (draft_.size() >= 3)
    Q_EMIT closeRequested();
  else
    overlay_->setDraft(draft_, world);
  return true;
}

bool DrawFootprintTool::release(const ToolEvent& e) {
  if (e.button != Qt::LeftButton) return false;
  if (!pressed_) return true;  // the release after a double-click
  pressed_ = false;
  if (distance(e.view, pressPos_) >= 4.0) return true;
  if (draft_.size() >= 3 && nearView(draft_.front(), e.view, 7.0)) {
    Q_EMIT closeRequested();
    return true;
  }
  const cv::Point2d world = doc_->sceneToWorld(e.scene);
  if (draft_.empty() || !nearView(draft_.back(), e.view, 2.0)) draft_.push_back(world);
  overlay_->setDraft(draft_, world);
  return true;
}

}  // namespace fl::ui
