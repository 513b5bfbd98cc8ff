#pragma once
// The Sequence workspace (thesis ch. 4): the image view over a filmstrip of the frames, the
// Mosaic and Clean options, Sequence ▸ Clean (runs fl::pipeline::runCleanJob through the
// JobRunner: progress, ETA, live preview of the filling, Cancel; result = one undo step), the
// Ω mask brush, a median | clean swipe compare, the source-frame map with a legend and a
// "frame k (name)" read-out under the cursor, and File ▸ Export Clean Mosaic… (PNG/TIFF +
// JSON provenance sidecar, atomic).
#include <QHash>
#include <QPointF>

#include "ui/workspaces/workspace.h"

class QAction;
class QButtonGroup;
class QCheckBox;
class QComboBox;
class QGroupBox;
class QLabel;
class QPushButton;
class QSlider;
class QSpinBox;
class QToolButton;

namespace fl::ui {

class CleanOptionsPanel;
class Filmstrip;
class MadHistogram;
class MaskBrushTool;
class MosaicOptionsPanel;
class SequenceDocument;
class Stage1ReplayPlayer;

class SequenceWorkspace : public Workspace {
  Q_OBJECT

 public:
  SequenceWorkspace(SequenceDocument* doc, QWidget* parent = nullptr);
  ~SequenceWorkspace() override;

  Filmstrip* filmstrip() const { return filmstrip_; }
  SequenceDocument* sequence() const { return seq_; }
  CleanOptionsPanel* cleanPanel() const { return cleanPanel_; }
  MaskBrushTool* maskBrush() const { return brush_; }
  // Sequence ▸ Replay Stage 1 (action "replayStage1").
  Stage1ReplayPlayer* stage1Replay() const { return replay_; }
  QSpinBox* brushRadius() const { return radius_; }
  QSlider* compareSlider() const { return compareSlider_; }
  QLabel* cleanStatus() const { return status_; }
  // Live pixel counts of the running clean ("stage 1: N filled, M left"), from its previews.
  QLabel* cleanCounts() const { return counts_; }
  QLabel* legend() const { return legend_; }
  MadHistogram* madHistogram() const { return histogram_; }
  // Where the next Clean starts: registration | mask | stage1 | stage2 (item data); the later
  // stages are enabled once a run left its cache (SequenceDocument::cleanCache).
  QComboBox* rerunFrom() const { return rerunFrom_; }
  // "clean", "maskBrush", "resetMask", "compare", "replayStage1", "exportClean".
  QAction* action(const QString& name) const { return actions_.value(name); }

  void addMenus(QMenuBar* bar) override;

  // Sequence ▸ Clean on the included frames with the document's options and mask edit.
  // False (reported) when it cannot start.
  bool runClean();
  QString toolHint() const override;
  // File ▸ Export Clean Mosaic: writes PATH (.png/.tif/.tiff) and PATH's base + ".json"
  // through a job, atomically. False (reported) when it cannot start.
  bool exportClean(const QString& path);
  // Median | clean swipe: `split` in [0, 1] is where the clean part starts (from the left).
  void setCompare(bool on, double split = 0.5);
  // What the source-frame map says at a mosaic position ("frame 3 (frame_002.png)"), or empty.
  QString sourceTextAt(const QPointF& scenePos) const;
  const QString& lastSourceText() const { return sourceText_; }

 private:
  void createActions();
  QWidget* createOptionsWidget();
  void updateActions();
  void updateCompare();
  void applyThreshold(double threshold);
  void updateResultInfo();
  void updateLegend();
  void onProgress(double fraction, const QString& stage);
  void onCursor(const QPointF& scenePos, bool inside);
  QString exportDialogPath();

  SequenceDocument* seq_;
  Filmstrip* filmstrip_;
  MosaicOptionsPanel* mosaicPanel_ = nullptr;
  CleanOptionsPanel* cleanPanel_ = nullptr;
  MaskBrushTool* brush_ = nullptr;
  Stage1ReplayPlayer* replay_ = nullptr;
  QSpinBox* radius_ = nullptr;
  MadHistogram* histogram_ = nullptr;
  QButtonGroup* modeGroup_ = nullptr;
  QSlider* compareSlider_ = nullptr;
  QLabel* status_ = nullptr;
  QLabel* counts_ = nullptr;
  bool countsShowReplay_ = false;  // counts_ holds the replay's "k of n" line
  QComboBox* rerunFrom_ = nullptr;
  QLabel* result_ = nullptr;
  QLabel* legend_ = nullptr;
  QHash<QString, QAction*> actions_;
  QString sourceText_;
  bool cleanRunning_ = false;
  bool previewFitted_ = false;
  qint64 cleanStartMs_ = 0;
};

}  // namespace fl::ui
