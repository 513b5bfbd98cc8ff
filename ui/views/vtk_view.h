#pragma once
// The VTK render view of the editor: a QWidget hosting a native GL window (a QWindow with its
// own QOpenGLContext, embedded with QWidget::createWindowContainer) that drives a
// vtkGenericOpenGLRenderWindow (VTK's Qt module is built for Qt5 on Debian, so we embed VTK
// ourselves, the way VTK's QVTKRenderWindowAdapter does). No VTK types in this header (pimpl,
// F3D style).
//
// Why a window and not a QOpenGLWidget: a QOpenGLWidget renders into an FBO that Qt then
// composes into the top-level's backing store every frame (the whole window's raster backing
// store uploaded as a texture, a textured quad drawn, the result swapped). On this machine's
// software GL (llvmpipe under Xvfb) that composition doubled the frame time of the 50-building
// campus (docs/benchmarks.md, 3D view frame rate). The native window gets VTK's frame blitted straight
// into its back buffer and swapped; the rest of the editor stays raster.
//
// Each render resets VTK's cached GL state, renders into VTK's framebuffers (device-pixel
// size), blits the display framebuffer into the window's default framebuffer and swaps. VTK's
// make-current requests make our context current on the window (or an offscreen surface when
// the window has none); Finalize() releases VTK's GL resources before the context goes.
// Mouse: left = orbit, middle or shift+left = pan, right drag or wheel = zoom; R resets; a left
// click that does not move (<= 3 px) is a click (clicked()), for picking. Events the native
// window receives are forwarded to this widget, so QTest can click the widget itself.
#include <memory>

#include <QImage>
#include <QSurfaceFormat>
#include <QWidget>

namespace fl::ui {

class VtkGlWindow;

class VtkView : public QWidget {
  Q_OBJECT
 public:
  explicit VtkView(QWidget* parent = nullptr);
  ~VtkView() override;

  // Frames the whole scene (keeps the viewing direction).
  void resetCamera();
  // Schedules a render of the GL window (coalesced: one frame per event-loop turn).
  void requestRender();
  // Renders now and returns the frame (device pixels, opaque).
  QImage screenshot();
  // Frames rendered so far, and the time of the last render (ms) — for the status bar/bench.
  int framesRendered() const;
  double lastPaintMs() const;
  bool graphicsInitialized() const;
  // GL errors seen after renders, and VTK error/warning messages (all views) — tests assert 0.
  int glErrors() const;
  static int vtkMessages();
  // The surface format VTK 9.1 needs (OpenGL 3.2 core, depth 24, stencil 8, 8-bit RGBA, no
  // multisampling in the window's buffer). Set it with QSurfaceFormat::setDefaultFormat before
  // the QApplication exists.
  static QSurfaceFormat defaultFormat();

 Q_SIGNALS:
  void frameRendered();
  // The frame was handed to the window system (swapBuffers returned).
  void frameSwapped();
  // A left click without a drag, in widget (logical) coordinates.
  void clicked(const QPoint& pos);

 protected:
  // For subclasses (their .cpp): the vtkRenderer* the scene goes into (void* keeps VTK out of
  // this header).
  void* rendererHandle() const;

  // The native window covers this widget on screen; its own paint draws the current frame so
  // QWidget::grab()/render() (the editor's --screenshot) show the 3D view. A frame already read
  // back is reused, so on screen this costs one read-back per show/resize, not per frame.
  void paintEvent(QPaintEvent* e) override;
  void mousePressEvent(QMouseEvent* e) override;
  void mouseReleaseEvent(QMouseEvent* e) override;
  void mouseMoveEvent(QMouseEvent* e) override;
  void wheelEvent(QWheelEvent* e) override;
  void keyPressEvent(QKeyEvent* e) override;

 private:
  friend class VtkGlWindow;
  struct Impl;
  std::unique_ptr<Impl> d_;
};

}  // namespace fl::ui
