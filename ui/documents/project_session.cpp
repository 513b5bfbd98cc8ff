#include "ui/documents/project_session.h"

#include <filesystem>

#include <QFileInfo>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "ui/documents/autosave.h"

namespace fl::ui {

ProjectSession::ProjectSession(QObject* parent)
    : QObject(parent),
      aerial_(new AerialDocument(this)),
      sequence_(new SequenceDocument(this)),
      facade_(new FacadeDocument(this)),
      group_(new QUndoGroup(this)) {
  for (Document* d : documents()) watch(d);
  group_->setActiveStack(sequence_->undoStack());
}

void ProjectSession::watch(Document* d) {
  group_->addStack(d->undoStack());
  connect(d->undoStack(), &QUndoStack::cleanChanged, this, &ProjectSession::updateModified);
  connect(d->undoStack(), &QUndoStack::indexChanged, this, [this]() {
    updateModified();
    Q_EMIT edited();
  });
  connect(d, &Document::contentReset, this, [this]() {
    if (applying_) return;
    dirty_ = true;
    updateModified();
    Q_EMIT edited();
  });
}

void ProjectSession::addDocument(Document* doc) {
  if (!doc || documents().contains(doc)) return;
  extra_.push_back(doc);
  watch(doc);
  connect(doc, &QObject::destroyed, this, [this, doc]() { extra_.removeAll(doc); });
  doc->readFrom(base_);
}

QString ProjectSession::displayName() const {
  if (path_.isEmpty()) return tr("Untitled");
  if (!base_.name.empty()) return QString::fromStdString(base_.name);
  return QFileInfo(path_).completeBaseName();
}

void ProjectSession::reset() {
  applying_ = true;
  base_ = fl::io::Project();
  for (Document* d : documents()) d->clear();
  applying_ = false;
  setPath({});
  markClean();
}

void ProjectSession::apply(const fl::io::Project& project, const QString& path) {
  applying_ = true;
  base_ = project;
  for (Document* d : documents()) d->readFrom(project);
  applying_ = false;
  setPath(path);
}

void ProjectSession::load(const QString& file) {
  const QString abs = QFileInfo(file).absoluteFilePath();
  const fl::io::Project project = fl::io::Project::load(abs.toStdString());  // throws, no change
  apply(project, abs);
  markClean();
  Q_EMIT loaded();
}

void ProjectSession::recover(const QString& autosaveFile, const QString& projectPath) {
  // The autosave stores its paths relative to the project file (ui/documents/autosave.h).
  const std::filesystem::path relativeTo =
      projectPath.isEmpty() ? std::filesystem::path() : std::filesystem::path(projectPath.toStdString());
  const fl::io::Project project = fl::io::Project::load(autosaveFile.toStdString(), relativeTo);
  apply(project, projectPath.isEmpty() ? QString() : QFileInfo(projectPath).absoluteFilePath());
  markClean();
  dirty_ = true;  // the recovered edits are not in the project file yet
  updateModified();
  Q_EMIT edited();
  Q_EMIT loaded();
}

void ProjectSession::relink(const fl::io::Project& project) {
  apply(project, path_);
  dirty_ = true;  // the new paths are not in the project file until it is saved
  updateModified();
  Q_EMIT edited();
  Q_EMIT loaded();
}

fl::io::Project ProjectSession::snapshot() const {
  fl::io::Project p = base_;
  for (Document* d : documents()) d->writeTo(p);
  if (p.name.empty() && !path_.isEmpty()) p.name = QFileInfo(path_).completeBaseName().toStdString();
  return p;
}

void ProjectSession::save(const QString& file) {
  const QString abs = QFileInfo(file).absoluteFilePath();
  const fl::io::Project p = snapshot();
  p.save(abs.toStdString());  // atomic; throws fl::Error naming the file
  const QString oldPath = path_;
  base_ = p;
  setPath(abs);
  markClean();
}

void ProjectSession::setPath(const QString& path) {
  if (path_ == path) return;
  path_ = path;
  Q_EMIT pathChanged(path);
}

void ProjectSession::markClean() {
  for (Document* d : documents()) d->undoStack()->setClean();
  dirty_ = false;
  updateModified();
}

void ProjectSession::updateModified() {
  bool m = dirty_;
  for (Document* d : documents()) m = m || !d->undoStack()->isClean();
  if (m == modified_) return;
  modified_ = m;
  Q_EMIT modifiedChanged(m);
}

}  // namespace fl::ui
