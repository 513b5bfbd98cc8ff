#pragma once
// The Aerial workspace (thesis ch. 3): the orthophoto with footprints, roads, the view plan and
// GPS tracks drawn over it (AerialOverlay), the options dock (AerialPanel) and the Aerial menu:
// open a map, footprints, roads and a GPS track (GPX/CSV); click a building to select it (drag a
// vertex of the selected footprint to edit it, undoable); Plan Views and Correct Track run as
// jobs (the particle cloud is shown live while tracing) and land as one undo step each; export
// the plan, the tour and the corrected track (atomic writes). Route preview: play/pause/scrub a
// camera along the smoothed tour with its ray fan; Draw Footprint: click a new polygon (undoable).
#include <filesystem>
#include <memory>
#include <mutex>
#include <vector>

#include <QPointF>
#include <QTimer>

#include <opencv2/core/types.hpp>

#include "ui/workspaces/workspace.h"

namespace fl::aerial {
class TraceControl;
}

class QAction;

namespace fl::ui {

class AerialDocument;
struct AerialPlan;
class AerialOverlay;
class AerialPanel;
class DrawFootprintTool;
class FootprintEditTool;
class ToolController;

class AerialWorkspace : public Workspace {
  Q_OBJECT

 public:
  explicit AerialWorkspace(AerialDocument* doc, QWidget* parent = nullptr);

  AerialDocument* aerialDocument() const { return doc_; }
  AerialOverlay* overlay() const { return overlay_; }
  AerialPanel* panel() const { return panel_; }
  void addMenus(QMenuBar* bar) override;

  // The menu commands without their file dialogs (tests, --screenshot). Errors go to the host
  // (message + log) and return false; the document is unchanged then.
  bool openMap(const QString& file);
  // Loads the pixels of the document's map path as a job (the window calls it for projects).
  bool startMapLoad();
  bool loadFootprints(const QString& file);
  bool loadRoads(const QString& file);
  bool loadGpsTrack(const QString& file);
  bool selectBuilding(const QString& id);
  bool planViews();
  bool correctTrack();
  bool exportPlan(const QString& file);      // GeoJSON: guards + tours
  bool exportTourGpx(const QString& file);   // the smoothed tour in WGS84
  bool exportTrack(const QString& file);     // .gpx (WGS84) or .geojson (map metres)

  // Route playback (§3.1.4 tour preview): the camera moves along the smoothed tour on a GUI
  // timer; at each position its θ-wide view (best heading toward the planned building) is
  // ray-cast and drawn as a fan. Position = metres along the smoothed tour.
  void setPlaying(bool on);
  bool isPlaying() const { return playTimer_.isActive(); }
  void setPlaybackDistance(double metres);  // clamped to [0, tour length]
  double playbackDistance() const { return playDist_; }
  double playbackLength() const;            // smoothed tour length (0 without a plan)
  cv::Point2d playbackPosition() const;     // the camera marker, map metres

  // Draw Footprint tool: while on, left clicks add vertices of a new footprint; a click on the
  // first vertex or a double-click closes it. A simple polygon (engine isSimple) is added as
  // one undo step with the panel's height; a self-intersecting one is refused with a message.
  void setDrawing(bool on);
  bool isDrawing() const;
  const std::vector<cv::Point2d>& draftVertices() const;
  bool finishDraft();  // closes the current draft (false + message if refused)
  // Adds a vertex (map metres) to the draft as a click would: closes it when `world` is the
  // first vertex of a draft of ≥ 3 (the --screenshot flag and the mouse both use it).
  void addDraftVertex(const cv::Point2d& world);

  // Particles received from the running trace (tests: the live preview arrived).
  int particleFramesShown() const { return particleFrames_; }
  // The live tracer (§3.2 particle filter): the last frame shown and whether the trace waits
  // paused on it. The panel's Pause / Resume / Step fix / Step N / Cancel drive it.
  struct LiveFrame {
    int pass = 0, passes = 0, step = 0, steps = 0, iteration = 0;
    bool has_fix = false;
    double time_s = 0.0;
    double ess = 0.0;
    int model = 1;
    std::size_t particles = 0;
  };
  const LiveFrame& liveFrame() const { return live_; }
  bool tracerPaused() const;  // the trace is blocked between iterations
  bool isTracing() const { return tracing_; }

  // Route preview: perimeter bucket goodness from the guards the camera has passed at
  // `metres` along the smoothed tour (a guard counts once the camera reaches it).
  std::vector<double> bucketsCoveredAt(double metres) const;

 private:
  struct ParticleFeed {
    std::mutex mutex;
    std::vector<cv::Point2f> points;
    std::vector<unsigned char> models;
    std::vector<float> weights;
    std::vector<cv::Point2d> path;  // this pass's estimates so far
    LiveFrame frame;
    bool fresh = false;
  };
  void error(const QString& title, const QString& message);
  JobRunner* runner() const;
  void pollParticles();
  void updateTraceControls();
  // Per plan: each guard's arc length along the smoothed tour and its bucket deposits.
  void preparePlaybackGuards() const;
  void updateActions();
  void playbackTick();
  void updatePlayback();  // marker + ray fan at playDist_, slider and read-out in step

  AerialDocument* doc_;
  AerialOverlay* overlay_;
  AerialPanel* panel_;
  QTimer particleTimer_;
  std::shared_ptr<ParticleFeed> feed_;
  int particleFrames_ = 0;
  std::shared_ptr<fl::aerial::TraceControl> control_;
  LiveFrame live_;
  mutable std::weak_ptr<const AerialPlan> guardsFor_;  // the plan the cache below was made for
  mutable std::vector<std::pair<double, std::vector<std::pair<int, double>>>> playbackGuards_;
  QTimer playTimer_;
  double playDist_ = 0.0;
  bool syncingSlider_ = false;
  ToolController* tools_ = nullptr;
  FootprintEditTool* editTool_ = nullptr;
  DrawFootprintTool* drawTool_ = nullptr;
  QAction* drawAct_ = nullptr;
  bool tracing_ = false;
  QAction *planAct_ = nullptr, *traceAct_ = nullptr, *exportPlanAct_ = nullptr,
          *exportTourAct_ = nullptr, *exportTrackAct_ = nullptr;
};

}  // namespace fl::ui
