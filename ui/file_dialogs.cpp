#include "ui/file_dialogs.h"

#include <QAction>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QMenu>
#include <QSettings>
#include <QStandardPaths>

namespace fl::ui {

namespace {

const char* const kKey = "dialogs/lastFolder";

QString& fallback() {
  static QString folder;
  return folder;
}

}  // namespace

QString lastFileDialogFolder() {
  const QString saved = QSettings().value(QLatin1String(kKey)).toString();
  if (!saved.isEmpty() && QFileInfo(saved).isDir()) return saved;
  if (!fallback().isEmpty() && QFileInfo(fallback()).isDir()) return fallback();
  return QStandardPaths::writableLocation(QStandardPaths::DocumentsLocation);
}

void rememberFileDialogFolder(const QString& fileOrFolder) {
  if (fileOrFolder.isEmpty()) return;
  const QFileInfo fi(fileOrFolder);
  const QString folder = fi.isDir() ? fi.absoluteFilePath() : fi.absolutePath();
  QSettings().setValue(QLatin1String(kKey), folder);
}

void setFallbackFileDialogFolder(const QString& folder) { fallback() = folder; }

QString chooseOpenFile(QWidget* parent, const QString& title, const QString& filter) {
  const QString f = QFileDialog::getOpenFileName(parent, title, lastFileDialogFolder(), filter);
  rememberFileDialogFolder(f);
  return f;
}

QAction* addOpenFileAction(QMenu* menu, QWidget* dialogParent, const char* name, const QString& text,
                           const QString& title, const QString& filter, std::function<void(const QString&)> open) {
  QAction* a = menu->addAction(text);
  a->setObjectName(QString::fromLatin1(name));
  QObject::connect(a, &QAction::triggered, dialogParent, [dialogParent, title, filter, open = std::move(open)] {
    const QString f = chooseOpenFile(dialogParent, title, filter);
    if (!f.isEmpty()) open(f);
  });
  return a;
}

QStringList chooseOpenFiles(QWidget* parent, const QString& title, const QString& filter) {
  const QStringList f = QFileDialog::getOpenFileNames(parent, title, lastFileDialogFolder(), filter);
  if (!f.isEmpty()) rememberFileDialogFolder(f.front());
  return f;
}

QString chooseSaveFile(QWidget* parent, const QString& title, const QString& suggestedName, const QString& filter) {
  const QString start = QDir(lastFileDialogFolder()).filePath(QFileInfo(suggestedName).fileName());
  const QString f = QFileDialog::getSaveFileName(parent, title, start, filter);
  rememberFileDialogFolder(f);
  return f;
}

QString chooseFolder(QWidget* parent, const QString& title) {
  const QString d = QFileDialog::getExistingDirectory(parent, title, lastFileDialogFolder());
  rememberFileDialogFolder(d);
  return d;
}

QString exportFileName(const QString& input, const QString& what) {
  const QFileInfo fi(input);
  const QString stem = fi.isDir() || fi.suffix().isEmpty() ? fi.fileName() : fi.completeBaseName();
  return stem.isEmpty() ? what : stem + QLatin1Char('_') + what;
}

QString sidecarPath(const QString& image) {
  const QFileInfo fi(image);
  return fi.dir().filePath(fi.completeBaseName() + QStringLiteral(".json"));
}

}  // namespace fl::ui
