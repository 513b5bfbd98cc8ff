#include "ui/workspaces/sequence_workspace.h"
#include "ui/workspaces/stage1_replay_player.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <system_error>

#include <QAction>
#include <QButtonGroup>
#include <QCheckBox>
#include <QComboBox>
#include <QDateTime>
#include <QElapsedTimer>
#include <QFileDialog>
#include <QFileInfo>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QMainWindow>
#include <QMenu>
#include <QMenuBar>
#include <QPainter>
#include <QPushButton>
#include <QRadioButton>
#include <QScrollArea>
#include <QSlider>
#include <QSpinBox>
#include <QStandardItemModel>
#include <QStatusBar>
#include <QTimer>
#include <QToolButton>
#include <QVBoxLayout>

#include <nlohmann/json.hpp>

#include "facadelab_version.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/geometry/homography.h"
#include "engine/inpaint/timeline_inpaint.h"
#include "engine/io/image_io.h"
#include "engine/mosaic/pollution.h"
#include "engine/pipeline/clean_job.h"
#include "ui/commands/clean_commands.h"
#include "ui/documents/sequence_document.h"
#include "ui/file_dialogs.h"
#include "ui/jobs/job_runner.h"
#include "ui/panels/clean_options_panel.h"
#include "ui/panels/filmstrip.h"
#include "ui/panels/jobs_panel.h"
#include "ui/panels/mad_histogram.h"
#include "ui/panels/mosaic_options_panel.h"
#include "ui/panels/panel_widgets.h"
#include "ui/tools/mask_brush.h"
#include "ui/views/image_convert.h"
#include "ui/views/image_view.h"

namespace fl::ui {
namespace {

constexpr int kZCompare = 6;  // over median/clean, under the analysis layers
const QString kCompareKey = QStringLiteral("compare");

struct CleanOutput {
  std::shared_ptr<const MosaicData> mosaic;
  std::shared_ptr<const CleanData> clean;
  std::shared_ptr<const fl::pipeline::CleanCache> cache;
};

// The re-run cache is kept up to this size (it holds every stabilised frame and its timeline).
constexpr std::size_t kMaxCacheBytes = std::size_t(2) << 30;
const QString kLiveLikelihoodKey = QStringLiteral("likelihood_live");

QColor fromBgr(const cv::Vec3b& c) { return QColor(c[2], c[1], c[0]); }

nlohmann::json numberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

// The provenance sidecar of an exported clean texture.
nlohmann::json sidecarJson(const CleanData& c, const QString& imageFile,
                           const fl::pipeline::MosaicJobOptions& mosaicOptions) {
  const auto& r = c.result;
  const auto& m = r.mosaic;
  nlohmann::json j;
  j["generator"] = std::string("facadelab ") + FACADELAB_VERSION;
  j["created_utc"] = QDateTime::currentDateTimeUtc().toString(Qt::ISODate).toStdString();
  j["image"] = QFileInfo(imageFile).fileName().toStdString();
  j["size"] = {r.clean.cols, r.clean.rows};
  j["reference"] = m.reference;  // 0-based, as the Options panel shows it
  if (m.reference >= 0 && m.reference < static_cast<int>(m.frames.size()))
    j["reference_file"] = m.frames[static_cast<std::size_t>(m.reference)].name;
  j["mosaic_size"] = {m.mosaic_size.width, m.mosaic_size.height};
  j["offset"] = {m.offset.x, m.offset.y};
  j["frames"] = nlohmann::json::array();
  for (const auto& f : m.frames) {
    nlohmann::json H = nlohmann::json::array();
    for (double v : fl::geometry::toArray(f.to_mosaic)) H.push_back(v);
    j["frames"].push_back({{"file", f.name}, {"H", H}, {"inliers", f.inliers}, {"rms_px", f.rms_px}});
  }
  j["rms_px"] = {{"initial", m.rms_chained_px}, {"refined", m.rms_refined_px}};
  nlohmann::json options = cleanOptionsToJson(c.options);
  options["mosaic"] = {{"features", mosaicOptions.features},
                       {"max_features", mosaicOptions.max_features},
                       {"ransac_reproj_px", mosaicOptions.ransac_reproj_px},
                       {"reference", mosaicOptions.reference}};
  j["options"] = options;
  j["mask_edited"] = c.usedMaskEdit;
  j["counts"] = {{"omega_pixels", r.omega_pixels},
                 {"stage1_pixels", r.stage1_pixels},
                 {"stage2_pixels", r.stage2_pixels},
                 {"unfilled_pixels", r.unfilled_pixels}};
  j["appearance"] = r.appearance;
  j["classifier_error"] = numberOrNull(r.classifier_error);
  j["training"] = {{"patches", r.training_patches},
                   {"positives", r.training_positives},
                   {"negatives", r.training_negatives}};
  j["timings_ms"] = {{"mosaic", r.mosaic_ms}, {"motion", r.motion_ms}, {"learning", r.learning_ms},
                     {"stage1", r.stage1_ms}, {"stage2", r.stage2_ms}, {"total", r.total_ms}};
  return j;
}

}  // namespace

SequenceWorkspace::SequenceWorkspace(SequenceDocument* doc, QWidget* parent)
    : Workspace(QStringLiteral("sequence"), tr("Sequence"),
                QIcon(QStringLiteral(":/icons/sequence.svg")), doc, parent),
      seq_(doc),
      filmstrip_(new Filmstrip(doc, this)) {
  view_->setPlaceholderText(
      tr("Sequence workspace\n\nOpen a folder of frames (Ctrl+Shift+O) or drop it here,\n"
         "then run the mosaic (Ctrl+M) or Clean (Ctrl+Shift+C)."));
  auto* layout = new QVBoxLayout(this);
  layout->setContentsMargins(0, 0, 0, 0);
  layout->setSpacing(0);
  layout->addWidget(view_, 1);
  layout->addWidget(filmstrip_);
  brush_ = new MaskBrushTool(view_, doc, this);
  replay_ = new Stage1ReplayPlayer(doc, this);
  createActions();
  setOptionsWidget(createOptionsWidget());
  // A new mosaic is larger than a frame: show all of it.
  connect(doc, &SequenceDocument::mosaicChanged, view_, [this, doc]() {
    if (doc->mosaic()) view_->fitToWindow();
  });
  for (auto sig : {&SequenceDocument::framesReset, &SequenceDocument::framesLoaded,
                   &SequenceDocument::mosaicChanged, &SequenceDocument::cleanChanged,
                   &SequenceDocument::maskEditChanged})
    connect(doc, sig, this, &SequenceWorkspace::updateActions);
  connect(doc, &SequenceDocument::frameIncludedChanged, this, &SequenceWorkspace::updateActions);
  connect(doc, &Document::lockedChanged, this, &SequenceWorkspace::updateActions);
  connect(doc, &SequenceDocument::cleanChanged, this, [this]() {
    updateCompare();
    updateResultInfo();
    updateLegend();
  });
  connect(doc, &SequenceDocument::framesReset, this, [this]() {
    status_->clear();
    updateResultInfo();
  });
  connect(doc, &SequenceDocument::mosaicChanged, this, [this]() {
    const auto& m = seq_->mosaic();
    histogram_->setData(m ? m->result.mad : cv::Mat(), m ? m->result.mad_threshold : 0.0);
    // A Clean re-runs the mosaic: the line stays at the edited Ω's threshold, which it used.
    histogram_->setThreshold(seq_->maskEditThreshold());
  });
  connect(doc, &SequenceDocument::maskEditChanged, this,
          [this]() { histogram_->setThreshold(seq_->maskEditThreshold()); });
  connect(doc, &Document::lockedChanged, histogram_, [this](bool locked) { histogram_->setEnabled(!locked); });
  connect(view_, &ImageView::cursorMoved, this,
          [this](const QPointF& p, bool inside, const QColor&, const QString&) { onCursor(p, inside); });
  optionsWidget()->hide();
  updateActions();
  updateResultInfo();
  updateLegend();
}

SequenceWorkspace::~SequenceWorkspace() = default;

void SequenceWorkspace::createActions() {
  auto make = [this](const QString& name, const QString& text, const QKeySequence& key) {
    auto* a = new QAction(text, this);
    a->setObjectName(name);
    if (!key.isEmpty()) a->setShortcut(key);
    actions_.insert(name, a);
    return a;
  };
  QAction* clean = make(QStringLiteral("clean"), tr("&Clean…"), QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_C));
  clean->setText(tr("&Clean"));
  clean->setIcon(QIcon::fromTheme(QStringLiteral("edit-clear")));
  clean->setToolTip(tr("Clean texture map (§4.2–4.3): building likelihood, Stage 1 timeline and "
                       "Stage 2 spatial inpainting of Ω"));
  connect(clean, &QAction::triggered, this, [this]() { runClean(); });

