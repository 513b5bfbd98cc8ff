#pragma once
// Autosave and crash recovery. Every interval, a modified project is written atomically
// (fl::atomicWriteFile) to a side file in the platform's app-data folder
// (QStandardPaths::AppDataLocation + "/autosave", e.g. ~/.local/share/facadelab/facadelab/autosave;
// FACADELAB_AUTOSAVE_DIR overrides it): `<name>-<hash of the project's path>.facadelab.autosave`
// for a project, `untitled.facadelab.autosave` for an untitled one. Never beside the project: its
// folder may be read-only (a sample installed in /usr/share, a network share), and a side file
// there is clutter the user did not ask for. Paths inside are stored relative to the project file,
// as in the project itself. A clean exit or a save removes it, so an autosave that is still there
// (and newer than its project) on the next start was left by a crash and is offered for recovery.
#include <QObject>
#include <QString>
#include <QTimer>

namespace fl::ui {

class ProjectSession;

class Autosaver : public QObject {
  Q_OBJECT

 public:
  static constexpr int kDefaultIntervalMs = 3 * 60 * 1000;

  explicit Autosaver(ProjectSession* session, QObject* parent = nullptr);

  void setInterval(int ms);
  int interval() const { return timer_.interval(); }

  // The folder of every autosave (created on the first autosave).
  static QString autosaveDir();
  // Side file for a project path (empty path = untitled).
  static QString autosavePathFor(const QString& projectPath);
  // The autosave to offer for `projectPath` (empty = untitled), or an empty string: it exists
  // and is newer than the project file (or the project file is gone).
  static QString recoverableFor(const QString& projectPath);
  // Removes the autosave of `projectPath`.
  static void removeFor(const QString& projectPath);

  // Writes the autosave now if the session is modified and changed since the last autosave.
  // Returns true if it wrote one.
  bool saveNow();
  // Removes the current project's autosave (clean exit, save).
  void removeCurrent();
  const QString& lastError() const { return lastError_; }

 Q_SIGNALS:
  void autosaved(const QString& file);
  void failed(const QString& message);

 private:
  ProjectSession* session_;
  QTimer timer_;
  QString lastPath_;  // where the last autosave went (removed when the project moves)
  QString lastError_;
  bool stale_ = true;  // edits since the last autosave
};

}  // namespace fl::ui
