// Plan and trace on engine/synth's aerial scene (footprints incl. L/U shapes, dark/bright roads
// with sidewalks and lane markings, GPS σ = 8 m with AR(1) correlation, outliers, 20 s outage).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "engine/aerial/guide.h"
#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/core/error.h"
#include "engine/synth/aerial.h"
#include "tests/engine/aerial/aerial_test_util.h"
#include "tests/engine/probability_map_check.h"

namespace fl::aerial {
namespace {

using test::mapOf;

struct TraceNumbers {
  double err = 0, gps = 0, mode = 0, hz = 0;
};

TraceNumbers traceScene(std::uint64_t sceneSeed, std::uint64_t seed, bool smoothed = true) {
  synth::AerialOptions so;
  so.seed = sceneSeed;
  const synth::AerialScene s = synth::generateAerial(so);
  const AerialMap map = mapOf(s);
  std::vector<TrackFix> fixes;
  std::vector<cv::Point2d> truth, raw;
  for (const auto& f : s.fixes) {
    truth.push_back(f.truth);
    if (f.in_outage) continue;
    fixes.push_back({f.t, f.measured});
    raw.push_back(f.measured);
  }
  TracerOptions opt;
  opt.seed = seed;
  if (!smoothed) opt.two_filter = false, opt.smooth_lag = 0;
  const TraceResult r = traceRoad(map, fixes, opt, JobContext());
  std::vector<cv::Point2d> corrected;
  int ok = 0, n = 0;
  for (const auto& p : r.points) {
    if (!p.has_fix) continue;
    corrected.push_back(p.position);
    // Model check against the kind of the road nearest the true position.
    const synth::GpsFix* f = nullptr;
    for (const auto& g : s.fixes)
      if (std::abs(g.t - p.time_s) < 1e-6) f = &g;
    if (!f) continue;
    double best = 1e300;
    std::string kind;
    for (const auto& road : s.roads) {
      const double d = distanceToPolyline(f->truth, road.centerline);
      if (d < best) best = d, kind = road.kind;
    }
    ++n;
    ok += (p.model == 1) == (kind == "dark") ? 1 : 0;
  }
  TraceNumbers t;
  t.err = meanDistanceToPolyline(corrected, truth);
  t.gps = meanDistanceToPolyline(raw, truth);
  t.mode = n ? static_cast<double>(ok) / n : 0;
  t.hz = r.iterationsPerSecond();
  std::printf("[synth aerial %llu, tracer seed %llu%s] traced %.2f m vs raw GPS %.2f m from the true "
              "track (%.2fx lower), mode right %.1f%%, %d reinitialisations, %.0f Hz (%.2f "
              "ms/iteration; filter only %.0f Hz)\n",
              static_cast<unsigned long long>(sceneSeed), static_cast<unsigned long long>(seed),
              smoothed ? "" : ", forward filter only", t.err, t.gps, t.gps / t.err, 100 * t.mode, r.reinitialisations, t.hz,
              1000.0 / t.hz, r.filterIterationsPerSecond());
  return t;
}

// The issue's target: mean error <= 2 m and >= 3x lower than raw GPS, >= 90% of fixes in the
// right mode (dark road = M1), on six engine/synth aerial scenes. Measured (tracer seed 1):
// 1.71 / 0.32 / 1.42 / 0.69 / 0.53 / 0.55 m against raw 6.99 / 8.66 / 7.08 / 9.18 / 7.44 /
// 7.22 m (4.1x-27x), modes 93-100%. Tracer seeds 2-6 on scenes 1-3 stayed <= 1.72 m. Before the
// two-filter smoother, the edge median and gain 5 it was 2.17 / 1.67 / 3.50 m on scenes 1-3.
TEST(SynthAerial, TraceMeetsTheIssueTarget) {
  for (std::uint64_t scene : {1, 2, 3, 4, 5, 6}) {
    const TraceNumbers t = traceScene(scene, 1);
    EXPECT_LE(t.err, 2.0) << "scene " << scene;
    EXPECT_LE(3.0 * t.err, t.gps) << "scene " << scene;
    EXPECT_GE(t.mode, 0.9) << "scene " << scene;
  }
}

// The two-filter smoother (forward and time-reversed passes fused where their clouds agree)
// is what removes the wrong-branch stretches: without it the same filter errs more in total.
TEST(SynthAerial, TwoFilterSmoothingBeatsTheForwardFilter) {
  double forward = 0.0, smoothed = 0.0;
  for (std::uint64_t scene : {1, 2, 3}) {
    forward += traceScene(scene, 1, false).err;
    smoothed += traceScene(scene, 1, true).err;
  }
  std::printf("[two-filter] sum of mean errors over scenes 1-3: %.2f m forward only, %.2f m "
              "smoothed\n", forward, smoothed);
  EXPECT_LT(smoothed, 0.85 * forward);
}

// Regression guard at what the tracer reaches today (not the target above).
TEST(SynthAerial, TraceImprovesOnRawGps) {
  const TraceNumbers t = traceScene(1, 1);
  EXPECT_LE(t.err, 2.0);
  EXPECT_LE(3.0 * t.err, t.gps);
}

// Guidance (§3.2.4) on the synthetic map: the road ahead of a position 5 m off the first road
// stays on that road's surface and moves along it; 40 m off, the plan goes straight back.
TEST(SynthAerial, GuideFollowsTheRoadAheadAndReturnsToTheCorridor) {
  synth::AerialOptions so;
  so.seed = 1;
  const synth::AerialScene s = synth::generateAerial(so);
  const AerialMap map = mapOf(s);
  const synth::SynthRoad& road = s.roads.front();
  const auto& line = road.centerline;
  // Point at ~100 m along the road, and the road's unit normal there.
  double acc = 0.0;
  std::size_t i = 0;
  while (i + 2 < line.size() && acc + cv::norm(line[i + 1] - line[i]) < 100.0)
    acc += cv::norm(line[i + 1] - line[i]), ++i;
  const cv::Point2d t = (line[i + 1] - line[i]) * (1.0 / cv::norm(line[i + 1] - line[i]));
  const cv::Point2d nrm(-t.y, t.x);
  GuideOptions o;
  o.tracer.seed = 3;
  const GuidePlan near = guideAhead(map, line[i] + 5.0 * nrm, line, o, JobContext());
  ASSERT_EQ(near.mode, GuidePlan::Mode::Traced);
  ASSERT_EQ(near.waypoints.size(), static_cast<std::size_t>(o.steps + 1));
  const double onRoad = meanDistanceToPolyline(near.waypoints, line);
  const double progress = (near.waypoints.back() - line[i]).dot(t);
  std::printf("[guide] mean distance to the road centreline %.2f m (road %.1f m wide), %.0f m "
              "ahead in %d steps of %.0f m\n",
              onRoad, road.width, progress, o.steps, o.step_m);
  EXPECT_LE(onRoad, 0.5 * road.width);
  EXPECT_GE(progress, 0.8 * o.steps * o.step_m);
  const GuidePlan far = guideAhead(map, line[i] + 40.0 * nrm, line, o, JobContext());
  ASSERT_EQ(far.mode, GuidePlan::Mode::BackToCorridor);
  EXPECT_NEAR(far.distance_to_route_m, 40.0, 0.5);
  EXPECT_LE(distanceToPolyline(far.waypoints.back(), line), 1e-6);
  EXPECT_THROW(guideAhead(map, {0.0, 0.0}, line, o, JobContext()), InputError);
}

// Guidance without a route (§3.2.4, "steer a stranded robot towards the nearest road"): the
// heading comes from the Gabor bank's orientation response around the position, and the tracer
// follows the texture alone — on the straight first road and on the curved one.
TEST(SynthAerial, GuideWithoutRouteFollowsTheRoad) {
  synth::AerialOptions so;
  so.seed = 1;
  const synth::AerialScene s = synth::generateAerial(so);
  const AerialMap map = mapOf(s);
  for (std::size_t ri : {std::size_t{0}, std::size_t{3}}) {
    const synth::SynthRoad& road = s.roads[ri];
    const auto& line = road.centerline;
    // A point on the road ~150 m from its first in-map vertex (the plan may go either way: a
    // road has no preferred sense), 2 m off the centreline.
    std::size_t i = 0;
    while (i + 2 < line.size() && !map.containsWorld(line[i])) ++i;
    double acc = 0.0;
    while (i + 2 < line.size() && acc + cv::norm(line[i + 1] - line[i]) < 150.0)
      acc += cv::norm(line[i + 1] - line[i]), ++i;
    const cv::Point2d t = (line[i + 1] - line[i]) * (1.0 / cv::norm(line[i + 1] - line[i]));
    const cv::Point2d at = line[i] + 2.0 * cv::Point2d(-t.y, t.x);
    GuideOptions o;
    o.tracer.seed = 3;
    o.steps = 20;
    const GuidePlan plan = guideAhead(map, at, {}, o, JobContext());
    ASSERT_EQ(plan.mode, GuidePlan::Mode::Traced);
    // At a junction the tracer may take the crossing road: measure against the nearest road
    // (its half-width), and the first 25 m of the plan against the starting road.
    double offRoad = 0.0, firstHalf = 0.0;
    for (std::size_t k = 0; k < plan.waypoints.size(); ++k) {
      double worst = 1e300;
      for (const auto& other : s.roads)
        worst = std::min(worst, distanceToPolyline(plan.waypoints[k], other.centerline) /
                                    (0.5 * other.width));
      offRoad += worst / plan.waypoints.size();
      if (k <= 5)
        firstHalf = std::max(firstHalf, distanceToPolyline(plan.waypoints[k], line));
    }
    const double travelled = cv::norm(plan.waypoints.back() - at);
    std::printf("[guide, no route, road %zu (%s, %.1f m wide)] mean distance to the nearest road "
                "centreline %.2f half-widths, first 25 m at most %.2f m off the starting road, "
                "end %.0f m from the start in %d steps of %.0f m\n",
                ri, road.kind.c_str(), road.width, offRoad, firstHalf, travelled, o.steps, o.step_m);
    EXPECT_LE(offRoad, 0.5) << "road " << ri;
    EXPECT_LE(firstHalf, 0.5 * road.width) << "road " << ri;
    EXPECT_GE(travelled, 0.6 * o.steps * o.step_m) << "road " << ri;
  }
}

TEST(SynthAerial, PlanCoversEveryFootprint) {
  synth::AerialOptions so;
  so.seed = 1;
  const synth::AerialScene s = synth::generateAerial(so);
  const io::FeatureCollection fc = synth::footprintsGeoJson(s);
  Scene scene(buildingsFromFeatures(fc, "footprints", NAN));
  PlanOptions opt;
  double worst = 1.0, secs = 0.0;
  for (int b = 0; b < static_cast<int>(scene.buildings().size()); ++b) {
    const BuildingPlan p = planBuilding(scene, b, opt, JobContext());
    worst = std::min(worst, p.fraction_covered);
    secs += p.seconds_guards + p.seconds_tour;
    EXPECT_GE(p.fraction_covered, 0.99) << p.id;
    EXPECT_LE(p.tour.length, 1.3 * p.tour_2opt.length) << p.id;
    for (const auto& q : p.tour.smoothed) EXPECT_LT(scene.buildingAt(q), 0) << p.id;
    for (std::size_t k = 0; k + 1 < p.tour.smoothed.size(); ++k)
      EXPECT_FALSE(scene.segmentBlocked(p.tour.smoothed[k], p.tour.smoothed[k + 1])) << p.id;
  }
  std::printf("[synth aerial plan] %zu buildings, worst coverage %.3f, %.2f s total\n",
              scene.buildings().size(), worst, secs);
}

}  // namespace
}  // namespace fl::aerial

