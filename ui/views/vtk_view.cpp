#include "ui/views/vtk_view.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <QCoreApplication>
#include <QKeyEvent>
#include <QMouseEvent>
#include <QOffscreenSurface>
#include <QOpenGLContext>
#include <QOpenGLExtraFunctions>
#include <QPainter>
#include <QPlatformSurfaceEvent>
#include <QVBoxLayout>
#include <QWheelEvent>
#include <QWindow>

#include <vtkCallbackCommand.h>
#include <vtkCamera.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkGenericRenderWindowInteractor.h>
#include <vtkInteractorStyleTrackballCamera.h>
#include <vtkNew.h>
#include <vtkOpenGLFramebufferObject.h>
#include <vtkOpenGLState.h>
#include <vtkOutputWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>

namespace fl::ui {

namespace {
int g_vtkMessages = 0;
void countVtkMessages() {
  static vtkNew<vtkCallbackCommand> counter;
  static bool installed = false;
  if (installed) return;
  installed = true;
  counter->SetCallback([](vtkObject*, unsigned long, void*, void*) { ++g_vtkMessages; });
  vtkOutputWindow::GetInstance()->AddObserver(vtkCommand::ErrorEvent, counter);
  vtkOutputWindow::GetInstance()->AddObserver(vtkCommand::WarningEvent, counter);
}
}  // namespace

// The native GL window: renders on expose and on (coalesced) update requests, forwards input
// to the VtkView that hosts it.
class VtkGlWindow : public QWindow {
 public:
  explicit VtkGlWindow(VtkView* view) : view_(view) {
    setSurfaceType(QWindow::OpenGLSurface);
    QSurfaceFormat fmt = QSurfaceFormat::defaultFormat();
    // VTK renders (and blends) in its own RGBA framebuffers; the window only shows the result.
    fmt.setAlphaBufferSize(0);
    fmt.setSamples(0);
    setFormat(fmt);
  }
  bool updatePending = false;

 protected:
  void exposeEvent(QExposeEvent*) override;
  bool event(QEvent* e) override;

 private:
  VtkView* view_;
};

struct VtkView::Impl {
  VtkView* q = nullptr;
  // Declared first: destroyed last (VTK's window may ask for its context while it goes).
  std::unique_ptr<QOpenGLContext> ctx;
  std::unique_ptr<QOffscreenSurface> offscreen;  // for make-current without a window surface
  VtkGlWindow* glwin = nullptr;                  // owned by `container`
  QWidget* container = nullptr;
  vtkSmartPointer<vtkGenericOpenGLRenderWindow> window = vtkSmartPointer<vtkGenericOpenGLRenderWindow>::New();
  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkGenericRenderWindowInteractor> interactor;
  vtkNew<vtkInteractorStyleTrackballCamera> style;
  vtkNew<vtkCallbackCommand> makeCurrent, isCurrent, frame, renderRequest;
  bool initialized = false;
  bool contextFailed = false;
  bool inRender = false;
  int frames = 0;
  int glErrors = 0;
  double lastMs = 0.0;
  QPoint pressPos;
  bool clickCandidate = false;
  bool softwareGl = false;
  QImage lastGrab;  // the frame paintEvent() drew last, and its number
  int lastGrabFrame = -1;
  // FACADELAB_GL_PROFILE=1: glFinish after VTK's render and after the blit, per-stage times on
  // stderr (measurement only: the finishes serialise the pipeline).
  const bool profile = qEnvironmentVariableIsSet("FACADELAB_GL_PROFILE");

  int dw() const { return std::max(1, qRound(glwin->width() * glwin->devicePixelRatio())); }
  int dh() const { return std::max(1, qRound(glwin->height() * glwin->devicePixelRatio())); }

  void syncSize() {
    const int w = dw(), h = dh();
    if (window->GetSize()[0] != w || window->GetSize()[1] != h) interactor->UpdateSize(w, h);
  }

