#include "engine/core/job.h"

#include <algorithm>

#include "engine/core/error.h"

namespace fl {

struct JobContext::Shared {
  JobSinks sinks;
  std::stop_token stop;
  std::atomic<double> fraction{0.0};
  mutable std::mutex mutex;  // guards stage
  std::string stage;
};

JobContext::JobContext() : shared_(std::make_shared<Shared>()) {}

JobContext::JobContext(JobSinks sinks, std::stop_token stop) : shared_(std::make_shared<Shared>()) {
  shared_->sinks = std::move(sinks);
  shared_->stop = std::move(stop);
}

void JobContext::setProgress(double fraction) const {
  const double f = lo_ + (hi_ - lo_) * std::clamp(fraction, 0.0, 1.0);
  shared_->fraction.store(f, std::memory_order_relaxed);
  if (shared_->sinks.progress) shared_->sinks.progress(f, lastStage());
}

void JobContext::setProgress(double fraction, std::string_view stage) const {
  {
    std::lock_guard lock(shared_->mutex);
    shared_->stage.assign(stage);
  }
  setProgress(fraction);
}

void JobContext::setStage(std::string_view stage) const {
  {
    std::lock_guard lock(shared_->mutex);
    shared_->stage.assign(stage);
  }
  if (shared_->sinks.progress) shared_->sinks.progress(lastFraction(), std::string(stage));
}

void JobContext::publishPreview(const cv::Mat& image, std::string_view label) const {
  if (shared_->sinks.preview && !image.empty()) shared_->sinks.preview(image, std::string(label));
}

void JobContext::log(LogLevel level, std::string_view message) const {
  if (shared_->sinks.log) shared_->sinks.log(level, std::string(message));
}

bool JobContext::stopRequested() const noexcept { return shared_->stop.stop_requested(); }

void JobContext::throwIfCancelled() const {
  if (stopRequested()) throw Cancelled();
}

const std::stop_token& JobContext::stopToken() const noexcept { return shared_->stop; }

JobContext JobContext::sub(double begin, double end) const {
  JobContext child(*this);
  child.lo_ = lo_ + (hi_ - lo_) * std::clamp(begin, 0.0, 1.0);
  child.hi_ = lo_ + (hi_ - lo_) * std::clamp(end, 0.0, 1.0);
  return child;
}

double JobContext::lastFraction() const noexcept {
  return shared_->fraction.load(std::memory_order_relaxed);
}

std::string JobContext::lastStage() const {
  std::lock_guard lock(shared_->mutex);
  return shared_->stage;
}

}  // namespace fl
