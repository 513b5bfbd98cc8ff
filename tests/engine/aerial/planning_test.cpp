// View planning (§3.1): analytic goodness checks, GOODNESSGREEDY coverage on convex and concave
// footprints, tours that stay out of buildings, heuristic vs 2-opt tour lengths.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "engine/aerial/goodness.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/scene.h"
#include "engine/core/error.h"

namespace fl::aerial {
namespace {

geometry::Polygon rect(double x0, double y0, double x1, double y1) {
  return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}};
}

Building building(std::string id, geometry::Polygon poly, double h = 10.0) {
  return {std::move(id), std::move(poly), h};
}

TEST(Goodness, OrthogonalViewHasForeshorteningOne) {
  Scene scene({building("A", rect(0, 0, 20, 20))});
  ViewOptions opt;
  // From (10, -10) looking north (+y) at the south wall.
  const RayGoodness g = rayGoodness(scene, 0, {10, -10}, {0, 1}, opt);
  ASSERT_TRUE(g.line_of_sight && g.in_range && g.incidence_ok);
  EXPECT_NEAR(g.hit.distance, 10.0, 1e-9);
  EXPECT_NEAR(g.foreshortening, 1.0, 1e-12);
  EXPECT_NEAR(g.total, g.framing, 1e-12);
  // 45° hit: foreshortening cos 45°, inside the 60° FOV's 30° incidence limit? No: rejected.
  const cv::Point2d r45(std::sqrt(0.5), std::sqrt(0.5));
  const RayGoodness g45 = rayGoodness(scene, 0, {5, -5}, r45, opt);
  EXPECT_TRUE(g45.line_of_sight);
  EXPECT_FALSE(g45.incidence_ok);
  EXPECT_EQ(g45.total, 0.0);
  ViewOptions wide = opt;
  wide.fov_h_deg = 120;  // τ = 60°: a 45° hit is allowed
  const RayGoodness w45 = rayGoodness(scene, 0, {5, -5}, r45, wide);
  EXPECT_TRUE(w45.incidence_ok);
  EXPECT_NEAR(w45.foreshortening, std::sqrt(0.5), 1e-9);
}

TEST(Goodness, OccludedRayIsZero) {
  // B (target) behind A: the ray from the south hits A first.
  Scene scene({building("A", rect(0, 0, 20, 10)), building("B", rect(0, 20, 20, 30))});
  ViewOptions opt;
  const RayGoodness g = rayGoodness(scene, 1, {10, -5}, {0, 1}, opt);
  EXPECT_EQ(g.hit.building, 0);
  EXPECT_FALSE(g.line_of_sight);
  EXPECT_EQ(g.total, 0.0);
  // Same ray toward A is fine; beyond d_max nothing counts.
  EXPECT_GT(rayGoodness(scene, 0, {10, -5}, {0, 1}, opt).total, 0.0);
  EXPECT_EQ(rayGoodness(scene, 0, {10, -60}, {0, 1}, opt).total, 0.0);
  // Inside d_min nothing counts either.
  ViewOptions near = opt;
  near.d_min = 6;
  EXPECT_EQ(rayGoodness(scene, 0, {10, -5}, {0, 1}, near).total, 0.0);
}

TEST(Goodness, VerticalFramingFormula) {
  // h_p' = d·tan φ; framing = min/max with h_B.
  const double phi = 30.0, t = std::tan(phi * 3.14159265358979323846 / 180.0);
  EXPECT_NEAR(verticalFraming(10.0, 10.0, phi), 10.0 * t / 10.0, 1e-12);
  EXPECT_NEAR(verticalFraming(40.0, 10.0, phi), 10.0 / (40.0 * t), 1e-12);
  EXPECT_NEAR(verticalFraming(10.0 / t, 10.0, phi), 1.0, 1e-12);
  Scene scene({building("A", rect(0, 0, 20, 20), 12.0)});
  const RayGoodness g = rayGoodness(scene, 0, {10, -15}, {0, 1}, ViewOptions{});
  EXPECT_NEAR(g.framing, std::min(15 * t, 12.0) / std::max(15 * t, 12.0), 1e-12);
}

TEST(Goodness, PositionGoodnessAndHeading) {
  Scene scene({building("A", rect(0, 0, 20, 20))});
  ViewOptions opt;
  EXPECT_EQ(positionGoodness(scene, 0, {10, 10}, opt), 0.0);  // inside
  const double south = positionGoodness(scene, 0, {10, -15}, opt);
  EXPECT_GT(south, 0.0);
  EXPECT_LT(south, 0.5);
  std::vector<double> rays;
  for (int k = 0; k < opt.rays; ++k)
    rays.push_back(rayGoodness(scene, 0, {10, -15}, rayDirection(k, opt.rays), opt).total);
  double w = 0.0;
  const double heading = bestHeading(rays, opt, &w);
  EXPECT_NEAR(heading, 0.0, 1.0);  // looking north at the south wall
  EXPECT_GT(w, south);
}

