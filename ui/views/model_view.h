#pragma once
// The 3D preview (thesis §1.1): extruded buildings with their clean facade texture maps and
// the planned camera positions, in a VtkView. VTK stays in the .cpp files.
#include <memory>
#include <vector>

#include "engine/model/building.h"
#include "render/model_scene.h"
#include "ui/views/vtk_view.h"

namespace fl::ui {

class ModelView : public VtkView {
  Q_OBJECT
 public:
  explicit ModelView(QWidget* parent = nullptr);
  ~ModelView() override;

  // Replaces the shown buildings and frames them (default three-quarter view).
  void setModels(std::vector<model::BuildingModel> models);
  const std::vector<model::BuildingModel>& models() const;
  // Ties `texture` to facade `facade` of building `building` (model::assignTexture: corners,
  // rectification) and re-uploads that building only. Throws fl::InputError like assignTexture.
  void setFacadeTexture(int building, int facade, model::FacadeTexture texture);
  // Back to the neutral wall material.
  void clearFacadeTexture(int building, int facade);
  void setCameras(const std::vector<render::CameraMarker>& cameras);
  // Default view framing everything, or only building `building` (>= 0).
  void resetView(int building = -1);

  // The building and facade under widget point `pos` (facade -1 = roof; building -1 = none).
  render::ModelScene::Pick pickAt(const QPoint& pos) const;
  // Frames facade `facade` of `building` in yellow (building < 0: none).
  void setHighlight(int building, int facade);
  render::ModelScene::Pick highlight() const;

  int actorCount() const;
  int textureCount() const;
  int cameraCount() const;

 Q_SIGNALS:
  // A click (no drag) on a building: what pickAt() found there.
  void facadeClicked(int building, int facade);

 private:
  std::unique_ptr<render::ModelScene> scene_;
};

}  // namespace fl::ui