  QAction* brush = make(QStringLiteral("maskBrush"), tr("Ω &Mask Brush"), QKeySequence(Qt::CTRL | Qt::Key_B));
  brush->setCheckable(true);
  brush->setToolTip(tr("Paint to add to Ω (left button) or erase (right button); [ and ] change the radius"));
  connect(brush, &QAction::toggled, this, [this](bool on) {
    brush_->setActive(on);
    if (on) {  // show the Ω being edited
      const bool edited = seq_->layer(QStringLiteral("omega")) != nullptr;
      seq_->setLayerVisible(edited ? QStringLiteral("omega") : QStringLiteral("mask"), true);
    }
  });
  connect(brush_, &MaskBrushTool::activeChanged, brush, &QAction::setChecked);
  connect(brush_, &MaskBrushTool::activeChanged, this, &Workspace::toolHintChanged);
  connect(brush_, &MaskBrushTool::modeChanged, this, &Workspace::toolHintChanged);

  QAction* reset = make(QStringLiteral("resetMask"), tr("&Reset Ω to the MAD Mask"), {});
  connect(reset, &QAction::triggered, this, [this]() {
    if (!seq_->hasMaskEdit() || seq_->isLocked()) return;
    seq_->undoStack()->push(new SetMaskEditCommand(seq_, {}, tr("Reset Ω")));
  });

  QAction* compare = make(QStringLiteral("compare"), tr("Compare Median | Clean"),
                          QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_K));
  compare->setCheckable(true);
  connect(compare, &QAction::toggled, this, [this](bool) { updateCompare(); });

  // Stage 1 is often over before one can watch it: replay it after the job, patch by patch.
  QAction* replay = make(QStringLiteral("replayStage1"), tr("&Replay Stage 1"), {});
  replay->setCheckable(true);
  replay->setStatusTip(tr("Replay the last Clean's Stage 1: the source-frame map building up patch by patch over "
                          "the median, in the order Stage 1 copied them; again to stop"));
  connect(replay, &QAction::triggered, this, [this](bool on) {
    if (!on) {
      replay_->stop();
      return;
    }
    QString why;
    if (!replay_->start(&why)) {
      action(QStringLiteral("replayStage1"))->setChecked(false);
      if (host()) host()->reportError(tr("Replay Stage 1"), why);
    }
  });
  connect(replay_, &Stage1ReplayPlayer::stepped, this, [this](int step, int steps) {
    counts_->setText(tr("Replay: %1 of %2 Stage 1 patches").arg(step).arg(steps));
    counts_->show();
    countsShowReplay_ = true;
  });
  // Checked while the replay's layer is shown (also after its last frame, until stopped); its
  // count line goes with it (a stopped replay still said "529 of 529 Stage 1 patches").
  connect(seq_, &Document::layersChanged, this, [this]() {
    const bool shown = seq_->layer(QString::fromLatin1(Stage1ReplayPlayer::kLayerKey)) != nullptr;
    if (action(QStringLiteral("replayStage1"))->isChecked() != shown) action(QStringLiteral("replayStage1"))->setChecked(shown);
    if (!shown && countsShowReplay_) {
      counts_->hide();
      countsShowReplay_ = false;
    }
  });

  QAction* exp = make(QStringLiteral("exportClean"), tr("Export Clean &Mosaic…"),
                      QKeySequence(Qt::CTRL | Qt::SHIFT | Qt::Key_E));
  // "Mosaic", not "Texture": File also holds the Facade workspace's Export Clean Texture… (the
  // scrubbed facade, §6.4), and two identical entries left the user guessing which is which.
  exp->setStatusTip(tr("Save the clean texture map of the sequence (timeline inpainting, §4.3) as PNG or TIFF"));
  connect(exp, &QAction::triggered, this, [this]() {
    const QString f = exportDialogPath();
    if (!f.isEmpty()) exportClean(f);
  });
}

