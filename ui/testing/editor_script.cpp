#include "ui/testing/editor_script.h"

#include <algorithm>
#include <cstdio>
#include <memory>

#include <QApplication>
#include <QCheckBox>
#include <QCommandLineParser>
#include <QElapsedTimer>
#include <QFileInfo>
#include <QImage>
#include <QPixmap>
#include <QPushButton>
#include <QSpinBox>
#include <QTimer>

#include "ui/commands/sequence_commands.h"
#include "ui/documents/document.h"
#include "ui/documents/facade_document.h"
#include "ui/documents/project_session.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/aerial_panel.h"
#include "ui/views/image_view.h"
#include "ui/workspaces/aerial_workspace.h"
#include "ui/workspaces/facade_workspace.h"
#include "ui/workspaces/model_workspace.h"
#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/stage1_replay_player.h"
#include "ui/testing/stall_probe.h"
#include "ui/workspaces/workspace.h"

namespace fl::ui::testing {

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

// --test-edit-loop MS (hidden; the crash-safety test kills the editor with SIGKILL in the middle
// of it): every MS ms one undoable edit (the mosaic options' max_features = 1000 + n) and every
// 25th edit File > Save; each edit, save and autosave is printed to stdout as
// "edit|saved|autosave <n> <ms since start>" so the test knows what had reached the disk.
void startEditLoop(MainWindow& window, int periodMs, const QElapsedTimer& clock) {
  auto* timer = new QTimer(&window);
  auto count = std::make_shared<int>(0);
  auto print = [&clock, count](const char* what) {
    std::printf("%s %d %.1f\n", what, *count, clock.nsecsElapsed() * 1e-6);
    std::fflush(stdout);
  };
  QObject::connect(window.autosaver(), &Autosaver::autosaved, &window,
                   [print](const QString&) { print("autosave"); });
  QObject::connect(timer, &QTimer::timeout, &window, [&window, count, print]() {
    SequenceDocument* doc = window.session()->sequence();
    if (doc->isLocked()) return;
    fl::pipeline::MosaicJobOptions o = doc->mosaicOptions();
    o.max_features = 1000 + ++*count;
    doc->undoStack()->push(new SetMosaicOptionsCommand(doc, o));
    print("edit");
    if (*count % 25 == 0 && window.saveProject()) print("saved");
  });
  timer->start(periodMs);
}

// How a job of the --screenshot story went (each runs to completion before the grab).
enum class JobRun { NotStarted, Failed, Succeeded };

// Runs one job of the --screenshot story to completion. `started` is what starting it returned;
// the caller says why a job could not start (the reason differs per job). A job that did not
// succeed prints "error: WHAT: <the job's message>".
JobRun runScreenshotJob(MainWindow& window, const char* what, bool started, int timeoutMs) {
  if (!started) return JobRun::NotStarted;
  window.waitForJobs(timeoutMs);
  if (window.jobRunner()->lastOutcome() != JobRunner::Outcome::Succeeded) {
    std::fprintf(stderr, "error: %s: %s\n", what, qPrintable(window.jobRunner()->lastMessage()));
    return JobRun::Failed;
  }
  return JobRun::Succeeded;
}

// The scripting options: name, help, value name (none: a flag), default value. In --help's order.
struct ScriptOption {
  const char* name;
  const char* help;
  const char* value = nullptr;
  const char* fallback = nullptr;
};

const ScriptOption kScriptOptions[] = {
    {"screenshot", "Render the window to PATH (PNG) and exit.", "PATH"},
    {"project", "Open project P.", "P"},
    {"workspace", "Start in workspace aerial|sequence|facade|model.", "NAME"},
    {"run-mosaic", "Run the mosaic job once the frames are loaded."},
    {"size", "Window size for --screenshot (default 1280x800).", "WxH", "1280x800"},
    {"timing", "Print the time to the first paint and the worst GUI stall while jobs run."},
    {"show-layers",
     "For --screenshot: the layers to show (comma-separated keys: median,mad,mask,coverage,frame,image, "
     "omega,stage1,clean,source,compare).",
     "KEYS"},
    {"run-lattice", "For --screenshot: run Facade ▸ Find Windows once the image is loaded."},
    {"run-parse", "For --screenshot: run Facade ▸ Parse Windows (after --run-lattice, or on the project's lattice)."},
    {"facade-tool",
     "For --screenshot: the active Facade tool (corner, addEdge, removeEdge, addNode, deleteNode, split).", "ID"},
    {"show-tokens", "For --screenshot: show the lattice tokens."},
    {"view-rect", "For --screenshot: show this image rectangle instead of fitting the whole image.", "X,Y,W,H"},
    {"select-node",
     "For --screenshot: select lattice node ID (its E_score heat map); -1 selects the first window's node.", "ID"},
    {"run-clean", "Run Sequence ▸ Clean once the frames are loaded (after --run-mosaic)."},
    {"compare", "For --screenshot after --run-clean: median | clean swipe at F in [0,1].", "F"},
    {"replay-at",
     "For --screenshot after --run-clean: start Sequence ▸ Replay Stage 1 and grab it when F in [0,1] of its "
     "patches are shown.",
     "F"},
    {"screenshot-widget",
     "For --screenshot: grab only the widget with this object name (e.g. sequenceOptionsContent), at its full size.",
     "NAME"},
    {"screenshot-during",
     "For --screenshot: also grab the window to PATH once a job's progress passes F (the live preview), e.g. 0.6.",
     "F"},
    {"select", "For --screenshot: select the aerial footprint ID.", "ID"},
    {"run-plan", "For --screenshot: run Aerial ▸ Plan Views on the selected building."},
    {"run-trace", "For --screenshot: run Aerial ▸ Correct Track."},
    {"play-at",
     "For --screenshot: put the aerial route preview's camera at fraction F (0..1) of the smoothed tour (after "
     "--run-plan).",
     "F"},
    {"draw-footprint",
     "For --screenshot: Aerial ▸ Draw Footprint through these image pixels \"x,y;x,y;…\" (repeat the first to "
     "close it).",
     "PTS"},
    {"trace-paused-at",
     "For --screenshot: run Aerial ▸ Correct Track paused, step it to iteration N and grab the live particle "
     "cloud there.",
     "N"},
    {"facade-run",
     "For --screenshot: Facade jobs to run in order after --run-lattice/--run-parse: resolve[:ITERATIONS], "
     "complete, accept-all, segment, scrub, bricks, rectify, find, like:X:Y:W:H (Find Windows Like This on that "
     "box, image pixels), export-lattice:PATH (comma-separated).",
     "LIST"},
    {"facade-swipe", "For --screenshot after scrub: before/after swipe at F in [0,1].", "F"},
};

}  // namespace

