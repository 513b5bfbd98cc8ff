#include "ui/documents/model_document.h"

#include <QFileInfo>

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

void ModelDocument::setCameras(std::vector<render::CameraMarker> cameras, const QString& source) {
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
  // Where it comes from too: the Sequence's live result or a file (the user must see that the
  // 3D layer is the clean map they just made, not a stale median).
  const QString kind = median ? tr("median") : tr("clean");
  if (t->origin == QStringLiteral("sequence"))
    layer.name = tr("Facade texture (%1, from Sequence)").arg(kind);
  else
    layer.name = tr("Facade texture (%1: %2)")
                     .arg(kind, QFileInfo(median && !t->medianFile.isEmpty() ? t->medianFile : t->cleanFile).fileName());
  layer.image = toQImage(t->image(showMedian_));
  setLayer(std::move(layer));
}

fl::io::ProjectModelTexture ModelDocument::projectEntry(int building, int facade,
                                                        const FacadeTextureSource& s) const {
  fl::io::ProjectModelTexture e;
  if (building >= 0 && building < static_cast<int>(buildings_.size()))
    e.building = buildings_[static_cast<std::size_t>(building)].id;
  e.building_index = building;
  e.facade = facade;
  e.source = s.origin == QStringLiteral("sequence") ? "sequence" : "file";
  if (e.source == "file") {
    e.clean = s.cleanFile.toStdString();
    e.median = s.medianFile.toStdString();
  }
  for (const cv::Point2d& c : s.corners) e.corners.push_back({c.x, c.y});
  return e;
}

// The model's geometry comes from the project's footprints (aerial section); the document
// stores the facade texture assignments (files + corners) and the median/clean toggle.
void ModelDocument::writeTo(fl::io::Project& project) const {
  project.model_textures.clear();
  for (const auto& [key, s] : textures_) {
    // A texture made in memory only (no file, not the sequence's) cannot be re-applied.
    if (s.origin != QStringLiteral("sequence") && s.cleanFile.isEmpty() && s.medianFile.isEmpty())
      continue;
    project.model_textures.push_back(projectEntry(key.first, key.second, s));
  }
  for (const auto& e : pending_) project.model_textures.push_back(e);
  project.model_show_median = showMedian_;
  // Footprints opened in this workspace (Model ▸ Open Footprints…) are the project's when the
  // Aerial workspace has none: the texture assignments refer to them.
  if (project.footprints.empty() && !source_.isEmpty()) project.footprints = source_.toStdString();
}

void ModelDocument::readFrom(const fl::io::Project& project) {
  // The buildings arrive later (the workspace extrudes the project's footprints when the
  // session reports `loaded`); it then applies the pending assignments.
  setBuildings({}, {});
  pending_ = project.model_textures;
  setShowMedian(project.model_show_median);
}

void ModelDocument::clear() {
  pending_.clear();
  setBuildings({}, {});
  setCameras({}, {});
  setShowMedian(false);
}

}  // namespace fl::ui
