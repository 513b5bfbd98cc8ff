#include "ui/documents/model_document.h"

#include "ui/views/image_convert.h"

namespace fl::ui {

const cv::Mat& FacadeTextureSource::image(bool wantMedian) const {
  if (wantMedian) return median.empty() ? clean : median;
  return clean.empty() ? median : clean;
}

std::vector<cv::Point2d> FacadeTextureSource::effectiveCorners() const {
  if (corners.size() == 4) return corners;
  const cv::Mat& img = image(false);
  const double w = img.cols, h = img.rows;
  return {{0, 0}, {w, 0}, {w, h}, {0, h}};
}

ModelDocument::ModelDocument(QObject* parent) : Document(QStringLiteral("model"), parent) {}

void ModelDocument::setBuildings(std::vector<model::BuildingModel> buildings, const QString& source) {
  buildings_ = std::move(buildings);
  source_ = source;
  textures_.clear();
  building_ = 0;
  facade_ = 0;
  undoStack()->clear();
  updateTextureLayer();
  Q_EMIT buildingsReset();
  Q_EMIT currentChanged();
}

const FacadeTextureSource* ModelDocument::texture(int building, int facade) const {
  const auto it = textures_.find({building, facade});
  return it == textures_.end() ? nullptr : &it->second;
}

void ModelDocument::setTexture(int building, int facade, std::optional<FacadeTextureSource> source) {
  if (source)
    textures_[{building, facade}] = std::move(*source);
  else
    textures_.erase({building, facade});
  if (building == building_ && facade == facade_) updateTextureLayer();
  Q_EMIT textureChanged(building, facade);
}

void ModelDocument::setCameras(std::vector<CameraMarker> cameras, const QString& source) {
  (void)source;
  cameras_ = std::move(cameras);
  Q_EMIT camerasChanged();
}

void ModelDocument::setCurrent(int building, int facade) {
  if (building == building_ && facade == facade_) return;
  building_ = building;
  facade_ = facade;
  updateTextureLayer();
  Q_EMIT currentChanged();
}

void ModelDocument::setShowMedian(bool median) {
  if (median == showMedian_) return;
  showMedian_ = median;
  updateTextureLayer();
  Q_EMIT showMedianChanged(median);
}

void ModelDocument::updateTextureLayer() {
  const FacadeTextureSource* t = texture(building_, facade_);
  if (!t) {
    removeLayer(QStringLiteral("texture"));
    return;
  }
  Layer layer;
  layer.key = QStringLiteral("texture");
  // Name what is shown: image() falls back to the median when no clean map exists yet.
  const bool median = (showMedian_ && !t->median.empty()) || t->clean.empty();
  layer.name = median ? tr("Facade texture (median)") : tr("Facade texture (clean)");
  layer.image = toQImage(t->image(showMedian_));
  setLayer(std::move(layer));
}

// The model's inputs are the project's (aerial footprints, sequence result): nothing of its
// own is saved yet.
void ModelDocument::writeTo(fl::io::Project&) const {}
void ModelDocument::readFrom(const fl::io::Project&) {}

void ModelDocument::clear() {
  setBuildings({}, {});
  setCameras({}, {});
}

}  // namespace fl::ui
