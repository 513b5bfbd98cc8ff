#pragma once
// JobRunner: runs one engine job at a time off the GUI thread (Krita/Meshroom model).
//  - the job works on a snapshot of the document's data and gets a fl::JobContext whose
//    stop token is the runner's std::stop_source (cancel() stops it);
//  - progress, previews and log lines come back as queued signals, throttled on the worker
//    (progress <= 20 Hz, previews <= 10 Hz and dropped while the GUI has not taken the last
//    one; previews are converted to QImage on the worker);
//  - on success the result is applied on the GUI thread, typically as ONE QUndoCommand pushed
//    on the target document's stack; a failure (fl::Error) is reported with its message and
//    nothing is applied; a cancelled job applies nothing;
//  - the target document is locked (undo/redo disabled, edits refused) while the job runs.
// Workers never block on the GUI thread (no BlockingQueuedConnection).
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <stop_token>
#include <thread>

#include <QElapsedTimer>
#include <QImage>
#include <QObject>
#include <QPointer>
#include <QString>
#include <QUndoCommand>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "ui/documents/document.h"

namespace fl::ui {

class JobRunner : public QObject {
  Q_OBJECT

 public:
  enum class Outcome { Succeeded, Failed, Cancelled };
  Q_ENUM(Outcome)

  explicit JobRunner(QObject* parent = nullptr);
  // Requests stop and joins the worker (a window closing mid-job).
  ~JobRunner() override;

  // Starts `work` on a worker thread; `apply(result)` runs on the GUI thread if it succeeds.
  // Returns false (and does nothing) while another job runs.
  template <class R>
  bool start(const QString& title, Document* target, std::function<R(const fl::JobContext&)> work,
             std::function<void(R&&)> apply) {
    return startErased(title, target,
                       [work = std::move(work), apply = std::move(apply)](
                           const fl::JobContext& ctx) -> std::function<void()> {
                         auto result = std::make_shared<R>(work(ctx));
                         return [apply, result]() { apply(std::move(*result)); };
                       });
  }

  // Same, the result becomes one undoable command on target->undoStack().
  template <class R>
  bool startCommand(const QString& title, Document* target,
                    std::function<R(const fl::JobContext&)> work,
                    std::function<QUndoCommand*(R&&)> makeCommand) {
    QPointer<Document> doc(target);
    return start<R>(title, target, std::move(work), [doc, makeCommand](R&& r) {
      if (doc) doc->undoStack()->push(makeCommand(std::move(r)));
    });
  }

  bool isBusy() const { return busy_; }
  const QString& title() const { return title_; }
  Document* target() const { return target_; }
  // Requests the running job to stop; finished(Cancelled) follows once it has.
  void cancel();
  // Spins the event loop until idle or `timeoutMs` passed (screenshots, tests). True if idle.
  bool waitForIdle(int timeoutMs);

  Outcome lastOutcome() const { return lastOutcome_; }
  const QString& lastMessage() const { return lastMessage_; }
  // Milliseconds from cancel() to finished(Cancelled) of the last cancelled job (-1: none).
  double lastCancelLatencyMs() const { return cancelLatencyMs_; }
  // Milliseconds the GUI thread spent applying the last successful result (the command).
  double lastApplyMs() const { return applyMs_; }

 Q_SIGNALS:
  void started(const QString& title);
  void progressChanged(double fraction, const QString& stage);
  void previewChanged(const QImage& image, const QString& label);
  void logMessage(int level, const QString& message);
  void cancelRequested();
  void finished(fl::ui::JobRunner::Outcome outcome, const QString& message, double seconds);
  void busyChanged(bool busy);

 private:
  using ErasedWork = std::function<std::function<void()>(const fl::JobContext&)>;
  bool startErased(const QString& title, Document* target, ErasedWork work);
  void onWorkerDone(Outcome outcome, const QString& message, std::function<void()> apply);

  // Worker-side throttling state, shared with the worker thread.
  struct Throttle {
    std::mutex mutex;
    std::chrono::steady_clock::time_point lastProgress{};
    std::chrono::steady_clock::time_point lastPreview{};
    std::string lastStage;
    bool previewPending = false;
    // Trailing edge of the preview throttle: the newest preview that came too soon, delivered
    // once the interval has passed (or, for a job that succeeds, just before its result lands),
    // so that the last state of a stage (e.g. Stage 1's final fill counts) is never lost.
    cv::Mat trailing;
    std::string trailingLabel;
    bool trailingScheduled = false;
  };
  // GUI thread: emits `throttle`'s trailing preview, if any and if it belongs to the running job.
  void deliverTrailingPreview(const std::shared_ptr<Throttle>& throttle);

  std::jthread worker_;
  std::stop_source stop_;
  std::shared_ptr<Throttle> throttle_;
  bool busy_ = false;
  QString title_;
  QPointer<Document> target_;
  QElapsedTimer clock_;
  QElapsedTimer cancelClock_;
  Outcome lastOutcome_ = Outcome::Succeeded;
  QString lastMessage_;
  double cancelLatencyMs_ = -1.0;
  double applyMs_ = 0.0;
};

}  // namespace fl::ui
