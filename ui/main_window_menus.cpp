// MainWindow's actions and menus (File with its Export submenu, Edit with Preferences, View,
// Sequence, the workspaces' own menus, Help), apart from main_window.cpp so that neither file
// grows past a screenful of concerns.
#include "ui/main_window.h"

#include <QActionGroup>
#include <QApplication>
#include <QDesktopServices>
#include <QDockWidget>
#include <QMenuBar>
#include <QMessageBox>
#include <QStyle>
#include <QToolBar>
#include <QUndoGroup>
#include <QUrl>

#include "ui/documents/autosave.h"
#include "ui/documents/project_session.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/app_dialogs.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/workspace.h"

namespace fl::ui {

QAction* MainWindow::addAction(const QString& name, const QString& text, const QKeySequence& shortcut,
                               const QIcon& icon) {
  auto* a = new QAction(icon, text, this);
  a->setObjectName(name);
  if (!shortcut.isEmpty()) a->setShortcut(shortcut);
  actions_.insert(name, a);
  QMainWindow::addAction(a);  // shortcuts work even when the menu bar is hidden
  return a;
}

void MainWindow::createActions() {
  QStyle* s = style();
  auto icon = [](const char* theme, const QIcon& fallback) {
    return QIcon::fromTheme(QString::fromLatin1(theme), fallback);
  };
  connect(addAction(QStringLiteral("new"), tr("&New"), QKeySequence::New,
                    icon("document-new", s->standardIcon(QStyle::SP_FileIcon))),
          &QAction::triggered, this, &MainWindow::newProject);
  connect(addAction(QStringLiteral("open"), tr("&Open…"), QKeySequence::Open,
                    icon("document-open", s->standardIcon(QStyle::SP_DialogOpenButton))),
          &QAction::triggered, this, [this]() {
            const QString f = chooseOpenFile(this, tr("Open"), tr("facadelab projects (*.facadelab);;Images (*.png *.jpg *.jpeg *.tif *.tiff "
                   "*.bmp);;All files (*)"));
            if (!f.isEmpty()) openPath(f);
          });
  connect(addAction(QStringLiteral("openFolder"), tr("Open Sequence &Folder…"),
                    QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_O),
                    s->standardIcon(QStyle::SP_DirOpenIcon)),
          &QAction::triggered, this, [this]() {
            const QString d = chooseFolder(this, tr("Open a folder of frames"));
            if (!d.isEmpty()) openSequenceFolder(d);
          });
  connect(addAction(QStringLiteral("openImage"), tr("Open &Image…"), QKeySequence(Qt::CTRL | Qt::Key_I)),
          &QAction::triggered, this, [this]() {
            const QString f = chooseOpenFile(this, tr("Open image"), tr("Images (*.png *.jpg *.jpeg *.tif *.tiff *.bmp);;All files (*)"));
            const QString ws = currentWorkspaceId() == QStringLiteral("aerial") ? QStringLiteral("aerial")
                                                                               : QStringLiteral("facade");
            if (!f.isEmpty()) openImage(f, ws);
          });
  connect(addAction(QStringLiteral("relinkInputs"), tr("Re&link Inputs…"), QKeySequence()),
          &QAction::triggered, this, &MainWindow::relinkInputs);
  connect(addAction(QStringLiteral("save"), tr("&Save"), QKeySequence::Save,
                    icon("document-save", s->standardIcon(QStyle::SP_DialogSaveButton))),
          &QAction::triggered, this, &MainWindow::saveProject);
  connect(addAction(QStringLiteral("saveAs"), tr("Save &As…"), QKeySequence::SaveAs), &QAction::triggered,
          this, [this]() {
            const QString f = chooseSaveFile(this, tr("Save project"), QString(), tr("facadelab projects (*.facadelab)"));
            if (!f.isEmpty()) {
              saveProjectAs(f.endsWith(QStringLiteral(".facadelab")) ? f : f + QStringLiteral(".facadelab"));
            }
          });
  connect(addAction(QStringLiteral("quit"), tr("&Quit"), QKeySequence::Quit), &QAction::triggered, this,
          &QWidget::close);

  QAction* undo = addAction(QStringLiteral("undo"), tr("&Undo"), QKeySequence::Undo,
                            icon("edit-undo", s->standardIcon(QStyle::SP_ArrowBack)));
  connect(undo, &QAction::triggered, session_->undoGroup(), &QUndoGroup::undo);
  QAction* redo = addAction(QStringLiteral("redo"), tr("&Redo"), QKeySequence::Redo,
                            icon("edit-redo", s->standardIcon(QStyle::SP_ArrowForward)));
  connect(redo, &QAction::triggered, session_->undoGroup(), &QUndoGroup::redo);

