#pragma once
// The goodness of a viewing ray Γ(q, r) and of a viewing position Γ(q) (§3.1.2), and the
// goodness heat map raster (Fig. 3.2c–e).
#include <vector>

#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/scene.h"
#include "engine/core/job.h"

namespace fl::aerial {

struct ViewOptions {
  double fov_h_deg = 60.0;  // horizontal FOV θ (the camera's); incidence limit τ = θ/2 §3.1.2
  double fov_v_deg = 30.0;  // vertical FOV φ §3.1.5
  double d_min = 1.0;       // range constraint, metres §3.1.5
  double d_max = 50.0;      // §3.1.5
  int rays = 360;           // rays per full turn: 1 per degree §3.1.5
  void Check() const;
};

// Components of one ray's goodness; total = los·range·incidence·foreshortening·framing.
struct RayGoodness {
  RayHit hit;                   // first building hit (any building: neighbours occlude)
  bool line_of_sight = false;   // the first hit is a target building
  bool in_range = false;        // d_min ≤ d ≤ d_max
  bool incidence_ok = false;    // ∠(n, q − p) ≤ θ/2
  double foreshortening = 0.0;  // −r·n
  double framing = 0.0;         // min(h_p', h_B)/max(h_p', h_B), h_p' = d·tan φ
  double total = 0.0;
};

// Γ(q, r) for unit direction r. `target` is the building being covered; -1 = any building.
RayGoodness rayGoodness(const Scene& scene, int target, const cv::Point2d& q,
                        const cv::Point2d& r, const ViewOptions& options);
// The vertical framing term alone (exposed for tests and the editor's read-outs).
double verticalFraming(double distance, double buildingHeight, double fovVDeg);
// Unit direction of ray k of `rays` (k·360°/rays, counter-clockwise from +x / east).
cv::Point2d rayDirection(int k, int rays);
// Γ(q): mean ray goodness over options.rays rays around q (0 inside a building).
double positionGoodness(const Scene& scene, int target, const cv::Point2d& q,
                        const ViewOptions& options);
// Best camera heading at q for a θ-wide view: the θ window of rays with the largest mean
// goodness. Returns the heading in degrees clockwise from north and writes the window's mean.
double bestHeading(const std::vector<double>& rayGoodness, const ViewOptions& options,
                   double* windowGoodness = nullptr);

// Goodness heat map: Γ(q) at the centre of every `resolution`-metre cell of `area` (world
// metres, y up). Row 0 is the north edge. `targets` empty = any building is a target.
struct HeatMap {
  cv::Mat goodness;  // CV_32F
  WorldTransform transform;
};
HeatMap goodnessHeatMap(const Scene& scene, const std::vector<int>& targets,
                        const cv::Rect2d& area, double resolution, const ViewOptions& options,
                        const JobContext& ctx);

}  // namespace fl::aerial