EditorScript::EditorScript(QCommandLineParser& parser) : parser_(parser) {
  for (const ScriptOption& o : kScriptOptions) {
    const QString name = QString::fromUtf8(o.name), help = QString::fromUtf8(o.help);
    parser_.addOption(o.value ? QCommandLineOption(name, help, QString::fromUtf8(o.value),
                                                   o.fallback ? QString::fromUtf8(o.fallback) : QString())
                              : QCommandLineOption(name, help));
  }
  QCommandLineOption editLoop(QStringLiteral("test-edit-loop"),
                              QStringLiteral("Test only: an edit every MS ms, a save every 25."),
                              QStringLiteral("MS"));
  editLoop.setFlags(QCommandLineOption::HiddenFromHelp);
  parser_.addOption(editLoop);
}

bool EditorScript::isSet(const QString& name) const { return parser_.isSet(name); }
QString EditorScript::value(const QString& name) const { return parser_.value(name); }

int EditorScript::check() const {
  if (isSet(QStringLiteral("workspace"))) {
    const QString name = value(QStringLiteral("workspace"));
    if (name != QStringLiteral("aerial") && name != QStringLiteral("sequence") &&
        name != QStringLiteral("facade") && name != QStringLiteral("model")) {
      std::fprintf(stderr, "error: --workspace: unknown workspace '%s' (aerial, sequence, facade, model)\n",
                   qPrintable(name));
      return 2;
    }
  }
  return 0;
}

