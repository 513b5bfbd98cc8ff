#pragma once
// The editor's command-line scripting (tests, the README's pictures, benchmarks): --screenshot
// and the story before it (--run-mosaic, --run-clean, --facade-run, --run-plan, …), --timing,
// --workspace and the hidden --test-edit-loop of the crash-safety test. app/editor_main.cpp
// only builds the application and hands the window to run().
#include <QString>
#include <QStringList>

#include "ui/main_window.h"

class QCommandLineParser;
class QCoreApplication;
class QElapsedTimer;

namespace fl::ui::testing {

class EditorScript {
 public:
  // Adds the options to `parser` (before parser.process()).
  explicit EditorScript(QCommandLineParser& parser);
  // After parser.process(): 0, or the exit code of a bad value (the message printed).
  int check() const;
  // The window's options: the environment's, with dialogs and saved layouts off for a
  // screenshot (deterministic pictures).
  MainWindow::Options windowOptions() const;
  // Shows the window, opens `inputs` (MainWindow::openPaths; --project wins; none: offers an
  // untitled recovery), then runs the event loop, or for --screenshot the story and the grab.
  // Returns the exit code.
  int run(QCoreApplication& app, MainWindow& window, QStringList inputs, const QElapsedTimer& clock);

 private:
  bool isSet(const QString& name) const;
  QString value(const QString& name) const;
  QCommandLineParser& parser_;
};

}  // namespace fl::ui::testing
