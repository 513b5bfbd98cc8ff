// Hardening UI tests, real widgets under QT_QPA_PLATFORM=offscreen:
//  - relinkMissingInputs: a project whose inputs moved opens with a clear message, File ▸
//    Relink Inputs… lists them, new paths are validated, the project file is not touched until
//    the user saves;
//  - killDuringEditLoopLosesAtMostOneInterval: the editor binary runs an edit/save/autosave
//    loop and is killed with SIGKILL; the project file always parses (polled while it runs),
//    the next start offers the recovery, and what is recovered is at least the last autosave
//    or save the editor reported (so at most the edits of the last autosave interval are lost);
//  - responsivenessProbe: every heavy job (mosaic, clean, lattice, parse, plan, trace) through
//    the JobRunner while a 5 ms timer measures the GUI thread's worst stall, then again with a
//    cancel: prints the table of worst stall and cancel latency. Numbers are printed, never
//    asserted (STYLE.md); the outcomes (finished, cancelled, nothing applied) are asserted.
#include <algorithm>
#include <memory>

#include <QtTest>

#include <QDialogButtonBox>
#include <QLineEdit>
#include <QMessageBox>
#include <QProcess>
#include <QPushButton>
#include <QTableWidget>

#include <opencv2/imgcodecs.hpp>

#include "app/cli/bench_workloads.h"
#include "engine/core/error.h"
#include "engine/io/project.h"
#include "engine/synth/sequence.h"
#include "tests/ui/ui_test_util.h"
#include "ui/documents/autosave.h"
#include "ui/documents/project_session.h"
#include "ui/documents/sequence_document.h"
#include "ui/jobs/job_runner.h"
#include "ui/main_window.h"
#include "ui/panels/log_panel.h"
#include "ui/panels/relink_dialog.h"
#include "ui/testing/stall_probe.h"

using fl::ui::JobRunner;
using fl::ui::MainWindow;
using fl::ui::testing::StallProbe;
using namespace fl::ui::test;

namespace {

QByteArray readAll(const QString& file) {
  QFile f(file);
  return f.open(QIODevice::ReadOnly) ? f.readAll() : QByteArray();
}

// max_features of the mosaic options = 1000 + the edit number of the editor's --test-edit-loop.
int editNumber(const fl::io::Project& p) {
  const auto m = p.options.find("mosaic");
  if (m == p.options.end() || !m->contains("max_features")) return 0;
  return (*m)["max_features"].get<int>() - 1000;
}

}  // namespace

class HardenTest : public QObject {
  Q_OBJECT

 private Q_SLOTS:
  void initTestCase();
  void relinkMissingInputs();
  void killDuringEditLoopLosesAtMostOneInterval();
  void responsivenessProbe();

 private:
  QTemporaryDir tmp_;
};

void HardenTest::initTestCase() {
  QVERIFY(tmp_.isValid());
  initUiTestEnvironment(tmp_, QStringLiteral("facadelab-harden-test"), /*removeUntitledAutosave=*/false);
}

