#include "ui/views/model_view.h"

#include <algorithm>

#include <vtkRenderer.h>

namespace fl::ui {

ModelView::ModelView(QWidget* parent)
    : VtkView(parent), scene_(std::make_unique<render::ModelScene>(static_cast<vtkRenderer*>(rendererHandle()))) {
  connect(this, &VtkView::clicked, this, [this](const QPoint& pos) {
    const render::ModelScene::Pick p = pickAt(pos);
    if (p.building >= 0) Q_EMIT facadeClicked(p.building, p.facade);
  });
}

ModelView::~ModelView() {
  // Actors leave the renderer before VtkView releases the GL resources.
  scene_.reset();
}

void ModelView::setModels(std::vector<model::BuildingModel> models) {
  scene_->setModels(std::move(models));
  scene_->setDefaultView();
  requestRender();
}

const std::vector<model::BuildingModel>& ModelView::models() const { return scene_->models(); }

void ModelView::setFacadeTexture(int building, int facade, model::FacadeTexture texture) {
  model::assignTexture(scene_->model(building), facade, std::move(texture));
  scene_->updateBuilding(building);
  requestRender();
}

void ModelView::clearFacadeTexture(int building, int facade) {
  model::BuildingModel& m = scene_->model(building);
  if (!m.textures.erase(facade)) return;
  scene_->updateBuilding(building);
  requestRender();
}

void ModelView::setCameras(const std::vector<render::CameraMarker>& cameras) {
  scene_->setCameras(cameras);
  requestRender();
}

void ModelView::resetView(int building) {
  scene_->setDefaultView(building);
  requestRender();
}

render::ModelScene::Pick ModelView::pickAt(const QPoint& pos) const {
  // VTK's display coordinates: device pixels, origin bottom-left (pixel centres).
  const double r = devicePixelRatioF();
  const double h = std::max(1, qRound(height() * r));
  return scene_->pick(pos.x() * r, h - 1 - pos.y() * r);
}

void ModelView::setHighlight(int building, int facade) {
  scene_->setHighlight(building, facade);
  requestRender();
}

render::ModelScene::Pick ModelView::highlight() const { return scene_->highlight(); }

int ModelView::actorCount() const { return scene_->actorCount(); }
int ModelView::textureCount() const { return scene_->textureCount(); }
int ModelView::cameraCount() const { return scene_->cameraCount(); }

}  // namespace fl::ui
