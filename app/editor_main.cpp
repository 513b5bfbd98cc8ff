// facadelab — the editor. Thin: parse the command line, build the main window, open what was
// given, and for --screenshot render the window to a PNG once loading/jobs are done.
#include <algorithm>
#include <memory>
#include <cstdio>

#include <QApplication>
#include <QCommandLineParser>
#include <QElapsedTimer>
#include <QFileInfo>
#include <QImage>
#include <QPixmap>
#include <QTimer>

#include "ui/commands/sequence_commands.h"
#include "ui/documents/document.h"
#include "ui/documents/project_session.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/resources.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/workspace.h"

namespace {

// Prints the time from process start to the window's first paint (--timing).
class FirstPaintProbe : public QObject {
 public:
  explicit FirstPaintProbe(const QElapsedTimer& clock) : clock_(clock) {}
  bool eventFilter(QObject* obj, QEvent* event) override {
    if (event->type() == QEvent::Paint && !done_) {
      done_ = true;
      std::fprintf(stderr, "timing: first paint after %.1f ms\n", clock_.nsecsElapsed() * 1e-6);
    }
    return QObject::eventFilter(obj, event);
  }

 private:
  const QElapsedTimer& clock_;
  bool done_ = false;
};

// Largest gap between ticks of a 5 ms timer: the longest the GUI thread was blocked.
class StallProbe : public QObject {
 public:
  explicit StallProbe(const fl::ui::JobRunner* runner) : runner_(runner) {
    clock_.start();
    startTimer(5, Qt::PreciseTimer);
  }
  double worstMs() const { return worst_; }

 protected:
  void timerEvent(QTimerEvent*) override {
    const qint64 now = clock_.nsecsElapsed();
    const bool busy = runner_->isBusy();
    if (last_ >= 0 && busy && wasBusy_) {
      const double gap = (now - last_) * 1e-6 - 5.0;
      worst_ = std::max(worst_, gap);
      if (gap > 50 && qEnvironmentVariableIsSet("FACADELAB_STALL_TRACE"))
        std::fprintf(stderr, "stall %.1f ms ending at %.1f ms\n", gap, now * 1e-6);
    }
    last_ = now;
    wasBusy_ = busy;
  }

 private:
  const fl::ui::JobRunner* runner_;
  QElapsedTimer clock_;
  qint64 last_ = -1;
  bool wasBusy_ = false;
  double worst_ = 0.0;
};

// --test-edit-loop MS (hidden; the crash-safety test kills the editor with SIGKILL in the middle
// of it): every MS ms one undoable edit (the mosaic options' max_features = 1000 + n) and every
// 25th edit File > Save; each edit, save and autosave is printed to stdout as
// "edit|saved|autosave <n> <ms since start>" so the test knows what had reached the disk.
void startEditLoop(fl::ui::MainWindow& window, int periodMs, const QElapsedTimer& clock) {
  auto* timer = new QTimer(&window);
  auto count = std::make_shared<int>(0);
  auto print = [&clock, count](const char* what) {
    std::printf("%s %d %.1f\n", what, *count, clock.nsecsElapsed() * 1e-6);
    std::fflush(stdout);
  };
  QObject::connect(window.autosaver(), &fl::ui::Autosaver::autosaved, &window,
                   [print](const QString&) { print("autosave"); });
  QObject::connect(timer, &QTimer::timeout, &window, [&window, count, print]() {
    fl::ui::SequenceDocument* doc = window.session()->sequence();
    if (doc->isLocked()) return;
    fl::pipeline::MosaicJobOptions o = doc->mosaicOptions();
    o.max_features = 1000 + ++*count;
    doc->undoStack()->push(new fl::ui::SetMosaicOptionsCommand(doc, o));
    print("edit");
    if (*count % 25 == 0 && window.saveProject()) print("saved");
  });
  timer->start(periodMs);
}

}  // namespace