void HardenTest::relinkMissingInputs() {
  // A project with a sequence (frames listed) and a facade image, then both moved away.
  const QString root = tmp_.filePath(QStringLiteral("relink"));
  const QString frames = root + QStringLiteral("/frames");
  writeSynthSequence(frames, 4, 160, 120, 3);
  const QString facade = root + QStringLiteral("/facade.png");
  QVERIFY(cv::imwrite(facade.toStdString(), cv::Mat(64, 80, CV_8UC3, cv::Scalar(40, 90, 160))));
  const QString projectFile = root + QStringLiteral("/street.facadelab");
  {
    auto w = makeWindow();
    QVERIFY(w->openSequenceFolder(frames));
    QVERIFY(w->waitForJobs(60000));
    QVERIFY(openImageAndWait(*w, facade));
    QVERIFY(w->saveProjectAs(projectFile));
  }
  const QString movedFrames = root + QStringLiteral("/elsewhere/frames");
  const QString movedFacade = root + QStringLiteral("/elsewhere/facade.png");
  QVERIFY(QDir().mkpath(root + QStringLiteral("/elsewhere")));
  QVERIFY(QDir().rename(frames, movedFrames));
  QVERIFY(QFile::rename(facade, movedFacade));
  const QByteArray before = readAll(projectFile);
  QVERIFY(!before.isEmpty());

  auto w = makeWindow();
  QVERIFY(w->openProject(projectFile));
  QVERIFY(w->waitForJobs(60000));
  // A clear message naming both inputs and what to do; no failed load jobs.
  QVERIFY2(w->lastError().contains(QStringLiteral("Relink Inputs")), qPrintable(w->lastError()));
  QVERIFY2(w->lastError().contains(QStringLiteral("Sequence folder")), qPrintable(w->lastError()));
  QVERIFY2(w->lastError().contains(QStringLiteral("facade.png")), qPrintable(w->lastError()));
  QCOMPARE(w->jobRunner()->lastOutcome(), JobRunner::Outcome::Succeeded);
  QVERIFY(!w->session()->sequence()->isLoaded());
  QVERIFY(!w->session()->isModified());

  // File ▸ Relink Inputs… lists the two inputs.
  QAction* relink = w->action(QStringLiteral("relinkInputs"));
  QVERIFY(relink && relink->isEnabled());
  relink->trigger();
  auto* dialog = w->findChild<fl::ui::RelinkDialog*>();
  QVERIFY(dialog);
  QVERIFY(dialog->isVisible());
  QCOMPARE(dialog->table()->rowCount(), 2);
  QStringList keys;
  for (const auto& m : dialog->missing()) keys << m.key;
  QCOMPARE(keys, (QStringList{QStringLiteral("sequence"), QStringLiteral("facade")}));

  // A wrong path is refused with a message; the dialog stays open.
  auto* seqEdit = dialog->findChild<QLineEdit*>(QStringLiteral("relink.sequence"));
  QVERIFY(seqEdit);
  seqEdit->setText(root + QStringLiteral("/nowhere"));
  auto* ok = dialog->findChild<QDialogButtonBox*>()->button(QDialogButtonBox::Ok);
  QTest::mouseClick(ok, Qt::LeftButton);
  QVERIFY(dialog->isVisible());
  QVERIFY2(dialog->errorText().contains(QStringLiteral("no such folder")), qPrintable(dialog->errorText()));
  QVERIFY(!w->session()->isModified());

  // The right paths: the inputs load, the session is modified, the file is untouched.
  seqEdit->setText(movedFrames);
  QVERIFY(dialog->setNewPath(QStringLiteral("facade"), movedFacade));
  QPointer<fl::ui::RelinkDialog> guard(dialog);
  QTest::mouseClick(ok, Qt::LeftButton);
  QTRY_VERIFY(guard.isNull() || !guard->isVisible());
  QVERIFY(w->waitForJobs(60000));
  QVERIFY(w->session()->sequence()->isLoaded());
  QCOMPARE(w->session()->sequence()->frameCount(), 4);
  QCOMPARE(QString::fromStdString(w->session()->facade()->imagePath().string()), movedFacade);
  QVERIFY(w->session()->facade()->hasImage());
  QVERIFY(w->session()->isModified());
  QCOMPARE(readAll(projectFile), before);  // nothing rewritten before the user saves
  QVERIFY(fl::ui::findMissingInputs(w->session()->snapshot()).isEmpty());
  QVERIFY(!w->relinkInputs());  // nothing missing any more

  // Save: the file now names the new locations and reopens without a message.
  QVERIFY(w->saveProject());
  const fl::io::Project saved = fl::io::Project::load(projectFile.toStdString());
  QCOMPARE(QString::fromStdString(saved.sequence_folder.string()), movedFrames);
  QCOMPARE(QString::fromStdString(saved.facade_image.string()), movedFacade);
  w.reset();
  auto w2 = makeWindow();
  QVERIFY(w2->openProject(projectFile));
  QVERIFY(w2->waitForJobs(60000));
  QVERIFY2(w2->lastError().isEmpty(), qPrintable(w2->lastError()));
  QCOMPARE(w2->session()->sequence()->frameCount(), 4);
}

