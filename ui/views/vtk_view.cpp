#include "ui/views/vtk_view.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include <QKeyEvent>
#include <QMouseEvent>
#include <QOpenGLContext>
#include <QOpenGLExtraFunctions>
#include <QWheelEvent>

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

struct VtkView::Impl {
  VtkView* q = nullptr;
  vtkNew<vtkGenericOpenGLRenderWindow> window;
  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkGenericRenderWindowInteractor> interactor;
  vtkNew<vtkInteractorStyleTrackballCamera> style;
  vtkNew<vtkCallbackCommand> makeCurrent, isCurrent, frame, renderRequest;
  bool initialized = false;
  bool inPaint = false;
  int frames = 0;
  int glErrors = 0;
  double lastMs = 0.0;
  QMetaObject::Connection contextConnection;
  QPoint pressPos;
  bool clickCandidate = false;
  bool softwareGl = false;
  // FACADELAB_GL_PROFILE=1: glFinish after VTK's render and after the blit, per-stage times on
  // stderr (measurement only: the finishes serialise the pipeline).
  const bool profile = qEnvironmentVariableIsSet("FACADELAB_GL_PROFILE");

  int dw() const { return std::max(1, qRound(q->width() * q->devicePixelRatioF())); }
  int dh() const { return std::max(1, qRound(q->height() * q->devicePixelRatioF())); }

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
    QOpenGLFunctions* gl = q->context()->functions();
    for (int i = 0; i < 16; ++i) {
      const GLenum err = gl->glGetError();
      if (err == GL_NO_ERROR) break;
      if (qEnvironmentVariableIsSet("FACADELAB_GL_DEBUG")) qWarning("VtkView: GL error 0x%x", err);
      ++n;
    }
    return n;
  }
};

VtkView::VtkView(QWidget* parent) : QOpenGLWidget(parent), d_(std::make_unique<Impl>()) {
  d_->q = this;
  countVtkMessages();
  setFocusPolicy(Qt::StrongFocus);
  auto& w = d_->window;
  w->SetReadyForRendering(false);
  // Qt composes the widget: VTK renders into its own framebuffers and we blit (paintGL).
  w->SetFrameBlitModeToNoBlit();
  w->AddRenderer(d_->renderer);
  d_->renderer->SetBackground(0.93, 0.94, 0.96);
  d_->renderer->SetBackground2(0.62, 0.70, 0.80);
  d_->renderer->GradientBackgroundOn();

  // VTK asks for its context (texture uploads, Finalize, its own Render calls): make Qt's
  // context current on its own surface. QOpenGLWidget::makeCurrent() would also bind the
  // widget's FBO behind vtkOpenGLState's cache — the blank-render bug of the first attempt.
  d_->makeCurrent->SetClientData(this);
  d_->makeCurrent->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    auto* self = static_cast<VtkView*>(client);
    QOpenGLContext* ctx = self->context();
    if (ctx && QOpenGLContext::currentContext() != ctx) ctx->makeCurrent(ctx->surface());
  });
  d_->isCurrent->SetClientData(this);
  d_->isCurrent->SetCallback([](vtkObject*, unsigned long, void* client, void* call) {
    auto* self = static_cast<VtkView*>(client);
    *static_cast<bool*>(call) =
        self->context() != nullptr && QOpenGLContext::currentContext() == self->context();
  });
  // End of a VTK render that did not come from paintGL (someone called Render()): show it.
  d_->frame->SetClientData(this);
  d_->frame->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    auto* self = static_cast<VtkView*>(client);
    if (!self->d_->inPaint) self->update();
  });
  w->AddObserver(vtkCommand::WindowMakeCurrentEvent, d_->makeCurrent);
  w->AddObserver(vtkCommand::WindowIsCurrentEvent, d_->isCurrent);
  w->AddObserver(vtkCommand::WindowFrameEvent, d_->frame);

  d_->interactor->SetRenderWindow(w);
  d_->interactor->SetInteractorStyle(d_->style);
  // Renders happen in paintGL only: the interactor's render requests schedule a paint.
  d_->interactor->EnableRenderOff();
  d_->renderRequest->SetClientData(this);
  d_->renderRequest->SetCallback([](vtkObject*, unsigned long, void* client, void*) {
    static_cast<VtkView*>(client)->update();
  });
  d_->interactor->AddObserver(vtkCommand::RenderEvent, d_->renderRequest);
  d_->interactor->Initialize();
}

VtkView::~VtkView() {
  QObject::disconnect(d_->contextConnection);
  if (d_->initialized && context()) {
    makeCurrent();
    teardownGL();
    doneCurrent();
  }
}

