#pragma once
// A QOpenGLWidget that drives a vtkGenericOpenGLRenderWindow (VTK's Qt module is built for Qt5
// on Debian, so we embed VTK ourselves, the way VTK's QVTKRenderWindowAdapter does). No VTK
// types in this header (pimpl, F3D style).
//
// VTK renders on Qt's context into its own framebuffers; each paint resets VTK's cached GL
// state (Qt changed it behind VTK's back), renders, and blits VTK's display framebuffer into
// the widget's defaultFramebufferObject(). VTK's make-current requests only make the context
// current — never QOpenGLWidget::makeCurrent(), which rebinds the widget's framebuffer behind
// VTK's state cache (VTK then attached its textures to Qt's FBO: GL_FRAMEBUFFER_UNSUPPORTED).
// Mouse: left = orbit, middle or shift+left = pan, right drag or wheel = zoom; R resets; a left
// click that does not move (<= 3 px) is a click (clicked()), for picking.
#include <memory>

#include <QImage>
#include <QOpenGLWidget>
#include <QSurfaceFormat>

namespace fl::ui {

class VtkView : public QOpenGLWidget {
  Q_OBJECT
 public:
  explicit VtkView(QWidget* parent = nullptr);
  ~VtkView() override;

  // Frames the whole scene (keeps the viewing direction).
  void resetCamera();
  // Renders now and returns the frame (device pixels, opaque).
  QImage screenshot();
  // Frames rendered so far, and the time of the last paint (ms) — for the status bar/bench.
  int framesRendered() const;
  double lastPaintMs() const;
  bool graphicsInitialized() const;
  // GL errors seen after paints, and VTK error/warning messages (all views) — tests assert 0.
  int glErrors() const;
  static int vtkMessages();
  // The surface format VTK 9.1 needs (OpenGL 3.2 core, depth 24, stencil 8, 8-bit RGBA, no
  // multisampling in Qt's buffer). Set it with QSurfaceFormat::setDefaultFormat before the
  // QApplication exists.
  static QSurfaceFormat defaultFormat();

 Q_SIGNALS:
  void frameRendered();
  // A left click without a drag, in widget (logical) coordinates.
  void clicked(const QPoint& pos);

 protected:
  // For subclasses (their .cpp): the vtkRenderer* the scene goes into (void* keeps VTK out of
  // this header).
  void* rendererHandle() const;

  void initializeGL() override;
  void paintGL() override;
  void resizeGL(int w, int h) override;
  void mousePressEvent(QMouseEvent* e) override;
  void mouseReleaseEvent(QMouseEvent* e) override;
  void mouseMoveEvent(QMouseEvent* e) override;
  void wheelEvent(QWheelEvent* e) override;
  void keyPressEvent(QKeyEvent* e) override;

 private:
  void teardownGL();
  struct Impl;
  std::unique_ptr<Impl> d_;
};

}  // namespace fl::ui