void HardenTest::killDuringEditLoopLosesAtMostOneInterval() {
  const QString root = tmp_.filePath(QStringLiteral("crash"));
  QVERIFY(QDir().mkpath(root));
  // The editor process and this one look for the autosaves in the same folder (the editor's
  // app-data folder differs from this test-mode process's).
  const QString autosaveDir = root + QStringLiteral("/autosave");
  qputenv("FACADELAB_AUTOSAVE_DIR", autosaveDir.toUtf8());
  const auto unsetAutosaveDir = qScopeGuard([] { qunsetenv("FACADELAB_AUTOSAVE_DIR"); });
  constexpr int kAutosaveMs = 300;
  constexpr int kEditMs = 15;
  std::printf("\nkill -9 during the edit loop (edit every %d ms, save every 25 edits, autosave "
              "every %d ms)\n%-6s %8s %8s %9s %9s %9s %8s %10s\n",
              kEditMs, kAutosaveMs, "round", "edits", "file", "autosave", "recovered", "lost",
              "lost ms", "parses ok");
  // Kill after different numbers of edits, so that the kill lands at different points of the
  // save/autosave cycle (the last one right after a save, 25 | 50).
  const int killAfter[] = {37, 71, 50};
  for (int round = 0; round < 3; ++round) {
    const QString projectFile = root + QStringLiteral("/edits%1.facadelab").arg(round);
    fl::io::Project p;
    p.name = "crash test";
    p.save(projectFile.toStdString());
    QFile::remove(fl::ui::Autosaver::autosavePathFor(projectFile));

    QProcess editor;
    QProcessEnvironment env = QProcessEnvironment::systemEnvironment();
    env.insert(QStringLiteral("QT_QPA_PLATFORM"), QStringLiteral("offscreen"));
    env.insert(QStringLiteral("FACADELAB_AUTOSAVE_MS"), QString::number(kAutosaveMs));
    env.insert(QStringLiteral("FACADELAB_RECOVERY"), QStringLiteral("ignore"));
    env.insert(QStringLiteral("FACADELAB_AUTOSAVE_DIR"), autosaveDir);
    env.insert(QStringLiteral("XDG_CONFIG_HOME"), root + QStringLiteral("/config"));
    env.insert(QStringLiteral("XDG_DATA_HOME"), root + QStringLiteral("/data"));
    editor.setProcessEnvironment(env);
    editor.setProcessChannelMode(QProcess::SeparateChannels);
    editor.start(QStringLiteral(FACADELAB_EDITOR_EXE),
                 {QStringLiteral("--test-edit-loop"), QString::number(kEditMs), projectFile});
    QVERIFY2(editor.waitForStarted(10000), qPrintable(editor.errorString()));

    // Read the loop's report; meanwhile parse the project file as often as possible: a reader
    // must never see a half-written file (atomic rename).
    int lastEdit = 0, lastDurable = 0, parses = 0, parseFailures = 0;
    double lastEditMs = 0.0;
    QMap<int, double> editTime;
    QString firstFailure;
    QByteArray pending;
    QElapsedTimer guard;
    guard.start();
    while (lastEdit < killAfter[round] && guard.elapsed() < 60000) {
      editor.waitForReadyRead(5);
      pending += editor.readAllStandardOutput();
      int nl;
      while ((nl = pending.indexOf('\n')) >= 0) {
        const QList<QByteArray> f = pending.left(nl).trimmed().split(' ');
        pending.remove(0, nl + 1);
        if (f.size() != 3) continue;
        const int n = f[1].toInt();
        if (f[0] == "edit") {
          lastEdit = n;
          lastEditMs = f[2].toDouble();
          editTime[n] = lastEditMs;
        } else if (f[0] == "saved" || f[0] == "autosave") {
          lastDurable = std::max(lastDurable, n);
        }
      }
      try {
        fl::io::Project::load(projectFile.toStdString());
        ++parses;
      } catch (const std::exception& e) {
        ++parseFailures;
        if (firstFailure.isEmpty()) firstFailure = QString::fromUtf8(e.what());
      }
      QVERIFY2(editor.state() == QProcess::Running,
               qPrintable(QStringLiteral("editor exited: ") + QString::fromUtf8(editor.readAllStandardError())));
    }
    QVERIFY2(lastEdit >= killAfter[round], "the editor's edit loop did not report its edits");
    editor.kill();  // SIGKILL: no clean-exit handler runs
    QVERIFY(editor.waitForFinished(10000));
    QCOMPARE(editor.exitStatus(), QProcess::CrashExit);
    // Output written before the kill still counts (the kill can land after a print).
    pending += editor.readAllStandardOutput();
    for (const QByteArray& line : pending.split('\n')) {
      const QList<QByteArray> f = line.trimmed().split(' ');
      if (f.size() != 3) continue;
      if (f[0] == "edit") lastEdit = std::max(lastEdit, f[1].toInt()), editTime[f[1].toInt()] = f[2].toDouble();
      if (f[0] == "saved" || f[0] == "autosave") lastDurable = std::max(lastDurable, f[1].toInt());
    }
    QVERIFY2(parseFailures == 0, qPrintable(firstFailure));

    // On disk: the project file parses; the autosave (if any) parses.
    const fl::io::Project inFile = fl::io::Project::load(projectFile.toStdString());
    const QString autosave = fl::ui::Autosaver::autosavePathFor(projectFile);
    const int fileEdits = editNumber(inFile);
    int autosaveEdits = -1;
    if (QFileInfo::exists(autosave)) autosaveEdits = editNumber(fl::io::Project::load(autosave.toStdString()));
    const int best = std::max(fileEdits, autosaveEdits);
    // Everything the editor reported as saved or autosaved is on disk.
    QVERIFY2(best >= lastDurable, qPrintable(QStringLiteral("on disk: %1 edits, reported durable: %2")
                                                   .arg(best)
                                                   .arg(lastDurable)));
    QVERIFY(best <= lastEdit);

    // The next start offers the recovery (when the autosave is ahead of the file) and takes it.
    const bool offered = !fl::ui::Autosaver::recoverableFor(projectFile).isEmpty();
    if (autosaveEdits > fileEdits) QVERIFY2(offered, "the autosave ahead of the project is not offered");
    fl::ui::MainWindowOptions o = testOptions();
    o.interactive = true;
    o.recovery = fl::ui::RecoveryPolicy::Ask;
    auto w = makeWindow(o);
    bool asked = false;
    QTimer answer;
    answer.setInterval(20);
    connect(&answer, &QTimer::timeout, this, [&asked]() {
      auto* box = qobject_cast<QMessageBox*>(QApplication::activeModalWidget());
      if (!box) return;
      if (QAbstractButton* yes = box->button(QMessageBox::Yes)) {  // the recovery question
        asked = asked || box->text().contains(QStringLiteral("did not exit cleanly"));
        yes->click();
      } else if (QAbstractButton* discard = box->button(QMessageBox::Discard)) {
        discard->click();  // "unsaved changes" at close: the test exits without saving
      }
    });
    answer.start();
    QVERIFY(w->openProject(projectFile));
    QCOMPARE(asked, offered);
    const int recovered = editNumber(w->session()->snapshot());
    QCOMPARE(recovered, best);
    if (offered) QVERIFY(w->session()->isModified());
    const double lostMs = editTime.contains(best) || best == 0
                              ? editTime.value(lastEdit) - editTime.value(best, 0.0)
                              : -1.0;
    std::printf("%-6d %8d %8d %9d %9d %9d %8.0f %10d\n", round, lastEdit, fileEdits, autosaveEdits,
                recovered, lastEdit - recovered, lostMs, parses);
    std::fflush(stdout);
    w->close();  // a clean exit removes the autosave
    answer.stop();
    QVERIFY(!QFileInfo::exists(autosave));
  }
}