MainWindow::Options EditorScript::windowOptions() const {
  const bool shot = isSet(QStringLiteral("screenshot"));
  MainWindow::Options options = MainWindow::optionsFromEnvironment();
  if (shot) {
    // Deterministic pictures: no dialogs, no saved window layout, autosaves left alone.
    options.interactive = false;
    options.restoreSettings = false;
    options.recovery = MainWindow::RecoveryPolicy::Ignore;
  }
  return options;
}

int EditorScript::run(QCoreApplication& app, MainWindow& window, QStringList inputs, const QElapsedTimer& clock) {
  const bool shot = isSet(QStringLiteral("screenshot"));
  FirstPaintProbe probe(clock);
  if (isSet(QStringLiteral("timing"))) window.installEventFilter(&probe);
  if (shot) {
    const QStringList wh = value(QStringLiteral("size")).split(QLatin1Char('x'));
    const int w = wh.size() == 2 ? wh[0].toInt() : 1280;
    const int h = wh.size() == 2 ? wh[1].toInt() : 800;
    window.resize(w > 0 ? w : 1280, h > 0 ? h : 800);
  }
  window.show();

  bool ok = true;
  if (isSet(QStringLiteral("project"))) inputs = QStringList{value(QStringLiteral("project"))};
  if (!inputs.isEmpty()) {
    ok = window.openPaths(inputs);
  } else if (!shot) {
    QTimer::singleShot(0, &window, [&window]() { window.checkUntitledRecovery(); });
  }
  if (!shot) {
    if (isSet(QStringLiteral("workspace"))) window.setWorkspace(value(QStringLiteral("workspace")));
    if (isSet(QStringLiteral("test-edit-loop"))) startEditLoop(window, std::max(1, value(QStringLiteral("test-edit-loop")).toInt()), clock);
    if (isSet(QStringLiteral("run-mosaic")) || isSet(QStringLiteral("run-clean"))) {
      const bool runMosaic = isSet(QStringLiteral("run-mosaic")), runClean = isSet(QStringLiteral("run-clean"));
      QObject::connect(window.jobRunner(), &JobRunner::busyChanged, &window,
                       [&window, runMosaic, runClean, done = false](bool busy) mutable {
                         if (!busy && !done && window.session()->sequence()->isLoaded()) {
                           done = true;
                           QTimer::singleShot(0, &window, [&window, runMosaic, runClean]() {
                             if (runMosaic) window.runMosaic();
                             else if (runClean) window.sequenceWorkspace()->runClean();
                           });
                         }
                       });
    }
    return app.exec();
  }

  // --screenshot-during F: PATH with "-during" before the suffix, once the clean/mosaic job
  // passes F (loads are skipped: they have no preview worth seeing).
  if (isSet(QStringLiteral("screenshot-during"))) {
    const double at = value(QStringLiteral("screenshot-during")).toDouble();
    QFileInfo fi(value(QStringLiteral("screenshot")));
    const QString path = fi.path() + QLatin1Char('/') + fi.completeBaseName() + QStringLiteral("-during.png");
    QObject::connect(window.jobRunner(), &JobRunner::progressChanged, &window,
                     [&window, at, path, done = false](double f, const QString& stage) mutable {
                       if (done || f < at || window.jobRunner()->title().startsWith(QStringLiteral("Load"))) return;
                       done = true;
                       QApplication::processEvents();  // the preview that came with this progress
                       window.grab().toImage().save(path, "PNG");
                       std::fprintf(stderr, "screenshot during the job (%.0f %%, %s): %s\n", f * 100,
                                    qPrintable(stage), qPrintable(QFileInfo(path).absoluteFilePath()));
                     });
  }
  // --screenshot: wait for the loads (and the mosaic), then grab the window.
  constexpr int kTimeoutMs = 120000;
  StallProbe stall(window.jobRunner());
  if (!window.waitForJobs(kTimeoutMs)) {
    std::fprintf(stderr, "error: jobs did not finish within %d s\n", kTimeoutMs / 1000);
    return 1;
  }
  if (ok && window.jobRunner()->lastOutcome() == JobRunner::Outcome::Failed) ok = false;
  // The Model workspace decodes its texture files in a job of its own.
  for (auto* model : window.findChildren<ModelWorkspace*>()) model->waitForTextures(kTimeoutMs);
  if (isSet(QStringLiteral("run-mosaic"))) {
    const JobRun r = runScreenshotJob(window, "mosaic", window.runMosaic(), kTimeoutMs);
    if (r == JobRun::NotStarted)
      std::fprintf(stderr, "error: cannot run the mosaic (no loaded sequence with >= 2 frames)\n");
    if (r != JobRun::Succeeded) ok = false;
  }
  auto* facade = qobject_cast<FacadeWorkspace*>(window.workspace(QStringLiteral("facade")));
  auto runFacadeJob = [&](const char* what, bool started) {
    const JobRun r = runScreenshotJob(window, what, started, kTimeoutMs);
    if (r == JobRun::NotStarted)
      std::fprintf(stderr, "error: %s: could not start (%s)\n", what, qPrintable(window.lastError()));
    else if (r == JobRun::Succeeded && isSet(QStringLiteral("timing")))
      std::fprintf(stderr, "timing: %s result applied in %.1f ms\n", what, window.jobRunner()->lastApplyMs());
    if (r != JobRun::Succeeded) ok = false;
  };
  if (facade && isSet(QStringLiteral("run-lattice"))) runFacadeJob("find windows", facade->findWindows());
  if (facade && isSet(QStringLiteral("run-parse"))) runFacadeJob("parse windows", facade->parseWindows());
  if (facade && isSet(QStringLiteral("facade-run"))) {
    for (const QString& job : value(QStringLiteral("facade-run")).split(QLatin1Char(','), Qt::SkipEmptyParts)) {
      const QString j = job.trimmed();
      if (j.startsWith(QStringLiteral("resolve:"))) {  // resolve:N runs N MCMC iterations
        FacadeOptions o = facade->facadeDocument()->options();
        o.lattice.mcmc.iterations = j.mid(8).toInt();
        facade->facadeDocument()->setOptions(o);
        runFacadeJob("re-solve", facade->resolve());
      } else if (j.startsWith(QStringLiteral("like:"))) {
        const QStringList v = j.mid(5).split(QLatin1Char(':'));
        if (v.size() != 4) {
          std::fprintf(stderr, "error: --facade-run: like:X:Y:W:H, not '%s'\n", qPrintable(j));
          ok = false;
          continue;
        }
        runFacadeJob("find windows like this",
                     facade->findLike(QRectF(v[0].toDouble(), v[1].toDouble(), v[2].toDouble(), v[3].toDouble())));
      } else if (j.startsWith(QStringLiteral("export-lattice:"))) {
        if (!facade->exportLattice(j.mid(15))) ok = false;
      } else if (j == QStringLiteral("resolve")) runFacadeJob("re-solve", facade->resolve());
      else if (j == QStringLiteral("complete")) runFacadeJob("complete", facade->completeLattice());
      else if (j == QStringLiteral("segment")) runFacadeJob("segment wall", facade->segmentWall());
      else if (j == QStringLiteral("scrub")) runFacadeJob("scrub", facade->scrub());
      else if (j == QStringLiteral("bricks")) runFacadeJob("find bricks", facade->findBricks());
      else if (j == QStringLiteral("rectify")) runFacadeJob("rectify", facade->rectifyAuto());
      else if (j == QStringLiteral("find")) runFacadeJob("find windows", facade->findWindows());
      else if (j == QStringLiteral("accept-all")) facade->action(QStringLiteral("acceptAll"))->trigger();
      else {
        std::fprintf(stderr, "error: --facade-run: unknown job '%s'\n", qPrintable(j));
        ok = false;
      }
    }
  }
  if (facade && isSet(QStringLiteral("facade-swipe")))
    facade->facadeDocument()->setShowClean(true, value(QStringLiteral("facade-swipe")).toDouble());
  if (facade && isSet(QStringLiteral("facade-tool"))) facade->setTool(value(QStringLiteral("facade-tool")));
  if (facade && isSet(QStringLiteral("show-tokens"))) facade->facadeDocument()->setShowTokens(true);
  if (facade && isSet(QStringLiteral("select-node"))) {
    const auto& l = facade->facadeDocument()->lattice();
    int id = value(QStringLiteral("select-node")).toInt();
    if (id < 0 && !l.windows.empty()) id = l.windows.front().node;
    facade->facadeDocument()->setSelectedNode(id >= 0 && id < l.nodeCount() ? id : -1);
  }
  if (ok && isSet(QStringLiteral("run-clean"))) {
    const JobRun r = runScreenshotJob(window, "clean", window.sequenceWorkspace()->runClean(), kTimeoutMs);
    const auto* c = r == JobRun::Succeeded ? window.session()->sequence()->clean().get() : nullptr;
    if (r == JobRun::NotStarted)
      std::fprintf(stderr, "error: cannot run clean: %s\n", qPrintable(window.lastError()));
    else if (r == JobRun::Succeeded && !c)  // succeeded without a result
      std::fprintf(stderr, "error: clean: %s\n", qPrintable(window.jobRunner()->lastMessage()));
    else if (c)
      std::fprintf(stderr,
                   "clean: |omega| %d, stage 1 %d, stage 2 %d, unfilled %d px; mosaic %.0f ms, "
                   "learning %.0f ms, stage 1 %.0f ms, stage 2 %.0f ms, total %.0f ms\n",
                   c->result.omega_pixels, c->result.stage1_pixels, c->result.stage2_pixels,
                   c->result.unfilled_pixels, c->result.mosaic_ms, c->result.learning_ms,
                   c->result.stage1_ms, c->result.stage2_ms, c->result.total_ms);
    if (!c) ok = false;
  }
  if (ok && isSet(QStringLiteral("compare"))) window.sequenceWorkspace()->setCompare(true, value(QStringLiteral("compare")).toDouble());
  if (ok && isSet(QStringLiteral("replay-at"))) {
    // The replay as the user sees it: the action, then its timer, until the fraction is shown.
    SequenceWorkspace* seq = window.sequenceWorkspace();
    seq->action(QStringLiteral("replayStage1"))->trigger();
    Stage1ReplayPlayer* player = seq->stage1Replay();
    const double at = std::clamp(value(QStringLiteral("replay-at")).toDouble(), 0.0, 1.0);
    QElapsedTimer t;
    t.start();
    while (player->isRunning() && player->step() < at * player->steps() && t.elapsed() < 30000)
      QApplication::processEvents(QEventLoop::AllEvents, 20);
    if (player->steps() == 0) {
      std::fprintf(stderr, "error: --replay-at: nothing to replay (%s)\n", qPrintable(window.lastError()));
      ok = false;
    } else {
      player->pause();
      std::fprintf(stderr, "replay: %d of %d Stage 1 patches shown\n", player->step(), player->steps());
    }
  }
  if (auto* aerial = qobject_cast<AerialWorkspace*>(window.workspace(QStringLiteral("aerial")))) {
    // Aerial jobs one after the other, each to completion (the pictures of the story).
    const auto runAerial = [&](const char* what, bool started) {
      const JobRun r = runScreenshotJob(window, what, started, kTimeoutMs);
      if (r == JobRun::NotStarted) std::fprintf(stderr, "error: cannot run %s (see above)\n", what);
      if (r != JobRun::Succeeded) ok = false;
    };
    if (isSet(QStringLiteral("select")) && !aerial->selectBuilding(value(QStringLiteral("select")))) ok = false;
    if (isSet(QStringLiteral("run-plan"))) runAerial("Plan Views", aerial->planViews());
    if (isSet(QStringLiteral("run-trace"))) runAerial("Correct Track", aerial->correctTrack());
    if (isSet(QStringLiteral("trace-paused-at"))) {  // the live tracer, paused at iteration N (the job stays open)
      const int n = std::max(1, value(QStringLiteral("trace-paused-at")).toInt());
      aerial->panel()->startPaused()->setChecked(true);
      const bool started = aerial->correctTrack();
      QElapsedTimer waited;
      waited.start();
      const auto waitPaused = [&](int iteration) {
        while (started && waited.elapsed() < kTimeoutMs &&
               !(aerial->tracerPaused() && aerial->liveFrame().iteration >= iteration))
          QApplication::processEvents(QEventLoop::AllEvents, 20);
      };
      waitPaused(1);
      if (n > 1) {
        aerial->panel()->traceStepCount()->setValue(n - 1);
        aerial->panel()->traceStepNButton()->click();
        waitPaused(n);
      }
      if (!aerial->tracerPaused()) ok = false;
    }
    if (isSet(QStringLiteral("play-at"))) aerial->setPlaybackDistance(value(QStringLiteral("play-at")).toDouble() * aerial->playbackLength());
    if (isSet(QStringLiteral("draw-footprint"))) {  // "x,y;x,y;…" image pixels; repeating the first closes it
      for (const QString& v : value(QStringLiteral("draw-footprint")).split(QLatin1Char(';'), Qt::SkipEmptyParts)) {
        const QStringList xy = v.split(QLatin1Char(','));
        if (xy.size() == 2)
          aerial->addDraftVertex(aerial->aerialDocument()->sceneToWorld({xy[0].toDouble(), xy[1].toDouble()}));
      }
    }
  }
  if (isSet(QStringLiteral("workspace"))) window.setWorkspace(value(QStringLiteral("workspace")));
  if (isSet(QStringLiteral("show-layers"))) {
    const QStringList keys = value(QStringLiteral("show-layers")).split(QLatin1Char(','), Qt::SkipEmptyParts);
    Document* doc = window.currentWorkspace()->document();
    for (const Layer& l : doc->layers()) doc->setLayerVisible(l.key, keys.contains(l.key));
  }
  window.currentWorkspace()->view()->fitToWindow();
  if (isSet(QStringLiteral("view-rect"))) {
    QApplication::processEvents();  // the final layout first: fitInView centres in the real viewport
    const QStringList r = value(QStringLiteral("view-rect")).split(QLatin1Char(','));
    if (r.size() == 4)
      window.currentWorkspace()->view()->fitInView(QRectF(r[0].toDouble(), r[1].toDouble(), r[2].toDouble(), r[3].toDouble()),
                                                   Qt::KeepAspectRatio);
  }
  QApplication::processEvents();
  if (isSet(QStringLiteral("timing"))) {
    std::fprintf(stderr, "timing: worst GUI stall while jobs ran: %.1f ms; last result applied in %.1f ms\n",
                 stall.worstMs(), window.jobRunner()->lastApplyMs());
  }
  QWidget* grabbed = &window;
  if (isSet(QStringLiteral("screenshot-widget"))) {
    grabbed = window.findChild<QWidget*>(value(QStringLiteral("screenshot-widget")));
    if (!grabbed) {
      std::fprintf(stderr, "error: --screenshot-widget: no widget named '%s'\n", qPrintable(value(QStringLiteral("screenshot-widget"))));
      return 1;
    }
  }
  // A widget inside a scroll area is grabbed whole (its size hint), the window as it is.
  const QSize grabSize = grabbed == &window ? window.size() : grabbed->size().expandedTo(grabbed->sizeHint());
  const QImage image = grabbed->grab(QRect(QPoint(0, 0), grabSize)).toImage();
  const QString out = value(QStringLiteral("screenshot"));
  if (image.isNull() || !image.save(out, "PNG")) {
    std::fprintf(stderr, "error: %s: cannot write the screenshot\n", qPrintable(out));
    return 1;
  }
  std::fprintf(stderr, "screenshot: %s (%dx%d)%s\n", qPrintable(QFileInfo(out).absoluteFilePath()),
               image.width(), image.height(), ok ? "" : " — with errors, see above");
  if (!window.lastError().isEmpty()) std::fprintf(stderr, "error: %s\n", qPrintable(window.lastError()));
  return ok ? 0 : 1;
}

}  // namespace fl::ui::testing
