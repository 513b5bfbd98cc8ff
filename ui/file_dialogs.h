#pragma once
// The editor's file dialogs: every open, save and export dialog starts in the folder the user
// last chose a file in (kept in QSettings across sessions; before any choice: the project's
// folder, then Documents), so an export lands beside the previous one instead of in a folder
// that depends on which menu was used. And one rule for export sidecars.
#include <functional>

#include <QString>

class QAction;
class QMenu;
class QWidget;

namespace fl::ui {

// The folder the next dialog starts in.
QString lastFileDialogFolder();
// Remembers the folder of `fileOrFolder` (a file's parent, or the folder itself).
void rememberFileDialogFolder(const QString& fileOrFolder);
// The folder used before the user chose any (the open project's folder); empty = Documents.
void setFallbackFileDialogFolder(const QString& folder);

// QFileDialog's static functions, started in lastFileDialogFolder() (a save proposes
// `suggestedName` there) and remembering the folder chosen. Empty = cancelled.
QString chooseOpenFile(QWidget* parent, const QString& title, const QString& filter);
QStringList chooseOpenFiles(QWidget* parent, const QString& title, const QString& filter);
QString chooseSaveFile(QWidget* parent, const QString& title, const QString& suggestedName, const QString& filter);
QString chooseFolder(QWidget* parent, const QString& title);

// A menu item `text` (objectName `name`) that asks for a file to open (chooseOpenFile with
// `title` and `filter`, over `dialogParent`) and hands the chosen one to `open`.
QAction* addOpenFileAction(QMenu* menu, QWidget* dialogParent, const char* name, const QString& text,
                           const QString& title, const QString& filter, std::function<void(const QString&)> open);

// The name a save dialog proposes for an export of `input` (an image or a frames folder):
// "<input's name>_<what>" (cmp_b0010.jpg, "clean.png" -> cmp_b0010_clean.png), or `what` alone
// without an input. Every export is named after what it came from, so two workspaces' exports
// in the one remembered folder do not propose the same file ("clean.png" twice).
QString exportFileName(const QString& input, const QString& what);

// The provenance sidecar of an exported image: the image's name with ".json" for its extension
// (clean.png -> clean.json), the same for the Sequence's and the Facade's exports.
QString sidecarPath(const QString& image);

}  // namespace fl::ui
