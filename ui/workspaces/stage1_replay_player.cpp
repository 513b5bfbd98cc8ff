#include "ui/workspaces/stage1_replay_player.h"

#include <algorithm>

#include "engine/pipeline/clean_job.h"
#include "ui/documents/sequence_document.h"
#include "ui/views/image_convert.h"

namespace fl::ui {

namespace {
constexpr int kTickMs = 40;  // 25 frames a second
}

Stage1ReplayPlayer::Stage1ReplayPlayer(SequenceDocument* doc, QObject* parent) : QObject(parent), doc_(doc) {
  timer_.setInterval(kTickMs);
  connect(&timer_, &QTimer::timeout, this, &Stage1ReplayPlayer::tick);
  // A new or undone Clean: the replay of the old one no longer applies.
  connect(doc_, &SequenceDocument::cleanChanged, this, &Stage1ReplayPlayer::stop);
}

bool Stage1ReplayPlayer::start(QString* why, int durationMs) {
  stop();
  const auto& c = doc_->clean();
  if (!c) {
    if (why) *why = tr("no Clean result yet: run Sequence ▸ Clean first");
    return false;
  }
  const auto& r = c->result;
  plan_ = makeStage1ReplayPlan(r.stage1_step);
  if (plan_.empty()) {
    if (why) *why = tr("Stage 1 filled no pixel of Ω in the last Clean: nothing to replay");
    return false;
  }
  background_ = r.mosaic.median;
  omega_ = r.omega;
  colours_ = fl::pipeline::sourceFrameVisualization(r.source_frame, static_cast<int>(c->frameNames.size()));
  if (background_.size() != plan_.size || background_.type() != CV_8UC3) {
    if (why) *why = tr("the last Clean's median and source map differ in size: nothing to replay");
    plan_ = {};
    return false;
  }
  const int ticks = std::max(1, durationMs / kTickMs);
  perTick_ = std::max(1, (steps() + ticks - 1) / ticks);
  step_ = 0;
  show();
  timer_.start();
  Q_EMIT runningChanged(true);
  return true;
}

void Stage1ReplayPlayer::stop() {
  const bool was = timer_.isActive();
  timer_.stop();
  if (doc_->layer(QString::fromLatin1(kLayerKey))) doc_->removeLayer(QString::fromLatin1(kLayerKey));
  if (was) Q_EMIT runningChanged(false);
}

void Stage1ReplayPlayer::pause() {
  if (!timer_.isActive()) return;
  timer_.stop();
  Q_EMIT runningChanged(false);
}

void Stage1ReplayPlayer::tick() {
  step_ = std::min(steps(), step_ + perTick_);
  show();
  if (step_ >= steps()) {
    // The last frame stays until the user stops the replay (or starts it again).
    timer_.stop();
    Q_EMIT runningChanged(false);
  }
}

void Stage1ReplayPlayer::show() {
  const cv::Mat frame = renderStage1Replay(plan_, step_, background_, omega_, colours_);
  if (frame.empty()) return;
  // On top of every layer (the mask is at 40, Ω at 45): it is a whole picture of its own.
  doc_->setLayer({QString::fromLatin1(kLayerKey),
                  tr("Stage 1 replay (%1 of %2 patches, in fill order)").arg(step_).arg(steps()),
                  toQImage(frame), {}, 50, true, 1.0});
  Q_EMIT stepped(step_, steps());
}

}  // namespace fl::ui
