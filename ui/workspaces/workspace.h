#pragma once
// A workspace: the central widget of one mode (Aerial, Sequence, Facade) — its document, its
// image view and the widget the Options dock shows while it is active.
#include <QIcon>
#include <QWidget>

class QLabel;
class QMenu;
class QMenuBar;

namespace fl::ui {

class Document;
class ImageView;
class JobRunner;

// What a workspace may ask of the window it lives in (MainWindow implements it): the one job
// runner, error reporting (log + status bar + a message box when interactive), log lines, and
// switching the active workspace.
class WorkspaceHost {
 public:
  virtual ~WorkspaceHost() = default;
  virtual JobRunner* jobRunner() const = 0;
  virtual void reportError(const QString& title, const QString& message) = 0;
  virtual void logInfo(const QString& message) = 0;
  virtual void setWorkspace(const QString& id) = 0;
  // The window's menus a workspace adds to, by id: "file", "export" (File ▸ Export, every
  // export of every workspace), "sequence", "help"; null when the host has none (tests).
  virtual QMenu* menu(const QString& id) const {
    (void)id;
    return nullptr;
  }
};

class Workspace : public QWidget {
  Q_OBJECT

 public:
  Workspace(QString id, QString title, QIcon icon, Document* doc, QWidget* parent = nullptr);

  const QString& id() const { return id_; }
  const QString& title() const { return title_; }
  const QIcon& icon() const { return icon_; }
  Document* document() const { return doc_; }
  ImageView* view() const { return view_; }
  QWidget* optionsWidget() const { return options_; }

  // Set by the window before addMenus(); null for a workspace shown on its own (tests).
  void setHost(WorkspaceHost* host) { host_ = host; }
  WorkspaceHost* host() const { return host_; }
  // Called once after the window's own menus exist (before Help): a workspace adds its own menu
  // and actions here, so the main window does not grow with every workspace.
  virtual void addMenus(QMenuBar* bar) { (void)bar; }
  // What the active tool does and how to use it, shown in the status bar while the workspace is
  // current (empty: no tool of its own is active). toolHintChanged() when it changes.
  virtual QString toolHint() const { return {}; }

 Q_SIGNALS:
  void toolHintChanged();
  // A gesture of the active tool that did nothing, and why (shown for a few seconds).
  void toolFeedback(const QString& message);

 protected:
  void setOptionsWidget(QWidget* w) { options_ = w; }

  ImageView* view_;

 private:
  QString id_;
  QString title_;
  QIcon icon_;
  Document* doc_;
  QWidget* options_ = nullptr;
  WorkspaceHost* host_ = nullptr;
};

}  // namespace fl::ui
