#pragma once
// The Sequence workspace's document: a folder of frames (the filmstrip), which frames take part
// in the mosaic (an undoable correction saved in the project), the mosaic options, and the last
// mosaic result shown as layers (median, MAD, mask, coverage) under the current frame; the clean
// options, the user's edit of the target region Ω (mask brush, saved in the project) and the
// last clean result (Stage 1, clean texture, source-frame map).
#include <filesystem>
#include <memory>
#include <vector>

#include <QColor>
#include <QImage>
#include <QList>
#include <QString>
#include <QStringList>

#include <nlohmann/json_fwd.hpp>

#include <opencv2/core/mat.hpp>

#include "engine/pipeline/clean_job.h"
#include "engine/pipeline/mosaic_job.h"
#include "ui/documents/document.h"

namespace fl::ui {

struct SequenceFrame {
  QString name;  // file name, the key used in the project's corrections
  std::filesystem::path path;
  bool included = true;
  QImage thumbnail;  // empty until the frames are loaded
};

// A mosaic result with its display images (converted on the worker thread).
struct MosaicData {
  fl::pipeline::MosaicJobResult result;
  QStringList frameNames;  // frames that went into the mosaic, in result.frames order
  QImage median, mad, mask, coverage;
};

// A clean job's result with its display images (converted on the worker thread).
struct CleanData {
  fl::pipeline::CleanJobResult result;
  fl::pipeline::CleanJobOptions options;  // as run (mask_edit cleared; usedMaskEdit says)
  bool usedMaskEdit = false;
  QStringList frameNames;  // frames that went into the clean, in result index order
  QImage stage1, clean, source;
  // B = p_motion · p_app, p_app and p_motion of the best view (engine likelihoodVisualization).
  QImage likelihood, likelihoodApp, likelihoodMotion;
  QList<QColor> frameColors;    // the source map's colour of each frame (the legend)
  QList<QColor> specialColors;  // Stage 2, never filled, median
};

class SequenceDocument : public Document {
  Q_OBJECT

 public:
  explicit SequenceDocument(QObject* parent = nullptr);

  // A new input (not undoable: clears the undo stack and the mosaic). `excluded` are frame
  // names to start excluded (from the project's corrections).
  void setSource(const std::filesystem::path& folder, const std::vector<std::filesystem::path>& files,
                 const QStringList& excluded = {});
  const std::filesystem::path& folder() const { return folder_; }
  bool hasSource() const { return !frames_.isEmpty(); }
  // Why the project's sequence input could not be listed (missing folder, no images), or empty.
  const QString& sourceProblem() const { return sourceProblem_; }

  // Pixels arrive later from a load job (all frames, in order).
  void setLoadedFrames(std::vector<cv::Mat> images, const QList<QImage>& thumbnails);
  bool isLoaded() const { return !images_.empty(); }
  const std::vector<cv::Mat>& images() const { return images_; }

  int frameCount() const { return static_cast<int>(frames_.size()); }
  const SequenceFrame& frame(int i) const { return frames_[i]; }
  int includedCount() const;
  QStringList excludedNames() const;
  // Called by SetFrameIncludedCommand only.
  void setFrameIncluded(int index, bool included);

  // The frame shown as the "frame" layer (placed over the mosaic by its homography).
  int currentFrame() const { return current_; }
  void showFrame(int index);

  const fl::pipeline::MosaicJobOptions& mosaicOptions() const { return options_; }
  // Called by SetMosaicOptionsCommand only.
  void setMosaicOptions(const fl::pipeline::MosaicJobOptions& options);

  const std::shared_ptr<const MosaicData>& mosaic() const { return mosaic_; }
  // Called by ApplyMosaicCommand only; null removes the mosaic layers.
  void setMosaic(std::shared_ptr<const MosaicData> mosaic);

  // Clean options (the mosaic part is mosaicOptions(); mask_edit is maskEdit()).
  const fl::pipeline::CleanJobOptions& cleanOptions() const { return cleanOptions_; }
  // Called by SetCleanOptionsCommand only.
  void setCleanOptions(const fl::pipeline::CleanJobOptions& options);

  const std::shared_ptr<const CleanData>& clean() const { return clean_; }
  // Called by ApplyCleanCommand only; null removes the clean layers.
  void setClean(std::shared_ptr<const CleanData> clean);

  // What the last successful clean keeps for a re-run from a chosen stage (registration,
  // warped frames, likelihood, Stage 1), or null. Not undoable and not saved: the engine
  // checks it still fits the frames and options when a re-run uses it.
  const std::shared_ptr<const fl::pipeline::CleanCache>& cleanCache() const { return cleanCache_; }
  void setCleanCache(std::shared_ptr<const fl::pipeline::CleanCache> cache) { cleanCache_ = std::move(cache); }

  // The user's Ω (CV_8U, 0/255, mosaic size) or empty: Clean then uses the MAD mask.
  const cv::Mat& maskEdit() const { return maskEdit_; }
  bool hasMaskEdit() const { return !maskEdit_.empty(); }
  // The Ω the next Clean starts from: the edit, else the last clean's Ω, else the MAD mask.
  cv::Mat effectiveOmega() const;
  // The MAD threshold the edited Ω was made at by dragging the histogram's line (brush strokes
  // on top keep it), or 0 when the edit was painted or there is none: the histogram shows the
  // threshold the next Clean's Ω came from, not the mosaic's automatic one.
  double maskEditThreshold() const { return maskEdit_.empty() ? 0.0 : maskEditThreshold_; }
  // Called by the mask commands only (whole mask, or one rectangle of it).
  void setMaskEdit(cv::Mat mask, double threshold = 0.0);
  void setMaskEditRect(const cv::Rect& rect, const cv::Mat& patch);
  // Live painting by the brush (not undoable by itself: the stroke's command records it).
  cv::Mat& maskEditForPainting();
  void maskEditPainted(const cv::Rect& rect);

  void writeTo(fl::io::Project& project) const override;
  void readFrom(const fl::io::Project& project) override;
  void clear() override;

 Q_SIGNALS:
  void framesReset();
  void frameIncludedChanged(int index);
  void framesLoaded();
  void currentFrameChanged(int index);
  void mosaicChanged();
  void mosaicOptionsChanged();
  void cleanOptionsChanged();
  void cleanChanged();
  void maskEditChanged();

 private:
  void updateFrameLayer();
  void updateOmegaLayer(const cv::Rect& dirty = {});

  std::filesystem::path folder_;
  QString sourceProblem_;
  QList<SequenceFrame> frames_;
  std::vector<cv::Mat> images_;
  int current_ = -1;
  fl::pipeline::MosaicJobOptions options_;
  std::shared_ptr<const MosaicData> mosaic_;
  fl::pipeline::CleanJobOptions cleanOptions_;
  std::shared_ptr<const CleanData> clean_;
  std::shared_ptr<const fl::pipeline::CleanCache> cleanCache_;
  cv::Mat maskEdit_;
  double maskEditThreshold_ = 0.0;
  std::shared_ptr<nlohmann::json> unreadMaskEdit_;  // a project value that did not decode
  QImage omegaOverlay_;  // the "omega" layer's pixels, updated in place while painting
};

// Project (de)serialisation of the clean options and of a mask (PNG in base64, lossless).
nlohmann::json cleanOptionsToJson(const fl::pipeline::CleanJobOptions& o);
fl::pipeline::CleanJobOptions cleanOptionsFromJson(const nlohmann::json& j);
std::string encodeMaskPng(const cv::Mat& mask);
cv::Mat decodeMaskPng(const std::string& base64);  // empty on a corrupt value

}  // namespace fl::ui