void VtkView::teardownGL() {
  if (!d_->initialized) return;
  // Releases every GL resource (textures, buffers, VTK's framebuffers) on the current context.
  d_->window->Finalize();
  d_->window->SetReadyForRendering(false);
  d_->initialized = false;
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

void VtkView::resetCamera() {
  d_->renderer->ResetCamera();
  d_->renderer->ResetCameraClippingRange();
  update();
}

QImage VtkView::screenshot() {
  QImage img = grabFramebuffer();  // calls paintGL on the widget's framebuffer
  return img.convertToFormat(QImage::Format_RGB32);
}

void VtkView::initializeGL() {
  // Qt recreates the context when the widget moves to another top-level window: release VTK's
  // resources on the old one while it is still alive; the next initializeGL rebuilds them.
  QObject::disconnect(d_->contextConnection);
  d_->contextConnection = connect(context(), &QOpenGLContext::aboutToBeDestroyed, this, [this] {
    makeCurrent();
    teardownGL();
    doneCurrent();
  });
  auto& win = d_->window;
  d_->interactor->UpdateSize(d_->dw(), d_->dh());
  // As QVTKRenderWindowAdapter: a context VTK does not own, initialised while current.
  win->SetForceMaximumHardwareLineWidth(1);
  // Multisampling: VTK's default is 8 samples in its render framebuffer. On a software
  // rasteriser (Mesa llvmpipe under Xvfb) that was the editor's frame-rate problem — measured
  // on the 50-building campus, 1280x800: see docs/benchmarks.md. Hardware keeps VTK's default;
  // FACADELAB_MSAA=N overrides.
  {
    const auto* glRenderer = reinterpret_cast<const char*>(context()->functions()->glGetString(GL_RENDERER));
    const QByteArray name = glRenderer ? QByteArray(glRenderer).toLower() : QByteArray();
    d_->softwareGl = name.contains("llvmpipe") || name.contains("softpipe") || name.contains("swrast") ||
                     name.contains("software");
    bool ok = false;
    const int forced = qEnvironmentVariableIntValue("FACADELAB_MSAA", &ok);
    if (ok) win->SetMultiSamples(std::max(0, forced));
    else if (d_->softwareGl) win->SetMultiSamples(0);
  }
  win->SetReadyForRendering(true);
  win->SetOwnContext(0);
  win->SetMapped(1);
  win->OpenGLInitContext();
  d_->glErrors += d_->drainGlErrors();
  d_->initialized = true;
}

void VtkView::resizeGL(int, int) { d_->syncSize(); }

void VtkView::paintGL() {
  if (!d_->initialized) return;
  const auto t0 = std::chrono::steady_clock::now();
  d_->inPaint = true;
  d_->syncSize();
  auto& win = d_->window;
  // Qt (and other GL widgets sharing the context) changed GL state behind VTK's cache.
  vtkOpenGLState* state = win->GetState();
  state->Reset();
  state->Push();
  state->vtkglDepthMask(GL_TRUE);
  state->vtkglDepthFunc(GL_LEQUAL);  // Qt leaves GL_LESS
  win->Render();
  state->Pop();
  const auto t1 = std::chrono::steady_clock::now();
  if (d_->profile) context()->functions()->glFinish();  // the rasterisation, not only the submit
  const auto t2 = std::chrono::steady_clock::now();

  // VTK's display framebuffer -> the widget's framebuffer, then an opaque alpha channel (Qt
  // composes the widget premultiplied; VTK's background alpha is 0).
  QOpenGLExtraFunctions* gl = context()->extraFunctions();
  const int w = d_->dw(), h = d_->dh();
  gl->glBindFramebuffer(GL_DRAW_FRAMEBUFFER, defaultFramebufferObject());
  const GLenum attachment = GL_COLOR_ATTACHMENT0;
  gl->glDrawBuffers(1, &attachment);
  gl->glDisable(GL_SCISSOR_TEST);
  const int* src = win->GetRenderFramebuffer()->GetLastSize();
  win->BlitDisplayFramebuffer(0, 0, 0, src[0], src[1], 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  gl->glBindFramebuffer(GL_FRAMEBUFFER, defaultFramebufferObject());
  gl->glViewport(0, 0, w, h);
  gl->glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_TRUE);
  gl->glClearColor(0.f, 0.f, 0.f, 1.f);
  gl->glClear(GL_COLOR_BUFFER_BIT);
  gl->glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  if (d_->profile) gl->glFinish();
  d_->glErrors += d_->drainGlErrors();
  d_->inPaint = false;
  ++d_->frames;
  const auto t3 = std::chrono::steady_clock::now();
  d_->lastMs = std::chrono::duration<double, std::milli>(t3 - t0).count();
  if (d_->profile) {
    using Ms = std::chrono::duration<double, std::milli>;
    std::fprintf(stderr, "[gl-profile] paint %d: Render() %.1f ms, finish %.1f ms, blit %.1f ms, samples %d\n",
                 d_->frames, Ms(t1 - t0).count(), Ms(t2 - t1).count(), Ms(t3 - t2).count(),
                 win->GetMultiSamples());
  }
  Q_EMIT frameRendered();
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
  QOpenGLWidget::keyPressEvent(e);
}

}  // namespace fl::ui
