// The tracer's live controls (pause / step / resume / cancel, the editor's "particle cloud
// with pause/step"), its working resolution on fine maps (§3.2.5: 1 m/px), and lon/lat plans
// (inputs in lon/lat give outputs in lon/lat). Measured against engine/synth ground truth.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <thread>

#include <cpl_conv.h>
#include <cpl_string.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include "engine/aerial/export.h"
#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/synth/aerial.h"
#include "tests/engine/aerial/aerial_test_util.h"
#include "tests/engine/test_util.h"

namespace fl::aerial {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using fl::test::TempDir;

using test::mapOf;
using test::errors;
using test::fixesOf;
using test::setEpsg;

// Paused from the start, stepped by N iterations and by GPS epochs (across the 20 s outage),
// then resumed: the trace ends with exactly the path of an uninterrupted run with the seed,
// and every step ran exactly as many iterations as asked.
// The default synthetic aerial scene with the given seed.
synth::AerialScene sceneOf(std::uint64_t seed) {
  synth::AerialOptions so;
  so.seed = seed;
  return synth::generateAerial(so);
}

TEST(TracerControl, PauseStepResumeGivesTheSamePath) {
  const synth::AerialScene s = sceneOf(1);
  const AerialMap map = mapOf(s);
  const std::vector<TrackFix> fixes = fixesOf(s);
  TracerOptions opt;
  opt.seed = 7;
  const TraceResult plain = traceRoad(map, fixes, opt, JobContext());

  TraceControl control;
  control.pause();
  std::mutex m;
  std::vector<TraceFrame> frames;  // particles pointer not kept
  const ParticleObserver observer = [&](const TraceFrame& f) {
    std::lock_guard lock(m);
    TraceFrame c = f;
    c.particles = nullptr;
    frames.push_back(c);
  };
  auto count = [&] {
    std::lock_guard lock(m);
    return static_cast<int>(frames.size());
  };
  auto last = [&] {
    std::lock_guard lock(m);
    return frames.back();
  };
  TraceResult stepped;
  std::thread worker([&] { stepped = traceRoad(map, fixes, opt, JobContext(), observer, &control); });
  ASSERT_TRUE(control.waitUntilBlocked(60s));
  EXPECT_EQ(count(), 1);  // paused after the first iteration
  EXPECT_TRUE(control.blocked());
  control.step(5);
  ASSERT_TRUE(control.waitUntilBlocked(60s));
  while (!control.blocked() && !control.finished()) std::this_thread::sleep_for(1ms);
  EXPECT_EQ(count(), 6);
  EXPECT_EQ(last().iteration, 6);
  // GPS epochs: each ends on an iteration with a fix; the one across the outage runs the
  // outage steps too.
  int longest = 0;
  for (int e = 0; e < 200 && last().pass == 0; ++e) {
    const int before = count();
    control.stepEpoch();
    ASSERT_TRUE(control.waitUntilBlocked(60s));
    while (count() == before && !control.finished()) std::this_thread::sleep_for(1ms);
    while (!control.blocked() && !control.finished()) std::this_thread::sleep_for(1ms);
    const TraceFrame f = last();
    EXPECT_TRUE(f.estimate.has_fix) << "epoch " << e << " ended inside the outage";
    longest = std::max(longest, count() - before);
  }
  EXPECT_EQ(last().pass, 1);  // the epochs went on into the backward pass
  EXPECT_GE(longest, 15);     // the 20 s outage at 1 Hz: one epoch ran its ~19 steps + the fix
  std::printf("[tracer control] %d iterations stepped, longest GPS epoch %d iterations\n",
              count(), longest);
  control.resume();
  worker.join();
  EXPECT_TRUE(control.finished());
  EXPECT_EQ(count(), stepped.iterations);
  ASSERT_EQ(stepped.points.size(), plain.points.size());
  for (std::size_t i = 0; i < plain.points.size(); ++i) {
    ASSERT_EQ(stepped.points[i].position.x, plain.points[i].position.x) << i;
    ASSERT_EQ(stepped.points[i].position.y, plain.points[i].position.y) << i;
    ASSERT_EQ(stepped.points[i].model, plain.points[i].model) << i;
  }
}

// Cancel while paused: the blocked gate wakes and the trace ends with Cancelled.
TEST(TracerControl, CancelWhilePaused) {
  const synth::AerialScene s = sceneOf(2);
  const AerialMap map = mapOf(s);
  const std::vector<TrackFix> fixes = fixesOf(s);
  TracerOptions opt;
  TraceControl control;
  control.pause();
  std::stop_source stop;
  const JobContext ctx(JobSinks{}, stop.get_token());
  bool cancelled = false;
  std::thread worker([&] {
    try {
      traceRoad(map, fixes, opt, ctx, {}, &control);
    } catch (const Cancelled&) {
      cancelled = true;
    }
  });
  ASSERT_TRUE(control.waitUntilBlocked(60s));
  EXPECT_EQ(control.iterationsPassed(), 0);
  stop.request_stop();
  worker.join();
  EXPECT_TRUE(cancelled);
  EXPECT_TRUE(control.finished());
}

// A fine orthophoto (the same synth scene rendered at 0.25 m/px: 2400 × 2400 px over 600 m)
// is traced at the tracer's working resolution: decimated 4× in memory, and read decimated
// through GDAL from a tiled GeoTIFF with overviews. The error to the true track stays within
// the 1 m/px bar (<= 2 m, >= 3x better than raw GPS).
TEST(TracerResolution, FineMapIsTracedAtOneMetrePerPixel) {
  synth::AerialOptions so;
  so.seed = 1;
  const synth::AerialScene coarse = synth::generateAerial(so);
  so.metres_per_pixel = 0.25;
  so.width = so.height = 2400;
  const synth::AerialScene fine = synth::generateAerial(so);
  ASSERT_EQ(fine.image.cols, 2400);
  const AerialMap fineMap = mapOf(fine);
  EXPECT_EQ(tracerDecimation(fineMap.metresPerPixel(), 1.0), 4);
  const AerialMap used = mapForTracer(fineMap, 1.0);
  EXPECT_EQ(used.image.cols, 600);
  EXPECT_NEAR(used.metresPerPixel(), 1.0, 1e-9);
  // The decimated map's pixel centres land where the fine map's 4×4 blocks are centred.
  const cv::Point2d w0 = used.pixelToWorld({10, 20});
  const cv::Point2d w1 = fineMap.pixelToWorld({10 * 4 + 1.5, 20 * 4 + 1.5});
  EXPECT_LT(cv::norm(w0 - w1), 1e-9);

  TracerOptions opt;
  opt.seed = 1;
  const auto [errCoarse, rawCoarse] = errors(coarse, traceRoad(mapOf(coarse), fixesOf(coarse), opt, JobContext()));
  const TraceResult rf = traceRoad(fineMap, fixesOf(fine), opt, JobContext());
  const auto [errFine, rawFine] = errors(fine, rf);

  // The same pixels as a GeoTIFF (UTM 17N, tiled, 2× and 4× overviews) read for the tracer.
  TempDir dir;
  const fs::path tif = dir / "fine.tif";
  {
    GDALAllRegister();
    char** co = nullptr;
    co = CSLSetNameValue(co, "TILED", "YES");
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), tif.string().c_str(), 2400, 2400,
                                 3, GDT_Byte, co);
    CSLDestroy(co);
    ASSERT_NE(ds, nullptr);
    // Pixel-corner geotransform from the synth's pixel-centre world file.
    const double gt[6] = {fine.world[4] - 0.5 * fine.world[0], fine.world[0], 0.0,
                          fine.world[5] - 0.5 * fine.world[3], 0.0, fine.world[3]};
    GDALSetGeoTransform(ds, const_cast<double*>(gt));
    setEpsg(ds, "EPSG:32617");
    std::vector<cv::Mat> bgr;
    cv::split(fine.image, bgr);
    for (int b = 0; b < 3; ++b)  // band 1 = R
      ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, b + 1), GF_Write, 0, 0, 2400, 2400,
                             bgr[static_cast<std::size_t>(2 - b)].data, 2400, 2400, GDT_Byte, 0,
                             0),
                CE_None);
    int levels[2] = {2, 4};
    ASSERT_EQ(GDALBuildOverviews(ds, "AVERAGE", 2, levels, 0, nullptr, nullptr, nullptr), CE_None);
    GDALClose(ds);
  }
  std::ofstream(dir / "geo.json")
      << "{\"origin\": {\"lat\": " << std::setprecision(17) << fine.lat0 << ", \"lon\": " << fine.lon0
      << ", \"x\": " << fine.origin.x << ", \"y\": " << fine.origin.y << "}}\n";
  const AerialMap read = loadTracerMap(tif, opt.working_resolution_m);
  EXPECT_EQ(read.decimation, 4);
  EXPECT_EQ(read.image.cols, 600);
  EXPECT_NEAR(read.metresPerPixel(), 1.0, 1e-9);
  EXPECT_LT(cv::norm(read.pixelToWorld({10, 20}) - w0), 1e-6);
  const TraceResult rt = traceRoad(read, fixesOf(fine), opt, JobContext());
  const auto [errTiff, rawTiff] = errors(fine, rt);
  std::printf("[tracer resolution] 1 m/px scene: %.2f m (raw %.2f m); 0.25 m/px scene decimated "
              "in memory: %.2f m (raw %.2f m, %.0f Hz); read from a GeoTIFF through its "
              "overviews: %.2f m\n",
              errCoarse, rawCoarse, errFine, rawFine, rf.iterationsPerSecond(), errTiff);
  EXPECT_LE(errFine, 2.0);
  EXPECT_LE(3.0 * errFine, rawFine);
  EXPECT_LE(errTiff, 2.0);
  EXPECT_LE(3.0 * errTiff, rawTiff);
}

