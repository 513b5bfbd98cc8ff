#pragma once
// The window's small dialogs: Edit ▸ Preferences… (settings that were environment variables),
// Help ▸ Keyboard Shortcuts (every action with a shortcut, read from the live window so the
// list cannot go stale) and where the documentation is.
#include <QDialog>
#include <QString>

class QSpinBox;

namespace fl::ui {

// Settings kept in QSettings (read at start; FACADELAB_AUTOSAVE_MS still overrides for tests).
struct Preferences {
  int autosaveMinutes = 3;  // Autosaver::kDefaultIntervalMs
  static Preferences load();
  void save() const;
};

class PreferencesDialog : public QDialog {
  Q_OBJECT

 public:
  explicit PreferencesDialog(const Preferences& current, QWidget* parent = nullptr);
  Preferences preferences() const;
  QSpinBox* autosaveMinutes() const { return autosave_; }

 private:
  QSpinBox* autosave_;
};

// A table of every action of `window` that has a shortcut: menu path, name, keys. Non-modal;
// deleted on close.
QDialog* showShortcutsDialog(QWidget* window);

// The README of this installation: <prefix>/share/doc/facadelab/README.md beside an installed
// binary, the source tree's README.md beside a build-tree binary; empty when neither exists.
QString documentationFile();

}  // namespace fl::ui
