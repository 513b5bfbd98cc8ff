#pragma once
// Guidance (§3.2.4): from the current position, run the road tracer forward within the route
// corridor and return the predicted road ahead as dense waypoints; when the position is
// outside the corridor, a straight plan back to the nearest point of the route.
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/road_tracer.h"
#include "engine/core/job.h"

namespace fl::aerial {

struct GuideOptions {
  TracerOptions tracer;       // particles, models, seed … (texture-driven dynamics)
  int steps = 30;             // tracer iterations ahead (t in §3.2.4)
  double step_m = 5.0;        // distance per iteration (the prediction's speed × 1 s)
  double corridor_m = 20.0;   // half-width of the route corridor
  // Heading at the start, degrees clockwise from north; without it: along the route, or
  // (no route) the best road orientation of the Gabor bank at the position.
  std::optional<double> heading_deg;
  void Check() const;
};

struct GuidePlan {
  enum class Mode { Traced, BackToCorridor };
  Mode mode = Mode::Traced;
  std::vector<cv::Point2d> waypoints;  // map metres, starting at the position
  std::vector<int> models;             // per waypoint (traced mode), 1 = M1, 2 = M2
  double distance_to_route_m = 0.0;    // 0 without a route
  double length_m = 0.0;
};

// `route`: the corridor's centreline (map metres), may be empty. Throws InputError when the
// position is not on the map.
GuidePlan guideAhead(const AerialMap& map, const cv::Point2d& at,
                     const std::vector<cv::Point2d>& route, const GuideOptions& options,
                     const JobContext& ctx);

}  // namespace fl::aerial
