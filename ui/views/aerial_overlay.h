#pragma once
// The Aerial workspace's vector overlay on the orthophoto: footprints (the selected one
// highlighted, its vertices as handles), road centrelines, the plan (guard cameras with their
// view cones, per-bucket coverage coloured along the building perimeter, the raw and the
// smoothed tour), the raw GPS track, the corrected track colour-coded by road model (M1 dark
// blue, M2 bright magenta) and, while tracing, the live particle cloud. One item painting from
// the document (cheap: a few thousand primitives), with cosmetic pens. During route playback
// the camera marker on the smoothed tour and its ray fan (the θ-wide view, one ray per ray of
// the planner's turn, clipped at the first building hit, coloured by the ray's goodness Γ(q, r)).
#include <optional>
#include <vector>

#include <QGraphicsItem>

#include <opencv2/core/types.hpp>

namespace fl::ui {

class AerialDocument;

class AerialOverlay : public QGraphicsItem {
 public:
  explicit AerialOverlay(AerialDocument* doc);

  QRectF boundingRect() const override;
  void paint(QPainter* painter, const QStyleOptionGraphicsItem* option, QWidget* widget) override;

  // Recomputes the bounds after the document changed and repaints.
  void refresh();
  // Live particles (map metres), their model (1/2) and normalised weight; empty = none shown.
  void setParticles(std::vector<cv::Point2f> pts, std::vector<unsigned char> models,
                    std::vector<float> weights = {});
  std::size_t particleCount() const { return particles_.size(); }
  // Particle colour: by observation model (M1 cyan, M2 magenta) or by weight relative to the
  // uniform 1/N (blue ≤ 0.1 → green 1 → red ≥ 10, log scale).
  enum class ParticleColour { Mode, Weight };
  void setParticleColour(ParticleColour c);
  ParticleColour particleColour() const { return particleColour_; }
  // The running filter's estimates so far in this pass and the current one (eq. 3.4), drawn
  // as a white line ending in a ring coloured by the dominant model; empty = none.
  void setLiveEstimate(std::vector<cv::Point2d> path, int model);
  const std::vector<cv::Point2d>& liveEstimate() const { return livePath_; }
  // A footprint vertex being dragged (building, vertex, position in map metres); -1 = none.
  void setDrag(int building, int vertex, const cv::Point2d& p);

  // Route playback: the camera at `position` looking along compass `heading_deg` (clockwise
  // from north); ray k ends at rayEnds[k] with goodness rayGoodness[k]. active = false hides it.
  struct Playback {
    bool active = false;
    cv::Point2d position;
    double heading_deg = 0.0;
    std::vector<cv::Point2d> rayEnds;
    std::vector<double> rayGoodness;
    // Perimeter bucket goodness accumulated from the guards passed so far (drawn instead of
    // the plan's final coverage while playing); empty = the plan's buckets.
    std::vector<double> buckets;
  };
  void setPlayback(Playback p);
  const Playback& playback() const { return playback_; }

  // The footprint being drawn (map metres) and the cursor (rubber band); empty = none.
  void setDraft(std::vector<cv::Point2d> vertices, std::optional<cv::Point2d> cursor);

  struct Visibility {
    bool footprints = true, roads = true, plan = true, gps = true, trace = true;
  };
  Visibility& visibility() { return vis_; }

 private:
  QPointF s(const cv::Point2d& w) const;
  AerialDocument* doc_;
  QRectF bounds_;
  std::vector<cv::Point2f> particles_;
  std::vector<unsigned char> particleModels_;
  std::vector<float> particleWeights_;
  ParticleColour particleColour_ = ParticleColour::Mode;
  std::vector<cv::Point2d> livePath_;
  int liveModel_ = 1;
  int dragBuilding_ = -1, dragVertex_ = -1;
  cv::Point2d dragPos_;
  Visibility vis_;
  Playback playback_;
  std::vector<cv::Point2d> draft_;
  std::optional<cv::Point2d> draftCursor_;
};

}  // namespace fl::ui
