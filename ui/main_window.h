#pragma once
// The editor's main window: a mode bar with three workspaces (Aerial, Sequence, Facade), dock
// panels (Layers, Options, Jobs, Log), File/Edit/View/Sequence menus, the status bar (cursor
// position, pixel value, zoom, job progress with Cancel), drag-and-drop, autosave and crash
// recovery. It owns the ProjectSession and the JobRunner; jobs go through the runner only.
#include <deque>
#include <functional>

#include <QHash>
#include <QMainWindow>
#include <QPointer>

#include "ui/documents/autosave.h"
#include "ui/jobs/job_runner.h"
#include "ui/workspaces/workspace.h"

class QActionGroup;
class QFileInfo;
class QLabel;
class QMenu;
class QStackedWidget;

namespace fl::ui {

class FacadeDocument;
class JobProgressWidget;
class JobsPanel;
class LayersPanel;
class LogPanel;
class ProjectSession;
class SequenceWorkspace;

// What to do with an autosave left by a crash: ask, recover it, delete it, or leave it.
enum class RecoveryPolicy { Ask, Accept, Discard, Ignore };

struct MainWindowOptions {
  bool interactive = true;  // dialogs (questions, error boxes); off in tests and screenshots
  RecoveryPolicy recovery = RecoveryPolicy::Ask;
  int autosaveIntervalMs = Autosaver::kDefaultIntervalMs;
  bool restoreSettings = true;  // window geometry/state from QSettings
};

class MainWindow : public QMainWindow, public WorkspaceHost {
  Q_OBJECT

 public:
  using RecoveryPolicy = fl::ui::RecoveryPolicy;
  using Options = MainWindowOptions;
  // FACADELAB_RECOVERY=ask|accept|discard|ignore and FACADELAB_AUTOSAVE_MS override defaults.
  static Options optionsFromEnvironment(Options base = {});

  explicit MainWindow(Options options = {}, QWidget* parent = nullptr);
  ~MainWindow() override;

  // A .facadelab project, a folder of frames (Sequence) or an image (Facade). False on error
  // (reported in the log, the status bar and, when interactive, a message box).
  bool openPath(const QString& path);
  bool openProject(const QString& file);
  bool openSequenceFolder(const QString& folder);
  // Several paths at once (a drop, the command line): images of one folder open as a sequence
  // of exactly those frames (the folder's other images excluded); one path is openPath.
  bool openPaths(const QStringList& paths);
  bool openImage(const QString& file, const QString& workspace = QStringLiteral("facade"));
  bool saveProject();
  bool saveProjectAs(const QString& file);
  void newProject();
  // At startup without a file: offers the untitled project's autosave, if a crash left one.
  void checkUntitledRecovery();
  // File ▸ Relink Inputs…: a dialog listing the project's missing inputs to choose new paths
  // for (window-modal, returns at once; false when nothing is missing).
  bool relinkInputs();
  // Sequence ▸ Run Mosaic: starts the mosaic job on the included frames.
  bool runMosaic();
  // Blocks (spinning the event loop) until the job queue is empty. True if it got there.
  bool waitForJobs(int timeoutMs);

  void setWorkspace(const QString& id) override;
  QString currentWorkspaceId() const;
  Workspace* workspace(const QString& id) const;
  Workspace* currentWorkspace() const;
  SequenceWorkspace* sequenceWorkspace() const { return sequenceWs_; }

  ProjectSession* session() const { return session_; }
  JobRunner* jobRunner() const override { return runner_; }
  Autosaver* autosaver() const { return autosaver_; }
  LayersPanel* layersPanel() const { return layers_; }
  LogPanel* logPanel() const { return log_; }
  JobsPanel* jobsPanel() const { return jobs_; }
  JobProgressWidget* jobProgress() const { return jobProgress_; }
  // Actions by name: "new", "open", "openFolder", "openImage", "relinkInputs", "save", "saveAs", "quit",
  // "undo", "redo", "fit", "actualSize", "zoomIn", "zoomOut", "runMosaic", "cancelJob",
  // "workspace.aerial", "workspace.sequence", "workspace.facade".
  QAction* action(const QString& name) const { return actions_.value(name); }
  QString cursorText() const;
  QString pixelText() const;
  const QString& lastError() const { return lastError_; }
  QStringList recentFiles() const;
  // WorkspaceHost: log + status bar (+ a message box when interactive); a log line.
  void reportError(const QString& title, const QString& message) override;
  void logInfo(const QString& message) override;
  QMenu* menu(const QString& id) const override;
  // Edit ▸ Preferences… (modal): applied and kept in QSettings when accepted.
  void showPreferences();

 protected:
  void closeEvent(QCloseEvent* event) override;
  void dragEnterEvent(QDragEnterEvent* event) override;
  void dropEvent(QDropEvent* event) override;

 private:
  void createWorkspaces();
  void createActions();
  void createMenus();
  void createDocks();
  void createStatusBar();
  void readSettings();
  void writeSettings() const;
  void addRecentFile(const QString& file);
  void updateRecentMenu();
  void updateTitle();
  void updateActions();
  void updateUndoActions();
  bool maybeSave();
  bool askRecovery(const QString& projectPath, const QString& autosave);
  void clearStaleModeHover();
  // Whether openImage may replace the Facade image (and its lattice) by `image`.
  bool replaceFacadeImage(const FacadeDocument& facade, const QFileInfo& image);
  // Input loads queue behind each other (the runner runs one job at a time).
  void enqueueJob(std::function<bool()> start);
  void pumpJobs();
  void loadInputs();
  bool startSequenceLoad();
  bool startImageLoad(const QString& workspace);
  void onJobFinished(JobRunner::Outcome outcome, const QString& message, double seconds);
  QAction* addAction(const QString& name, const QString& text, const QKeySequence& shortcut,
                     const QIcon& icon = {});

  Options options_;
  ProjectSession* session_;
  JobRunner* runner_;
  Autosaver* autosaver_;
  QStackedWidget* stack_ = nullptr;
  QList<Workspace*> workspaces_;
  SequenceWorkspace* sequenceWs_ = nullptr;
  QActionGroup* workspaceGroup_ = nullptr;
  QStackedWidget* optionsStack_ = nullptr;
  LayersPanel* layers_ = nullptr;
  LogPanel* log_ = nullptr;
  JobsPanel* jobs_ = nullptr;
  JobProgressWidget* jobProgress_ = nullptr;
  QLabel* cursorLabel_ = nullptr;
  QLabel* pixelLabel_ = nullptr;
  QLabel* toolHintLabel_ = nullptr;
  QMenu* fileMenu_ = nullptr;
  QMenu* exportMenu_ = nullptr;
  QMenu* sequenceMenu_ = nullptr;
  QMenu* helpMenu_ = nullptr;
  QLabel* zoomLabel_ = nullptr;
  QMenu* recentMenu_ = nullptr;
  QMenu* viewMenu_ = nullptr;
  QHash<QString, QAction*> actions_;
  std::deque<std::function<bool()>> queue_;
  QString lastError_;
  int loadGeneration_ = 0;  // a newer input makes older load results stale
};

}  // namespace fl::ui
