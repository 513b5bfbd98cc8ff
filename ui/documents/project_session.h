#pragma once
// The open project: the fl::io::Project file (path, fields this editor does not interpret)
// and the three workspace documents whose inputs, options and corrections it stores. The
// undo group makes Edit ▸ Undo act on the active workspace's stack. Modified = any stack not
// at its clean index, or an input opened since the last save.
#include <QObject>
#include <QString>
#include <QUndoGroup>

#include "engine/io/project.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/aerial_document.h"
#include "ui/documents/image_document.h"
#include "ui/documents/sequence_document.h"

namespace fl::ui {

class ProjectSession : public QObject {
  Q_OBJECT

 public:
  explicit ProjectSession(QObject* parent = nullptr);

  AerialDocument* aerial() const { return aerial_; }
  SequenceDocument* sequence() const { return sequence_; }
  FacadeDocument* facade() const { return facade_; }
  QList<Document*> documents() const { return QList<Document*>{aerial_, sequence_, facade_} + extra_; }
  // A workspace's own document (the 3D model's) that is saved in the project too: read on
  // load, written on save, its undo stack counts for "modified". The session does not own it.
  void addDocument(Document* doc);
  QUndoGroup* undoGroup() const { return group_; }

  // Absolute path of the project file, empty while untitled.
  const QString& path() const { return path_; }
  QString displayName() const;
  bool isModified() const { return modified_; }

  // File ▸ New.
  void reset();
  // Loads `file` (throws fl::Error with a message naming the file/field; the session is
  // unchanged then). Pixels are not loaded: the window starts load jobs for the inputs.
  void load(const QString& file);
  // Loads an autosave left by a crash as the state of project `projectPath` (may be empty);
  // the session stays modified (the recovered edits are not saved yet).
  void recover(const QString& autosaveFile, const QString& projectPath);
  // File ▸ Relink Inputs…: `project` (snapshot() with inputs moved) becomes the state. Nothing
  // is written: the session is modified until the user saves; the inputs are reloaded.
  void relink(const fl::io::Project& project);
  // Atomic save (throws fl::Error); marks the session clean.
  void save(const QString& file);
  // The project as it would be saved now.
  fl::io::Project snapshot() const;

 Q_SIGNALS:
  void modifiedChanged(bool modified);
  // Something changed (an undo step, a new input, a recovery): the autosave is stale.
  void edited();
  void pathChanged(const QString& path);
  // A project was loaded or recovered: the window (re)loads the inputs' pixels.
  void loaded();

 private:
  void apply(const fl::io::Project& project, const QString& path);
  void setPath(const QString& path);
  void markClean();
  void updateModified();
  void watch(Document* d);

  fl::io::Project base_;
  QString path_;
  AerialDocument* aerial_;
  SequenceDocument* sequence_;
  FacadeDocument* facade_;
  QUndoGroup* group_;
  QList<Document*> extra_;
  bool dirty_ = false;     // changed outside the undo stacks since the last save
  bool applying_ = false;  // inside load/recover: document resets are not edits
  bool modified_ = false;
};

}  // namespace fl::ui
