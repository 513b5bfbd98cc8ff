#include "ui/main_window.h"

#include <QActionGroup>
#include <QApplication>
#include <QCloseEvent>
#include <QCursor>
#include <QDir>
#include <QDockWidget>
#include <QDragEnterEvent>
#include <QDropEvent>
#include <QEventLoop>
#include <QFileDialog>
#include <QFileInfo>
#include <QLabel>
#include <QMenuBar>
#include <QMessageBox>
#include <QMimeData>
#include <QSettings>
#include <QStackedWidget>
#include <QStatusBar>
#include <QStyle>
#include <QTimer>
#include <QToolBar>
#include <QUndoGroup>

#include "facadelab_version.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/pipeline/mosaic_job.h"
#include "ui/commands/sequence_commands.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/project_session.h"
#include "ui/file_dialogs.h"
#include "ui/panels/app_dialogs.h"
#include "ui/panels/filmstrip.h"
#include "ui/panels/jobs_panel.h"
#include "ui/panels/layers_panel.h"
#include "ui/panels/log_panel.h"
#include "ui/panels/relink_dialog.h"
#include "ui/resources.h"
#include "ui/views/image_convert.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/facade_workspace.h"
#include "ui/workspaces/model_workspace.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/workspace.h"

namespace fl::ui {
namespace {

constexpr int kMaxRecent = 8;
constexpr int kThumbnailHeight = 96;

const QStringList& imageSuffixes() {
  static const QStringList s = {QStringLiteral("png"), QStringLiteral("jpg"), QStringLiteral("jpeg"),
                                QStringLiteral("tif"), QStringLiteral("tiff"), QStringLiteral("bmp"),
                                QStringLiteral("webp")};
  return s;
}

struct LoadedSequence {
  std::vector<cv::Mat> frames;
  QList<QImage> thumbnails;
};

struct LoadedImage {
  QImage image;
};

}  // namespace

MainWindow::Options MainWindow::optionsFromEnvironment(Options base) {
  const QByteArray r = qgetenv("FACADELAB_RECOVERY").toLower();
  if (r == "ask") base.recovery = RecoveryPolicy::Ask;
  if (r == "accept") base.recovery = RecoveryPolicy::Accept;
  if (r == "discard") base.recovery = RecoveryPolicy::Discard;
  if (r == "ignore") base.recovery = RecoveryPolicy::Ignore;
  // The user's preference first (Edit ▸ Preferences…), the environment over it (tests, scripts).
  base.autosaveIntervalMs = Preferences::load().autosaveMinutes * 60 * 1000;
  bool ok = false;
  const int ms = qEnvironmentVariableIntValue("FACADELAB_AUTOSAVE_MS", &ok);
  if (ok && ms > 0) base.autosaveIntervalMs = ms;
  return base;
}

MainWindow::MainWindow(Options options, QWidget* parent)
    : QMainWindow(parent),
      options_(options),
      session_(new ProjectSession(this)),
      runner_(new JobRunner(this)),
      autosaver_(new Autosaver(session_, this)) {
  initResources();
  setObjectName(QStringLiteral("MainWindow"));
  setWindowIcon(QIcon(QStringLiteral(":/icons/facadelab.svg")));
  setAcceptDrops(true);
  setDockNestingEnabled(true);
  autosaver_->setInterval(options_.autosaveIntervalMs);

  createWorkspaces();
  createActions();
  createDocks();
  createMenus();
  createStatusBar();

  connect(session_, &ProjectSession::modifiedChanged, this, &MainWindow::updateTitle);
  connect(session_, &ProjectSession::pathChanged, this, &MainWindow::updateTitle);
  connect(session_, &ProjectSession::loaded, this, &MainWindow::loadInputs);
  connect(session_->sequence(), &SequenceDocument::framesLoaded, this, &MainWindow::updateActions);
  connect(session_->sequence(), &SequenceDocument::framesReset, this, &MainWindow::updateActions);
  connect(session_->sequence(), &SequenceDocument::frameIncludedChanged, this, &MainWindow::updateActions);
  connect(session_->undoGroup(), &QUndoGroup::canUndoChanged, this, &MainWindow::updateUndoActions);
  connect(session_->undoGroup(), &QUndoGroup::canRedoChanged, this, &MainWindow::updateUndoActions);
  connect(session_->undoGroup(), &QUndoGroup::undoTextChanged, this, &MainWindow::updateUndoActions);
  connect(session_->undoGroup(), &QUndoGroup::redoTextChanged, this, &MainWindow::updateUndoActions);
  connect(session_->undoGroup(), &QUndoGroup::activeStackChanged, this, &MainWindow::updateUndoActions);
  for (Document* d : session_->documents()) {
    connect(d, &Document::lockedChanged, this, &MainWindow::updateUndoActions);
  }
  connect(runner_, &JobRunner::busyChanged, this, &MainWindow::updateActions);
  connect(runner_, &JobRunner::finished, this, &MainWindow::onJobFinished);
  connect(runner_, &JobRunner::logMessage, log_, &LogPanel::append);
  connect(runner_, &JobRunner::started, this,
          [this](const QString& title) { logInfo(tr("%1 started").arg(title)); });
  connect(runner_, &JobRunner::previewChanged, this, [this](const QImage& img, const QString& label) {
    for (Workspace* w : std::as_const(workspaces_)) {
      if (w->document() == runner_->target()) w->view()->setPreview(img, label);
    }
  });
  connect(autosaver_, &Autosaver::autosaved, this, [this](const QString& file) {
    statusBar()->showMessage(tr("Autosaved to %1").arg(QDir::toNativeSeparators(file)), 3000);
  });
  connect(autosaver_, &Autosaver::failed, this,
          [this](const QString& m) { log_->append(LogPanel::Warning, tr("autosave failed: %1").arg(m)); });

  resize(1280, 800);
  if (options_.restoreSettings) readSettings();
  setWorkspace(QStringLiteral("sequence"));
  if (options_.restoreSettings) {
    const QString ws = QSettings().value(QStringLiteral("workspace")).toString();
    if (workspace(ws)) setWorkspace(ws);
  }
  updateTitle();
  updateActions();
  updateUndoActions();
  updateRecentMenu();
  logInfo(tr("facadelab %1 ready").arg(QStringLiteral(FACADELAB_VERSION)));
}

MainWindow::~MainWindow() {
  // Not a clean exit by itself: the autosave stays (a crash looks the same from outside).
  queue_.clear();
  runner_->cancel();
  // The documents die with their children after this destructor body: keep their last
  // signals (undo stacks leaving the group) away from this half-destroyed window.
  session_->undoGroup()->disconnect(this);
  for (Document* d : session_->documents()) d->disconnect(this);
  session_->disconnect(this);
  runner_->disconnect(this);
}

void MainWindow::createWorkspaces() {
  stack_ = new QStackedWidget(this);
  stack_->setObjectName(QStringLiteral("workspaces"));
  auto* aerial = new AerialWorkspace(session_->aerial(), stack_);
  sequenceWs_ = new SequenceWorkspace(session_->sequence(), stack_);
  auto* facade = new FacadeWorkspace(session_->facade(), stack_);
  auto* model = new ModelWorkspace(session_, stack_);
  workspaces_ = {aerial, sequenceWs_, facade, model};
  for (Workspace* w : std::as_const(workspaces_)) {
    w->setHost(this);
    stack_->addWidget(w);
    w->view()->setAcceptDrops(false);  // drops go to the window
    connect(w, &Workspace::toolHintChanged, this, [this, w]() {
      if (w == currentWorkspace()) toolHintLabel_->setText(w->toolHint());
    });
    connect(w, &Workspace::toolFeedback, this, [this](const QString& m) { statusBar()->showMessage(m, 6000); });
    connect(w->view(), &ImageView::cursorMoved, this,
            [this](const QPointF& p, bool inside, const QColor& c, const QString& layer) {
              if (!inside) {
                cursorLabel_->setText(tr("—"));
                pixelLabel_->clear();
                return;
              }
              cursorLabel_->setText(tr("x %1  y %2").arg(qFloor(p.x())).arg(qFloor(p.y())));
              pixelLabel_->setText(c.isValid() ? tr("RGB %1 %2 %3 (%4)")
                                                     .arg(c.red())
                                                     .arg(c.green())
                                                     .arg(c.blue())
                                                     .arg(layer)
                                               : QString());
            });
    connect(w->view(), &ImageView::zoomChanged, this, [this, w](double z) {
      if (w == currentWorkspace()) zoomLabel_->setText(QStringLiteral("%1 %").arg(qRound(z * 100)));
    });
  }
  setCentralWidget(stack_);
}

void MainWindow::createDocks() {
  auto dock = [this](const QString& name, const QString& title, QWidget* w, Qt::DockWidgetArea area) {
    auto* d = new QDockWidget(title, this);
    d->setObjectName(name);
    d->setWidget(w);
    addDockWidget(area, d);
    return d;
  };
  layers_ = new LayersPanel(this);
  dock(QStringLiteral("layersDock"), tr("Layers"), layers_, Qt::RightDockWidgetArea);
  optionsStack_ = new QStackedWidget(this);
  for (Workspace* w : std::as_const(workspaces_)) {
    optionsStack_->addWidget(w->optionsWidget());  // the stack shows only the current one
  }
  dock(QStringLiteral("optionsDock"), tr("Options"), optionsStack_, Qt::RightDockWidgetArea);
  jobs_ = new JobsPanel(runner_, this);
  QDockWidget* jobsDock = dock(QStringLiteral("jobsDock"), tr("Jobs"), jobs_, Qt::BottomDockWidgetArea);
  log_ = new LogPanel(this);
  QDockWidget* logDock = dock(QStringLiteral("logDock"), tr("Log"), log_, Qt::BottomDockWidgetArea);
  splitDockWidget(jobsDock, logDock, Qt::Horizontal);
  resizeDocks({jobsDock}, {150}, Qt::Vertical);
  resizeDocks({findChild<QDockWidget*>(QStringLiteral("layersDock"))}, {300}, Qt::Horizontal);
}

void MainWindow::createStatusBar() {
  jobProgress_ = new JobProgressWidget(runner_, this);
  cursorLabel_ = new QLabel(tr("—"), this);
  cursorLabel_->setObjectName(QStringLiteral("cursorLabel"));
  cursorLabel_->setMinimumWidth(fontMetrics().horizontalAdvance(QStringLiteral("x 00000  y 00000")));
  pixelLabel_ = new QLabel(this);
  pixelLabel_->setObjectName(QStringLiteral("pixelLabel"));
  pixelLabel_->setMinimumWidth(fontMetrics().horizontalAdvance(QStringLiteral("RGB 255 255 255 (Median)")));
  zoomLabel_ = new QLabel(QStringLiteral("100 %"), this);
  // The active tool's instruction (left, stretching): temporary messages (a tool's feedback on a
  // gesture that did nothing, "Saved …") cover it for a few seconds, then it shows again.
  toolHintLabel_ = new QLabel(this);
  toolHintLabel_->setObjectName(QStringLiteral("toolHint"));
  toolHintLabel_->setTextFormat(Qt::PlainText);
  toolHintLabel_->setMinimumWidth(80);
  statusBar()->addWidget(toolHintLabel_, 1);
  statusBar()->addPermanentWidget(jobProgress_);
  statusBar()->addPermanentWidget(cursorLabel_);
  statusBar()->addPermanentWidget(pixelLabel_);
  statusBar()->addPermanentWidget(zoomLabel_);
  if (currentWorkspace()) toolHintLabel_->setText(currentWorkspace()->toolHint());
  statusBar()->showMessage(tr("Ready"), 2000);
}

QString MainWindow::cursorText() const { return cursorLabel_->text(); }
QString MainWindow::pixelText() const { return pixelLabel_->text(); }

void MainWindow::readSettings() {
  QSettings s;
  const QByteArray geometry = s.value(QStringLiteral("window/geometry")).toByteArray();
  if (!geometry.isEmpty()) restoreGeometry(geometry);
  const QByteArray state = s.value(QStringLiteral("window/state")).toByteArray();
  if (!state.isEmpty()) restoreState(state);
}

void MainWindow::writeSettings() const {
  QSettings s;
  s.setValue(QStringLiteral("window/geometry"), saveGeometry());
  s.setValue(QStringLiteral("window/state"), saveState());
  s.setValue(QStringLiteral("workspace"), currentWorkspaceId());
}

QStringList MainWindow::recentFiles() const {
  return QSettings().value(QStringLiteral("recentFiles")).toStringList();
}

void MainWindow::addRecentFile(const QString& file) {
  QStringList files = recentFiles();
  const QString abs = QFileInfo(file).absoluteFilePath();
  files.removeAll(abs);
  files.prepend(abs);
  while (files.size() > kMaxRecent) files.removeLast();
  QSettings().setValue(QStringLiteral("recentFiles"), files);
  updateRecentMenu();
}

void MainWindow::updateRecentMenu() {
  recentMenu_->clear();
  const QStringList files = recentFiles();
  for (const QString& f : files) {
    QAction* a = recentMenu_->addAction(QDir::toNativeSeparators(f));
    connect(a, &QAction::triggered, this, [this, f]() { openPath(f); });
  }
  if (!files.isEmpty()) {
    recentMenu_->addSeparator();
    recentMenu_->addAction(tr("Clear List"), this, [this]() {
      QSettings().remove(QStringLiteral("recentFiles"));
      updateRecentMenu();
    });
  }
  recentMenu_->setEnabled(!files.isEmpty());
}

void MainWindow::updateTitle() {
  setWindowTitle(tr("%1[*] — facadelab").arg(session_->displayName()));
  setWindowModified(session_->isModified());
}

void MainWindow::updateActions() {
  const SequenceDocument* seq = session_->sequence();
  const bool busy = runner_->isBusy();
  action(QStringLiteral("runMosaic"))->setEnabled(!busy && seq->isLoaded() && seq->includedCount() >= 2);
  action(QStringLiteral("cancelJob"))->setEnabled(busy);
}

void MainWindow::updateUndoActions() {
  QUndoGroup* g = session_->undoGroup();
  const Document* doc = currentWorkspace() ? currentWorkspace()->document() : nullptr;
  const bool locked = doc && doc->isLocked();  // a job will write this document
  QAction* undo = action(QStringLiteral("undo"));
  QAction* redo = action(QStringLiteral("redo"));
  undo->setEnabled(!locked && g->canUndo());
  redo->setEnabled(!locked && g->canRedo());
  undo->setText(g->canUndo() ? tr("&Undo %1").arg(g->undoText()) : tr("&Undo"));
  redo->setText(g->canRedo() ? tr("&Redo %1").arg(g->redoText()) : tr("&Redo"));
}

void MainWindow::setWorkspace(const QString& id) {
  Workspace* w = workspace(id);
  if (!w) return;
  stack_->setCurrentWidget(w);
  optionsStack_->setCurrentWidget(w->optionsWidget());
  layers_->setDocument(w->document());
  session_->undoGroup()->setActiveStack(w->document()->undoStack());
  if (QAction* a = action(QStringLiteral("workspace.") + id)) a->setChecked(true);
  clearStaleModeHover();
  if (toolHintLabel_) toolHintLabel_->setText(w->toolHint());
  zoomLabel_->setText(QStringLiteral("%1 %").arg(qRound(w->view()->zoom() * 100)));
  updateUndoActions();
}

void MainWindow::clearStaleModeHover() {
  // A mode button kept its hover frame next to the checked one when Qt missed the pointer's
  // leave (seen after Facade work: the 3D view's native GL window takes crossing events). After
  // a switch only the button the pointer is really over may look hovered.
  auto* bar = findChild<QToolBar*>(QStringLiteral("modeBar"));
  if (!bar || !workspaceGroup_) return;
  const QPoint pointer = QCursor::pos();
  for (QAction* a : workspaceGroup_->actions()) {
    QWidget* b = bar->widgetForAction(a);
    if (!b || !b->testAttribute(Qt::WA_UnderMouse) || b->rect().contains(b->mapFromGlobal(pointer))) continue;
    b->setAttribute(Qt::WA_UnderMouse, false);
    b->update();
  }
}

QString MainWindow::currentWorkspaceId() const {
  return currentWorkspace() ? currentWorkspace()->id() : QString();
}

Workspace* MainWindow::workspace(const QString& id) const {
  for (Workspace* w : workspaces_) {
    if (w->id() == id) return w;
  }
  return nullptr;
}

Workspace* MainWindow::currentWorkspace() const {
  return stack_ ? qobject_cast<Workspace*>(stack_->currentWidget()) : nullptr;
}

void MainWindow::logInfo(const QString& message) { log_->append(LogPanel::Info, message); }

void MainWindow::reportError(const QString& title, const QString& message) {
  lastError_ = message;
  log_->append(LogPanel::Error, QStringLiteral("%1: %2").arg(title, message));
  statusBar()->showMessage(QStringLiteral("%1: %2").arg(title, message), 15000);
  if (options_.interactive) {
    auto* box = new QMessageBox(QMessageBox::Critical, title, message, QMessageBox::Ok, this);
    box->setAttribute(Qt::WA_DeleteOnClose);
    box->open();  // window-modal, does not block the event loop
  }
}

bool MainWindow::maybeSave() {
  if (!session_->isModified() || !options_.interactive) return true;
  const auto answer = QMessageBox::warning(
      this, tr("Unsaved changes"),
      tr("%1 has unsaved changes. Save them?").arg(session_->displayName()),
      QMessageBox::Save | QMessageBox::Discard | QMessageBox::Cancel, QMessageBox::Save);
  if (answer == QMessageBox::Cancel) return false;
  if (answer == QMessageBox::Save) return saveProject();
  return true;
}

bool MainWindow::askRecovery(const QString& projectPath, const QString& autosave) {
  switch (options_.recovery) {
    case RecoveryPolicy::Accept:
      return true;
    case RecoveryPolicy::Discard:
      QFile::remove(autosave);
      return false;
    case RecoveryPolicy::Ignore:
      return false;
    case RecoveryPolicy::Ask:
      break;
  }
  if (!options_.interactive) return false;
  const QString name = projectPath.isEmpty() ? tr("an untitled project") : QFileInfo(projectPath).fileName();
  const auto answer = QMessageBox::question(
      this, tr("Recover unsaved changes?"),
      tr("facadelab did not exit cleanly while editing %1. An autosave from %2 holds changes "
         "that were not saved.\n\nRecover them?")
          .arg(name, QFileInfo(autosave).lastModified().toString()),
      QMessageBox::Yes | QMessageBox::No | QMessageBox::Discard, QMessageBox::Yes);
  if (answer == QMessageBox::Discard) QFile::remove(autosave);
  return answer == QMessageBox::Yes;
}

bool MainWindow::openPath(const QString& path) {
  const QFileInfo fi(path);
  if (fi.isDir()) return openSequenceFolder(path);
  if (fi.suffix().compare(QStringLiteral("facadelab"), Qt::CaseInsensitive) == 0) return openProject(path);
  if (imageSuffixes().contains(fi.suffix().toLower())) return openImage(path);
  if (!fi.exists()) {
    reportError(tr("Cannot open"), tr("%1: no such file or folder").arg(path));
    return false;
  }
  reportError(tr("Cannot open"),
              tr("%1: not a project (.facadelab), a folder of frames or an image").arg(path));
  return false;
}

bool MainWindow::openPaths(const QStringList& paths) {
  if (paths.isEmpty()) return false;
  if (paths.size() == 1) return openPath(paths.front());
  // Several images are the frames of a facade walk (ch. 4): one Sequence of exactly them.
  QString folder;
  QStringList names;
  for (const QString& p : paths) {
    const QFileInfo fi(p);
    if (!fi.isFile() || !imageSuffixes().contains(fi.suffix().toLower())) {
      reportError(tr("Cannot open %1 items").arg(paths.size()),
                  tr("%1: several items open together only as images (the frames of one sequence); drop a "
                     "project or a folder on its own").arg(fi.fileName()));
      return false;
    }
    if (folder.isEmpty()) folder = fi.absolutePath();
    if (fi.absolutePath() != folder) {
      reportError(tr("Cannot open %1 images").arg(paths.size()),
                  tr("The images come from different folders (%1, %2): the frames of a sequence are one "
                     "folder's images. Put them in one folder, or drop one image to open it in Facade.")
                      .arg(folder, fi.absolutePath()));
      return false;
    }
    names << fi.fileName();
  }
  std::vector<std::filesystem::path> files;
  try {
    files = fl::io::listImageFiles(folder.toStdString());
  } catch (const std::exception& e) {
    reportError(tr("Cannot open folder"), QString::fromStdString(e.what()));
    return false;
  }
  QStringList excluded;
  for (const auto& f : files) {
    const QString n = QString::fromStdString(f.filename().string());
    if (!names.contains(n)) excluded << n;
  }
  if (runner_->isBusy() && runner_->target() == session_->sequence()) {
    runner_->cancel();
    runner_->waitForIdle(5000);
  }
  session_->sequence()->setSource(folder.toStdString(), files, excluded);
  logInfo(tr("opened %1 images of %2 as a sequence (%3 other image(s) of the folder left out)")
              .arg(names.size())
              .arg(folder)
              .arg(excluded.size()));
  setWorkspace(QStringLiteral("sequence"));
  enqueueJob([this]() { return startSequenceLoad(); });
  return true;
}

bool MainWindow::openProject(const QString& file) {
  if (!maybeSave()) return false;
  const QString abs = QFileInfo(file).absoluteFilePath();
  const QString autosave = Autosaver::recoverableFor(abs);
  queue_.clear();
  runner_->cancel();
  runner_->waitForIdle(5000);
  try {
    if (!autosave.isEmpty() && askRecovery(abs, autosave)) {
      session_->recover(autosave, abs);
      logInfo(tr("recovered unsaved changes of %1 from %2").arg(abs, autosave));
      statusBar()->showMessage(tr("Recovered unsaved changes from the autosave"), 5000);
    } else {
      session_->load(abs);
      logInfo(tr("opened %1").arg(abs));
    }
  } catch (const std::exception& e) {
    reportError(tr("Cannot open project"), QString::fromStdString(e.what()));
    return false;
  }
  addRecentFile(abs);
  setFallbackFileDialogFolder(QFileInfo(abs).absolutePath());  // dialogs start beside the project
  const QList<MissingInput> missing = findMissingInputs(session_->snapshot());
  if (!missing.isEmpty()) {
    reportError(tr("Inputs not found"),
                tr("%n input(s) of %1 are not where the project says; use File ▸ Relink Inputs… to "
                   "choose where they are now (the project file is unchanged until you save):\n%2",
                   nullptr, static_cast<int>(missing.size()))
                    .arg(QFileInfo(abs).fileName(), describeMissing(missing)));
  } else if (!session_->sequence()->sourceProblem().isEmpty()) {
    reportError(tr("Sequence input not found"), session_->sequence()->sourceProblem());
  }
  if (session_->sequence()->hasSource()) setWorkspace(QStringLiteral("sequence"));
  else if (!session_->facade()->imagePath().empty()) setWorkspace(QStringLiteral("facade"));
  return true;
}

void MainWindow::checkUntitledRecovery() {
  const QString autosave = Autosaver::recoverableFor({});
  if (autosave.isEmpty() || !askRecovery({}, autosave)) return;
  try {
    session_->recover(autosave, {});
    logInfo(tr("recovered an untitled project from %1").arg(autosave));
  } catch (const std::exception& e) {
    reportError(tr("Cannot recover"), QString::fromStdString(e.what()));
  }
}

bool MainWindow::openSequenceFolder(const QString& folder) {
  std::vector<std::filesystem::path> files;
  try {
    files = fl::io::listImageFiles(QFileInfo(folder).absoluteFilePath().toStdString());
  } catch (const std::exception& e) {
    reportError(tr("Cannot open folder"), QString::fromStdString(e.what()));
    return false;
  }
  if (runner_->isBusy() && runner_->target() == session_->sequence()) {
    runner_->cancel();
    runner_->waitForIdle(5000);
  }
  session_->sequence()->setSource(QFileInfo(folder).absoluteFilePath().toStdString(), files);
  logInfo(tr("opened sequence %1 (%2 frames)").arg(folder).arg(files.size()));
  setWorkspace(QStringLiteral("sequence"));
  enqueueJob([this]() { return startSequenceLoad(); });
  return true;
}

namespace {

// The hand edits of a lattice (§5.3's corrections: pinned and removed edges, added, deleted and
// moved nodes).
std::size_t handEdits(const fl::lattice::LatticeConstraints& c) {
  return c.pinned.size() + c.forbidden.size() + c.added_nodes.size() + c.edited_quads.size() +
         c.deleted_nodes.size();
}

}  // namespace

bool MainWindow::replaceFacadeImage(const FacadeDocument& facade, const QFileInfo& image) {
  // The lattice belongs to its image: a new image (even the same file again) starts without it.
  // Opening the same image again keeps the work unless the user says to reload it; another image
  // asks first when the lattice holds hand edits. Without dialogs (tests, scripts) the same image
  // is kept and another one opened.
  const bool same = QFileInfo(QString::fromStdString(facade.imagePath().string())) == image;
  const std::size_t edits = handEdits(facade.lattice().constraints);
  if (!same && edits == 0) return true;
  if (same && facade.lattice().empty()) return true;
  const QString work = edits > 0 ? tr("its lattice with %n hand edit(s)", nullptr, static_cast<int>(edits))
                                 : tr("its lattice");
  if (!options_.interactive) {
    if (same) logInfo(tr("%1 is open already: kept with %2 (nothing reloaded)").arg(image.fileName(), work));
    return !same;
  }
  const QString question =
      same ? tr("%1 is open already. Reload it? That drops %2.").arg(image.fileName(), work)
           : tr("Open %1? That drops %2 of %3 (save the project to keep them).")
                 .arg(image.fileName(), work, QString::fromStdString(facade.imagePath().filename().string()));
  const auto answer = QMessageBox::question(this, same ? tr("Reload image?") : tr("Open another image?"), question,
                                            QMessageBox::Yes | QMessageBox::No, QMessageBox::No);
  return answer == QMessageBox::Yes;
}

bool MainWindow::openImage(const QString& file, const QString& ws) {
  auto* doc = qobject_cast<ImageDocument*>(workspace(ws) ? workspace(ws)->document() : nullptr);
  if (!doc) return false;
  const QFileInfo fi(file);
  if (!fi.isFile()) {
    reportError(tr("Cannot open image"), tr("%1: no such file").arg(file));
    return false;
  }
  if (auto* facade = qobject_cast<FacadeDocument*>(doc); facade && !replaceFacadeImage(*facade, fi)) {
    setWorkspace(ws);
    return QFileInfo(QString::fromStdString(facade->imagePath().string())) == fi;
  }
  doc->setImage(fi.absoluteFilePath().toStdString(), {});
  setWorkspace(ws);
  enqueueJob([this, ws]() { return startImageLoad(ws); });
  return true;
}

void MainWindow::loadInputs() {
  ++loadGeneration_;
  // Missing inputs are reported by openProject and wait for File ▸ Relink Inputs….
  QStringList missing;
  for (const MissingInput& m : findMissingInputs(session_->snapshot())) missing << m.key;
  if (session_->sequence()->hasSource() && !missing.contains(QStringLiteral("sequence")))
    enqueueJob([this]() { return startSequenceLoad(); });
  for (const QString& ws : {QStringLiteral("facade"), QStringLiteral("aerial")}) {
    auto* doc = qobject_cast<ImageDocument*>(workspace(ws)->document());
    if (!doc->imagePath().empty() && !missing.contains(ws))
      enqueueJob([this, ws]() { return startImageLoad(ws); });
  }
}

bool MainWindow::relinkInputs() {
  const fl::io::Project project = session_->snapshot();
  const QList<MissingInput> missing = findMissingInputs(project);
  if (missing.isEmpty()) {
    logInfo(tr("relink: every input of the project is where it says"));
    statusBar()->showMessage(tr("All inputs found — nothing to relink"), 5000);
    return false;
  }
  auto* dialog = new RelinkDialog(project, missing, this);
  dialog->setAttribute(Qt::WA_DeleteOnClose);
  connect(dialog, &QDialog::accepted, this, [this, dialog]() {
    queue_.clear();
    runner_->cancel();
    runner_->waitForIdle(5000);
    session_->relink(dialog->result());
    const int left = static_cast<int>(findMissingInputs(session_->snapshot()).size());
    logInfo(tr("relinked inputs (%1 still missing); save to keep the new paths").arg(left));
    statusBar()->showMessage(tr("Inputs relinked — save the project to keep the new paths"), 5000);
  });
  dialog->open();  // window-modal, does not block the event loop
  return true;
}

void MainWindow::enqueueJob(std::function<bool()> start) {
  queue_.push_back(std::move(start));
  pumpJobs();
}

void MainWindow::pumpJobs() {
  while (!runner_->isBusy() && !queue_.empty()) {
    auto next = std::move(queue_.front());
    queue_.pop_front();
    next();
  }
}

bool MainWindow::waitForJobs(int timeoutMs) {
  QElapsedTimer t;
  t.start();
  while (runner_->isBusy() || !queue_.empty()) {
    const int left = timeoutMs - static_cast<int>(t.elapsed());
    if (left <= 0) return false;
    runner_->waitForIdle(left);
    QCoreApplication::processEvents();
  }
  return true;
}

bool MainWindow::startSequenceLoad() {
  SequenceDocument* doc = session_->sequence();
  if (!doc->hasSource()) return false;
  std::vector<std::filesystem::path> files;
  for (int i = 0; i < doc->frameCount(); ++i) files.push_back(doc->frame(i).path);
  const int generation = ++loadGeneration_;
  QPointer<SequenceDocument> target(doc);
  return runner_->start<LoadedSequence>(
      tr("Load frames"), doc,
      [files](const fl::JobContext& ctx) {
        ctx.setProgress(0.0, "reading frames");
        fl::io::SequenceSource src;
        src.kind = fl::io::SequenceSource::Kind::Files;
        src.files = files;
        fl::io::ImageSequence seq = fl::io::loadSequence(src);
        LoadedSequence out;
        for (size_t i = 0; i < seq.frames.size(); ++i) {
          ctx.throwIfCancelled();
          out.thumbnails.push_back(toThumbnail(seq.frames[i], kThumbnailHeight));
          ctx.setProgress(0.5 + 0.5 * static_cast<double>(i + 1) / seq.frames.size(), "thumbnails");
        }
        out.frames = std::move(seq.frames);
        return out;
      },
      [this, target, generation](LoadedSequence&& loaded) {
        if (!target || generation != loadGeneration_) return;  // a newer input replaced it
        target->setLoadedFrames(std::move(loaded.frames), loaded.thumbnails);
        sequenceWs_->view()->fitToWindow();
        logInfo(tr("loaded %1 frames").arg(target->frameCount()));
      });
}

bool MainWindow::startImageLoad(const QString& ws) {
  // The Aerial workspace reads maps through GDAL (GeoTIFF, 16-bit bands, overviews).
  if (auto* aerial = qobject_cast<AerialWorkspace*>(workspace(ws))) return aerial->startMapLoad();
  auto* doc = qobject_cast<ImageDocument*>(workspace(ws)->document());
  if (!doc || doc->imagePath().empty()) return false;
  const std::filesystem::path path = doc->imagePath();
  QPointer<ImageDocument> target(doc);
  return runner_->start<LoadedImage>(
      tr("Load image"), doc,
      [path](const fl::JobContext& ctx) {
        ctx.setProgress(0.0, "reading " + path.filename().string());
        return LoadedImage{toQImage(fl::io::loadImage(path))};
      },
      [this, target, path, ws](LoadedImage&& loaded) {
        if (!target || target->imagePath() != path) return;
        target->setPixels(loaded.image);  // the input was already recorded: not an edit
        workspace(ws)->view()->fitToWindow();
      });
}

bool MainWindow::runMosaic() {
  SequenceDocument* doc = session_->sequence();
  if (runner_->isBusy() || !doc->isLoaded()) return false;
  const fl::pipeline::MosaicJobOptions options = doc->mosaicOptions();
  try {
    options.Check();
  } catch (const std::exception& e) {
    reportError(tr("Mosaic options"), QString::fromStdString(e.what()));
    return false;
  }
  // The snapshot: the included frames (shared, immutable pixels) and their names.
  std::vector<cv::Mat> frames;
  std::vector<std::string> names;
  for (int i = 0; i < doc->frameCount(); ++i) {
    if (!doc->frame(i).included) continue;
    frames.push_back(doc->images()[static_cast<size_t>(i)]);
    names.push_back(doc->frame(i).name.toStdString());
  }
  if (frames.size() < 2) {
    reportError(tr("Mosaic"), tr("at least 2 frames must be included (%1 are)").arg(frames.size()));
    return false;
  }
  setWorkspace(QStringLiteral("sequence"));
  using Data = std::shared_ptr<const MosaicData>;
  QPointer<SequenceDocument> target(doc);
  return runner_->startCommand<Data>(
      tr("Mosaic"), doc,
      [frames, names, options](const fl::JobContext& ctx) -> Data {
        auto data = std::make_shared<MosaicData>();
        data->result = fl::pipeline::runMosaicJob(frames, names, options, ctx.sub(0.0, 0.95));
        ctx.setProgress(0.95, "display images");
        const auto& r = data->result;
        // Frames the job dropped are not in the result: name the registered ones.
        for (const auto& f : r.frames) data->frameNames << QString::fromStdString(f.name);
        data->median = toQImage(r.median);
        data->mad = toHeatImage(r.mad_vis.empty() ? r.mad : r.mad_vis);
        data->mask = toMaskOverlay(r.mask, QColor(255, 48, 48, 190));
        data->coverage = toHeatImage(r.coverage);
        ctx.setProgress(1.0, "done");
        return data;
      },
      [target](Data&& data) -> QUndoCommand* { return new ApplyMosaicCommand(target, std::move(data)); });
}

void MainWindow::onJobFinished(JobRunner::Outcome outcome, const QString& message, double seconds) {
  for (Workspace* w : std::as_const(workspaces_)) w->view()->clearPreview();
  const QString title = runner_->title();
  switch (outcome) {
    case JobRunner::Outcome::Succeeded:
      logInfo(tr("%1 done in %2").arg(title, formatDuration(seconds)));
      statusBar()->showMessage(tr("%1 done in %2").arg(title, formatDuration(seconds)), 5000);
      break;
    case JobRunner::Outcome::Cancelled:
      logInfo(tr("%1 cancelled after %2 (stopped %3 ms after Cancel)")
                  .arg(title, formatDuration(seconds))
                  .arg(runner_->lastCancelLatencyMs(), 0, 'f', 1));
      statusBar()->showMessage(tr("%1 cancelled — nothing changed").arg(title), 5000);
      break;
    case JobRunner::Outcome::Failed:
      reportError(tr("%1 failed").arg(title), message);
      break;
  }
  // Let the runner finish its bookkeeping before the next queued job starts.
  QTimer::singleShot(0, this, &MainWindow::pumpJobs);
}

bool MainWindow::saveProject() {
  if (session_->path().isEmpty()) {
    if (!options_.interactive) return false;
    const QString f = chooseSaveFile(this, tr("Save project"), QString(), tr("facadelab projects (*.facadelab)"));
    if (f.isEmpty()) return false;
    return saveProjectAs(f.endsWith(QStringLiteral(".facadelab")) ? f : f + QStringLiteral(".facadelab"));
  }
  return saveProjectAs(session_->path());
}

bool MainWindow::saveProjectAs(const QString& file) {
  const QString oldPath = session_->path();
  try {
    session_->save(file);
  } catch (const std::exception& e) {
    reportError(tr("Cannot save project"), QString::fromStdString(e.what()));
    return false;
  }
  // The project file now holds everything: no autosave of the old or the new path is needed.
  Autosaver::removeFor(oldPath);
  autosaver_->removeCurrent();
  addRecentFile(session_->path());
  setFallbackFileDialogFolder(QFileInfo(session_->path()).absolutePath());
  logInfo(tr("saved %1").arg(session_->path()));
  statusBar()->showMessage(tr("Saved %1").arg(QDir::toNativeSeparators(session_->path())), 3000);
  return true;
}

void MainWindow::newProject() {
  if (!maybeSave()) return;
  queue_.clear();
  runner_->cancel();
  runner_->waitForIdle(5000);
  autosaver_->removeCurrent();
  session_->reset();
  logInfo(tr("new project"));
}

void MainWindow::closeEvent(QCloseEvent* event) {
  if (!maybeSave()) {
    event->ignore();
    return;
  }
  queue_.clear();
  runner_->cancel();
  runner_->waitForIdle(5000);
  autosaver_->removeCurrent();  // a clean exit leaves no autosave behind
  if (options_.restoreSettings) writeSettings();
  event->accept();
}

void MainWindow::dragEnterEvent(QDragEnterEvent* event) {
  if (!event->mimeData()->hasUrls()) return;
  for (const QUrl& url : event->mimeData()->urls()) {
    if (!url.isLocalFile()) return;
  }
  event->acceptProposedAction();
}

void MainWindow::dropEvent(QDropEvent* event) {
  const QList<QUrl> urls = event->mimeData()->urls();
  if (urls.isEmpty()) return;
  event->acceptProposedAction();
  // Open after the drop returns (a dialog inside a drop handler is bad manners on X11).
  QStringList paths;
  for (const QUrl& url : urls) paths << url.toLocalFile();
  QTimer::singleShot(0, this, [this, paths]() { openPaths(paths); });
}

}  // namespace fl::ui