std::vector<Building> campus() {
  // A concave U-shaped target (perimeter ~ 340 m), an L-shaped neighbour and a box.
  geometry::Polygon u{{{0, 0}, {80, 0}, {80, 60}, {55, 60}, {55, 25}, {25, 25}, {25, 60}, {0, 60}}};
  geometry::Polygon l{{{100, -10}, {130, -10}, {130, 40}, {118, 40}, {118, 2}, {100, 2}}};
  return {building("U", u, 12.0), building("L", l, 8.0), building("box", rect(-40, 30, -25, 50), 6.0)};
}

bool pathEntersBuilding(const Scene& scene, const std::vector<cv::Point2d>& path) {
  for (std::size_t k = 0; k + 1 < path.size(); ++k) {
    const cv::Point2d a = path[k], b = path[k + 1];
    for (int s = 0; s <= 20; ++s)
      if (scene.buildingAt(a + (b - a) * (s / 20.0)) >= 0) return true;
    for (const auto& bd : scene.buildings()) {
      const auto& p = bd.footprint.points;
      for (std::size_t i = 0; i < p.size(); ++i)
        if (geometry::segmentsIntersect(a, b, p[i], p[(i + 1) % p.size()])) return true;
    }
  }
  return false;
}

TEST(Planner, CoversConcaveAndConvexFootprints) {
  Scene scene(campus());
  PlanOptions opt;
  for (int b = 0; b < 3; ++b) {
    const auto t0 = std::chrono::steady_clock::now();
    const BuildingPlan plan = planBuilding(scene, b, opt, JobContext());
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[plan] %s: perimeter %.0f m, %d samples, %zu guards, coverage %.3f, tour %.1f m "
                "(2-opt %.1f m, smoothed %.1f m, %d fallbacks), %.3f s (guards %.3f, tour %.3f)\n",
                plan.id.c_str(), geometry::perimeter(scene.buildings()[b].footprint), plan.samples,
                plan.guards.size(), plan.fraction_covered, plan.tour.length,
                plan.tour_2opt.length, plan.tour.smoothed_length, plan.tour.smoothing_fallbacks,
                s, plan.seconds_guards, plan.seconds_tour);
    EXPECT_GE(plan.fraction_covered, 0.99) << plan.id;
    ASSERT_GE(plan.guards.size(), 2u);
    for (const auto& g : plan.guards) {
      EXPECT_LT(scene.buildingAt(g.position), 0);
      EXPECT_LE(scene.distanceToBuilding(g.position, b), opt.view.d_max);
    }
    EXPECT_FALSE(pathEntersBuilding(scene, plan.tour.path)) << plan.id;
    EXPECT_FALSE(pathEntersBuilding(scene, plan.tour.smoothed)) << plan.id;
    EXPECT_FALSE(pathEntersBuilding(scene, plan.tour_2opt.smoothed)) << plan.id;
    EXPECT_LE(plan.tour.length, 1.3 * plan.tour_2opt.length) << plan.id;
    EXPECT_LE(plan.tour_2opt.length, plan.tour.length + 1e-9);
    // Every guard is on the path, in tour order.
    EXPECT_EQ(plan.tour.order.size(), plan.guards.size());
  }
}

TEST(Planner, SharedWallIsBlockedNotMissed) {
  // Two row houses sharing the 12 m wall x = 20: nothing outside the buildings can see it, so
  // it is blocked length, and the rest of the perimeter is fully covered.
  Scene scene({building("A", rect(0, 0, 20, 12)), building("B", rect(20, 0, 40, 12))});
  const BuildingPlan plan = planBuilding(scene, 0, PlanOptions(), JobContext());
  EXPECT_NEAR(plan.blocked_length_m, 12.0, 2.0 * plan.bucket_width + 1e-9);
  EXPECT_LT(plan.fraction_covered, 0.9);
  EXPECT_GE(plan.fraction_visible_covered, 0.99);
  ASSERT_EQ(plan.reachable.size(), plan.buckets.size());
  // A lone house has nothing blocked.
  Scene lone({building("A", rect(0, 0, 20, 12))});
  const BuildingPlan p1 = planBuilding(lone, 0, PlanOptions(), JobContext());
  EXPECT_EQ(p1.blocked_length_m, 0.0);
  EXPECT_DOUBLE_EQ(p1.fraction_visible_covered, p1.fraction_covered);
}

