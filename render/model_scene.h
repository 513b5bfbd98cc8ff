#pragma once
// The VTK scene of the 3D preview (thesis §1.1): extruded buildings with their clean facade
// texture maps, and the planned camera positions as frustums. Qt-free (a VTK-only library
// shared by the editor's ModelView and the CLI's `export-model --screenshot`); the editor's
// public headers never include it. Untextured facades are a neutral wall colour, roofs grey.
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/model/building.h"

class vtkRenderer;

namespace fl::render {

// A planned camera (§3.1): where it stands and where it looks, in the footprints' metres.
struct CameraMarker {
  cv::Point2d position;
  double heading_deg = 0.0;  // clockwise from north (+y)
  double fov_deg = 60.0;     // horizontal field of view
  double eye_height = 1.6;   // metres above ground
  double range = 10.0;       // drawn frustum depth, metres
};

class ModelScene {
 public:
  explicit ModelScene(vtkRenderer* renderer);
  ~ModelScene();
  ModelScene(const ModelScene&) = delete;
  ModelScene& operator=(const ModelScene&) = delete;

  // Replaces the buildings. They are placed by their origins relative to the first model's,
  // so a campus keeps its layout; the first model's origin is the scene's origin.
  void setModels(std::vector<model::BuildingModel> models);
  const std::vector<model::BuildingModel>& models() const { return models_; }
  // For edits (assignTexture): call updateBuilding(b) afterwards to rebuild its actors only.
  model::BuildingModel& model(int b) { return models_.at(static_cast<std::size_t>(b)); }
  void updateBuilding(int b);
  // Camera positions in the footprints' (world) coordinates; drawn as wireframe pyramids.
  void setCameras(const std::vector<CameraMarker>& cameras);
  int cameraCount() const { return cameraCount_; }

  // Click-to-pick (a VTK cell picker along the ray through display pixel x, y — VTK's
  // convention, origin bottom-left): the building and facade under it. facade = -1 for a roof
  // (or floor); building = -1 when the ray hits nothing. Camera frustums are not pickable.
  struct Pick {
    int building = -1;
    int facade = -1;
  };
  Pick pick(double x, double y) const;
  // Outlines facade `facade` of building `building` (a bright frame just outside the wall);
  // building < 0 removes it.
  void setHighlight(int building, int facade);
  Pick highlight() const { return highlight_; }

  // A three-quarter view from the south-west, looking slightly down, framing everything, or
  // only building `building` (>= 0).
  void setDefaultView(int building = -1);
  int actorCount() const;
  // Distinct GL textures (facades sharing one image share one texture).
  int textureCount() const;
  cv::Point2d sceneOrigin() const { return base_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> d_;
  std::vector<model::BuildingModel> models_;
  cv::Point2d base_;
  int cameraCount_ = 0;
  Pick highlight_;
};

// Renders `models` (and cameras) offscreen with VTK, default view: a BGR image of `size`.
// Needs an X display (xvfb-run on a headless machine); throws fl::Error otherwise.
cv::Mat renderModelsOffscreen(const std::vector<model::BuildingModel>& models,
                              const std::vector<CameraMarker>& cameras, cv::Size size);

// Software-GL timing of the scene (bench): an offscreen window of `size`, the first frame
// (texture uploads), then `frames` frames orbiting the default view by 360/frames degrees each.
struct RenderTiming {
  double first_ms = 0.0;
  std::vector<double> frame_ms;
  std::vector<double> frame_cpu_ms;  // process CPU time (all threads): robust to a busy machine
  int actors = 0, textures = 0;
  std::string renderer;  // GL_RENDERER
};
RenderTiming timeRenderOffscreen(const std::vector<model::BuildingModel>& models, cv::Size size,
                                 int frames);

}  // namespace fl::render