void HardenTest::responsivenessProbe() {
  fl::cli::bench::WorkloadOptions wo;
  wo.quick = qEnvironmentVariableIsSet("FACADELAB_PROBE_QUICK");
  // FACADELAB_PROBE_ONLY=lattice,trace: only these (by hand, when looking into one job).
  std::vector<std::string> only;
  for (const QString& n : qEnvironmentVariable("FACADELAB_PROBE_ONLY").split(QLatin1Char(','), Qt::SkipEmptyParts))
    only.push_back(n.toStdString());
  std::vector<fl::cli::bench::Workload> workloads = fl::cli::bench::makeWorkloads(wo, only);
  QCOMPARE(workloads.size(), only.empty() ? std::size_t{7} : only.size());
  auto w = makeWindow();
  JobRunner* runner = w->jobRunner();
  fl::ui::Document* doc = w->session()->facade();

  struct Row {
    std::string name, size;
    double runMs = 0, stallMs = 0, cpuMs = 0, cancelAtMs = 0, cancelMs = 0;
  };
  std::vector<Row> rows;
  for (const auto& wl : workloads) {
    Row row{wl.name, wl.size};
    auto work = [&wl](const fl::JobContext& ctx) { return wl.run(ctx); };
    // 1. To completion; the result is applied on the GUI thread.
    {
      std::string summary;
      StallProbe probe(runner);
      QElapsedTimer t;
      t.start();
      QVERIFY(runner->start<std::string>(QString::fromStdString(wl.name), doc, work,
                                         [&summary](std::string&& s) { summary = s; }));
      QVERIFY2(runner->waitForIdle(600000), wl.name.c_str());
      row.runMs = t.nsecsElapsed() * 1e-6;
      QVERIFY2(runner->lastOutcome() == JobRunner::Outcome::Succeeded,
               qPrintable(QString::fromStdString(wl.name) + QStringLiteral(": ") + runner->lastMessage()));
      QVERIFY2(!summary.empty(), wl.name.c_str());
      row.stallMs = probe.worstMs();
      row.cpuMs = probe.worstCpuMs();
    }
    // 2. Cancelled once the job reports progress past 20 % of its work (or a second stage):
    //    it must end as Cancelled, nothing applied.
    {
      bool applied = false;
      StallProbe probe(runner);
      QElapsedTimer t;
      t.start();
      QString firstStage;
      QMetaObject::Connection c = connect(
          runner, &JobRunner::progressChanged, this, [&](double f, const QString& stage) {
            if (firstStage.isEmpty()) firstStage = stage.isEmpty() ? QStringLiteral("-") : stage;
            if ((f >= 0.2 || (stage != firstStage && !stage.isEmpty())) && row.cancelAtMs == 0) {
              row.cancelAtMs = t.nsecsElapsed() * 1e-6;
              runner->cancel();
            }
          });
      QVERIFY(runner->start<std::string>(QString::fromStdString(wl.name), doc, work,
                                         [&applied](std::string&&) { applied = true; }));
      QVERIFY2(runner->waitForIdle(600000), wl.name.c_str());
      disconnect(c);
      QVERIFY2(row.cancelAtMs > 0, qPrintable(QString::fromStdString(wl.name) +
                                              QStringLiteral(": no progress report to cancel at")));
      QVERIFY2(runner->lastOutcome() == JobRunner::Outcome::Cancelled,
               qPrintable(QString::fromStdString(wl.name) + QStringLiteral(" was not cancelled")));
      QVERIFY(!applied);
      row.cancelMs = runner->lastCancelLatencyMs();
      row.stallMs = std::max(row.stallMs, probe.worstMs());
      row.cpuMs = std::max(row.cpuMs, probe.worstCpuMs());
    }
    QVERIFY(!doc->isLocked());
    rows.push_back(row);
  }
  std::printf("\nresponsiveness probe (%s sizes; targets: worst stall < 50 ms, cancel < 200 ms)\n",
              wo.quick ? "quick" : "issue");
  std::printf("%-8s %-30s %9s %15s %13s %12s %10s\n", "job", "input", "run ms", "worst stall ms",
              "GUI work ms", "cancel at ms", "cancel ms");
  double worstStall = 0, worstCpu = 0, worstCancel = 0;
  for (const Row& r : rows) {
    worstStall = std::max(worstStall, r.stallMs);
    worstCpu = std::max(worstCpu, r.cpuMs);
    worstCancel = std::max(worstCancel, r.cancelMs);
    std::printf("%-8s %-30s %9.0f %15.1f %13.1f %12.0f %10.1f\n", r.name.c_str(), r.size.c_str(),
                r.runMs, r.stallMs, r.cpuMs, r.cancelAtMs, r.cancelMs);
  }
  std::printf("maxima: worst stall %.1f ms (GUI thread's own work %.1f ms of it), cancel %.1f ms\n",
              worstStall, worstCpu, worstCancel);
  std::fflush(stdout);
}

QTEST_MAIN(HardenTest)
#include "harden_test.moc"