QWidget* SequenceWorkspace::createOptionsWidget() {
  auto* content = new QWidget();
  content->setObjectName(QStringLiteral("sequenceOptionsContent"));
  auto* layout = new QVBoxLayout(content);
  layout->setContentsMargins(0, 0, 0, 0);
  mosaicPanel_ = new MosaicOptionsPanel(seq_, content);
  layout->addWidget(mosaicPanel_);

  auto* cleanBox = new QGroupBox(tr("Clean (§4.2–4.3)"), content);
  auto* cl = new QVBoxLayout(cleanBox);
  cleanPanel_ = new CleanOptionsPanel(seq_, cleanBox);
  cl->addWidget(cleanPanel_);
  auto* fromRow = new QHBoxLayout();
  auto* fromLabel = new QLabel(tr("Run from"), cleanBox);
  rerunFrom_ = new QComboBox(cleanBox);
  rerunFrom_->setObjectName(QStringLiteral("cleanRerunFrom"));
  rerunFrom_->addItem(tr("Registration (everything)"), QStringLiteral("registration"));
  rerunFrom_->addItem(tr("Mask (median, MAD, likelihood)"), QStringLiteral("mask"));
  rerunFrom_->addItem(tr("Stage 1 (timeline)"), QStringLiteral("stage1"));
  rerunFrom_->addItem(tr("Stage 2 (spatial)"), QStringLiteral("stage2"));
  rerunFrom_->setToolTip(tr("Re-run Clean from this stage: the earlier stages come from the last run "
                            "(same frames and options), the edited Ω is kept as painted"));
  fromLabel->setBuddy(rerunFrom_);
  connect(rerunFrom_, &QComboBox::currentIndexChanged, this, &SequenceWorkspace::updateActions);
  fromRow->addWidget(fromLabel);
  fromRow->addWidget(rerunFrom_, 1);
  cl->addLayout(fromRow);
  auto* run = actionButton(cleanBox, action(QStringLiteral("clean")), "runCleanButton");
  cl->addWidget(run);
  status_ = infoLabel(cleanBox, "cleanStatus");
  cl->addWidget(status_);
  counts_ = infoLabel(cleanBox, "cleanCounts");
  counts_->hide();
  cl->addWidget(counts_);
  auto* replayButton = actionButton(cleanBox, action(QStringLiteral("replayStage1")), "replayStage1Button");
  cl->addWidget(replayButton);

  auto* maskBox = new QGroupBox(tr("Ω target region"), content);
  auto* ml = new QVBoxLayout(maskBox);
  histogram_ = new MadHistogram(maskBox);
  histogram_->setObjectName(QStringLiteral("madHistogram"));
  connect(histogram_, &MadHistogram::thresholdChosen, this, &SequenceWorkspace::applyThreshold);
  ml->addWidget(histogram_);
  auto* brushButton = new QToolButton(maskBox);
  brushButton->setObjectName(QStringLiteral("maskBrushButton"));
  brushButton->setDefaultAction(action(QStringLiteral("maskBrush")));
  brushButton->setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  ml->addWidget(brushButton);
  auto* modeRow = new QHBoxLayout();
  auto* add = new QRadioButton(tr("Add"), maskBox);
  add->setObjectName(QStringLiteral("maskAdd"));
  auto* erase = new QRadioButton(tr("Erase"), maskBox);
  erase->setObjectName(QStringLiteral("maskErase"));
  add->setChecked(true);
  modeGroup_ = new QButtonGroup(maskBox);
  modeGroup_->addButton(add, 0);
  modeGroup_->addButton(erase, 1);
  connect(modeGroup_, &QButtonGroup::idToggled, this, [this](int id, bool on) {
    if (on) brush_->setMode(id == 1 ? MaskBrushTool::Mode::Erase : MaskBrushTool::Mode::Add);
  });
  connect(brush_, &MaskBrushTool::modeChanged, this, [this](MaskBrushTool::Mode m) {
    modeGroup_->button(m == MaskBrushTool::Mode::Erase ? 1 : 0)->setChecked(true);
  });
  modeRow->addWidget(add);
  modeRow->addWidget(erase);
  modeRow->addStretch(1);
  ml->addLayout(modeRow);
  auto* radiusRow = new QHBoxLayout();
  radius_ = new QSpinBox(maskBox);
  radius_->setObjectName(QStringLiteral("maskRadius"));
  radius_->setRange(1, 500);
  radius_->setSuffix(tr(" px"));
  radius_->setValue(brush_->radius());
  connect(radius_, &QSpinBox::valueChanged, brush_, &MaskBrushTool::setRadius);
  connect(brush_, &MaskBrushTool::radiusChanged, radius_, &QSpinBox::setValue);
  radiusRow->addWidget(new QLabel(tr("Radius"), maskBox));
  radiusRow->addWidget(radius_, 1);
  ml->addLayout(radiusRow);
  auto* reset = new QPushButton(tr("Reset Ω"), maskBox);
  reset->setObjectName(QStringLiteral("maskReset"));
  connect(reset, &QPushButton::clicked, action(QStringLiteral("resetMask")), &QAction::trigger);
  connect(action(QStringLiteral("resetMask")), &QAction::changed, reset,
          [reset, this]() { reset->setEnabled(action(QStringLiteral("resetMask"))->isEnabled()); });
  ml->addWidget(reset);
  auto* hint = new QLabel(tr("Re-run Clean to inpaint the edited Ω."), maskBox);
  hint->setWordWrap(true);
  hint->setStyleSheet(QStringLiteral("color: palette(mid)"));
  ml->addWidget(hint);
  // Ω first: after a mosaic its threshold (the MAD histogram, §4.1) and the brush are what the
  // user works with, and on a laptop screen the Options dock is ~300 px under the layers — below
  // the mosaic's and the clean's option rows the histogram was out of sight.
  layout->insertWidget(0, maskBox);
  layout->addWidget(cleanBox);

  auto* resultBox = new QGroupBox(tr("Result"), content);
  auto* rl = new QVBoxLayout(resultBox);
  auto* compare = new QCheckBox(tr("Compare median | clean"), resultBox);
  compare->setObjectName(QStringLiteral("compareCheck"));
  QAction* ca = action(QStringLiteral("compare"));
  connect(compare, &QCheckBox::toggled, ca, &QAction::setChecked);
  connect(ca, &QAction::toggled, compare, &QCheckBox::setChecked);
  connect(ca, &QAction::changed, compare, [compare, ca]() { compare->setEnabled(ca->isEnabled()); });
  rl->addWidget(compare);
  compareSlider_ = new QSlider(Qt::Horizontal, resultBox);
  compareSlider_->setObjectName(QStringLiteral("compareSlider"));
  compareSlider_->setRange(0, 1000);
  compareSlider_->setValue(500);
  compareSlider_->setToolTip(tr("Where the clean texture starts (left: median, right: clean)"));
  connect(compareSlider_, &QSlider::valueChanged, this, [this]() { updateCompare(); });
  connect(ca, &QAction::changed, compareSlider_, [this, ca]() { compareSlider_->setEnabled(ca->isEnabled()); });
  rl->addWidget(compareSlider_);
  result_ = infoLabel(resultBox, "cleanResultInfo");
  result_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  rl->addWidget(result_);
  legend_ = new QLabel(resultBox);
  legend_->setObjectName(QStringLiteral("sourceLegend"));
  rl->addWidget(legend_);
  auto* exportButton = new QToolButton(resultBox);
  exportButton->setDefaultAction(action(QStringLiteral("exportClean")));
  exportButton->setSizePolicy(QSizePolicy::Expanding, QSizePolicy::Fixed);
  rl->addWidget(exportButton);
  layout->addWidget(resultBox);
  layout->addStretch(1);

  auto* scroll = new QScrollArea();
  scroll->setObjectName(QStringLiteral("sequenceOptions"));
  scroll->setWidget(content);
  scroll->setWidgetResizable(true);
  scroll->setFrameShape(QFrame::NoFrame);
  scroll->setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
  return scroll;
}

