#include "ui/documents/autosave.h"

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

QString Autosaver::autosavePathFor(const QString& projectPath) {
  if (!projectPath.isEmpty()) return projectPath + QStringLiteral(".autosave");
  const QString dir = QStandardPaths::writableLocation(QStandardPaths::AppDataLocation);
  return QDir(dir).filePath(QStringLiteral("untitled.facadelab.autosave"));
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
    const std::string bytes = session_->snapshot().toJson(file.toStdString()).dump(2);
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