// A 0.1 m/px GeoTIFF is read at 1 m/px (decimation 10) with its georeference intact.
TEST(TracerResolution, DecimetreGeoTiffIsReadAtOneMetre) {
  TempDir dir;
  const fs::path tif = dir / "dm.tif";
  GDALAllRegister();
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), tif.string().c_str(), 3000, 2000, 3,
                               GDT_Byte, nullptr);
  ASSERT_NE(ds, nullptr);
  const double gt[6] = {500000.0, 0.1, 0.0, 4760000.0, 0.0, -0.1};
  GDALSetGeoTransform(ds, const_cast<double*>(gt));
  setEpsg(ds, "EPSG:32617");
  std::vector<unsigned char> band(3000 * 2000);
  for (int y = 0; y < 2000; ++y)
    for (int x = 0; x < 3000; ++x) band[static_cast<std::size_t>(y) * 3000 + x] = (x / 10 + y / 10) % 2 ? 200 : 40;
  for (int b = 1; b <= 3; ++b)
    ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, b), GF_Write, 0, 0, 3000, 2000, band.data(), 3000,
                           2000, GDT_Byte, 0, 0),
              CE_None);
  GDALClose(ds);
  const AerialMap m = loadTracerMap(tif, 1.0);
  EXPECT_EQ(m.decimation, 10);
  EXPECT_EQ(m.image.cols, 300);
  EXPECT_EQ(m.image.rows, 200);
  EXPECT_NEAR(m.metresPerPixel(), 1.0, 1e-9);
  // Pixel (0, 0) of the decimated map is the centre of the file's first 10 × 10 block.
  const cv::Point2d c = m.pixelToWorld({0, 0});
  EXPECT_NEAR(c.x, 500000.5, 1e-6);
  EXPECT_NEAR(c.y, 4759999.5, 1e-6);
  // 1 m cells of the 0.1 m checkerboard: each decimated pixel is one cell (no blur across).
  EXPECT_EQ(m.image.at<cv::Vec3b>(0, 0)[0], 40);
  EXPECT_EQ(m.image.at<cv::Vec3b>(0, 1)[0], 200);
  const AerialMap full = loadTracerMap(tif, 0.0);
  EXPECT_EQ(full.decimation, 1);
  EXPECT_EQ(full.image.cols, 3000);
}