void SequenceWorkspace::addMenus(QMenuBar* bar) {
  QMenu* sequence = host() ? host()->menu(QStringLiteral("sequence")) : nullptr;
  if (!sequence) sequence = bar->addMenu(tr("&Sequence"));
  sequence->addSeparator();
  sequence->addAction(action(QStringLiteral("clean")));
  sequence->addAction(action(QStringLiteral("maskBrush")));
  sequence->addAction(action(QStringLiteral("resetMask")));
  sequence->addAction(action(QStringLiteral("compare")));
  sequence->addAction(action(QStringLiteral("replayStage1")));
  sequence->addSeparator();
  sequence->addAction(action(QStringLiteral("exportClean")));
  // File ▸ Export: every export of every workspace in one place.
  if (QMenu* ex = host() ? host()->menu(QStringLiteral("export")) : nullptr) {
    ex->addSection(tr("Sequence"));
    ex->addAction(action(QStringLiteral("exportClean")));
  }
  if (JobRunner* runner = host() ? host()->jobRunner() : nullptr) {
    connect(runner, &JobRunner::busyChanged, this, &SequenceWorkspace::updateActions);
    connect(runner, &JobRunner::progressChanged, this, &SequenceWorkspace::onProgress);
    // The filling mosaic is larger than the frame shown before: fit it once.
    connect(runner, &JobRunner::previewChanged, this, [this](const QImage& img, const QString& label) {
      if (!cleanRunning_) return;
      // The building likelihood arrives before Stage 1: a layer while the job runs.
      if (label == QLatin1String(fl::pipeline::kLikelihoodPreviewLabel)) {
        seq_->setLayer({kLiveLikelihoodKey, tr("Building likelihood B (live)"), img, {}, 13, false, 0.8});
      }
      // Stage 1/2 label their previews with the live counts (engine/inpaint fillCounts).
      if (label.contains(QStringLiteral(" filled, "))) {
        counts_->setText(tr("Filling %1").arg(label.toHtmlEscaped()));
        counts_->show();
        countsShowReplay_ = false;
      }
      if (previewFitted_) return;
      previewFitted_ = true;
      // After the window has put the preview into the view (its slot runs after this one).
      QTimer::singleShot(0, view_, [this]() { view_->fitToWindow(); });
    });
    connect(runner, &JobRunner::finished, this,
            [this](JobRunner::Outcome outcome, const QString& message, double seconds) {
              if (!cleanRunning_) return;
              cleanRunning_ = false;
              counts_->hide();  // the result panel has the final counts
              if (seq_->layer(kLiveLikelihoodKey)) seq_->removeLayer(kLiveLikelihoodKey);
              switch (outcome) {
                case JobRunner::Outcome::Succeeded: {
                  const auto& c = seq_->clean();
                  const QString reused = c ? QString::fromStdString(c->result.reused) : QString();
                  status_->setText(reused.isEmpty() ? tr("Clean done in %1.").arg(formatDuration(seconds))
                                                    : tr("Clean done in %1 (reused: %2).")
                                                          .arg(formatDuration(seconds), reused));
                  break;
                }
                case JobRunner::Outcome::Cancelled:
                  status_->setText(tr("Clean cancelled — nothing changed."));
                  break;
                case JobRunner::Outcome::Failed:
                  status_->setText(tr("Clean failed: %1").arg(message));
                  break;
              }
            });
  }
  updateActions();
}

