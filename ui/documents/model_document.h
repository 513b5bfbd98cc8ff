#pragma once
// The Model (3D) workspace's document: the buildings extruded from the project's footprints,
// the texture source of each textured facade (its clean map, the median mosaic to compare with,
// and the facade's 4 corners on the texture — the undoable part), the planned cameras, and
// which facade the 2D texture view edits. The 2D view shows the current facade's texture as
// the "texture" layer.
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include <QString>

#include <opencv2/core/mat.hpp>

#include "engine/io/project.h"
#include "engine/model/building.h"
#include "ui/documents/document.h"
#include "render/model_scene.h"

namespace fl::ui {

struct FacadeTextureSource {
  cv::Mat clean;   // 8-bit BGR clean texture map (may be empty when only a median exists)
  cv::Mat median;  // the median mosaic, for the before/after comparison (may be empty)
  // The facade's corners on the texture (top-left, top-right, bottom-right, bottom-left, as
  // seen from outside); empty = the whole image.
  std::vector<cv::Point2d> corners;
  QString origin;  // "sequence" or the file it came from
  // The files `clean` and `median` were read from (absolute; empty for the sequence's result):
  // what the project file stores.
  QString cleanFile, medianFile;

  // The image shown for `median` (falls back to the other one when missing).
  const cv::Mat& image(bool median) const;
  // Corners, or the image's corners when none were placed.
  std::vector<cv::Point2d> effectiveCorners() const;
};

class ModelDocument : public Document {
  Q_OBJECT

 public:
  explicit ModelDocument(QObject* parent = nullptr);

  // New buildings (untextured; not undoable: clears textures and the undo stack).
  void setBuildings(std::vector<model::BuildingModel> buildings, const QString& source);
  const std::vector<model::BuildingModel>& buildings() const { return buildings_; }
  const QString& buildingsSource() const { return source_; }

  using Key = std::pair<int, int>;  // building, facade
  const std::map<Key, FacadeTextureSource>& textures() const { return textures_; }
  const FacadeTextureSource* texture(int building, int facade) const;
  // Called by SetFacadeTextureCommand only (nullopt = untextured).
  void setTexture(int building, int facade, std::optional<FacadeTextureSource> source);

  const std::vector<render::CameraMarker>& cameras() const { return cameras_; }
  void setCameras(std::vector<render::CameraMarker> cameras, const QString& source);

  // View state (not undoable): the facade the 2D texture view edits, median vs clean.
  int currentBuilding() const { return building_; }
  int currentFacade() const { return facade_; }
  void setCurrent(int building, int facade);
  bool showMedian() const { return showMedian_; }
  void setShowMedian(bool median);

  // Texture assignments read from the project that are not applied yet: the buildings are not
  // loaded, a file is missing (File ▸ Relink Inputs…), or the Sequence result does not exist
  // yet. They are saved back unchanged, so opening and saving never drops an assignment.
  const std::vector<fl::io::ProjectModelTexture>& pendingTextures() const { return pending_; }
  void setPendingTextures(std::vector<fl::io::ProjectModelTexture> pending) { pending_ = std::move(pending); }
  // The project entry of a texture (the inverse of what the workspace restores).
  fl::io::ProjectModelTexture projectEntry(int building, int facade, const FacadeTextureSource& s) const;

  void writeTo(fl::io::Project& project) const override;
  void readFrom(const fl::io::Project& project) override;
  void clear() override;

 Q_SIGNALS:
  void buildingsReset();
  void textureChanged(int building, int facade);
  void camerasChanged();
  void currentChanged();
  void showMedianChanged(bool median);

 private:
  void updateTextureLayer();

  std::vector<model::BuildingModel> buildings_;
  QString source_;
  std::map<Key, FacadeTextureSource> textures_;
  std::vector<render::CameraMarker> cameras_;
  int building_ = 0, facade_ = 0;
  bool showMedian_ = false;
  std::vector<fl::io::ProjectModelTexture> pending_;
};

}  // namespace fl::ui
