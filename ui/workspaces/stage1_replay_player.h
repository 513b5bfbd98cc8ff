#pragma once
// Sequence ▸ Replay Stage 1: plays the Stage 1 replay (stage1_replay.h) of the document's last
// Clean as a layer over the mosaic, started and stopped by the user after the job. View state
// only: no undo step, nothing saved; a new Clean (or no clean) stops it.
#include <QObject>
#include <QTimer>

#include <opencv2/core.hpp>

#include "ui/workspaces/stage1_replay.h"

namespace fl::ui {

class SequenceDocument;

class Stage1ReplayPlayer : public QObject {
  Q_OBJECT

 public:
  static constexpr const char* kLayerKey = "stage1Replay";

  explicit Stage1ReplayPlayer(SequenceDocument* doc, QObject* parent = nullptr);

  // Starts from the first patch (false, with the reason in `why`, when there is no clean
  // result or Stage 1 filled nothing). The whole replay takes about `durationMs`.
  bool start(QString* why = nullptr, int durationMs = 6000);
  // Stops and removes the layer.
  void stop();
  // Holds the frame shown (the layer stays; start() plays from the beginning again).
  void pause();
  bool isRunning() const { return timer_.isActive(); }
  int step() const { return step_; }
  int steps() const { return static_cast<int>(plan_.patches.size()); }
  const Stage1ReplayPlan& plan() const { return plan_; }

 Q_SIGNALS:
  // After every shown frame (step of steps); running() false once it reached the end.
  void stepped(int step, int steps);
  void runningChanged(bool running);

 private:
  void tick();
  void show();

  SequenceDocument* doc_;
  QTimer timer_;
  Stage1ReplayPlan plan_;
  cv::Mat background_, omega_, colours_;
  int step_ = 0, perTick_ = 1;
};

}  // namespace fl::ui
