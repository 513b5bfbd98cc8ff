#pragma once
// The editor's one tool model (Tiled's AbstractTool, STYLE.md): a tool is a small state machine
// fed by its view through a ToolController, which filters the view's viewport events and hands
// each press, move, release, double-click, key press and leave to the active tool in both scene
// (image) and view coordinates. Every workspace's tools are AbstractTools: the Facade
// workspace's lattice, split and semantics tools (FacadeTool), the Sequence Ω brush, the 3D
// texture corner handles and the Aerial footprint tools. One controller per view
// (ToolController::of); with no tool the view pans as usual.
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

// One mouse event as a tool sees it.
struct ToolEvent {
  QPointF scene;  // image / scene coordinates
  QPointF view;   // viewport pixels (hit tests in screen units)
  Qt::MouseButton button = Qt::NoButton;    // the button that changed (press, release)
  Qt::MouseButtons buttons = Qt::NoButton;  // the buttons held
  Qt::KeyboardModifiers modifiers = Qt::NoModifier;
};

class AbstractTool : public QObject {
  Q_OBJECT

 public:
  AbstractTool(QString id, QString name, QString shortcut, ImageView* view, QObject* parent = nullptr);

  const QString& id() const { return id_; }
  const QString& name() const { return name_; }
  const QString& shortcut() const { return shortcut_; }
  virtual QString statusTip() const = 0;
  virtual QCursor cursor() const { return Qt::CrossCursor; }
  // A tool that takes only the presses it wants (returning false for the others) and leaves the
  // view its hand drag and cursor: the 3D texture's corner handles, Aerial's footprint editing.
  virtual bool sharesTheView() const { return false; }

  virtual void activate() {}
  virtual void deactivate() {}
  // Each returns true when the tool used the event: the view then neither pans nor selects.
  virtual bool press(const ToolEvent& e);
  virtual bool move(const ToolEvent& e);
  virtual bool release(const ToolEvent& e);
  virtual bool doubleClick(const ToolEvent& e) { return press(e); }
  virtual bool key(QKeyEvent* event);
  virtual void leave() {}

 Q_SIGNALS:
  // A gesture that did nothing, and why (a click where a drag is needed, nothing under the
  // cursor): the window shows it in the status bar so that no click is silently ignored.
  void feedback(const QString& message);

 protected:
  void tellUser(const QString& message) { Q_EMIT feedback(message); }
  ImageView* view_;

 private:
  QString id_, name_, shortcut_;
};

// A Facade workspace tool (ch. 5-6 editing): the document, the overlay, and the old
// (pos, button) interface its many tools implement. A locked document (a job is writing it)
// gets no edits; without an image a press does nothing.
class FacadeTool : public AbstractTool {
  Q_OBJECT

 public:
  FacadeTool(QString id, QString name, QString shortcut, FacadeDocument* doc, FacadeOverlay* overlay,
             ImageView* view, QObject* parent = nullptr);

  void deactivate() override;
  virtual void mousePressed(const QPointF& pos, Qt::MouseButton button, Qt::KeyboardModifiers mods) = 0;
  // Moves and releases do nothing unless a tool overrides them (hover read-outs, drags).
  virtual void mouseMoved(const QPointF& pos, Qt::MouseButtons buttons);
  virtual void mouseReleased(const QPointF& pos, Qt::MouseButton button);
  virtual bool keyPressed(QKeyEvent* event);

  bool press(const ToolEvent& e) override;
  bool move(const ToolEvent& e) override;
  bool release(const ToolEvent& e) override;
  bool key(QKeyEvent* event) override;

 protected:
  // Pick radius: 8 screen pixels in image units.
  double pickRadius() const;

  FacadeDocument* doc_;
  FacadeOverlay* overlay_;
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

// Feeds one view's events to its active tool. Null: pan (the view's hand drag).
class ToolController : public QObject {
  Q_OBJECT

 public:
  explicit ToolController(ImageView* view);
  // The view's controller (created, as a child of the view, on first use).
  static ToolController* of(ImageView* view);

  void setTool(AbstractTool* tool);
  AbstractTool* tool() const { return tool_; }

 Q_SIGNALS:
  void toolChanged(fl::ui::AbstractTool* tool);
  // The active tool's feedback() (a gesture that did nothing, and why).
  void feedback(const QString& message);

 protected:
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  ImageView* view_;
  QObject* viewport_;  // view_->viewport() at construction (eventFilter: why)
  QPointer<AbstractTool> tool_;
  int dragModeBefore_ = 0;  // the view's drag mode before a tool took it
};

}  // namespace fl::ui