void SequenceWorkspace::updateActions() {
  const JobRunner* runner = host() ? host()->jobRunner() : nullptr;
  const bool busy = runner && runner->isBusy();
  const bool locked = seq_->isLocked();
  action(QStringLiteral("clean"))->setEnabled(runner && !busy && seq_->isLoaded() && seq_->includedCount() >= 3);
  // Later stages only with a cached run to start from.
  if (rerunFrom_) {
    const bool cached = seq_->cleanCache() != nullptr;
    if (!cached && rerunFrom_->currentIndex() != 0) rerunFrom_->setCurrentIndex(0);
    if (auto* model = qobject_cast<QStandardItemModel*>(rerunFrom_->model()))
      for (int i = 1; i < model->rowCount(); ++i) model->item(i)->setEnabled(cached);
    rerunFrom_->setEnabled(!busy && !locked);
    action(QStringLiteral("clean"))->setText(rerunFrom_->currentIndex() == 0
                                                 ? tr("&Clean")
                                                 : tr("Re-run Clean from %1").arg(rerunFrom_->currentText()));
  }
  const bool canPaint = !locked && !seq_->effectiveOmega().empty() && (seq_->mosaic() || seq_->clean());
  action(QStringLiteral("maskBrush"))->setEnabled(canPaint);
  if (!canPaint && brush_->isActive() && !locked) brush_->setActive(false);
  action(QStringLiteral("resetMask"))->setEnabled(!locked && seq_->hasMaskEdit());
  action(QStringLiteral("compare"))->setEnabled(seq_->clean() != nullptr);
  action(QStringLiteral("replayStage1"))->setEnabled(!locked && seq_->clean() != nullptr);
  if (locked) replay_->stop();
  action(QStringLiteral("exportClean"))->setEnabled(runner && !busy && seq_->clean() != nullptr);
}

