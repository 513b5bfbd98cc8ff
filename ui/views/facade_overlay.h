#pragma once
// The Facade workspace's vector overlay, one QGraphicsObject over the image layers: tokens
// (toggle), lattice nodes coloured by lattice, edges (pinned solid green, forbidden red
// dashed), the selected lattice's windows, and the split grammar on every parsed window (bars
// with their posterior spread as a translucent band, locked splits orange, no-split leaves
// hatched). Tools set the hover/feedback state. Pens are cosmetic: widths are screen pixels.
#include <optional>

#include <QGraphicsObject>
#include <QImage>
#include <QPolygonF>
#include <QPointer>
#include <QTransform>

#include "ui/documents/facade_document.h"

namespace fl::ui {

// Unit square [0,1]^2 -> window quad (projective; exact for perspective quads).
QTransform windowTransform(const Quad& q);

class FacadeOverlay : public QGraphicsObject {
  Q_OBJECT

 public:
  explicit FacadeOverlay(FacadeDocument* doc);

  QRectF boundingRect() const override;
  void paint(QPainter* painter, const QStyleOptionGraphicsItem* option, QWidget* widget) override;

  // Tool feedback (not document state).
  void setHoverNode(int node);
  void setEdgeSource(int node);
  void setHoverEdge(std::optional<fl::lattice::EdgeRef> e);
  void setHoverCorner(int node, int corner);
  void setRubberBand(const QRectF& r);
  void setHoverSplit(const QString& path);
  void setHoverLeaf(const QString& path);
  void setHoverInferred(int index);
  void setBrushCursor(const QPointF& centre, int radius);
  QPointF brushCentre() const { return brushCentre_; }
  void setRectifyPoints(const QPolygonF& points);
  void clearFeedback();
  // The wall mask as drawn (tests): ARGB, translucent where the mask is wall.
  const QImage& wallImage() const { return wallImage_; }

 private:
  void documentChanged();
  void semanticsChanged();
  void paintSemantics(QPainter* p, double px);

  QPointer<FacadeDocument> doc_;
  QRectF bounds_;
  int hoverNode_ = -1, edgeSource_ = -1, hoverCornerNode_ = -1, hoverCorner_ = -1;
  std::optional<fl::lattice::EdgeRef> hoverEdge_;
  QRectF rubber_;
  QString hoverSplit_, hoverLeaf_;
  int hoverInferred_ = -1;
  QPointF brushCentre_;
  int brushRadius_ = 0;
  QPolygonF rectifyPoints_;
  QImage wallImage_, cleanImage_;
};

}  // namespace fl::ui