int main(int argc, char** argv) {
  QElapsedTimer clock;
  clock.start();
  QGuiApplication::setHighDpiScaleFactorRoundingPolicy(Qt::HighDpiScaleFactorRoundingPolicy::PassThrough);
  QApplication app(argc, argv);
  QApplication::setApplicationName(QStringLiteral("facadelab"));
  QApplication::setOrganizationName(QStringLiteral("facadelab"));
  QApplication::setApplicationVersion(QStringLiteral(FACADELAB_EDITOR_VERSION));
  fl::ui::initResources();
  QApplication::setWindowIcon(QIcon(QStringLiteral(":/icons/facadelab.svg")));
  QApplication::setDesktopFileName(QStringLiteral("facadelab"));

  QCommandLineParser parser;
  parser.setApplicationDescription(QStringLiteral("facadelab editor"));
  parser.addHelpOption();
  parser.addVersionOption();
  parser.addPositionalArgument(QStringLiteral("path"),
                               QStringLiteral("A project (.facadelab), a folder of frames or an image."),
                               QStringLiteral("[PROJECT_OR_FOLDER]"));
  const QCommandLineOption screenshot(QStringLiteral("screenshot"),
                                      QStringLiteral("Render the window to PATH (PNG) and exit."),
                                      QStringLiteral("PATH"));
  const QCommandLineOption project(QStringLiteral("project"), QStringLiteral("Open project P."),
                                   QStringLiteral("P"));
  const QCommandLineOption ws(QStringLiteral("workspace"),
                              QStringLiteral("Start in workspace aerial|sequence|facade."),
                              QStringLiteral("NAME"));
  const QCommandLineOption mosaic(QStringLiteral("run-mosaic"),
                                  QStringLiteral("Run the mosaic job once the frames are loaded."));
  const QCommandLineOption size(QStringLiteral("size"),
                                QStringLiteral("Window size for --screenshot (default 1280x800)."),
                                QStringLiteral("WxH"), QStringLiteral("1280x800"));
  const QCommandLineOption timing(QStringLiteral("timing"),
                                  QStringLiteral("Print the time to the first paint and the worst GUI stall while jobs run."));
  const QCommandLineOption layers(QStringLiteral("show-layers"),
                                  QStringLiteral("For --screenshot: the layers to show (comma-separated "
                                                 "keys: median,mad,mask,coverage,frame,image)."),
                                  QStringLiteral("KEYS"));
  QCommandLineOption editLoop(QStringLiteral("test-edit-loop"),
                              QStringLiteral("Test only: an edit every MS ms, a save every 25."),
                              QStringLiteral("MS"));
  editLoop.setFlags(QCommandLineOption::HiddenFromHelp);
  parser.addOptions({screenshot, project, ws, mosaic, size, timing, layers, editLoop});
  parser.process(app);

  if (parser.isSet(ws)) {
    const QString name = parser.value(ws);
    if (name != QStringLiteral("aerial") && name != QStringLiteral("sequence") &&
        name != QStringLiteral("facade")) {
      std::fprintf(stderr, "error: --workspace: unknown workspace '%s' (aerial, sequence, facade)\n",
                   qPrintable(name));
      return 2;
    }
  }
  const bool shot = parser.isSet(screenshot);
  fl::ui::MainWindow::Options options = fl::ui::MainWindow::optionsFromEnvironment();
  if (shot) {
    // Deterministic pictures: no dialogs, no saved window layout, autosaves left alone.
    options.interactive = false;
    options.restoreSettings = false;
    options.recovery = fl::ui::MainWindow::RecoveryPolicy::Ignore;
  }
  fl::ui::MainWindow window(options);
  FirstPaintProbe probe(clock);
  if (parser.isSet(timing)) window.installEventFilter(&probe);
  if (shot) {
    const QStringList wh = parser.value(size).split(QLatin1Char('x'));
    const int w = wh.size() == 2 ? wh[0].toInt() : 1280;
    const int h = wh.size() == 2 ? wh[1].toInt() : 800;
    window.resize(w > 0 ? w : 1280, h > 0 ? h : 800);
  }
  window.show();

  bool ok = true;
  QString input = parser.value(project);
  if (input.isEmpty() && !parser.positionalArguments().isEmpty()) input = parser.positionalArguments().front();
  if (!input.isEmpty()) {
    ok = window.openPath(input);
  } else if (!shot) {
    QTimer::singleShot(0, &window, [&window]() { window.checkUntitledRecovery(); });
  }
  if (!shot) {
    if (parser.isSet(ws)) window.setWorkspace(parser.value(ws));
    if (parser.isSet(editLoop)) startEditLoop(window, std::max(1, parser.value(editLoop).toInt()), clock);
    if (parser.isSet(mosaic)) {
      QObject::connect(window.jobRunner(), &fl::ui::JobRunner::busyChanged, &window,
                       [&window, done = false](bool busy) mutable {
                         if (!busy && !done && window.session()->sequence()->isLoaded()) {
                           done = true;
                           QTimer::singleShot(0, &window, [&window]() { window.runMosaic(); });
                         }
                       });
    }
    return app.exec();
  }

  // --screenshot: wait for the loads (and the mosaic), then grab the window.
  constexpr int kTimeoutMs = 120000;
  StallProbe stall(window.jobRunner());
  if (!window.waitForJobs(kTimeoutMs)) {
    std::fprintf(stderr, "error: jobs did not finish within %d s\n", kTimeoutMs / 1000);
    return 1;
  }
  if (ok && window.jobRunner()->lastOutcome() == fl::ui::JobRunner::Outcome::Failed) ok = false;
  if (parser.isSet(mosaic)) {
    if (!window.runMosaic()) {
      std::fprintf(stderr, "error: cannot run the mosaic (no loaded sequence with >= 2 frames)\n");
      ok = false;
    } else {
      window.waitForJobs(kTimeoutMs);
      if (window.jobRunner()->lastOutcome() != fl::ui::JobRunner::Outcome::Succeeded) {
        std::fprintf(stderr, "error: mosaic: %s\n", qPrintable(window.jobRunner()->lastMessage()));
        ok = false;
      }
    }
  }
  if (parser.isSet(ws)) window.setWorkspace(parser.value(ws));
  if (parser.isSet(layers)) {
    const QStringList keys = parser.value(layers).split(QLatin1Char(','), Qt::SkipEmptyParts);
    fl::ui::Document* doc = window.currentWorkspace()->document();
    for (const fl::ui::Layer& l : doc->layers()) doc->setLayerVisible(l.key, keys.contains(l.key));
  }
  window.currentWorkspace()->view()->fitToWindow();
  QApplication::processEvents();
  if (parser.isSet(timing)) {
    std::fprintf(stderr, "timing: worst GUI stall while jobs ran: %.1f ms; last result applied in %.1f ms\n",
                 stall.worstMs(), window.jobRunner()->lastApplyMs());
  }
  const QImage image = window.grab().toImage();
  const QString out = parser.value(screenshot);
  if (image.isNull() || !image.save(out, "PNG")) {
    std::fprintf(stderr, "error: %s: cannot write the screenshot\n", qPrintable(out));
    return 1;
  }
  std::fprintf(stderr, "screenshot: %s (%dx%d)%s\n", qPrintable(QFileInfo(out).absoluteFilePath()),
               image.width(), image.height(), ok ? "" : " — with errors, see above");
  if (!window.lastError().isEmpty()) std::fprintf(stderr, "error: %s\n", qPrintable(window.lastError()));
  return ok ? 0 : 1;
}