bool SequenceWorkspace::runClean() {
  JobRunner* runner = host() ? host()->jobRunner() : nullptr;
  if (!runner) return false;
  if (runner->isBusy()) {
    host()->reportError(tr("Clean"), tr("another job (%1) is running; wait for it or cancel it")
                                         .arg(runner->title()));
    return false;
  }
  if (!seq_->isLoaded()) {
    host()->reportError(tr("Clean"), tr("open a sequence folder first (File ▸ Open Sequence Folder…)"));
    return false;
  }
  fl::pipeline::CleanJobOptions options = seq_->cleanOptions();
  options.mosaic = seq_->mosaicOptions();
  options.keep_cache = true;
  fl::pipeline::CleanRerun rerun;
  rerun.from = fl::pipeline::parseCleanStage(rerunFrom_->currentData().toString().toStdString());
  if (rerun.from != fl::pipeline::CleanStage::Registration) {
    rerun.cache = seq_->cleanCache();
    if (!rerun.cache) {
      host()->reportError(tr("Clean"), tr("nothing to re-run from: run Clean from registration first"));
      return false;
    }
  }
  const bool usedEdit = seq_->hasMaskEdit();
  if (usedEdit) options.mask_edit = seq_->maskEdit().clone();  // the job's own snapshot
  try {
    options.Check();
  } catch (const std::exception& e) {
    host()->reportError(tr("Clean options"), QString::fromStdString(e.what()));
    return false;
  }
  std::vector<cv::Mat> frames;
  std::vector<std::string> names;
  QStringList qnames;
  for (int i = 0; i < seq_->frameCount(); ++i) {
    if (!seq_->frame(i).included) continue;
    frames.push_back(seq_->images()[static_cast<size_t>(i)]);
    names.push_back(seq_->frame(i).name.toStdString());
    qnames << seq_->frame(i).name;
  }
  if (frames.size() < 3) {
    host()->reportError(tr("Clean"), tr("at least 3 frames must be included (%1 are): timelines "
                                        "need a previous and a next frame")
                                         .arg(frames.size()));
    return false;
  }
  if (usedEdit && seq_->mosaic() && seq_->maskEdit().size() != seq_->mosaic()->result.median.size()) {
    host()->reportError(
        tr("Clean"), tr("the edited Ω is %1 × %2 px but the mosaic is %3 × %4 px (the frames or "
                        "the registration changed): use Sequence ▸ Reset Ω and paint it again")
                         .arg(seq_->maskEdit().cols)
                         .arg(seq_->maskEdit().rows)
                         .arg(seq_->mosaic()->result.median.cols)
                         .arg(seq_->mosaic()->result.median.rows));
    return false;
  }
  brush_->setActive(false);
  host()->setWorkspace(id());
  QPointer<SequenceDocument> target(seq_);
  const bool started = runner->startCommand<CleanOutput>(
      tr("Clean"), seq_,
      [frames, names, qnames, options, usedEdit, rerun](const fl::JobContext& ctx) -> CleanOutput {
        auto clean = std::make_shared<CleanData>();
        clean->result = fl::pipeline::runCleanJob(frames, names, options, ctx.sub(0.0, 0.97), rerun);
        ctx.setProgress(0.97, "display images");
        std::shared_ptr<const fl::pipeline::CleanCache> cache = std::move(clean->result.cache);
        clean->result.cache.reset();  // the document keeps one cache, not one per undo step
        if (cache && cache->bytes() > kMaxCacheBytes) {
          ctx.info("clean: the re-run cache would take " + std::to_string(cache->bytes() >> 20) +
                   " MiB; not kept (a re-run starts from registration)");
          cache.reset();
        }
        const auto& r = clean->result;
        if (!r.likelihood.empty()) {
          clean->likelihood = toQImage(fl::inpaint::likelihoodVisualization(r.likelihood.building));
          clean->likelihoodApp = toQImage(fl::inpaint::likelihoodVisualization(r.likelihood.app));
          clean->likelihoodMotion = toQImage(fl::inpaint::likelihoodVisualization(r.likelihood.motion));
        }
        auto mosaic = std::make_shared<MosaicData>();
        mosaic->result = r.mosaic;
        // Frames a job dropped are not in the result: name the registered ones.
        for (const auto& f : r.mosaic.frames) mosaic->frameNames << QString::fromStdString(f.name);
        for (const auto& d : r.mosaic.dropped)
          ctx.warn("dropped frame " + d.name + ": " + d.reason);
        mosaic->median = toQImage(r.mosaic.median);
        mosaic->mad = toHeatImage(r.mosaic.mad_vis.empty() ? r.mosaic.mad : r.mosaic.mad_vis);
        mosaic->mask = toMaskOverlay(r.mosaic.mask, QColor(255, 48, 48, 190));
        mosaic->coverage = toHeatImage(r.mosaic.coverage);
        clean->options = options;
        clean->options.mask_edit.release();
        clean->usedMaskEdit = usedEdit;
        clean->frameNames = qnames;
        clean->stage1 = toQImage(r.stage1);
        clean->clean = toQImage(r.clean);
        const int n = static_cast<int>(qnames.size());
        clean->source = toQImage(fl::pipeline::sourceFrameVisualization(r.source_frame, n));
        // The legend's colours come from the same function as the map.
        const int specials[] = {fl::inpaint::kSourceSpatial, fl::inpaint::kSourceUnfilled,
                                fl::inpaint::kSourceMedian};
        cv::Mat ramp(1, n + 3, CV_32S);
        for (int i = 0; i < n; ++i) ramp.at<int>(0, i) = i;
        for (int k = 0; k < 3; ++k) ramp.at<int>(0, n + k) = specials[k];
        const cv::Mat colors = fl::pipeline::sourceFrameVisualization(ramp, n);
        for (int i = 0; i < n; ++i) clean->frameColors << fromBgr(colors.at<cv::Vec3b>(0, i));
        for (int k = 0; k < 3; ++k) clean->specialColors << fromBgr(colors.at<cv::Vec3b>(0, n + k));
        ctx.setProgress(1.0, "done");
        return {std::move(mosaic), std::move(clean), std::move(cache)};
      },
      [target](CleanOutput&& out) -> QUndoCommand* {
        if (target) target->setCleanCache(std::move(out.cache));
        return new ApplyCleanCommand(target, std::move(out.mosaic), std::move(out.clean));
      });
  if (started) {
    cleanRunning_ = true;
    previewFitted_ = false;
    cleanStartMs_ = QDateTime::currentMSecsSinceEpoch();
    status_->setText(tr("Clean: starting on %1 frames%2%3…")
                         .arg(frames.size())
                         .arg(usedEdit ? tr(" with the edited Ω") : QString())
                         .arg(rerun.from == fl::pipeline::CleanStage::Registration
                                  ? QString()
                                  : tr(" from %1").arg(rerunFrom_->currentText())));
  }
  return started;
}

void SequenceWorkspace::onProgress(double fraction, const QString& stage) {
  if (!cleanRunning_) return;
  const double elapsed = (QDateTime::currentMSecsSinceEpoch() - cleanStartMs_) / 1000.0;
  QString eta = tr("ETA —");
  if (fraction > 0.03 && fraction < 1.0) eta = tr("ETA %1").arg(formatDuration(elapsed * (1.0 - fraction) / fraction));
  status_->setText(tr("Clean: %1 — %2 %<br>%3 elapsed · %4")
                       .arg(stage.toHtmlEscaped())
                       .arg(qRound(fraction * 100))
                       .arg(formatDuration(elapsed), eta));
}