  void forward(QMouseEvent* e, unsigned long event) {
    const double r = q->devicePixelRatioF();
    const QPointF p = e->position();
    // VTK's y axis points up, Qt's down: FlipY uses the render window's (device) height.
    interactor->SetEventInformationFlipY(qRound(p.x() * r), qRound(p.y() * r),
                                         (e->modifiers() & Qt::ControlModifier) ? 1 : 0,
                                         (e->modifiers() & Qt::ShiftModifier) ? 1 : 0);
    interactor->InvokeEvent(event, e);
  }

  int drainGlErrors() {
    int n = 0;
    QOpenGLFunctions* gl = ctx->functions();
    for (int i = 0; i < 16; ++i) {
      const GLenum err = gl->glGetError();
      if (err == GL_NO_ERROR) break;
      if (qEnvironmentVariableIsSet("FACADELAB_GL_DEBUG")) qWarning("VtkView: GL error 0x%x", err);
      ++n;
    }
    return n;
  }

  // Our context current on the window (which gets its native surface if it has none yet), or
  // on an offscreen surface when `windowSurface` is false (teardown of a window already gone).
  bool makeContextCurrent(bool windowSurface = true) {
    if (!ctx) {
      if (contextFailed) return false;
      ctx = std::make_unique<QOpenGLContext>();
      ctx->setFormat(glwin->requestedFormat());
      if (!ctx->create()) {
        contextFailed = true;
        ctx.reset();
        qWarning("VtkView: cannot create an OpenGL context");
        return false;
      }
    }
    if (windowSurface) {
      if (!glwin->handle()) glwin->create();
      if (glwin->handle()) return ctx->makeCurrent(glwin);
    }
    if (!offscreen) {
      offscreen = std::make_unique<QOffscreenSurface>();
      offscreen->setFormat(ctx->format());
      offscreen->create();
    }
    return ctx->makeCurrent(offscreen.get());
  }

