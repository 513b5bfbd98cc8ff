#pragma once
// JobContext: what a long engine computation needs from whoever runs it (CLI or GUI):
// progress (fraction + stage text + optional preview image), cancellation (a stop token that
// inner loops poll), and a log sink. Pure C++ — the UI adapts it to signals, the CLI to a
// progress bar. Modelled on COLMAP's controllers (STYLE.md).
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

namespace fl {

enum class LogLevel { Debug, Info, Warning, Error };

// Callbacks are invoked on the job's (worker) thread; sinks must be thread-safe and cheap.
struct JobSinks {
  std::function<void(double fraction, const std::string& stage)> progress;
  std::function<void(const cv::Mat& image, const std::string& label)> preview;
  std::function<void(LogLevel, const std::string&)> log;
};

class JobContext {
 public:
  // A context nobody listens to and nobody cancels (tests, simple calls).
  JobContext();
  JobContext(JobSinks sinks, std::stop_token stop);

  // Progress of this (sub)job, fraction in [0,1] of its own range.
  void setProgress(double fraction) const;
  void setProgress(double fraction, std::string_view stage) const;
  // Sets the stage text; the fraction stays.
  void setStage(std::string_view stage) const;
  // Publishes an intermediate image (copied by the receiver if it keeps it).
  void publishPreview(const cv::Mat& image, std::string_view label) const;
  void log(LogLevel level, std::string_view message) const;
  void info(std::string_view message) const { log(LogLevel::Info, message); }
  void warn(std::string_view message) const { log(LogLevel::Warning, message); }

  bool stopRequested() const noexcept;
  // Throws fl::Cancelled if a stop was requested. Call it in inner loops (every few ms).
  void throwIfCancelled() const;
  const std::stop_token& stopToken() const noexcept;

  // A child context covering [begin, end] of this one's progress range; stage texts are kept.
  JobContext sub(double begin, double end) const;

  double lastFraction() const noexcept;
  std::string lastStage() const;

 private:
  struct Shared;
  std::shared_ptr<Shared> shared_;
  double lo_ = 0.0;
  double hi_ = 1.0;
};

}  // namespace fl
