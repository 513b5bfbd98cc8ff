#include "ui/documents/autosave.h"

#include <QCryptographicHash>
#include <QDir>
#include <QFile>
#include <QFileInfo>
#include <QStandardPaths>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "ui/documents/project_session.h"

namespace fl::ui {

Autosaver::Autosaver(ProjectSession* session, QObject* parent) : QObject(parent), session_(session) {
  timer_.setInterval(kDefaultIntervalMs);
  connect(&timer_, &QTimer::timeout, this, &Autosaver::saveNow);
  timer_.start();
  connect(session_, &ProjectSession::edited, this, [this]() { stale_ = true; });
  // A project saved under a new name leaves no stale autosave behind.
  connect(session_, &ProjectSession::pathChanged, this, [this]() {
    if (!lastPath_.isEmpty() && lastPath_ != autosavePathFor(session_->path())) {
      QFile::remove(lastPath_);
      lastPath_.clear();
    }
  });
}

void Autosaver::setInterval(int ms) { timer_.start(std::max(ms, 50)); }

QString Autosaver::autosaveDir() {
  const QString forced = qEnvironmentVariable("FACADELAB_AUTOSAVE_DIR");
  if (!forced.isEmpty()) return QDir(forced).absolutePath();
  return QDir(QStandardPaths::writableLocation(QStandardPaths::AppDataLocation)).filePath(QStringLiteral("autosave"));
}

QString Autosaver::autosavePathFor(const QString& projectPath) {
  const QDir dir(autosaveDir());
  if (projectPath.isEmpty()) return dir.filePath(QStringLiteral("untitled.facadelab.autosave"));
  // The name for the user who looks into the folder, the hash of the absolute path so that two
  // projects of the same name in different folders never share an autosave.
  const QFileInfo project(projectPath);
  const QByteArray hash = QCryptographicHash::hash(project.absoluteFilePath().toUtf8(), QCryptographicHash::Sha1);
  return dir.filePath(QStringLiteral("%1-%2.facadelab.autosave")
                          .arg(project.completeBaseName(), QString::fromLatin1(hash.toHex().left(12))));
}

QString Autosaver::recoverableFor(const QString& projectPath) {
  const QFileInfo autosave(autosavePathFor(projectPath));
  if (!autosave.exists()) return {};
  if (!projectPath.isEmpty()) {
    const QFileInfo project(projectPath);
    if (project.exists() && project.lastModified() > autosave.lastModified()) return {};
  }
  return autosave.absoluteFilePath();
}

void Autosaver::removeFor(const QString& projectPath) { QFile::remove(autosavePathFor(projectPath)); }

bool Autosaver::saveNow() {
  if (!session_->isModified() || !stale_) return false;
  const QString file = autosavePathFor(session_->path());
  try {
    QDir().mkpath(QFileInfo(file).absolutePath());
    // Relative to the project file, where the project keeps them (the autosave lives elsewhere).
    const QString base = session_->path().isEmpty() ? file : session_->path();
    const std::string bytes = session_->snapshot().toJson(base.toStdString()).dump(2);
    fl::atomicWriteFile(file.toStdString(), bytes);
  } catch (const std::exception& e) {
    lastError_ = QString::fromStdString(e.what());
    Q_EMIT failed(lastError_);
    return false;
  }
  lastPath_ = file;
  stale_ = false;
  Q_EMIT autosaved(file);
  return true;
}

void Autosaver::removeCurrent() {
  stale_ = true;  // the next modification autosaves again
  QFile::remove(autosavePathFor(session_->path()));
  if (!lastPath_.isEmpty()) QFile::remove(lastPath_);
  lastPath_.clear();
}

}  // namespace fl::ui
