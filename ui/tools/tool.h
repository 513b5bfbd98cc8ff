#pragma once
// Tools of the Facade workspace (Tiled's model, STYLE.md): small state machines fed by the view.
// ToolController filters the view's viewport events: while a tool is active, left-button
// presses, moves and releases (in image coordinates) and key presses go to it; with no tool the
// view pans as usual. A locked document (a job is writing it) gets no edits.
#include <QCursor>
#include <QIcon>
#include <QObject>
#include <QPointF>
#include <QPointer>
#include <QRectF>

class QKeyEvent;

namespace fl::ui {

class FacadeDocument;
class FacadeOverlay;
class ImageView;

class FacadeTool : public QObject {
  Q_OBJECT

 public:
  FacadeTool(QString id, QString name, QString shortcut, FacadeDocument* doc, FacadeOverlay* overlay,
             ImageView* view, QObject* parent = nullptr);

  const QString& id() const { return id_; }
  const QString& name() const { return name_; }
  const QString& shortcut() const { return shortcut_; }
  virtual QString statusTip() const = 0;
  virtual QCursor cursor() const { return Qt::CrossCursor; }

  virtual void activate() {}
  virtual void deactivate();
  virtual void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) = 0;
  // Moves and releases do nothing unless a tool overrides them (hover read-outs, drags).
  virtual void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons);
  virtual void mouseReleased(const QPointF& pos, Qt::MouseButton button);
  virtual bool keyPressed(QKeyEvent* event);

 Q_SIGNALS:
  // A gesture that did nothing, and why (a click where a drag is needed, nothing under the
  // cursor): the window shows it in the status bar so that no click is silently ignored.
  void feedback(const QString& message);

 protected:
  // Pick radius: 8 screen pixels in image units.
  double pickRadius() const;
  void tellUser(const QString& message) { Q_EMIT feedback(message); }

  FacadeDocument* doc_;
  FacadeOverlay* overlay_;
  ImageView* view_;

 private:
  QString id_, name_, shortcut_;
};

// A tool that draws a rectangle with a left drag (the overlay's rubber band) and hands it to
// rectangleDrawn() on release: Add Node, NCC Patch.
class RectangleTool : public FacadeTool {
  Q_OBJECT

 public:
  RectangleTool(QString id, QString name, QString shortcut, FacadeDocument* doc, FacadeOverlay* overlay,
                ImageView* view, QObject* parent = nullptr);
  void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) override;
  void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons) override;
  void mouseReleased(const QPointF& pos, Qt::MouseButton button) override;

 protected:
  // The rectangle from the press to the release (normalised, image coordinates; a click gives
  // an empty one: the tool decides what is too small).
  virtual void rectangleDrawn(const QRectF& r) = 0;

 private:
  bool dragging_ = false;
  QPointF start_;
};

class ToolController : public QObject {
  Q_OBJECT

 public:
  ToolController(ImageView* view, FacadeDocument* doc, QObject* parent = nullptr);
  // Null: pan (the view's hand drag).
  void setTool(FacadeTool* tool);
  FacadeTool* tool() const { return tool_; }

 Q_SIGNALS:
  void toolChanged(fl::ui::FacadeTool* tool);
  // The active tool's feedback() (a gesture that did nothing, and why).
  void feedback(const QString& message);

 protected:
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  ImageView* view_;
  QObject* viewport_;  // view_->viewport() at construction (eventFilter: why)
  FacadeDocument* doc_;
  QPointer<FacadeTool> tool_;
};

}  // namespace fl::ui