// Footprints in lon/lat: plan.geojson (guards and tours) comes back in lon/lat, states its
// local frame, and round-trips to the planned metres within a millimetre.
TEST(LonLatPlan, PlanGeoJsonIsWrittenInTheInputsLonLat) {
  const synth::AerialScene s = sceneOf(1);
  io::FeatureCollection fc = synth::footprintsGeoJson(s);
  // The footprints as a SpaceNet-style lon/lat file.
  for (auto& f : fc.features)
    for (auto& poly : f.polygons)
      for (auto& p : poly.points) {
        double lat = 0, lon = 0;
        s.mapToLatLon(p, lat, lon);
        p = {lon, lat};
      }
  fc.crs.clear();
  TempDir dir;
  io::writeGeoJson(dir / "ll.geojson", fc);
  io::FeatureCollection in = io::readGeoJson(dir / "ll.geojson");
  ASSERT_TRUE(isLonLat(in));
  const auto frame = featuresToLocalMetres(in);
  ASSERT_TRUE(frame.has_value());
  const Scene scene(buildingsFromFeatures(in, "ll.geojson", 10.0));
  PlanOptions opt;
  opt.view.rays = 120;
  const BuildingPlan plan = planBuilding(scene, 0, opt, JobContext());
  nlohmann::json j = planGeoJson({plan}, in.crs);
  geoJsonToLonLat(j, *frame);
  writeJsonFile(dir / "plan.geojson", j);
  const io::FeatureCollection out = io::readGeoJson(dir / "plan.geojson");
  EXPECT_TRUE(isLonLat(out));
  const std::string text = [&] {
    std::ifstream is(dir / "plan.geojson");
    return std::string(std::istreambuf_iterator<char>(is), {});
  }();
  const nlohmann::json back = nlohmann::json::parse(text);
  ASSERT_TRUE(back.contains("facadelab:planned_in"));
  EXPECT_FALSE(back.contains("facadelab:crs"));
  EXPECT_NEAR(back["facadelab:planned_in"]["origin"]["lat"].get<double>(), frame->lat0, 1e-12);
  const LocalProjection stated{back["facadelab:planned_in"]["origin"]["lat"].get<double>(),
                               back["facadelab:planned_in"]["origin"]["lon"].get<double>(),
                               back["facadelab:planned_in"]["origin"]["x"].get<double>(),
                               back["facadelab:planned_in"]["origin"]["y"].get<double>()};
  // Guards (in tour order) and the smoothed tour back in metres.
  std::size_t guards = 0;
  double worst = 0.0;
  for (const auto& f : back["features"]) {
    const auto& g = f["geometry"];
    const std::string kind = f["properties"]["kind"];
    if (kind == "guard") {
      const double lon = g["coordinates"][0], lat = g["coordinates"][1];
      EXPECT_LT(std::abs(lon - s.lon0), 0.1);
      EXPECT_LT(std::abs(lat - s.lat0), 0.1);
      const auto& want = plan.guards[static_cast<std::size_t>(plan.tour.order[f["properties"]["tour_index"].get<std::size_t>()])];
      worst = std::max(worst, cv::norm(stated.toMap(lat, lon) - want.position));
      ++guards;
    } else if (kind == "tour_smoothed") {
      ASSERT_EQ(g["coordinates"].size(), plan.tour.smoothed.size());
      for (std::size_t k = 0; k < plan.tour.smoothed.size(); ++k)
        worst = std::max(worst, cv::norm(stated.toMap(g["coordinates"][k][1], g["coordinates"][k][0]) -
                                         plan.tour.smoothed[k]));
    }
  }
  EXPECT_EQ(guards, plan.guards.size());
  EXPECT_LT(worst, 1e-3);
  // Tied to the true geography: every guard, taken from lon/lat into the synth's own metres
  // (its lon/lat came from a different origin), lies outside all footprints and within d_max
  // of the planned one.
  const Scene truth(buildingsFromFeatures(synth::footprintsGeoJson(s), "truth", 10.0));
  for (const auto& f : back["features"]) {
    if (f["properties"]["kind"] != "guard") continue;
    const cv::Point2d q = s.latLonToMap(f["geometry"]["coordinates"][1], f["geometry"]["coordinates"][0]);
    EXPECT_LT(truth.buildingAt(q), 0);
    EXPECT_LE(truth.distanceToBuilding(q, 0), opt.view.d_max + 0.5);
  }
}

