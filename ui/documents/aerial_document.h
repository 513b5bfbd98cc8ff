#pragma once
// The Aerial workspace's document (thesis ch. 3): the orthophoto (base layer "image") with its
// georeference, building footprints (and optional road centrelines), the selected building, the
// planner and tracer options, the last view plan (guards, buckets, tours) with its goodness
// heat map layer, a GPS track and its road-traced correction. Inputs are recorded in the
// project (aerial.image/footprints/gps); options under options.aerial_plan/aerial_trace; the
// selection, roads, a footprint's edited vertices and the plan/trace results under
// corrections.aerial.
#include <memory>
#include <optional>
#include <vector>

#include <QString>
#include <QStringList>

#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/io/gpx.h"
#include "ui/documents/image_document.h"

namespace fl::ui {

// A finished plan of one building and its heat map (shared between undo steps).
struct AerialPlan {
  fl::aerial::BuildingPlan plan;
  fl::aerial::ViewOptions view;  // the options it was made with (cones, framing)
  fl::aerial::HeatMap heat;      // empty when restored from a project
};

struct AerialTrace {
  std::vector<fl::aerial::TracedPoint> points;
  int iterations = 0;
  double seconds = 0.0;
  double iterations_per_second = 0.0;
  int resamplings = 0;
  double meanShift() const;      // mean distance traced – GPS over the fixes, metres
  double fractionM1() const;
  double meanEss() const;
};

class AerialDocument : public ImageDocument {
  Q_OBJECT

 public:
  explicit AerialDocument(QObject* parent = nullptr);

  // Georeference of the map (read when the image path changes; pixels come from the load job).
  // Empty when the image has no world file/CRS: georefError() says why.
  const std::optional<fl::aerial::AerialMap>& georef() const { return georef_; }
  const QString& georefError() const { return georefError_; }
  // Map metres <-> scene (image pixel corner) coordinates. Identity-like when not georeferenced.
  QPointF worldToScene(const cv::Point2d& w) const;
  cv::Point2d sceneToWorld(const QPointF& s) const;
  double metresPerPixel() const;

  // Inputs (not undoable, like File ▸ Open): throw fl::Error with the file and what is wrong;
  // the document is unchanged then.
  void loadFootprints(const std::filesystem::path& path);
  void loadRoads(const std::filesystem::path& path);
  void loadGpsTrack(const std::filesystem::path& path);
  // Aerial ▸ Open Map: `path` becomes the map (its georeference is read now, its pixels load in a
  // job). What was computed on the previous map goes (the plan and the corrected track: their
  // likelihoods and visibility came from its pixels; the undo history), and so do the
  // footprints, roads and GPS track that lie wholly outside the new map (another city's data
  // left on screen read as if it belonged here). Returns what was removed, for the log.
  QStringList openMap(const std::filesystem::path& path);
  const std::filesystem::path& footprintsPath() const { return footprintsPath_; }
  const std::filesystem::path& roadsPath() const { return roadsPath_; }
  const std::filesystem::path& gpsPath() const { return gpsPath_; }

  const std::vector<fl::aerial::Building>& buildings() const { return buildings_; }
  const std::vector<std::vector<cv::Point2d>>& roads() const { return roads_; }
  // GPS fixes in map metres (empty until both the track and the georeference are known).
  const std::vector<fl::aerial::TrackFix>& fixes() const { return fixes_; }
  const QString& gpsError() const { return gpsError_; }
  // Facade height for footprints without properties.height (metres).
  double defaultHeight() const { return defaultHeight_; }

  // Selection is view state (not undoable, but saved).
  int selectedBuilding() const { return selected_; }
  void selectBuilding(int index);
  int buildingAt(const cv::Point2d& world, double tolerance) const;

  const fl::aerial::PlanOptions& planOptions() const { return planOptions_; }
  void setPlanOptions(const fl::aerial::PlanOptions& o);  // via SetAerialOptionsCommand
  const fl::aerial::TracerOptions& tracerOptions() const { return tracerOptions_; }
  void setTracerOptions(const fl::aerial::TracerOptions& o);

  const std::shared_ptr<const AerialPlan>& plan() const { return plan_; }
  void setPlan(std::shared_ptr<const AerialPlan> plan);  // via SetPlanCommand
  const std::shared_ptr<const AerialTrace>& trace() const { return trace_; }
  void setTrace(std::shared_ptr<const AerialTrace> trace);  // via SetTraceCommand
  // Moves one footprint vertex (via MoveFootprintVertexCommand; the caller checked simplicity).
  void setFootprintVertex(int building, int vertex, const cv::Point2d& p);
  // Inserts / removes a whole footprint (via AddFootprintCommand; the caller checked that it is
  // simple). The selection and the plan follow the indices; a removed selected one is deselected.
  void insertBuilding(int index, const fl::aerial::Building& b);
  void removeBuilding(int index);
  // An id not used by any footprint: "<stem>-1", "<stem>-2", …
  std::string unusedBuildingId(const std::string& stem) const;

  // Inputs of a loaded project that failed to load (shown in the panel), empty if none.
  const QString& loadProblems() const { return loadProblems_; }

  void writeTo(fl::io::Project& project) const override;
  void readFrom(const fl::io::Project& project) override;
  void clear() override;

 Q_SIGNALS:
  void georefChanged();
  void footprintsChanged();
  void roadsChanged();
  void selectionChanged(int index);
  void optionsChanged();
  void planChanged();
  void trackChanged();
  void traceChanged();

 private:
  void updateGeoref();
  void updateFixes();

  std::optional<fl::aerial::AerialMap> georef_;
  std::filesystem::path georefPath_;
  QString georefError_;
  std::filesystem::path footprintsPath_, roadsPath_, gpsPath_;
  std::vector<fl::aerial::Building> buildings_;
  std::vector<std::vector<cv::Point2d>> roads_;
  std::vector<fl::io::GpsTrack> gps_;
  std::vector<fl::aerial::TrackFix> fixes_;
  QString gpsError_;
  double defaultHeight_ = 10.0;
  bool footprintsEdited_ = false;
  QString loadProblems_;
  int selected_ = -1;
  fl::aerial::PlanOptions planOptions_;
  fl::aerial::TracerOptions tracerOptions_;
  std::shared_ptr<const AerialPlan> plan_;
  std::shared_ptr<const AerialTrace> trace_;
};

}  // namespace fl::ui