void SequenceWorkspace::updateResultInfo() {
  const auto& c = seq_->clean();
  if (!c) {
    result_->setText(tr("No clean texture yet. Run Sequence ▸ Clean (Ctrl+Shift+C)."));
    return;
  }
  const auto& r = c->result;
  result_->setText(
      tr("<b>Clean</b> %1 × %2 px, %3 frames<br>|Ω| %4 px%5<br>Stage 1 (timeline) %6 px · Stage 2 "
         "(spatial) %7 px · unfilled %8 px<br>appearance %9, classifier error %10<br>"
         "mosaic %11 · learning %12 · Stage 1 %13 · Stage 2 %14 · total %15")
          .arg(r.clean.cols)
          .arg(r.clean.rows)
          .arg(c->frameNames.size())
          .arg(r.omega_pixels)
          .arg(c->usedMaskEdit ? tr(" (edited)") : QString())
          .arg(r.stage1_pixels)
          .arg(r.stage2_pixels)
          .arg(r.unfilled_pixels)
          .arg(QString::fromStdString(r.appearance))
          .arg(std::isfinite(r.classifier_error) ? QString::number(r.classifier_error, 'f', 3) : tr("—"))
          .arg(formatDuration(r.mosaic_ms / 1000.0), formatDuration(r.learning_ms / 1000.0),
               formatDuration(r.stage1_ms / 1000.0), formatDuration(r.stage2_ms / 1000.0),
               formatDuration(r.total_ms / 1000.0)));
  // The frames the job left out, each with its reason (the log has them too, but scrolls away).
  if (!r.mosaic.dropped.empty()) {
    QString dropped = tr("<br><b>Dropped %n frame(s)</b>", nullptr, static_cast<int>(r.mosaic.dropped.size()));
    for (const auto& d : r.mosaic.dropped)
      dropped += tr("<br>%1: %2").arg(QString::fromStdString(d.name).toHtmlEscaped(),
                                      QString::fromStdString(d.reason).toHtmlEscaped());
    result_->setText(result_->text() + dropped);
  }
}

void SequenceWorkspace::updateLegend() {
  const auto& c = seq_->clean();
  if (!c || c->frameColors.isEmpty()) {
    legend_->clear();
    legend_->hide();
    return;
  }
  // Source-frame map legend: the frame ramp (first .. last) and the special values.
  const int n = static_cast<int>(c->frameColors.size());
  const int w = 240, rowH = 16;
  const QStringList specials = {tr("Stage 2 (spatial)"), tr("never filled"), tr("median (outside Ω)")};
  const QList<QColor>& specialColors = c->specialColors;
  QPixmap pm(w * devicePixelRatioF(), (rowH * (2 + specials.size()) + 4) * devicePixelRatioF());
  pm.setDevicePixelRatio(devicePixelRatioF());
  pm.fill(Qt::transparent);
  QPainter p(&pm);
  p.setPen(palette().color(QPalette::WindowText));
  const int barW = w - 8;
  for (int i = 0; i < n; ++i) {
    const int x0 = 4 + barW * i / n, x1 = 4 + barW * (i + 1) / n;
    p.fillRect(QRect(x0, 2, std::max(1, x1 - x0), rowH - 4), c->frameColors[i]);
  }
  p.drawText(QRect(4, rowH, barW, rowH), Qt::AlignLeft | Qt::AlignVCenter, tr("first frame"));
  p.drawText(QRect(4, rowH, barW, rowH), Qt::AlignRight | Qt::AlignVCenter, tr("last (%1)").arg(n));
  for (int k = 0; k < specials.size() && k < specialColors.size(); ++k) {
    const int y = rowH * (2 + k) + 2;
    p.fillRect(QRect(4, y + 2, rowH - 4, rowH - 4), specialColors[k]);
    p.drawText(QRect(4 + rowH + 2, y, barW - rowH, rowH), Qt::AlignLeft | Qt::AlignVCenter, specials[k]);
  }
  p.end();
  legend_->setPixmap(pm);
  legend_->setToolTip(tr("Source-frame map: which frame each Ω pixel was copied from (%1 … %2); "
                         "hover the image to read it")
                          .arg(c->frameNames.front(), c->frameNames.back()));
  legend_->show();
}

QString SequenceWorkspace::sourceTextAt(const QPointF& scenePos) const {
  const auto& c = seq_->clean();
  if (!c) return {};
  const cv::Mat& s = c->result.source_frame;
  const int x = static_cast<int>(std::floor(scenePos.x())), y = static_cast<int>(std::floor(scenePos.y()));
  if (s.empty() || x < 0 || y < 0 || x >= s.cols || y >= s.rows) return {};
  const int k = s.at<int>(y, x);
  if (k >= 0 && k < c->frameNames.size()) {
    // Numbered as the filmstrip and the frame layer are (1-based over all frames).
    const QString& name = c->frameNames[k];
    int shown = k + 1;
    for (int i = 0; i < seq_->frameCount(); ++i) {
      if (seq_->frame(i).name == name) shown = i + 1;
    }
    return tr("from frame %1 (%2)").arg(shown).arg(name);
  }
  switch (k) {
    case fl::inpaint::kSourceSpatial: return tr("Stage 2: spatially inpainted");
    case fl::inpaint::kSourceUnfilled: return tr("never filled");
    case fl::inpaint::kSourceMedian: return tr("median (outside Ω)");
    default: return tr("not imaged");
  }
}

void SequenceWorkspace::onCursor(const QPointF& scenePos, bool inside) {
  const auto& c = seq_->clean();
  const Layer* src = seq_->layer(QStringLiteral("source"));
  const Layer* cl = seq_->layer(QStringLiteral("clean"));
  const bool relevant = c && ((src && src->visible) || (cl && cl->visible));
  const QString text = inside && relevant ? sourceTextAt(scenePos) : QString();
  if (text == sourceText_) return;
  sourceText_ = text;
  view_->viewport()->setToolTip(text);
  if (auto* mw = qobject_cast<QMainWindow*>(window()); mw && !text.isEmpty()) {
    mw->statusBar()->showMessage(text, 4000);
  }
}

