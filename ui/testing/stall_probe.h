#pragma once
// The GUI thread's responsiveness while jobs run (the editor's --timing and the hardening
// test's probe): while the runner is busy, the largest gap between ticks of a 5 ms timer minus
// the period (the worst stall as the user sees it), and the most CPU time the GUI thread itself
// spent between two ticks (the work that blocked it; the rest of a stall is waiting for a core
// on a loaded machine). FACADELAB_STALL_TRACE prints every stall over 50 ms.
#include <algorithm>
#include <cstdio>
#include <ctime>

#include <QElapsedTimer>
#include <QObject>
#include <QTimerEvent>

#include "ui/jobs/job_runner.h"

namespace fl::ui::testing {

class StallProbe : public QObject {
 public:
  explicit StallProbe(const JobRunner* runner) : runner_(runner), trace_(qEnvironmentVariableIsSet("FACADELAB_STALL_TRACE")) {
    clock_.start();
    startTimer(5, Qt::PreciseTimer);
  }
  double worstMs() const { return worst_; }
  double worstCpuMs() const { return worstCpu_; }

 protected:
  void timerEvent(QTimerEvent*) override {
    const qint64 now = clock_.nsecsElapsed();
    const double cpu = threadCpuMs();
    const bool busy = runner_->isBusy();
    if (last_ >= 0 && busy && wasBusy_) {
      const double gap = (now - last_) * 1e-6 - 5.0;
      worst_ = std::max(worst_, gap);
      worstCpu_ = std::max(worstCpu_, cpu - lastCpu_);
      if (gap > 50 && trace_) std::fprintf(stderr, "stall %.1f ms ending at %.1f ms\n", gap, now * 1e-6);
    }
    last_ = now;
    lastCpu_ = cpu;
    wasBusy_ = busy;
  }

 private:
  static double threadCpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
  }

  const JobRunner* runner_;
  const bool trace_;
  QElapsedTimer clock_;
  qint64 last_ = -1;
  double lastCpu_ = 0.0;
  bool wasBusy_ = false;
  double worst_ = 0.0;
  double worstCpu_ = 0.0;
};

}  // namespace fl::ui::testing
