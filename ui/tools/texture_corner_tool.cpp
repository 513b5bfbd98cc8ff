#include "ui/tools/texture_corner_tool.h"

#include <cmath>

#include <QBrush>
#include <QGraphicsEllipseItem>
#include <QGraphicsPolygonItem>
#include <QGraphicsScene>
#include <QGraphicsSimpleTextItem>
#include <QMouseEvent>
#include <QPen>

#include "ui/commands/model_commands.h"
#include "ui/documents/model_document.h"
#include "ui/views/image_view.h"

namespace fl::ui {

TextureCornerTool::TextureCornerTool(ModelDocument* doc, ImageView* view, QObject* parent)
    : AbstractTool(QStringLiteral("textureCorners"), tr("Texture Corners"), QString(), view, parent), doc_(doc) {
  QGraphicsScene* scene = view_->scene();
  outline_ = scene->addPolygon(QPolygonF(), QPen(QColor(255, 210, 0), 0));
  outline_->setZValue(1e6);
  const char* names[4] = {"TL", "TR", "BR", "BL"};
  for (int k = 0; k < 4; ++k) {
    // Constant on-screen size whatever the zoom.
    auto* h = scene->addEllipse(QRectF(-6, -6, 12, 12), QPen(Qt::black, 1.5), QBrush(QColor(255, 210, 0)));
    h->setFlag(QGraphicsItem::ItemIgnoresTransformations);
    h->setZValue(1e6 + 1);
    handles_[static_cast<std::size_t>(k)] = h;
    auto* l = new QGraphicsSimpleTextItem(QString::fromLatin1(names[k]), h);
    l->setBrush(Qt::white);
    l->setPen(QPen(Qt::black, 0.5));
    l->setPos(8, -8);
    labels_[static_cast<std::size_t>(k)] = l;
  }
  ToolController::of(view_)->setTool(this);
  connect(doc_, &ModelDocument::textureChanged, this, &TextureCornerTool::sync);
  connect(doc_, &ModelDocument::currentChanged, this, &TextureCornerTool::sync);
  connect(doc_, &ModelDocument::buildingsReset, this, &TextureCornerTool::sync);
  sync();
}

TextureCornerTool::~TextureCornerTool() = default;

bool TextureCornerTool::isActive() const {
  return doc_->texture(doc_->currentBuilding(), doc_->currentFacade()) != nullptr;
}

QPointF TextureCornerTool::handle(int k) const { return handles_[static_cast<std::size_t>(k)]->pos(); }

void TextureCornerTool::sync() {
  const FacadeTextureSource* t = doc_->texture(doc_->currentBuilding(), doc_->currentFacade());
  outline_->setVisible(t != nullptr);
  for (auto* h : handles_) h->setVisible(t != nullptr);
  if (!t) return;
  const std::vector<cv::Point2d> c = t->effectiveCorners();
  QPolygonF poly;
  for (std::size_t k = 0; k < 4; ++k) {
    handles_[k]->setPos(c[k].x, c[k].y);
    poly << QPointF(c[k].x, c[k].y);
  }
  outline_->setPolygon(poly);
}

int TextureCornerTool::hit(const QPointF& viewPos) const {
  int best = -1;
  double bestD = kGrabPx;
  for (int k = 0; k < 4; ++k) {
    const QPointF p = view_->mapFromScene(handles_[static_cast<std::size_t>(k)]->pos());
    const double d = std::hypot(p.x() - viewPos.x(), p.y() - viewPos.y());
    if (d <= bestD) bestD = d, best = k;
  }
  return best;
}

QString TextureCornerTool::statusTip() const {
  return tr("Drag a corner handle (TL, TR, BR, BL) to place the facade's corners on the texture");
}

bool TextureCornerTool::press(const ToolEvent& e) {
  if (!isActive() || doc_->isLocked() || e.button != Qt::LeftButton) return false;
  dragging_ = hit(e.view);
  if (dragging_ < 0) return false;
  ++dragSerial_;
  return true;
}

bool TextureCornerTool::doubleClick(const ToolEvent& e) {
  (void)e;
  return false;
}

bool TextureCornerTool::move(const ToolEvent& e) {
  if (!isActive() || doc_->isLocked()) return false;
  if (dragging_ < 0) {
    view_->viewport()->setCursor(hit(e.view) >= 0 ? Qt::CrossCursor : Qt::ArrowCursor);
    return false;
  }
  const FacadeTextureSource* t = doc_->texture(doc_->currentBuilding(), doc_->currentFacade());
  const cv::Mat& img = t->image(false);
  QPointF p = e.scene;
  p.setX(std::clamp(p.x(), 0.0, static_cast<double>(img.cols)));
  p.setY(std::clamp(p.y(), 0.0, static_cast<double>(img.rows)));
  std::vector<cv::Point2d> c = t->effectiveCorners();
  c[static_cast<std::size_t>(dragging_)] = {p.x(), p.y()};
  doc_->undoStack()->push(
      new MoveTextureCornersCommand(doc_, doc_->currentBuilding(), doc_->currentFacade(), c, dragSerial_));
  return true;
}

bool TextureCornerTool::release(const ToolEvent& e) {
  (void)e;
  if (!isActive() || doc_->isLocked() || dragging_ < 0) return false;
  dragging_ = -1;
  return true;
}

}  // namespace fl::ui
