#pragma once
// The Aerial workspace's options dock: planner options (§3.1.5: FOV, height, d_min/d_max, grid,
// rays, buckets, threshold, method, seed) and tracer options (§3.2.5: particles, dynamics,
// models, seed) bound to the document (copy in, Check(), copy out as one merged undoable
// command), the Plan Views / Correct Track buttons, and the read-outs: selected building,
// coverage, guard count, the MST tour length beside the 2-opt tour length, the corrected
// track's shift from the GPS, model mix, effective sample size and speed.
#include <QList>
#include <QPointer>
#include <QWidget>

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QPushButton;
class QSlider;
class QSpinBox;

namespace fl::ui {

class AerialDocument;

class AerialPanel : public QWidget {
  Q_OBJECT

 public:
  explicit AerialPanel(AerialDocument* doc, QWidget* parent = nullptr);

  QPushButton* planButton() const { return plan_; }
  QPushButton* traceButton() const { return trace_; }
  QDoubleSpinBox* dmax() const { return dmax_; }
  QDoubleSpinBox* grid() const { return grid_; }
  QSpinBox* particles() const { return particles_; }
  // The tracer's road evidence: "gabor" (§3.2.2 bank) or "learned" (item data).
  QComboBox* evidence() const { return evidence_; }
  QLabel* planInfo() const { return planInfo_; }
  QLabel* traceInfo() const { return traceInfo_; }
  QLabel* inputInfo() const { return inputInfo_; }
  // Route playback (after Plan): a checkable play/pause button and a scrub slider over the
  // smoothed tour (0 … kPlaySteps); the workspace drives the camera marker from them.
  static constexpr int kPlaySteps = 1000;
  QPushButton* playButton() const { return play_; }
  QSlider* playSlider() const { return playSlider_; }
  QLabel* playInfo() const { return playInfo_; }
  // Draw Footprint tool: the checkable tool button and the facade height of the new footprint.
  QPushButton* drawButton() const { return draw_; }
  QDoubleSpinBox* drawHeight() const { return drawHeight_; }
  // Live tracer controls (enabled while a trace runs, even though the document is locked):
  // pause, resume, step one GPS epoch or N particle-filter iterations, cancel; the particle
  // colouring (mode or weight) and the live read-out. "Start paused" stops after iteration 1.
  QCheckBox* startPaused() const { return startPaused_; }
  QPushButton* tracePauseButton() const { return tracePause_; }
  QPushButton* traceResumeButton() const { return traceResume_; }
  QPushButton* traceStepFixButton() const { return traceStepFix_; }
  QPushButton* traceStepNButton() const { return traceStepN_; }
  QSpinBox* traceStepCount() const { return traceStepCount_; }
  QPushButton* traceCancelButton() const { return traceCancel_; }
  QComboBox* particleColour() const { return particleColour_; }
  QLabel* liveInfo() const { return liveInfo_; }
  QWidget* liveBox() const { return liveBox_; }
  // Enables the live controls for a running trace (paused or not), or disables them all.
  void setTraceControls(bool running, bool paused);

 Q_SIGNALS:
  void planRequested();
  void traceRequested();

 private:
  void load();
  void store();
  void updateInfo();

  QPointer<AerialDocument> doc_;
  QDoubleSpinBox *fovH_, *fovV_, *dmin_, *dmax_, *grid_, *bucket_, *threshold_;
  QSpinBox *rays_, *seed_, *particles_, *traceSeed_;
  QDoubleSpinBox *mapOffsetE_, *mapOffsetN_;  // the map's registration offset (trace --gps A B ...)
  QComboBox *method_, *dynamics_, *evidence_ = nullptr;
  QCheckBox *m1_, *m2_;
  QPushButton *plan_, *trace_, *play_;
  QSlider* playSlider_;
  QLabel* playInfo_;
  QPushButton* draw_;
  QDoubleSpinBox* drawHeight_;
  QLabel *inputInfo_, *planInfo_, *traceInfo_, *error_;
  QCheckBox* startPaused_;
  QPushButton *tracePause_, *traceResume_, *traceStepFix_, *traceStepN_, *traceCancel_;
  QSpinBox* traceStepCount_;
  QComboBox* particleColour_;
  QLabel* liveInfo_;
  QWidget* liveBox_;
  QList<QWidget*> lockable_;  // disabled while a job runs (the live controls are not)
  bool loading_ = false;
};

}  // namespace fl::ui