namespace fl::aerial {
namespace {

// The shipped learned road likelihood (resources/models/roads.onnx, trained on the SpaceNet
// Vegas tiles only) on a synthetic map it never saw: P is higher on the road surface than off
// it, and the learned tracer corrects the synthetic GPS. Skipped when no model is installed.
TEST(RoadLikelihood, ShippedModelFindsSyntheticRoads) {
  const std::filesystem::path model = defaultRoadModel();
  if (model.empty()) GTEST_SKIP() << "no roads.onnx";
  synth::AerialOptions so;
  so.seed = 3;
  const synth::AerialScene s = synth::generateAerial(so);
  const AerialMap map = mapOf(s);
  const cv::Mat p = roadProbability(map.image, model);
  ASSERT_NO_FATAL_FAILURE(fl::test::checkProbabilityMap(p, map.image.size()));
  const double on = cv::mean(p, s.road_mask)[0], off = cv::mean(p, ~s.road_mask)[0];
  EXPECT_GT(on, 2.0 * off) << "on road " << on << ", off road " << off;
  TracerOptions opt;
  opt.seed = 1;
  opt.evidence = RoadEvidence::Learned;
  const TraceResult r = traceRoad(map, test::fixesOf(s), opt, JobContext());
  // Never worse than the GPS: either the map confirmed a correction, and it helps, or the
  // whole track fell back (the model was trained on two real tiles, not on this map's style).
  const auto [traced, gps] = test::errors(s, r);
  EXPECT_LE(traced, gps + 1e-9);
  if (!r.track_fallback) {
    EXPECT_LT(traced, 0.7 * gps);
  }
  EXPECT_THROW(roadProbability(map.image, "/nonexistent/roads.onnx"), InputError);
}

}  // namespace
}  // namespace fl::aerial