TEST(Planner, DeterministicForASeed) {
  Scene scene(campus());
  PlanOptions opt;
  opt.seed = 7;
  const BuildingPlan a = planBuilding(scene, 0, opt, JobContext());
  const BuildingPlan b = planBuilding(scene, 0, opt, JobContext());
  ASSERT_EQ(a.guards.size(), b.guards.size());
  for (std::size_t i = 0; i < a.guards.size(); ++i) {
    EXPECT_EQ(a.guards[i].position, b.guards[i].position);
  }
  EXPECT_EQ(a.buckets, b.buckets);
  opt.seed = 8;
  const BuildingPlan c = planBuilding(scene, 0, opt, JobContext());
  EXPECT_NE(a.guards.front().position, c.guards.front().position);
}

TEST(Planner, NoReachableViewIsAnError) {
  // A courtyard building enclosed by a ring of neighbours closer than d_min allows.
  Scene scene({building("inner", rect(0, 0, 10, 10)),
               building("ring", {{{-3, -3}, {13, -3}, {13, 13}, {-3, 13}, {-3, -2}, {12, -2},
                                  {12, 12}, {-2, 12}, {-2, -3}}})});
  PlanOptions opt;
  opt.view.d_min = 5.0;
  try {
    planBuilding(scene, 0, opt, JobContext());
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no reachable view"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("inner"), std::string::npos);
  }
}

TEST(Planner, BadFootprintsAreReported) {
  io::FeatureCollection fc;
  io::Feature bow;
  bow.id = "bow";
  bow.polygons = {{{{0, 0}, {10, 10}, {10, 0}, {0, 10}}}};
  bow.properties["height"] = 10;
  fc.features = {bow};
  try {
    buildingsFromFeatures(fc, "f.geojson", NAN);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("self-intersecting"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bow"), std::string::npos);
  }
  io::Feature flat;
  flat.id = "flat";
  flat.polygons = {{{{0, 0}, {10, 0}, {20, 0}}}};
  fc.features = {flat};
  try {
    buildingsFromFeatures(fc, "f.geojson", 10.0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("empty footprint"), std::string::npos) << e.what();
  }
  io::Feature ok;
  ok.id = "ok";
  ok.polygons = {rect(0, 0, 5, 5)};
  fc.features = {ok};
  EXPECT_THROW(buildingsFromFeatures(fc, "f.geojson", NAN), InputError);  // no height
  EXPECT_EQ(buildingsFromFeatures(fc, "f.geojson", 9.0).front().height, 9.0);
}

TEST(Tour, MstTraversalAndTwoOpt) {
  // Points on a line: the traversal starts at an end and walks to the other.
  std::vector<cv::Point2d> pts{{3, 0}, {0, 0}, {1, 0}, {4, 0}, {2, 0}};
  std::vector<std::vector<double>> d(5, std::vector<double>(5));
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) d[i][j] = std::abs(pts[i].x - pts[j].x);
  const auto order = mstTraversal(d);
  EXPECT_NEAR(pathLength(order, d), 4.0, 1e-12);
  const std::vector<int> bad{0, 1, 3, 2, 4};
  const auto fixed = twoOpt(bad, d);
  EXPECT_LT(pathLength(fixed, d), pathLength(bad, d));
  EXPECT_NEAR(pathLength(fixed, d), 4.0, 1e-12);
}

}  // namespace
}  // namespace fl::aerial

namespace fl::aerial {
namespace {

TEST(Planner, ParticlePlannerCoversTheConcaveBuilding) {
  Scene scene(campus());
  PlanOptions opt;
  opt.method = PlanMethod::Particle;
  opt.seed = 3;
  const auto t0 = std::chrono::steady_clock::now();
  const BuildingPlan plan = planBuilding(scene, 0, opt, JobContext());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[plan particle] %s: %zu guards, coverage %.3f, %d random steps, %d stuck escapes, "
              "path %.1f m (2-opt of the same guards %.1f m), %.3f s\n",
              plan.id.c_str(), plan.guards.size(), plan.fraction_covered, plan.random_steps,
              plan.stuck_escapes, plan.tour.length, plan.tour_2opt.length, s);
  EXPECT_GE(plan.fraction_covered, 0.99);
  // Guards come in driving order: the path visits them as picked.
  for (std::size_t i = 0; i < plan.tour.order.size(); ++i) EXPECT_EQ(plan.tour.order[i], static_cast<int>(i));
  EXPECT_FALSE(pathEntersBuilding(scene, plan.tour.smoothed));
}

}  // namespace
}  // namespace fl::aerial
