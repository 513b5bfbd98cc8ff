#include "ui/documents/sequence_document.h"

#include <nlohmann/json.hpp>

#include "engine/io/image_io.h"
#include "engine/io/project.h"
#include "ui/views/image_convert.h"

namespace fl::ui {
namespace {

// Layer z order: mosaic products at the bottom, the frame above, the mask on top.
constexpr int kZMedian = 0, kZMad = 10, kZCoverage = 20, kZFrame = 30, kZMask = 40;

QTransform toQTransform(const fl::geom::Homography& h) {
  // QTransform(m11, m12, m13, m21, ...) maps row vectors: x' = m11 x + m21 y + m31.
  return QTransform(h(0, 0), h(1, 0), h(2, 0), h(0, 1), h(1, 1), h(2, 1), h(0, 2), h(1, 2),
                    h(2, 2));
}

nlohmann::json optionsToJson(const fl::pipeline::MosaicJobOptions& o) {
  return {{"features", o.features},
          {"max_features", o.max_features},
          {"ransac_reproj_px", o.ransac_reproj_px},
          {"reference", o.reference},
          {"max_mosaic_pixels", o.max_mosaic_pixels}};
}

fl::pipeline::MosaicJobOptions optionsFromJson(const nlohmann::json& j) {
  fl::pipeline::MosaicJobOptions o;
  if (!j.is_object()) return o;
  o.features = j.value("features", o.features);
  o.max_features = j.value("max_features", o.max_features);
  o.ransac_reproj_px = j.value("ransac_reproj_px", o.ransac_reproj_px);
  o.reference = j.value("reference", o.reference);
  o.max_mosaic_pixels = j.value("max_mosaic_pixels", o.max_mosaic_pixels);
  return o;
}

}  // namespace

SequenceDocument::SequenceDocument(QObject* parent) : Document(QStringLiteral("sequence"), parent) {}

void SequenceDocument::setSource(const std::filesystem::path& folder,
                                 const std::vector<std::filesystem::path>& files,
                                 const QStringList& excluded) {
  undoStack()->clear();
  folder_ = folder;
  sourceProblem_.clear();
  frames_.clear();
  images_.clear();
  mosaic_.reset();
  current_ = -1;
  clearLayers();
  for (const auto& f : files) {
    SequenceFrame frame;
    frame.name = QString::fromStdString(f.filename().string());
    frame.path = f;
    frame.included = !excluded.contains(frame.name);
    frames_.push_back(std::move(frame));
  }
  Q_EMIT framesReset();
  Q_EMIT mosaicChanged();
  Q_EMIT contentReset();
}

void SequenceDocument::setLoadedFrames(std::vector<cv::Mat> images, const QList<QImage>& thumbnails) {
  images_ = std::move(images);
  for (int i = 0; i < frames_.size() && i < thumbnails.size(); ++i) frames_[i].thumbnail = thumbnails[i];
  Q_EMIT framesLoaded();
  if (!images_.empty()) showFrame(current_ >= 0 ? current_ : 0);
}

int SequenceDocument::includedCount() const {
  int n = 0;
  for (const auto& f : frames_) n += f.included ? 1 : 0;
  return n;
}

QStringList SequenceDocument::excludedNames() const {
  QStringList out;
  for (const auto& f : frames_) {
    if (!f.included) out << f.name;
  }
  return out;
}

void SequenceDocument::setFrameIncluded(int index, bool included) {
  if (index < 0 || index >= frames_.size() || frames_[index].included == included) return;
  frames_[index].included = included;
  Q_EMIT frameIncludedChanged(index);
}

void SequenceDocument::showFrame(int index) {
  if (index < 0 || index >= frameCount()) return;
  current_ = index;
  updateFrameLayer();
  Q_EMIT currentFrameChanged(index);
}

void SequenceDocument::updateFrameLayer() {
  if (current_ < 0 || current_ >= static_cast<int>(images_.size())) return;
  Layer l;
  l.key = QStringLiteral("frame");
  l.name = tr("Frame %1 (%2)").arg(current_ + 1).arg(frames_[current_].name);
  l.image = toQImage(images_[static_cast<size_t>(current_)]);
  l.z = kZFrame;
  // Over a mosaic, the frame is drawn where it landed (its frame -> mosaic homography).
  if (mosaic_) {
    const int k = static_cast<int>(mosaic_->frameNames.indexOf(frames_[current_].name));
    if (k >= 0 && k < static_cast<int>(mosaic_->result.frames.size())) {
      l.transform = toQTransform(mosaic_->result.frames[static_cast<size_t>(k)].to_mosaic);
    }
  }
  const bool hadLayer = layer(l.key) != nullptr;
  setLayer(std::move(l));
  // With a mosaic, the frame starts hidden so that the median is what one sees.
  if (!hadLayer && mosaic_) setLayerVisible(QStringLiteral("frame"), false);
}

void SequenceDocument::setMosaicOptions(const fl::pipeline::MosaicJobOptions& options) {
  options_ = options;
  Q_EMIT mosaicOptionsChanged();
}

void SequenceDocument::setMosaic(std::shared_ptr<const MosaicData> mosaic) {
  mosaic_ = std::move(mosaic);
  if (!mosaic_) {
    for (const char* key : {"median", "mad", "mask", "coverage"}) removeLayer(QString::fromLatin1(key));
  } else {
    const bool first = layer(QStringLiteral("median")) == nullptr;
    setLayer({QStringLiteral("median"), tr("Median"), mosaic_->median, {}, kZMedian, true, 1.0});
    setLayer({QStringLiteral("mad"), tr("MAD"), mosaic_->mad, {}, kZMad, false, 1.0});
    setLayer({QStringLiteral("coverage"), tr("Coverage"), mosaic_->coverage, {}, kZCoverage, false, 1.0});
    setLayer({QStringLiteral("mask"), tr("Mask (MAD > mean)"), mosaic_->mask, {}, kZMask, false, 0.6});
    if (first) setLayerVisible(QStringLiteral("frame"), false);
  }
  updateFrameLayer();
  Q_EMIT mosaicChanged();
}

void SequenceDocument::writeTo(fl::io::Project& project) const {
  project.sequence_folder = folder_;
  project.sequence_files.clear();
  for (const auto& f : frames_) project.sequence_files.push_back(f.path);
  nlohmann::json& c = project.corrections["sequence"];
  if (!c.is_object()) c = nlohmann::json::object();
  nlohmann::json excluded = nlohmann::json::array();
  for (const QString& n : excludedNames()) excluded.push_back(n.toStdString());
  c["excluded_frames"] = excluded;
  project.options["mosaic"] = optionsToJson(options_);
}

void SequenceDocument::readFrom(const fl::io::Project& project) {
  options_ = optionsFromJson(project.options.value("mosaic", nlohmann::json::object()));
  Q_EMIT mosaicOptionsChanged();
  QStringList excluded;
  const auto c = project.corrections.find("sequence");
  if (c != project.corrections.end() && c->is_object() && c->contains("excluded_frames")) {
    for (const auto& n : (*c)["excluded_frames"]) {
      if (n.is_string()) excluded << QString::fromStdString(n.get<std::string>());
    }
  }
  // A project may name only the folder (e.g. hand-written or from the CLI): its frames are the
  // folder's images in natural order. A missing folder does not stop the project from opening;
  // the problem is reported and the user can relink the input.
  std::vector<std::filesystem::path> files = project.sequence_files;
  QString problem;
  if (files.empty() && !project.sequence_folder.empty()) {
    try {
      files = fl::io::listImageFiles(project.sequence_folder);
    } catch (const std::exception& e) {
      problem = QString::fromStdString(e.what());
    }
  }
  setSource(project.sequence_folder, files, excluded);
  sourceProblem_ = problem;
}

void SequenceDocument::clear() {
  options_ = {};
  Q_EMIT mosaicOptionsChanged();
  setSource({}, {});
}

}  // namespace fl::ui
