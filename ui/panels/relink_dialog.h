#pragma once
// File ▸ Relink Inputs…: the inputs of a project that moved or vanished (sequence folder and
// frames, facade image, aerial image, footprints, GPS track), each with a new path to choose.
// Relinking changes the open project in memory only (it becomes modified); the project file is
// rewritten when the user saves, never before.
#include <QDialog>
#include <QList>
#include <QMap>
#include <QString>

#include "engine/io/project.h"

class QLabel;
class QLineEdit;
class QTableWidget;

namespace fl::ui {

struct MissingInput {
  QString key;     // "sequence", "facade", "aerial", "footprints", "gps"
  QString label;   // "Sequence folder", ...
  QString path;    // the path the project names (absolute)
  bool folder = false;
  QString detail;  // "folder not found", "3 of 18 frames not found", ...
};

// The inputs of `project` that are not where it says (a sequence whose folder exists but lacks
// some of the listed frames counts as missing too).
QList<MissingInput> findMissingInputs(const fl::io::Project& project);
// `project` with the inputs in `newPaths` (key -> new absolute path) replaced. A new sequence
// folder keeps the frame list by file name (frame_007.png -> <new folder>/frame_007.png).
// Throws fl::InputError naming the input when a new path does not exist or, for the sequence,
// lacks frames of the list.
fl::io::Project relinkInputs(fl::io::Project project, const QMap<QString, QString>& newPaths);
// One line per missing input, for the log and the open-time message.
QString describeMissing(const QList<MissingInput>& missing);

class RelinkDialog : public QDialog {
  Q_OBJECT

 public:
  RelinkDialog(const fl::io::Project& project, const QList<MissingInput>& missing,
               QWidget* parent = nullptr);

  const QList<MissingInput>& missing() const { return missing_; }
  // Sets the new path of input `key` (as the Browse… button does). False for an unknown key.
  bool setNewPath(const QString& key, const QString& path);
  // The chosen paths (only non-empty ones).
  QMap<QString, QString> newPaths() const;
  // The relinked project, valid after accept().
  const fl::io::Project& result() const { return result_; }
  // The message shown for the last refused accept (a chosen path that does not exist...).
  QString errorText() const;
  QTableWidget* table() const { return table_; }

 public Q_SLOTS:
  // Validates the chosen paths; stays open with a message when one is wrong.
  void accept() override;

 private:
  void browse(int row);

  fl::io::Project project_;
  fl::io::Project result_;
  QList<MissingInput> missing_;
  QList<QLineEdit*> edits_;
  QTableWidget* table_;
  QLabel* error_;
};

}  // namespace fl::ui
