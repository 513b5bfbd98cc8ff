#include "ui/jobs/job_runner.h"

#include <algorithm>
#include <cstdint>

#include <QCoreApplication>
#include <QEventLoop>
#include <QMetaObject>
#include <QTimer>

#include <opencv2/core.hpp>

#include "engine/core/error.h"
#include "ui/views/image_convert.h"

namespace fl::ui {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kProgressInterval = std::chrono::milliseconds(50);  // <= 20 Hz
constexpr auto kPreviewInterval = std::chrono::milliseconds(100);  // <= 10 Hz

}  // namespace

JobRunner::JobRunner(QObject* parent) : QObject(parent) {}

JobRunner::~JobRunner() {
  stop_.request_stop();
  if (worker_.joinable()) worker_.join();
  if (target_) target_->setLocked(false);
}

bool JobRunner::startErased(const QString& title, Document* target, ErasedWork work) {
  if (busy_) return false;
  if (worker_.joinable()) worker_.join();
  busy_ = true;
  title_ = title;
  target_ = target;
  stop_ = std::stop_source();
  throttle_ = std::make_shared<Throttle>();
  if (target_) target_->setLocked(true);
  clock_.start();
  Q_EMIT busyChanged(true);
  Q_EMIT started(title);
  Q_EMIT progressChanged(0.0, tr("starting"));

  // The sinks run on the worker: they post to this object through the event queue. `self`
  // outlives the worker (the destructor joins it), so posting to it is safe.
  JobRunner* self = this;
  auto throttle = throttle_;
  fl::JobSinks sinks;
  sinks.progress = [self, throttle](double fraction, const std::string& stage) {
    {
      std::lock_guard lock(throttle->mutex);
      const auto now = Clock::now();
      if (stage == throttle->lastStage && now - throttle->lastProgress < kProgressInterval) return;
      throttle->lastStage = stage;
      throttle->lastProgress = now;
    }
    const QString s = QString::fromStdString(stage);
    QMetaObject::invokeMethod(
        self, [self, fraction, s]() { if (self->busy_) Q_EMIT self->progressChanged(fraction, s); },
        Qt::QueuedConnection);
  };
  sinks.preview = [self, throttle](const cv::Mat& image, const std::string& label) {
    {
      std::lock_guard lock(throttle->mutex);
      const auto now = Clock::now();
      if (throttle->previewPending || now - throttle->lastPreview < kPreviewInterval) {
        // Too soon: kept as the trailing preview (the newest wins), delivered when the
        // interval has passed.
        throttle->trailing = image.clone();
        throttle->trailingLabel = label;
        if (throttle->trailingScheduled) return;
        throttle->trailingScheduled = true;
        const auto left = kPreviewInterval - (now - throttle->lastPreview);
        const int waitMs = static_cast<int>(
            std::max<std::int64_t>(1, std::chrono::duration_cast<std::chrono::milliseconds>(left).count()));
        QMetaObject::invokeMethod(
            self,
            [self, throttle, waitMs]() {
              QTimer::singleShot(waitMs, self, [self, throttle]() { self->deliverTrailingPreview(throttle); });
            },
            Qt::QueuedConnection);
        return;
      }
      throttle->previewPending = true;
      throttle->lastPreview = now;
      throttle->trailing.release();  // older than this one
    }
    QImage img = toQImage(image);  // converted here, on the worker
    const QString l = QString::fromStdString(label);
    QMetaObject::invokeMethod(
        self,
        [self, throttle, img = std::move(img), l]() {
          {
            std::lock_guard lock(throttle->mutex);
            throttle->previewPending = false;
          }
          if (self->busy_) Q_EMIT self->previewChanged(img, l);
        },
        Qt::QueuedConnection);
  };
  sinks.log = [self](fl::LogLevel level, const std::string& message) {
    const QString m = QString::fromStdString(message);
    const int lv = static_cast<int>(level);
    QMetaObject::invokeMethod(self, [self, lv, m]() { Q_EMIT self->logMessage(lv, m); },
                              Qt::QueuedConnection);
  };

  fl::JobContext ctx(std::move(sinks), stop_.get_token());
  worker_ = std::jthread([self, ctx, work = std::move(work)]() {
    Outcome outcome = Outcome::Succeeded;
    QString message;
    std::function<void()> apply;
    try {
      apply = work(ctx);
    } catch (const fl::Cancelled&) {
      outcome = Outcome::Cancelled;
    } catch (const fl::Error& e) {
      outcome = Outcome::Failed;
      message = QString::fromStdString(e.what());
    } catch (const std::exception& e) {
      outcome = Outcome::Failed;
      message = QString::fromStdString(e.what());
    } catch (...) {
      outcome = Outcome::Failed;
      message = QStringLiteral("unknown error");
    }
    QMetaObject::invokeMethod(
        self,
        [self, outcome, message, apply = std::move(apply)]() mutable {
          self->onWorkerDone(outcome, message, std::move(apply));
        },
        Qt::QueuedConnection);
  });
  return true;
}

