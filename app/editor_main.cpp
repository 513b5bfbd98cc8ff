// facadelab — the editor. Thin: build the application, parse the command line, open what was
// given. The command-line scripting (--screenshot and its story, --timing, …) is
// ui/testing/editor_script.
#include <cstdio>
#include <memory>

#include <QApplication>
#include <QCommandLineParser>
#include <QElapsedTimer>
#include <QIcon>
#include <QSurfaceFormat>

#include "facadelab_version.h"
#include "ui/main_window.h"
#include "ui/resources.h"
#include "ui/testing/editor_script.h"
#include "ui/views/vtk_view.h"

namespace {

// --help, -h, -?, --help-all, --version, -v: the answer is text on stdout, so no window system
// is needed for it (a QApplication without a display aborts in its constructor).
bool wantsOnlyText(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const QByteArray a(argv[i]);
    if (a == "--") break;
    if (a == "--help" || a == "-h" || a == "-?" || a == "--help-all" || a == "--version" || a == "-v")
      return true;
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  QElapsedTimer clock;
  clock.start();
  QGuiApplication::setHighDpiScaleFactorRoundingPolicy(Qt::HighDpiScaleFactorRoundingPolicy::PassThrough);
  // The VTK 3D view (STYLE.md): its surface format before any window; on X11 the xcb platform
  // (VTK 9.1's GL needs GLX; a Wayland session would otherwise pick the wayland plugin).
  QSurfaceFormat::setDefaultFormat(fl::ui::VtkView::defaultFormat());
  if (qEnvironmentVariableIsEmpty("QT_QPA_PLATFORM") && !qEnvironmentVariableIsEmpty("DISPLAY"))
    qputenv("QT_QPA_PLATFORM", "xcb");
  // A global scale below 1 (QT_SCALE_FACTOR=0.75, as some remote-desktop set-ups export) makes
  // Qt 6.4 on X11 draw the window into part of itself, with unpainted bands, so clicks land
  // beside the controls: the editor runs at 1 instead and says so.
  bool scaled = false;
  const double scale = qEnvironmentVariable("QT_SCALE_FACTOR").toDouble(&scaled);
  if (scaled && scale > 0 && scale < 1) {
    std::fprintf(stderr, "facadelab: QT_SCALE_FACTOR=%g is below 1, which Qt does not draw correctly; using 1\n", scale);
    qunsetenv("QT_SCALE_FACTOR");
  }
  // A QCoreApplication for the text-only answers: parser.process() below prints and exits.
  const bool textOnly = wantsOnlyText(argc, argv);
  std::unique_ptr<QCoreApplication> appHolder;
  if (textOnly) appHolder = std::make_unique<QCoreApplication>(argc, argv);
  else appHolder = std::make_unique<QApplication>(argc, argv);
  QCoreApplication& app = *appHolder;
  QCoreApplication::setApplicationName(QStringLiteral("facadelab"));
  QCoreApplication::setOrganizationName(QStringLiteral("facadelab"));
  QCoreApplication::setApplicationVersion(QStringLiteral(FACADELAB_VERSION));
  if (!textOnly) {
    fl::ui::initResources();
    QApplication::setWindowIcon(QIcon(QStringLiteral(":/icons/facadelab.svg")));
    QApplication::setDesktopFileName(QStringLiteral("facadelab"));
  }

  QCommandLineParser parser;
  parser.setApplicationDescription(QStringLiteral("facadelab editor"));
  parser.addHelpOption();
  parser.addVersionOption();
  parser.addPositionalArgument(QStringLiteral("path"),
                               QStringLiteral("A project (.facadelab), a folder of frames, an image, or several "
                                              "images of one folder (the frames of a sequence)."),
                               QStringLiteral("[PATH...]"));
  fl::ui::testing::EditorScript script(parser);
  parser.process(app);
  if (const int bad = script.check()) return bad;
  fl::ui::MainWindow window(script.windowOptions());
  return script.run(app, window, parser.positionalArguments(), clock);
}
