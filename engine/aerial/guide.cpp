#include "engine/aerial/guide.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/aerial/road_filters.h"
#include "engine/core/error.h"

namespace fl::aerial {

namespace {
constexpr double kPi = 3.14159265358979323846;

// Nearest point of a polyline and its arc length from the start.
cv::Point2d nearestOnPolyline(const std::vector<cv::Point2d>& line, const cv::Point2d& p,
                              double* arc, double* dist) {
  double best = 1e300, bestArc = 0.0, acc = 0.0;
  cv::Point2d bestP = line.front();
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const cv::Point2d a = line[i], ab = line[i + 1] - a;
    const double len2 = ab.dot(ab), len = std::sqrt(len2);
    const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = a + t * ab;
    const double d = cv::norm(p - q);
    if (d < best) best = d, bestArc = acc + t * len, bestP = q;
    acc += len;
  }
  if (line.size() == 1) best = cv::norm(p - line.front());
  if (arc) *arc = bestArc;
  if (dist) *dist = best;
  return bestP;
}

cv::Point2d pointAtArc(const std::vector<cv::Point2d>& line, double s) {
  double acc = 0.0;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const double len = cv::norm(line[i + 1] - line[i]);
    if (acc + len >= s && len > 0) return line[i] + (s - acc) / len * (line[i + 1] - line[i]);
    acc += len;
  }
  return line.back();
}
}  // namespace

void GuideOptions::Check() const {
  tracer.Check();
  require(steps >= 1 && steps <= 100000, "steps", "guide steps must be in [1, 100000]");
  require(step_m > 0, "step", "step length must be > 0 m");
  require(corridor_m > 0, "corridor", "corridor half-width must be > 0 m");
  require(!heading_deg || std::isfinite(*heading_deg), "heading", "heading must be finite");
}

GuidePlan guideAhead(const AerialMap& fullMap, const cv::Point2d& at,
                     const std::vector<cv::Point2d>& route, const GuideOptions& options,
                     const JobContext& ctx) {
  options.Check();
  // The tracer's working resolution (§3.2.5, 1 m/px); traceRoad below then keeps it as is.
  const AerialMap map = mapForTracer(fullMap, options.tracer.working_resolution_m);
  if (!map.containsWorld(at)) {
    const cv::Rect2d b = map.worldBounds();
    throw InputError(map.source.string(),
                     "the position " + std::to_string(at.x) + ", " + std::to_string(at.y) +
                         " is not on the map (x " + std::to_string(b.x) + ".." +
                         std::to_string(b.x + b.width) + ", y " + std::to_string(b.y) + ".." +
                         std::to_string(b.y + b.height) + ")");
  }
  GuidePlan plan;
  double arc0 = 0.0;
  if (!route.empty()) {
    const cv::Point2d q = nearestOnPolyline(route, at, &arc0, &plan.distance_to_route_m);
    if (plan.distance_to_route_m > options.corridor_m) {
      // Outside the corridor: straight back to it (§3.2.4).
      plan.mode = GuidePlan::Mode::BackToCorridor;
      const int n = std::max(1, static_cast<int>(std::ceil(plan.distance_to_route_m / options.step_m)));
      for (int i = 0; i <= n; ++i) plan.waypoints.push_back(at + (q - at) * (static_cast<double>(i) / n));
      plan.length_m = plan.distance_to_route_m;
      return plan;
    }
  }
  // The direction ahead: given, along the route, or the strongest road orientation here.
  double heading = 0.0;
  if (options.heading_deg) {
    heading = *options.heading_deg * kPi / 180.0;
  } else if (route.size() >= 2) {
    const cv::Point2d d = pointAtArc(route, arc0 + options.step_m) - pointAtArc(route, arc0);
    heading = std::atan2(d.x, d.y);
  } else {
    // No route: the road orientation from the Gabor bank (§3.2.2) around the position — for
    // each candidate direction, the stronger of the two road models (M1 dark, M2 bright, at
    // the road width λ2) summed over samples along a ±2λ2 segment through the position, so a
    // single noisy pixel or a crossing edge does not decide it. A road has no preferred sense:
    // of the two, the one whose forward half responds more.
    cv::Mat gray;
    cv::cvtColor(map.image, gray, cv::COLOR_BGR2GRAY);
    RoadFilterBank bank(gray, map.metresPerPixel(), options.tracer.gabor);
    const double reach = 2.0 * options.tracer.gabor.lambda_road_m;
    double best = -1e300, bestFwd = 0.0, bestBack = 0.0;
    for (int k = 0; k < 36; ++k) {  // 0..175°
      const double h = k * kPi / 36.0;
      const cv::Point2d u(std::sin(h), std::cos(h));
      const cv::Point2d dir = map.transform.worldDirToPixel(u);
      const int o = bank.orientationBin(dir.x, dir.y);
      double dark[2] = {0, 0}, bright[2] = {0, 0};
      for (int j = -8; j <= 8; ++j) {
        const cv::Point2d q = map.worldToPixel(at + (reach * j / 8.0) * u);
        const double r = bank.response(RoadFilterBank::Road, o, q.x, q.y);
        dark[j > 0] -= r;
        bright[j > 0] += r;
      }
      const bool isDark = dark[0] + dark[1] > bright[0] + bright[1];
      const double* side = isDark ? dark : bright;
      const double score = side[0] + side[1];
      if (score > best) best = score, heading = h, bestBack = side[0], bestFwd = side[1];
    }
    if (bestBack > bestFwd) heading += kPi;
  }
  // Pseudo fixes ahead at 1 s: along the route (the corridor keeps the tracer on it) or
  // straight on; the texture-driven tracer follows the road under them (GPS bounded at the
  // corridor width).
  std::vector<TrackFix> fixes;
  for (int i = 0; i <= options.steps; ++i) {
    const double s = i * options.step_m;
    const cv::Point2d p = route.size() >= 2
                              ? (i == 0 ? at : pointAtArc(route, arc0 + s))
                              : at + s * cv::Point2d(std::sin(heading), std::cos(heading));
    fixes.push_back({static_cast<double>(i), p});
  }
  TracerOptions to = options.tracer;
  to.dynamics = Dynamics::Texture;
  to.gps_dmax_m = options.corridor_m;
  to.gps_sigma_m = std::max(to.gps_sigma_m, options.corridor_m);
  to.init_radius_m = std::min(to.init_radius_m, 5.0);
  // Along a route the whole corridor is known, so the plan is smoothed by the two-filter pass
  // too; without one, guidance only looks ahead (§3.2.4).
  to.two_filter = route.size() >= 2;
  if (route.size() < 2) {
    // No corridor: the pseudo fixes only carry the speed; the texture alone steers (the
    // straight line ahead must neither pull the particles nor trigger a lost-track restart).
    to.gps_sigma_m = 1e6;
    to.gps_dmax_m = 1e-3;
    to.gps_heading_fraction = 0.0;
    to.outage_heading_fraction = 0.0;
    to.lost_fixes = 1000000;
  }
  const TraceResult r = traceRoad(map, fixes, to, ctx);
  for (const auto& p : r.points) {
    if (!map.containsWorld(p.position)) {  // no image evidence beyond the map's edge
      ctx.warn("guide: the plan reaches the edge of the map after " +
               std::to_string(plan.waypoints.size()) + " waypoints");
      break;
    }
    plan.waypoints.push_back(p.position);
    plan.models.push_back(p.model);
  }
  for (std::size_t i = 1; i < plan.waypoints.size(); ++i)
    plan.length_m += cv::norm(plan.waypoints[i] - plan.waypoints[i - 1]);
  return plan;
}

}  // namespace fl::aerial