// The goodness heat map (Fig. 3.2c-e): north-up raster of Γ(q) toward the target — each cell
// is positionGoodness at its centre, zero inside buildings, beyond d_max, and in the shadow of a
// neighbour that hides the target.
TEST(HeatMap, GoodnessRasterMatchesPositionGoodnessAndOcclusion) {
  auto rect = [](const char* id, double x0, double y0, double x1, double y1) {
    Building b;
    b.id = id;
    b.height = 10.0;
    b.footprint.points = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
    return b;
  };
  // Target A (20 × 20 m) and a long blocker B 10 m south of it.
  const Scene scene({rect("A", 0, 0, 20, 20), rect("B", -20, -20, 40, -10)});
  ViewOptions v;
  v.rays = 180;
  v.d_max = 40;
  const cv::Rect2d area(-50, -70, 120, 140);
  const HeatMap hm = goodnessHeatMap(scene, {0}, area, 2.0, v, JobContext());
  ASSERT_EQ(hm.goodness.cols, 60);
  ASSERT_EQ(hm.goodness.rows, 70);
  int checked = 0;
  for (int r = 0; r < hm.goodness.rows; r += 3)
    for (int c = 0; c < hm.goodness.cols; c += 3) {
      const cv::Point2d q = hm.transform.pixelToWorld({static_cast<double>(c), static_cast<double>(r)});
      EXPECT_NEAR(hm.goodness.at<float>(r, c), positionGoodness(scene, 0, q, v), 1e-5);
      ++checked;
    }
  const auto at = [&](double x, double y) {
    const cv::Point2d px = hm.transform.worldToPixel({x, y});
    return hm.goodness.at<float>(static_cast<int>(std::lround(px.y)), static_cast<int>(std::lround(px.x)));
  };
  EXPECT_GT(at(10, 35), 0.05f);    // north of A, in view
  EXPECT_EQ(at(10, 10), 0.0f);     // inside A
  EXPECT_EQ(at(10, -15), 0.0f);    // inside B
  EXPECT_EQ(at(10, -35), 0.0f);    // behind B: A is hidden
  EXPECT_EQ(at(10, 66), 0.0f);     // beyond d_max
  EXPECT_GT(at(10, 35), at(10, 55));  // row 0 is north: goodness falls off with distance
  std::printf("[heat map] %dx%d cells, %d checked against positionGoodness\n", hm.goodness.cols,
              hm.goodness.rows, checked);
}

// The Gabor/NCC responses are computed lazily in 61 px tiles around the particles (§3.2.2):
// tracing the synth drive touches only part of the 600 × 600 px map.
TEST(TracerTiles, ResponsesOnlyAroundTheParticles) {
  const synth::AerialScene s = sceneOf(1);
  TracerOptions opt;
  opt.two_filter = false;
  const TraceResult r = traceRoad(mapOf(s), fixesOf(s), opt, JobContext());
  const double tiled = static_cast<double>(r.tiles) * opt.gabor.tile * opt.gabor.tile;
  const double pixels = static_cast<double>(s.image.total());
  std::printf("[tracer tiles] %lld tiles of %d px = %.0f%% of the map's pixels\n",
              static_cast<long long>(r.tiles), opt.gabor.tile, 100.0 * tiled / pixels);
  EXPECT_GT(r.tiles, 0);
  EXPECT_LT(tiled, 0.6 * pixels);
}

}  // namespace
}  // namespace fl::aerial