  auto view = [this]() { return currentWorkspace()->view(); };
  connect(addAction(QStringLiteral("fit"), tr("&Fit to Window"), QKeySequence(Qt::Key_F),
                    QIcon(QStringLiteral(":/icons/fit.svg"))),
          &QAction::triggered, this, [view]() { view()->fitToWindow(); });
  connect(addAction(QStringLiteral("actualSize"), tr("&Actual Pixels (1:1)"), QKeySequence(Qt::Key_1),
                    QIcon(QStringLiteral(":/icons/actual_size.svg"))),
          &QAction::triggered, this, [view]() { view()->actualSize(); });
  connect(addAction(QStringLiteral("zoomIn"), tr("Zoom &In"), QKeySequence::ZoomIn), &QAction::triggered,
          this, [view]() { view()->zoomIn(); });
  connect(addAction(QStringLiteral("zoomOut"), tr("Zoom &Out"), QKeySequence::ZoomOut),
          &QAction::triggered, this, [view]() { view()->zoomOut(); });

  QAction* mosaic = addAction(QStringLiteral("runMosaic"), tr("Run &Mosaic"),
                              QKeySequence(Qt::CTRL | Qt::Key_M), QIcon(QStringLiteral(":/icons/mosaic.svg")));
  mosaic->setToolTip(tr("Register the included frames, warp them into a mosaic and compute the "
                        "temporal median and MAD (§4.1) — Ctrl+M"));
  connect(mosaic, &QAction::triggered, this, &MainWindow::runMosaic);
  QAction* cancel = addAction(QStringLiteral("cancelJob"), tr("&Cancel Job"), QKeySequence(Qt::Key_Escape),
                              s->standardIcon(QStyle::SP_BrowserStop));
  connect(cancel, &QAction::triggered, runner_, &JobRunner::cancel);

  workspaceGroup_ = new QActionGroup(this);
  workspaceGroup_->setExclusive(true);
  int n = 1;
  for (Workspace* w : std::as_const(workspaces_)) {
    QAction* a = addAction(QStringLiteral("workspace.") + w->id(), w->title(),
                           QKeySequence(Qt::CTRL | static_cast<Qt::Key>(Qt::Key_0 + n++)), w->icon());
    a->setCheckable(true);
    a->setToolTip(tr("%1 workspace (%2)").arg(w->title(), a->shortcut().toString(QKeySequence::NativeText)));
    workspaceGroup_->addAction(a);
    const QString id = w->id();
    connect(a, &QAction::triggered, this, [this, id]() { setWorkspace(id); });
  }

  auto* modeBar = new QToolBar(tr("Workspaces"), this);
  modeBar->setObjectName(QStringLiteral("modeBar"));
  modeBar->setMovable(false);
  modeBar->setIconSize(QSize(32, 32));
  modeBar->setToolButtonStyle(Qt::ToolButtonTextUnderIcon);
  modeBar->addActions(workspaceGroup_->actions());
  addToolBar(Qt::LeftToolBarArea, modeBar);

  auto* main = new QToolBar(tr("Main"), this);
  main->setObjectName(QStringLiteral("mainToolBar"));
  main->setIconSize(QSize(20, 20));
  main->setToolButtonStyle(Qt::ToolButtonTextBesideIcon);
  main->addAction(action(QStringLiteral("openFolder")));
  main->addAction(action(QStringLiteral("open")));
  main->addAction(action(QStringLiteral("save")));
  main->addSeparator();
  main->addAction(undo);
  main->addAction(redo);
  main->addSeparator();
  main->addAction(action(QStringLiteral("fit")));
  main->addAction(action(QStringLiteral("actualSize")));
  main->addSeparator();
  main->addAction(mosaic);
  main->addAction(cancel);
  addToolBar(Qt::TopToolBarArea, main);
}