  void initialize();
  void teardown();
  // Renders one frame into the window's back buffer; `grab` (optional) gets a copy before the
  // swap. False when there is no context or surface.
  bool render(QImage* grab);
};

void VtkView::Impl::initialize() {
  interactor->UpdateSize(dw(), dh());
  // As QVTKRenderWindowAdapter: a context VTK does not own, initialised while current.
  window->SetForceMaximumHardwareLineWidth(1);
  // Multisampling: VTK's default is 8 samples in its render framebuffer. On a software
  // rasteriser (Mesa llvmpipe under Xvfb) that was the editor's frame-rate problem — measured
  // on the 50-building campus, 1280x800: see docs/benchmarks.md. Hardware keeps VTK's default;
  // FACADELAB_MSAA=N overrides.
  const auto* glRenderer = reinterpret_cast<const char*>(ctx->functions()->glGetString(GL_RENDERER));
  const QByteArray name = glRenderer ? QByteArray(glRenderer).toLower() : QByteArray();
  softwareGl = name.contains("llvmpipe") || name.contains("softpipe") || name.contains("swrast") ||
               name.contains("software");
  bool ok = false;
  const int forced = qEnvironmentVariableIntValue("FACADELAB_MSAA", &ok);
  if (ok) window->SetMultiSamples(std::max(0, forced));
  else if (softwareGl) window->SetMultiSamples(0);
  window->SetReadyForRendering(true);
  window->SetOwnContext(0);
  window->SetMapped(1);
  window->OpenGLInitContext();
  glErrors += drainGlErrors();
  initialized = true;
}

void VtkView::Impl::teardown() {
  if (!initialized) return;
  // Releases every GL resource (textures, buffers, VTK's framebuffers) on the current context.
  window->Finalize();
  window->SetReadyForRendering(false);
  initialized = false;
}

bool VtkView::Impl::render(QImage* grab) {
  if (inRender || !makeContextCurrent()) return false;
  if (!initialized) initialize();
  const auto t0 = std::chrono::steady_clock::now();
  inRender = true;
  syncSize();
  // Our context is VTK's alone, but Qt's helpers (and the blit below) change GL state behind
  // VTK's cache: reset it each frame.
  vtkOpenGLState* state = window->GetState();
  state->Reset();
  state->Push();
  state->vtkglDepthMask(GL_TRUE);
  state->vtkglDepthFunc(GL_LEQUAL);
  window->Render();
  state->Pop();
  QOpenGLExtraFunctions* gl = ctx->extraFunctions();
  const auto t1 = std::chrono::steady_clock::now();
  if (profile) gl->glFinish();  // the rasterisation, not only the submit
  const auto t2 = std::chrono::steady_clock::now();

  // VTK's display framebuffer -> the window's back buffer (no read-back, no composition).
  const int w = dw(), h = dh();
  const GLuint fb = ctx->defaultFramebufferObject();
  // (The window's draw buffer is GL_BACK: VTK never binds or changes framebuffer 0 here.)
  gl->glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fb);
  gl->glDisable(GL_SCISSOR_TEST);
  const int* src = window->GetRenderFramebuffer()->GetLastSize();
  window->BlitDisplayFramebuffer(0, 0, 0, src[0], src[1], 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  if (grab) {
    gl->glBindFramebuffer(GL_READ_FRAMEBUFFER, fb);
    if (fb == 0) gl->glReadBuffer(GL_BACK);
    QImage img(w, h, QImage::Format_RGBX8888);
    gl->glPixelStorei(GL_PACK_ALIGNMENT, 4);
    gl->glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, img.bits());
    // RGBX: the alpha channel (VTK's background alpha is 0) is ignored. GL rows go bottom-up.
    *grab = img.mirrored().convertToFormat(QImage::Format_RGB32);
  }
  const auto t3 = std::chrono::steady_clock::now();
  if (profile) gl->glFinish();
  glErrors += drainGlErrors();
  if (glwin->isExposed()) ctx->swapBuffers(glwin);
  inRender = false;
  ++frames;
  const auto t4 = std::chrono::steady_clock::now();
  lastMs = std::chrono::duration<double, std::milli>(t4 - t0).count();
  if (profile) {
    using Ms = std::chrono::duration<double, std::milli>;
    std::fprintf(stderr,
                 "[gl-profile] frame %d: Render() %.1f ms, finish %.1f ms, blit%s %.1f ms, swap %.1f ms, samples %d\n",
                 frames, Ms(t1 - t0).count(), Ms(t2 - t1).count(), grab ? " + read-back" : "",
                 Ms(t3 - t2).count(), Ms(t4 - t3).count(), window->GetMultiSamples());
  }
  Q_EMIT q->frameRendered();
  if (glwin->isExposed()) Q_EMIT q->frameSwapped();
  return true;
}

void VtkGlWindow::exposeEvent(QExposeEvent*) {
  if (isExposed()) view_->d_->render(nullptr);
}

bool VtkGlWindow::event(QEvent* e) {
  switch (e->type()) {
    case QEvent::UpdateRequest:
      updatePending = false;
      QWindow::event(e);
      if (isExposed()) view_->d_->render(nullptr);
      return true;
    case QEvent::MouseButtonPress:
    case QEvent::MouseButtonRelease:
    case QEvent::MouseMove:
    case QEvent::Wheel:
    case QEvent::KeyPress:
    case QEvent::KeyRelease:
      // The host widget handles input (QTest drives the widget; the window only receives it).
      QCoreApplication::sendEvent(view_, e);
      return true;
    case QEvent::PlatformSurface:
      // The native window goes (reparenting, hiding the top-level): the context stays, with
      // VTK's resources; it is made current on the next surface.
      if (static_cast<QPlatformSurfaceEvent*>(e)->surfaceEventType() ==
              QPlatformSurfaceEvent::SurfaceAboutToBeDestroyed &&
          view_->d_->ctx && QOpenGLContext::currentContext() == view_->d_->ctx.get())
        view_->d_->ctx->doneCurrent();
      break;
    default:
      break;
  }
  return QWindow::event(e);
}