void SequenceWorkspace::applyThreshold(double threshold) {
  const auto& m = seq_->mosaic();
  if (!m || seq_->isLocked() || m->result.mad_threshold <= 0.0) return;
  // The engine's own Ω rule (§4.1.2: MAD over the threshold, majority smoothing) at the
  // dragged threshold, as one undoable edit of Ω.
  fl::mosaic::PollutionOptions po;
  po.threshold = fl::mosaic::parseMadThreshold(seq_->mosaicOptions().threshold);
  po.majority_size = seq_->mosaicOptions().majority_size;
  po.threshold_scale = std::max(1e-6, threshold / m->result.mad_threshold);
  cv::Mat mask = fl::mosaic::pollutionMask(m->result.mad, m->result.coverage, po).mask;
  seq_->undoStack()->push(
      new SetMaskEditCommand(seq_, std::move(mask), tr("Ω threshold %1").arg(threshold, 0, 'f', 1), threshold));
  // The edited Ω replaces the mosaic's red one on the image (both drawn hid the edit).
  seq_->setLayerVisible(QStringLiteral("omega"), true);
  seq_->setLayerVisible(QStringLiteral("mask"), false);
}

void SequenceWorkspace::setCompare(bool on, double split) {
  compareSlider_->setValue(qRound(std::clamp(split, 0.0, 1.0) * 1000));
  action(QStringLiteral("compare"))->setChecked(on);
  updateCompare();
}

void SequenceWorkspace::updateCompare() {
  const auto& c = seq_->clean();
  QAction* a = action(QStringLiteral("compare"));
  if (!c || !a->isChecked()) {
    if (seq_->layer(kCompareKey)) seq_->removeLayer(kCompareKey);
    if (!c && a->isChecked()) a->setChecked(false);
    return;
  }
  // Left of the split the median, right of it the clean texture, a thin line between (8-bit
  // QImages only: no OpenCV call on the GUI thread).
  const QImage median = toQImage(c->result.mosaic.median);
  QImage img = median.convertToFormat(QImage::Format_RGB32);
  const int x = qRound(img.width() * compareSlider_->value() / 1000.0);
  QPainter p(&img);
  p.drawImage(QRect(x, 0, img.width() - x, img.height()), c->clean,
              QRect(x, 0, img.width() - x, img.height()));
  p.setPen(QPen(QColor(255, 255, 255, 230), 0));
  p.drawLine(x, 0, x, img.height() - 1);
  p.end();
  const bool first = seq_->layer(kCompareKey) == nullptr;
  seq_->setLayer({kCompareKey, tr("Compare: median | clean"), img, {}, kZCompare, true, 1.0});
  if (first) seq_->setLayerVisible(kCompareKey, true);
}

QString SequenceWorkspace::exportDialogPath() {
  // Named after the frames' folder, in the folder of the user's last export.
  const QString folder = seq_->folder().empty() ? QStringLiteral("sequence")
                                                : QString::fromStdString(seq_->folder().string());
  return chooseSaveFile(this, tr("Export clean mosaic"), exportFileName(folder, QStringLiteral("clean.png")),
                        tr("PNG (*.png);;TIFF (*.tif *.tiff)"));
}

bool SequenceWorkspace::exportClean(const QString& path) {
  JobRunner* runner = host() ? host()->jobRunner() : nullptr;
  if (!runner) return false;
  const auto c = seq_->clean();
  if (!c) {
    host()->reportError(tr("Export clean texture"), tr("no clean texture yet: run Sequence ▸ Clean first"));
    return false;
  }
  if (runner->isBusy()) {
    host()->reportError(tr("Export clean texture"), tr("another job (%1) is running").arg(runner->title()));
    return false;
  }
  const QFileInfo fi(path);
  const QString suffix = fi.suffix().toLower();
  if (suffix != QStringLiteral("png") && suffix != QStringLiteral("tif") && suffix != QStringLiteral("tiff")) {
    host()->reportError(tr("Export clean texture"),
                        tr("%1: choose a .png, .tif or .tiff file name").arg(fi.fileName()));
    return false;
  }
  const std::filesystem::path target = fi.absoluteFilePath().toStdString();
  const std::filesystem::path sidecar = sidecarPath(fi.absoluteFilePath()).toStdString();
  const std::string json = sidecarJson(*c, fi.fileName(), seq_->mosaicOptions()).dump(2) + "\n";
  const cv::Mat image = c->result.clean;
  QPointer<SequenceWorkspace> self(this);
  return runner->start<QString>(
      tr("Export clean texture"), seq_,
      [target, sidecar, json, image](const fl::JobContext& ctx) -> QString {
        ctx.setProgress(0.0, "encoding " + target.filename().string());
        // The image goes to a hidden sibling first, then the sidecar (atomic), then the image is
        // renamed into place: an error at any step leaves neither file new nor half written.
        const std::filesystem::path tmp =
            target.parent_path() / ("." + target.stem().string() + ".export-tmp" + target.extension().string());
        try {
          fl::io::writeImage(tmp, image);
        } catch (const fl::Error& e) {
          throw fl::Error(target.string(), "cannot write the clean texture: " + e.message());
        }
        ctx.setProgress(0.8, "sidecar");
        std::error_code ec;
        try {
          fl::atomicWriteFile(sidecar, json);
        } catch (...) {
          std::filesystem::remove(tmp, ec);
          throw;
        }
        std::filesystem::rename(tmp, target, ec);
        if (ec) {
          std::filesystem::remove(tmp, ec);
          throw fl::Error(target.string(), "cannot move the texture into place: " + ec.message());
        }
        ctx.setProgress(1.0, "done");
        return QString::fromStdString(target.string());
      },
      [self](QString&& file) {
        if (self && self->host()) self->host()->logInfo(tr("exported the clean texture to %1 (+ .json)").arg(file));
      });
}

QString SequenceWorkspace::toolHint() const {
  if (!brush_->isActive()) return {};
  return brush_->mode() == MaskBrushTool::Mode::Erase
             ? tr("Ω Mask Brush (erase, Ctrl+B): drag over pixels Clean should keep; Add/Erase and the radius "
                  "are in the Options panel")
             : tr("Ω Mask Brush (add, Ctrl+B): drag over foreground Clean should fill; Add/Erase and the radius "
                  "are in the Options panel");
}

}  // namespace fl::ui