void JobRunner::cancel() {
  if (!busy_ || stop_.stop_requested()) return;
  cancelClock_.start();
  stop_.request_stop();
  Q_EMIT cancelRequested();
  Q_EMIT progressChanged(-1.0, tr("cancelling…"));
}

void JobRunner::deliverTrailingPreview(const std::shared_ptr<Throttle>& throttle) {
  cv::Mat image;
  std::string label;
  {
    std::lock_guard lock(throttle->mutex);
    throttle->trailingScheduled = false;
    if (throttle->trailing.empty()) return;
    image = std::move(throttle->trailing);
    throttle->trailing.release();
    label = std::move(throttle->trailingLabel);
    throttle->lastPreview = Clock::now();
  }
  if (busy_ && throttle == throttle_) Q_EMIT previewChanged(toQImage(image), QString::fromStdString(label));
}

void JobRunner::onWorkerDone(Outcome outcome, const QString& message, std::function<void()> apply) {
  if (worker_.joinable()) worker_.join();  // the worker has nothing left to do but return
  // The last preview the job published is shown before its result lands (a stage faster than
  // the preview interval still shows its final state once).
  if (outcome == Outcome::Succeeded && !stop_.stop_requested() && throttle_) deliverTrailingPreview(throttle_);
  // A job that finished while a stop was pending counts as cancelled: nothing changes.
  if (stop_.stop_requested() && outcome == Outcome::Succeeded) outcome = Outcome::Cancelled;
  const double seconds = clock_.nsecsElapsed() * 1e-9;
  if (outcome == Outcome::Cancelled && cancelClock_.isValid()) {
    cancelLatencyMs_ = cancelClock_.nsecsElapsed() * 1e-6;
  }
  cancelClock_.invalidate();
  if (target_) target_->setLocked(false);
  QString finalMessage = message;
  if (outcome == Outcome::Succeeded && apply) {
    try {
      QElapsedTimer applyClock;
      applyClock.start();
      apply();
      applyMs_ = applyClock.nsecsElapsed() * 1e-6;
    } catch (const std::exception& e) {
      outcome = Outcome::Failed;
      finalMessage = QString::fromStdString(e.what());
    }
  }
  busy_ = false;
  lastOutcome_ = outcome;
  lastMessage_ = finalMessage;
  Q_EMIT finished(outcome, finalMessage, seconds);
  Q_EMIT busyChanged(false);
}

bool JobRunner::waitForIdle(int timeoutMs) {
  if (!busy_) return true;
  QEventLoop loop;
  QTimer timeout;
  timeout.setSingleShot(true);
  connect(&timeout, &QTimer::timeout, &loop, &QEventLoop::quit);
  connect(this, &JobRunner::busyChanged, &loop, [&loop](bool busy) {
    if (!busy) loop.quit();
  });
  timeout.start(timeoutMs);
  loop.exec();
  return !busy_;
}

}  // namespace fl::ui