void MainWindow::createMenus() {
  QMenu* file = menuBar()->addMenu(tr("&File"));
  file->addAction(action(QStringLiteral("new")));
  file->addAction(action(QStringLiteral("open")));
  file->addAction(action(QStringLiteral("openFolder")));
  file->addAction(action(QStringLiteral("openImage")));
  file->addAction(action(QStringLiteral("relinkInputs")));
  recentMenu_ = file->addMenu(tr("Open &Recent"));
  recentMenu_->setObjectName(QStringLiteral("recentMenu"));
  file->addSeparator();
  file->addAction(action(QStringLiteral("save")));
  file->addAction(action(QStringLiteral("saveAs")));
  file->addSeparator();
  // Every workspace's exports (WorkspaceHost::menu("export")), each under its workspace's name.
  exportMenu_ = file->addMenu(tr("&Export"));
  exportMenu_->setObjectName(QStringLiteral("exportMenu"));
  file->addSeparator();
  file->addAction(action(QStringLiteral("quit")));
  fileMenu_ = file;

  QMenu* edit = menuBar()->addMenu(tr("&Edit"));
  edit->addAction(action(QStringLiteral("undo")));
  edit->addAction(action(QStringLiteral("redo")));
  edit->addSeparator();
  QAction* prefs = edit->addAction(tr("&Preferences…"), this, &MainWindow::showPreferences);
  prefs->setObjectName(QStringLiteral("preferences"));
  prefs->setMenuRole(QAction::PreferencesRole);

  viewMenu_ = menuBar()->addMenu(tr("&View"));
  for (QAction* a : workspaceGroup_->actions()) viewMenu_->addAction(a);
  viewMenu_->addSeparator();
  viewMenu_->addAction(action(QStringLiteral("fit")));
  viewMenu_->addAction(action(QStringLiteral("actualSize")));
  viewMenu_->addAction(action(QStringLiteral("zoomIn")));
  viewMenu_->addAction(action(QStringLiteral("zoomOut")));
  viewMenu_->addSeparator();
  for (QDockWidget* d : findChildren<QDockWidget*>()) viewMenu_->addAction(d->toggleViewAction());

  sequenceMenu_ = menuBar()->addMenu(tr("&Sequence"));
  sequenceMenu_->setObjectName(QStringLiteral("sequenceMenu"));
  sequenceMenu_->addAction(action(QStringLiteral("runMosaic")));
  sequenceMenu_->addAction(action(QStringLiteral("cancelJob")));

  for (Workspace* w : std::as_const(workspaces_)) w->addMenus(menuBar());

  helpMenu_ = menuBar()->addMenu(tr("&Help"));
  helpMenu_->setObjectName(QStringLiteral("helpMenu"));
  QAction* docs = helpMenu_->addAction(tr("&Documentation"), this, [this]() {
    const QString f = documentationFile();
    if (f.isEmpty() || !QDesktopServices::openUrl(QUrl::fromLocalFile(f)))
      reportError(tr("Documentation"), f.isEmpty() ? tr("README.md was not found beside this installation; it is "
                                                        "in share/doc/facadelab of the package and at the top "
                                                        "of the source tree (with docs/method.md).")
                                                   : tr("No application opens %1").arg(f));
  });
  docs->setObjectName(QStringLiteral("documentation"));
  docs->setShortcut(QKeySequence::HelpContents);
  QAction* keys = helpMenu_->addAction(tr("&Keyboard Shortcuts"), this, [this]() { showShortcutsDialog(this); });
  keys->setObjectName(QStringLiteral("shortcuts"));
  helpMenu_->addSeparator();
  helpMenu_->addAction(tr("&About facadelab"), this, [this]() {
    QMessageBox::about(this, tr("About facadelab"),
                       tr("<b>facadelab</b> %1<br>Clean facade texture maps from image sequences.")
                           .arg(QApplication::applicationVersion()));
  });
  QAction* aboutQt = helpMenu_->addAction(tr("About &Qt"), qApp, &QApplication::aboutQt);
  aboutQt->setObjectName(QStringLiteral("aboutQt"));
  aboutQt->setMenuRole(QAction::AboutQtRole);
}

QMenu* MainWindow::menu(const QString& id) const {
  if (id == QStringLiteral("file")) return fileMenu_;
  if (id == QStringLiteral("export")) return exportMenu_;
  if (id == QStringLiteral("sequence")) return sequenceMenu_;
  if (id == QStringLiteral("help")) return helpMenu_;
  return nullptr;
}

void MainWindow::showPreferences() {
  PreferencesDialog d(Preferences::load(), this);
  if (!options_.interactive) d.setModal(false);
  if (d.exec() != QDialog::Accepted) return;
  const Preferences p = d.preferences();
  p.save();
  autosaver_->setInterval(p.autosaveMinutes * 60 * 1000);
  logInfo(tr("preferences: autosave every %1 min").arg(p.autosaveMinutes));
}

}  // namespace fl::ui