VtkView::VtkView(QWidget* parent) : QWidget(parent), d_(std::make_unique<Impl>()) {
  d_->q = this;
  countVtkMessages();
  setFocusPolicy(Qt::StrongFocus);
  d_->glwin = new VtkGlWindow(this);
  d_->container = QWidget::createWindowContainer(d_->glwin, this);
  d_->container->setFocusPolicy(Qt::NoFocus);
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->addWidget(d_->container);

  auto& w = d_->window;
  w->SetReadyForRendering(false);
  // We blit VTK's frame into the window's back buffer ourselves (render()).
  w->SetFrameBlitModeToNoBlit();
  w->AddRenderer(d_->renderer);
  d_->renderer->SetBackground(0.93, 0.94, 0.96);
  d_->renderer->SetBackground2(0.62, 0.70, 0.80);
  d_->renderer->GradientBackgroundOn();

  // VTK asks for its context (texture uploads, Finalize, its own Render calls).
  d_->makeCurrent->SetClientData(d_.get());
  d_->makeCurrent->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    auto* d = static_cast<Impl*>(client);
    if (!d->ctx || QOpenGLContext::currentContext() != d->ctx.get()) d->makeContextCurrent();
  });
  d_->isCurrent->SetClientData(d_.get());
  d_->isCurrent->SetCallback([](vtkObject*, unsigned long, void* client, void* call) {
    auto* d = static_cast<Impl*>(client);
    *static_cast<bool*>(call) = d->ctx && QOpenGLContext::currentContext() == d->ctx.get();
  });
  // End of a VTK render that did not come from render() (someone called Render()): show it.
  d_->frame->SetClientData(this);
  d_->frame->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    auto* self = static_cast<VtkView*>(client);
    if (!self->d_->inRender) self->requestRender();
  });
  w->AddObserver(vtkCommand::WindowMakeCurrentEvent, d_->makeCurrent);
  w->AddObserver(vtkCommand::WindowIsCurrentEvent, d_->isCurrent);
  w->AddObserver(vtkCommand::WindowFrameEvent, d_->frame);

  d_->interactor->SetRenderWindow(w);
  d_->interactor->SetInteractorStyle(d_->style);
  // Renders happen in render() only: the interactor's render requests schedule one.
  d_->interactor->EnableRenderOff();
  d_->renderRequest->SetClientData(this);
  d_->renderRequest->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    static_cast<VtkView*>(client)->requestRender();
  });
  d_->interactor->AddObserver(vtkCommand::RenderEvent, d_->renderRequest);
  d_->interactor->Initialize();
}

VtkView::~VtkView() {
  d_->window->RemoveObserver(d_->frame);
  if (d_->ctx) {
    // The window's native surface may be gone already (the top-level closed first).
    const bool current = d_->makeContextCurrent(d_->glwin->handle() != nullptr);
    if (current) d_->teardown();
    // VTK's window goes while its context is current and our callbacks are alive.
    d_->interactor->SetRenderWindow(nullptr);
    d_->window->RemoveRenderer(d_->renderer);
    d_->window = nullptr;
    if (current) d_->ctx->doneCurrent();
  }
  // The container and the GL window it owns go now, while d_ lives: left to ~QWidget (after
  // d_ is destroyed), the window's SurfaceAboutToBeDestroyed event read the freed d_->ctx in
  // VtkGlWindow::event (ASan heap-use-after-free, UI tests under sanitizers).
  delete d_->container;
  d_->container = nullptr;
  d_->glwin = nullptr;
}

void* VtkView::rendererHandle() const { return d_->renderer.GetPointer(); }
int VtkView::framesRendered() const { return d_->frames; }
double VtkView::lastPaintMs() const { return d_->lastMs; }
bool VtkView::graphicsInitialized() const { return d_->initialized; }
int VtkView::glErrors() const { return d_->glErrors; }
int VtkView::vtkMessages() { return g_vtkMessages; }

