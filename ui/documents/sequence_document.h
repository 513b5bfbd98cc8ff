#pragma once
// The Sequence workspace's document: a folder of frames (the filmstrip), which frames take part
// in the mosaic (an undoable correction saved in the project), the mosaic options, and the last
// mosaic result shown as layers (median, MAD, mask, coverage) under the current frame.
#include <filesystem>
#include <memory>
#include <vector>

#include <QImage>
#include <QList>
#include <QString>
#include <QStringList>

#include <opencv2/core/mat.hpp>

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

 private:
  void updateFrameLayer();

  std::filesystem::path folder_;
  QString sourceProblem_;
  QList<SequenceFrame> frames_;
  std::vector<cv::Mat> images_;
  int current_ = -1;
  fl::pipeline::MosaicJobOptions options_;
  std::shared_ptr<const MosaicData> mosaic_;
};

}  // namespace fl::ui
