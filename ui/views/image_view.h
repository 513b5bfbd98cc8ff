#pragma once
// A zoomable, pannable view of a document's layers (QGraphicsView): wheel zooms about the
// cursor, left-drag pans, fitToWindow()/actualSize() (1 image px = 1 device px on high-DPI
// screens). Reports the cursor's image coordinates and the RGB of the topmost visible layer
// under it. A job's live preview is shown as a temporary layer on top.
#include <QGraphicsPixmapItem>
#include <QGraphicsView>
#include <QHash>
#include <QPointer>

#include "ui/documents/document.h"

namespace fl::ui {

class ImageView : public QGraphicsView {
  Q_OBJECT

 public:
  explicit ImageView(QWidget* parent = nullptr);

  void setDocument(Document* doc);
  Document* document() const { return doc_; }
  // Text drawn when the document has no layer ("Drop a folder of frames here").
  void setPlaceholderText(const QString& text);

  double zoom() const;  // scene units per device-independent pixel inverse (1.0 = 100 %)
  void setZoom(double zoom, const QPointF& viewAnchor);
  // The pixmap item of a layer (tests, tools), null if none.
  QGraphicsPixmapItem* layerItem(const QString& key) const { return items_.value(key); }
  bool hasPreview() const { return preview_ != nullptr && preview_->isVisible(); }

 public Q_SLOTS:
  void fitToWindow();
  void actualSize();
  void zoomIn();
  void zoomOut();
  void setPreview(const QImage& image, const QString& label);
  void clearPreview();

 Q_SIGNALS:
  // Image (scene) coordinates under the cursor; `inside` false when over no layer.
  void cursorMoved(const QPointF& scenePos, bool inside, const QColor& rgb, const QString& layer);
  void zoomChanged(double zoom);

 protected:
  void wheelEvent(QWheelEvent* event) override;
  void mouseMoveEvent(QMouseEvent* event) override;
  void leaveEvent(QEvent* event) override;
  void resizeEvent(QResizeEvent* event) override;
  void showEvent(QShowEvent* event) override;
  void drawForeground(QPainter* painter, const QRectF& rect) override;

 private:
  void rebuild();
  void updateItem(const QString& key);
  void updateSceneRect();

  QGraphicsScene* scene_;
  QPointer<Document> doc_;
  QHash<QString, QGraphicsPixmapItem*> items_;
  QGraphicsPixmapItem* preview_ = nullptr;
  QString placeholder_;
  bool fitPending_ = true;  // fit when the first content arrives
  // A fit asked for while the view was hidden (a workspace not shown when the project opened)
  // used the hidden view's placeholder size and left the image at 4 % zoom: it is redone when
  // the view is shown and has its real size.
  bool fitOnShow_ = false;
};

}  // namespace fl::ui