QSurfaceFormat VtkView::defaultFormat() {
  QSurfaceFormat fmt;
  fmt.setRenderableType(QSurfaceFormat::OpenGL);
  fmt.setVersion(3, 2);
  fmt.setProfile(QSurfaceFormat::CoreProfile);
  fmt.setSwapBehavior(QSurfaceFormat::DoubleBuffer);
  fmt.setRedBufferSize(8);
  fmt.setGreenBufferSize(8);
  fmt.setBlueBufferSize(8);
  fmt.setAlphaBufferSize(8);
  fmt.setDepthBufferSize(24);
  fmt.setStencilBufferSize(8);
  fmt.setSamples(0);  // VTK's own framebuffers do any multisampling
  return fmt;
}

void VtkView::requestRender() {
  VtkGlWindow* w = d_->glwin;
  if (w->updatePending) return;
  w->updatePending = true;
  // Posted like QWidget::update(): the frame follows in this event-loop turn (QWindow's
  // requestUpdate() would wait for the platform's 5 ms update timer first).
  QCoreApplication::postEvent(w, new QEvent(QEvent::UpdateRequest), Qt::LowEventPriority);
}

void VtkView::resetCamera() {
  d_->renderer->ResetCamera();
  d_->renderer->ResetCameraClippingRange();
  requestRender();
}

QImage VtkView::screenshot() {
  QImage img;
  if (!d_->render(&img)) return {};
  d_->lastGrab = img;
  d_->lastGrabFrame = d_->frames;
  return img;
}

void VtkView::paintEvent(QPaintEvent*) {
  QPainter p(this);
  // Before the window's first frame there is nothing to show (and no reason to start GL here).
  if (d_->initialized && (d_->lastGrabFrame != d_->frames || d_->lastGrab.isNull())) (void)screenshot();
  if (d_->lastGrab.isNull()) {
    p.fillRect(rect(), QColor(237, 240, 245));
    return;
  }
  p.drawImage(rect(), d_->lastGrab);
}

void VtkView::mousePressEvent(QMouseEvent* e) {
  d_->clickCandidate = e->button() == Qt::LeftButton;
  d_->pressPos = e->position().toPoint();
  unsigned long ev = vtkCommand::LeftButtonPressEvent;
  if (e->button() == Qt::MiddleButton) ev = vtkCommand::MiddleButtonPressEvent;
  if (e->button() == Qt::RightButton) ev = vtkCommand::RightButtonPressEvent;
  d_->forward(e, ev);
}

void VtkView::mouseReleaseEvent(QMouseEvent* e) {
  unsigned long ev = vtkCommand::LeftButtonReleaseEvent;
  if (e->button() == Qt::MiddleButton) ev = vtkCommand::MiddleButtonReleaseEvent;
  if (e->button() == Qt::RightButton) ev = vtkCommand::RightButtonReleaseEvent;
  d_->forward(e, ev);
  const bool click = d_->clickCandidate && e->button() == Qt::LeftButton &&
                     (e->position().toPoint() - d_->pressPos).manhattanLength() <= 3;
  d_->clickCandidate = false;
  if (click) Q_EMIT clicked(e->position().toPoint());
}

void VtkView::mouseMoveEvent(QMouseEvent* e) {
  if (d_->clickCandidate && (e->position().toPoint() - d_->pressPos).manhattanLength() > 3)
    d_->clickCandidate = false;
  d_->forward(e, vtkCommand::MouseMoveEvent);
}

void VtkView::wheelEvent(QWheelEvent* e) {
  const double r = devicePixelRatioF();
  d_->interactor->SetEventInformationFlipY(qRound(e->position().x() * r),
                                           qRound(e->position().y() * r));
  if (e->angleDelta().y() != 0)
    d_->interactor->InvokeEvent(e->angleDelta().y() > 0 ? vtkCommand::MouseWheelForwardEvent
                                                        : vtkCommand::MouseWheelBackwardEvent,
                                e);
  e->accept();
}

void VtkView::keyPressEvent(QKeyEvent* e) {
  if (e->key() == Qt::Key_R && e->modifiers() == Qt::NoModifier) {
    resetCamera();
    return;
  }
  QWidget::keyPressEvent(e);
}

}  // namespace fl::ui
