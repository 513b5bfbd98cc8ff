// facadelab-cli plan / trace: thesis chapter 3 — camera view planning around building
// footprints (§3.1) and GPS correction by particle-filter road tracing on an aerial map
// (§3.2). Both write their --out DIR through a StagedDirectory: on error or Ctrl-C nothing is
// left behind.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli/cli_common.h"
#include "engine/aerial/export.h"
#include "engine/aerial/goodness.h"
#include "engine/aerial/guide.h"
#include "engine/aerial/map.h"
#include "engine/aerial/map_registration.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/aerial/road_tracer.h"
#include "engine/aerial/scene.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/io/gps_csv.h"
#include "engine/io/gpx.h"
#include "engine/io/image_io.h"

namespace fl::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

void writeJson(const fs::path& p, const json& j) { aerial::writeJsonFile(p, j); }

// --- plan -------------------------------------------------------------------------------------

struct PlanArgs {
  std::string footprints;
  std::string aerial;  // optional: lon/lat footprints are placed in this map's metres
  std::string building;
  std::string method = "greedy";
  double height = std::numeric_limits<double>::quiet_NaN();
  double heatmap_res = 1.0;
  int heatmap_max_pixels = 40000;
  std::string out;
  aerial::PlanOptions options;
};

void runPlan(const PlanArgs& args, const Globals& globals) {
  aerial::PlanOptions options = args.options;
  if (args.method == "greedy") options.method = aerial::PlanMethod::Greedy;
  else if (args.method == "particle") options.method = aerial::PlanMethod::Particle;
  else throw OptionError("method", "--method must be greedy or particle");
  options.Check();
  require(args.heatmap_res > 0, "heatmap-res", "heat map resolution must be > 0");
  require(args.heatmap_max_pixels >= 1, "heatmap-max-pixels", "must be >= 1");
  io::FeatureCollection fc = io::readGeoJson(args.footprints);
  // Lon/lat footprints (RFC 7946 default): into the map's metres, or a local metric frame.
  auto note = [&](const std::string& m) {
    if (!globals.quiet) std::fprintf(stderr, "plan: %s\n", m.c_str());
  };
  // Lon/lat in, lon/lat out: plan.geojson is taken back to WGS84 (the metric frame it was
  // planned in is stated in "facadelab:planned_in"), the heat map's world file too.
  std::optional<aerial::LocalProjection> frame;
  std::optional<aerial::AerialMap> mapInfo;
  if (!args.aerial.empty()) {
    mapInfo = aerial::readAerialMapInfo(args.aerial);
    if (aerial::featuresToMapMetres(fc, *mapInfo, args.footprints)) {
      note("footprints are lon/lat: planned in the metres of " + args.aerial +
           "; plan.geojson is written in lon/lat");
      if (mapInfo->projection) frame = mapInfo->projection;
    } else {
      mapInfo.reset();
    }
  } else if ((frame = aerial::featuresToLocalMetres(fc))) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "footprints are lon/lat: planned in local metres around lat %.6f, lon %.6f; "
                  "plan.geojson is written in lon/lat",
                  frame->lat0, frame->lon0);
    note(buf);
  }
  aerial::Scene scene(aerial::buildingsFromFeatures(fc, args.footprints, args.height));
  std::vector<int> targets;
  if (args.building.empty()) {
    for (int i = 0; i < static_cast<int>(scene.buildings().size()); ++i) targets.push_back(i);
  } else {
    for (int i = 0; i < static_cast<int>(scene.buildings().size()); ++i) {
      const std::string& id = scene.buildings()[static_cast<std::size_t>(i)].id;
      if (id == args.building || id.rfind(args.building + "#", 0) == 0) targets.push_back(i);
    }
    if (targets.empty()) {
      std::string ids;
      for (const auto& b : scene.buildings()) ids += (ids.empty() ? "" : ", ") + b.id;
      if (ids.size() > 200) ids = ids.substr(0, 200) + ", ...";
      throw InputError(args.footprints, "no footprint with id \"" + args.building +
                                            "\" (ids: " + ids + ")");
    }
  }

  CliJob job(globals, "plan");
  const JobContext& ctx = job.context();
  std::vector<aerial::BuildingPlan> plans;
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const JobContext sub = ctx.sub(0.8 * k / targets.size(), 0.8 * (k + 1) / targets.size());
    sub.setStage("planning " + scene.buildings()[static_cast<std::size_t>(targets[k])].id);
    plans.push_back(aerial::planBuilding(scene, targets[k], options, sub));
  }

  // Heat map over the planned buildings' surroundings, coarsened to stay within the pixel cap.
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const int t : targets) {
    const cv::Rect2d b = scene.buildingBounds(t);
    x0 = std::min(x0, b.x), y0 = std::min(y0, b.y);
    x1 = std::max(x1, b.x + b.width), y1 = std::max(y1, b.y + b.height);
  }
  const double m = args.options.view.d_max;
  const cv::Rect2d area(x0 - m, y0 - m, x1 - x0 + 2 * m, y1 - y0 + 2 * m);
  double res = args.heatmap_res;
  while ((area.width / res) * (area.height / res) > args.heatmap_max_pixels) res *= 1.25;
  const aerial::HeatMap hm =
      aerial::goodnessHeatMap(scene, targets, area, res, args.options.view, ctx.sub(0.8, 1.0));

  // Outputs per RFC 7946 (WGS84 lon/lat, no crs member) and the heat map as a GeoTIFF with its
  // CRS inside, through whatever placed the inputs: the map, the local frame of lon/lat
  // footprints, or the projected CRS the footprints named.
  json coverage = {{"buildings", aerial::coverageJson(plans, args.method)}};
  json planJson = aerial::planGeoJson(plans, std::string());
  aerial::WorldTransform heatTransform = hm.transform;
  std::string heatCrs;
  bool lonLat = true;
  if (frame) {
    // Lon/lat footprints in a local tangent plane (their own, or an EPSG:4326 / geo.json map's).
    aerial::geoJsonToLonLat(planJson, *frame);
    heatTransform = aerial::transformToLonLat(hm.transform, *frame);
    heatCrs = aerial::wgs84Wkt();
  } else if (mapInfo) {
    aerial::geoJsonToLonLat(planJson, *mapInfo);  // lon/lat footprints in a projected map
    heatCrs = mapInfo->crs;
  } else if (!fc.crs.empty()) {
    lonLat = aerial::geoJsonToWgs84(planJson, nullptr, fc.crs, args.footprints);
    heatCrs = fc.crs;
  } else if (!args.aerial.empty()) {
    // Metric footprints that name no CRS, with a map: they are taken to be in its metres.
    const aerial::AerialMap info = aerial::readAerialMapInfo(args.aerial);
    lonLat = aerial::geoJsonToWgs84(planJson, &info, info.crs, args.aerial);
    if (lonLat && info.projection) {
      heatTransform = aerial::transformToLonLat(hm.transform, *info.projection);
      heatCrs = aerial::wgs84Wkt();
    } else {
      heatCrs = info.crs;
    }
  } else {
    lonLat = false;
  }
  if (!lonLat)
    note("the footprints name no CRS and no georeferenced --aerial map places them: plan.geojson "
         "and goodness.tiff are in their unreferenced metres (not RFC 7946 lon/lat)");
  StagedDirectory staged(args.out);
  writeJson(staged.tempPath() / "plan.geojson", planJson);
  writeJson(staged.tempPath() / "coverage.json", coverage);
  aerial::writeGeoTiff(staged.tempPath() / "goodness.tiff", hm.goodness, heatTransform, heatCrs);
  staged.commit();
  job.finish();

  json report = {{"command", "plan"},
                 {"out", fs::absolute(args.out).string()},
                 {"buildings", coverage["buildings"].size()},
                 {"heatmap_resolution_m", res},
                 {"heatmap_size", {hm.goodness.cols, hm.goodness.rows}},
                 {"plan_coordinates", lonLat ? "lon/lat (WGS84)" : "unreferenced metres"},
                 {"goodness_crs", heatCrs.empty() ? json(nullptr) : json(heatCrs)},
                 {"files", json{"plan.geojson", "coverage.json", "goodness.tiff"}}};
  report["coverage"] = coverage["buildings"];
  for (auto& b : report["coverage"]) b.erase("buckets");
  std::ostringstream text;
  text << "plan: " << plans.size() << " building(s) -> " << args.out << "\n";
  for (const auto& p : plans)
    text << "  " << p.id << ": " << p.guards.size() << " guards, "
         << fmt("%.1f%%", 100 * p.fraction_covered) << " of " << p.buckets.size()
         << " buckets covered (" << fmt("%.1f%%", 100 * p.fraction_visible_covered)
         << " of the visible perimeter; " << fmt("%.1f", p.blocked_length_m)
         << " m shared or blocked), tour " << fmt("%.1f", p.tour.length) << " m (2-opt "
         << fmt("%.1f", p.tour_2opt.length) << " m)\n";
  std::string t = text.str();
  t.pop_back();
  emitReport(globals, report, t);
}

void registerPlan(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<PlanArgs>();
  auto& o = args->options;
  auto* cmd = app.add_subcommand(
      "plan",
      "Camera view planning around building footprints (§3.1): GOODNESSGREEDY guards and a "
      "smoothed tour. Writes plan.geojson (RFC 7946 lon/lat: guard Points with heading and "
      "goodness, tour LineStrings raw/smoothed/2-opt), coverage.json, goodness.tiff (GeoTIFF, "
      "CRS embedded)");
  cmd->add_option("--footprints", args->footprints, "Footprints GeoJSON (lon/lat, or metres of "
                  "the CRS the file names; properties.id, properties.height)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--aerial", args->aerial,
                  "Map whose metres lon/lat footprints are placed in (GeoTIFF or image + world "
                  "file; EPSG:4326 maps work in local metres)")->check(CLI::ExistingFile);
  cmd->add_option("--building", args->building, "Plan only this footprint id (default: all)");
  cmd->add_option("--method", args->method,
                  "greedy (GOODNESSGREEDY + MST tour) or particle (online planner, 300 "
                  "Gaussian samples of variance 150 m² per step)")
      ->capture_default_str();
  cmd->add_option("--fov-h", o.view.fov_h_deg, "Horizontal FOV θ, degrees (incidence ≤ θ/2)")
      ->capture_default_str();
  cmd->add_option("--fov-v", o.view.fov_v_deg, "Vertical FOV φ, degrees")->capture_default_str();
  cmd->add_option("--height", args->height,
                  "Facade height h_B (m) for footprints without properties.height");
  cmd->add_option("--dmin", o.view.d_min, "Minimum viewing distance, m")->capture_default_str();
  cmd->add_option("--dmax", o.view.d_max, "Maximum viewing distance, m")->capture_default_str();
  cmd->add_option("--grid", o.grid, "One candidate sample per grid × grid m cell")
      ->capture_default_str();
  cmd->add_option("--rays", o.view.rays, "Rays per viewing position (360 = 1 per degree)")
      ->capture_default_str();
  cmd->add_option("--bucket", o.bucket, "Perimeter bucket width, m")->capture_default_str();
  cmd->add_option("--threshold", o.bucket_threshold, "Total goodness each bucket must reach")
      ->capture_default_str();
  cmd->add_option("--heatmap-res", args->heatmap_res,
                  "Goodness heat map cell, m (coarsened to at most --heatmap-max-pixels)")
      ->capture_default_str();
  cmd->add_option("--heatmap-max-pixels", args->heatmap_max_pixels, "Heat map pixel cap")
      ->capture_default_str();
  cmd->add_option("--seed", o.seed, "Random seed (sample jitter): same seed, same plan")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->callback([args, &globals] { runPlan(*args, globals); });
}

// --- trace ------------------------------------------------------------------------------------

struct TraceArgs {
  std::string aerial;
  std::vector<std::string> gps;
  std::vector<std::string> truth;
  std::string dynamics = "texture";
  std::string models = "m1,m2";
  std::string evidence = "gabor";
  std::string out;
  std::vector<double> map_offset;  // east, north metres (known from elsewhere)
  // Rounds of registering the map to the GPS of all tracks (two or more) before the final
  // traces — what eval trace scores; one track cannot tell its own bias from the map's offset.
  int register_rounds = 3;
  aerial::MapRegistrationOptions registration;
  aerial::TracerOptions options;
};

std::vector<cv::Point2d> gpxPolyline(const std::string& path, const aerial::AerialMap& map) {
  std::vector<cv::Point2d> pts;
  for (const auto& t : io::readGpx(path))
    for (const auto& s : t.segments)
      for (const auto& p : s) pts.push_back(map.gpsToMap(p.lat, p.lon));
  return pts;
}

// One track's traced.gpx, traced.geojson and report.json in `dir`; returns the report.
json writeTraceOutputs(const fs::path& dir, const TraceArgs& args, const std::string& gps,
                       const std::string& truth, const aerial::RegisteredTrack& t,
                       const aerial::AerialMap& map, const cv::Point2d& mapOffset) {
  const aerial::TraceResult& r = t.result;
  const aerial::TracerOptions& opt = t.options;
  double shift = 0.0;
  int nFix = 0, m1 = 0;
  for (const auto& p : r.points) {
    if (p.has_fix) shift += std::hypot(p.position.x - p.gps.x, p.position.y - p.gps.y), ++nFix;
    m1 += p.model == 1 ? 1 : 0;
  }
  fs::create_directories(dir);
  io::writeGpx(dir / "traced.gpx", {aerial::traceGpx(r.points, map)});
  // RFC 7946: lon/lat through the map's GPS projection (the one the fixes came in through).
  json tracedJson = aerial::traceGeoJson(r.points, std::string());
  aerial::geoJsonToLonLat(tracedJson, map);
  writeJson(dir / "traced.geojson", tracedJson);
  json report = {{"command", "trace"},
                 {"aerial", args.aerial},
                 {"gps", gps},
                 {"dynamics", args.dynamics},
                 {"models", args.models},
                 {"particles", opt.particles},
                 {"seed", opt.seed},
                 {"fixes", t.fixes.size()},
                 {"iterations", r.iterations},
                 {"outage_steps", r.iterations - static_cast<int>(t.fixes.size())},
                 {"mean_shift_from_gps_m", nFix ? shift / nFix : 0.0},
                 {"fraction_m1", r.points.empty() ? 0.0 : static_cast<double>(m1) / r.points.size()},
                 {"resamplings", r.resamplings},
                 {"fallback_points", r.fallback_points},
                 {"evidence", args.evidence},
                 {"track_fallback", r.track_fallback},
                 {"fallback_reason", r.fallback_reason},
                 {"ambiguity", {{"odds", r.ambiguity},
                                {"alternative_offset_m", {r.alternative_offset_m.x, r.alternative_offset_m.y}},
                                {"alternative_evidence", r.alternative_evidence},
                                {"fell_back", r.ambiguous}}},
                 {"road_evidence", {{"traced", r.evidence_traced}, {"gps", r.evidence_gps}}},
                 {"median_correction_m", r.median_correction_m},
                 {"gps_correlation_time_s", opt.gps_correlation_time_s},
                 {"map_offset_m", {mapOffset.x, mapOffset.y}},
                 {"map_metres_per_pixel", map.metresPerPixel()},
                 {"map_decimation", map.decimation},
                 {"timings",
                  {{"seconds", r.seconds},
                   {"setup_seconds", r.seconds_setup},
                   {"iterations_per_second", r.iterationsPerSecond()},
                   {"ms_per_iteration", r.iterations ? 1000.0 * r.seconds / r.iterations : 0.0},
                   {"filter_only_iterations_per_second", r.filterIterationsPerSecond()},
                   {"ncc_tiles", r.tiles},
                   {"ncc_seconds", r.seconds_filtering}}},
                 {"files", {"traced.gpx", "traced.geojson", "report.json"}}};
  if (!truth.empty()) {
    const std::vector<cv::Point2d> line = gpxPolyline(truth, map);
    std::vector<cv::Point2d> corrected, raw;
    for (const auto& p : r.points)
      if (p.has_fix) corrected.push_back(p.position);
    for (const auto& f : t.fixes) raw.push_back(f.position);
    report["truth"] = truth;
    report["mean_error_to_truth_m"] = aerial::meanDistanceToPolyline(corrected, line);
    report["gps_mean_error_to_truth_m"] = aerial::meanDistanceToPolyline(raw, line);
  }
  writeJson(dir / "report.json", report);
  return report;
}

std::string traceSummary(const json& report, const aerial::TraceResult& r) {
  std::string text = std::to_string(report["fixes"].get<std::size_t>()) + " fixes, " +
                     std::to_string(r.iterations) + " iterations (mean shift from GPS " +
                     fmt("%.2f", report["mean_shift_from_gps_m"].get<double>()) + " m, " +
                     fmt("%.0f", r.iterationsPerSecond()) + " iterations/s";
  if (r.track_fallback)
    text += "; the output is the GPS track: " + r.fallback_reason;
  else if (r.fallback_points > 0)
    text += "; " + std::to_string(r.fallback_points) + " points without road evidence fall back to GPS";
  if (report.contains("mean_error_to_truth_m"))
    text += "; error to truth " + fmt("%.2f", report["mean_error_to_truth_m"].get<double>()) + " m vs GPS " +
            fmt("%.2f", report["gps_mean_error_to_truth_m"].get<double>()) + " m";
  return text + ")";
}

void runTrace(const TraceArgs& args, const Globals& globals) {
  aerial::TracerOptions opt = args.options;
  if (args.dynamics == "gps") opt.dynamics = aerial::Dynamics::Gps;
  else if (args.dynamics == "texture") opt.dynamics = aerial::Dynamics::Texture;
  else throw OptionError("dynamics", "--dynamics must be gps or texture");
  opt.model_dark = opt.model_bright = false;
  std::stringstream ms(args.models);
  for (std::string tok; std::getline(ms, tok, ',');) {
    if (tok == "m1") opt.model_dark = true;
    else if (tok == "m2") opt.model_bright = true;
    else throw OptionError("models", "--models is a list of m1 (dark road) and m2 (bright road)");
  }
  opt.evidence = args.evidence == "learned" ? aerial::RoadEvidence::Learned : aerial::RoadEvidence::Gabor;
  opt.Check();
  args.registration.Check();
  require(args.register_rounds >= 0 && args.register_rounds <= 5, "register-map",
          "--register-map must be in [0, 5]");
  if (args.gps.empty()) throw OptionError("gps", "--gps needs at least one track");
  if (!args.truth.empty() && args.truth.size() != args.gps.size())
    throw OptionError("truth", "--truth needs one file per --gps track (" +
                                   std::to_string(args.gps.size()) + "), in the same order");
  // Read at the tracer's working resolution (§3.2.5: ~1 m/px) through GDAL.
  const aerial::AerialMap map = aerial::loadTracerMap(args.aerial, opt.working_resolution_m);
  std::vector<aerial::RegisteredTrack> tracks;
  for (const auto& g : args.gps) {
    aerial::RegisteredTrack t;
    t.fixes = aerial::fixesFromGpx(io::readGpsTrack(g), map, g);
    t.options = opt;
    tracks.push_back(std::move(t));
  }
  cv::Point2d mapOffset(0, 0);
  const bool known = !args.map_offset.empty();
  if (known) {
    if (args.map_offset.size() != 2 || !std::isfinite(args.map_offset[0]) ||
        !std::isfinite(args.map_offset[1]))
      throw OptionError("map-offset", "--map-offset is two numbers: east and north metres");
    mapOffset = {args.map_offset[0], args.map_offset[1]};
  }
  // Several tracks of one map: the map is registered to all of their GPS (their biases average
  // out, the map's offset does not), as eval trace does; a known --map-offset is used as given.
  const int rounds = tracks.size() >= 2 && !known ? args.register_rounds : 0;
  CliJob job(globals, "trace");
  const JobContext& ctx = job.context();
  cv::Mat prob;
  if (opt.evidence == aerial::RoadEvidence::Learned && tracks.size() >= 2) {
    // One P raster for every track (traceRoad would run the net once per trace).
    const fs::path model = opt.road_model.empty() ? aerial::defaultRoadModel() : opt.road_model;
    if (model.empty())
      throw InputError("road model", "learned road evidence needs a model (roads.onnx) and none "
                                     "was found; give one or use the Gabor bank");
    prob = aerial::roadProbability(aerial::mapForTracer(map, opt.working_resolution_m).image, model);
  }
  // A known registration offset of the map moves its pixels (and P) before tracing (the
  // tracer's map_offset_m, as the editor's); the output stays in the GPS's frame.
  for (auto& t : tracks) t.options.map_offset_m = mapOffset;
  const aerial::MapOffset reg =
      aerial::traceRegistered(map, tracks, rounds, args.registration, ctx.sub(0.0, 0.95), prob);
  for (std::size_t k = 0; k < tracks.size(); ++k)
    if (!tracks[k].ok) throw InputError(args.gps[k], tracks[k].error);
  const cv::Point2d total = mapOffset + (rounds > 0 ? reg.offset : cv::Point2d(0, 0));
  const json registration =
      rounds > 0 ? json{{"rounds", rounds}, {"offset_m", {reg.offset.x, reg.offset.y}},
                        {"sd_m", {reg.sd.x, reg.sd.y}}, {"tracks", reg.tracks}, {"fixes", reg.fixes}}
                 : json(nullptr);

  StagedDirectory staged(args.out);
  json report;
  std::string text;
  if (tracks.size() == 1) {
    report = writeTraceOutputs(staged.tempPath(), args, args.gps[0],
                               args.truth.empty() ? std::string() : args.truth[0], tracks[0], map, total);
    text = "trace: " + traceSummary(report, tracks[0].result);
    text.insert(text.find(" (mean shift"), " -> " + args.out);
  } else {
    // One folder per track, named after its file (made unique), and a summary report.
    json per = json::array();
    std::vector<std::string> used;
    text = "trace: " + std::to_string(tracks.size()) + " tracks -> " + args.out;
    if (rounds > 0) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "\n  map registered to the GPS of %d tracks: offset %+.2f E %+.2f N m (sd %.2f, %.2f)",
                    reg.tracks, reg.offset.x, reg.offset.y, reg.sd.x, reg.sd.y);
      text += buf;
    }
    int fallbacks = 0;
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      std::string name = fs::path(args.gps[k]).stem().string();
      if (name.empty()) name = "track";
      std::string unique = name;
      for (int n = 2; std::find(used.begin(), used.end(), unique) != used.end(); ++n)
        unique = name + "_" + std::to_string(n);
      used.push_back(unique);
      json r = writeTraceOutputs(staged.tempPath() / unique, args, args.gps[k],
                                 args.truth.empty() ? std::string() : args.truth[k], tracks[k], map, total);
      r["folder"] = unique;
      r["map_registration"] = registration;
      writeJson(staged.tempPath() / unique / "report.json", r);
      fallbacks += tracks[k].result.track_fallback ? 1 : 0;
      text += "\n  " + unique + ": " + traceSummary(r, tracks[k].result);
      per.push_back(r);
    }
    report = {{"command", "trace"},
              {"aerial", args.aerial},
              {"tracks", tracks.size()},
              {"tracks_fallen_back", fallbacks},
              {"map_offset_m", {total.x, total.y}},
              {"per_track", per},
              {"files", {"report.json"}}};
  }
  report["map_registration"] = registration;
  if (rounds == 0 && tracks.size() == 1 && !known)
    report["map_registration_note"] =
        "one track: the map is not registered (a single track cannot tell its GPS bias from the "
        "map's offset); give several tracks of the map or --map-offset";
  writeJson(staged.tempPath() / "report.json", report);
  staged.commit();
  job.finish();
  report["out"] = fs::absolute(args.out).string();
  emitReport(globals, report, text);
}

void registerTrace(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<TraceArgs>();
  auto& o = args->options;
  auto* cmd = app.add_subcommand(
      "trace",
      "GPS correction by particle-filter road tracing on an aerial map (§3.2). The map is a "
      "GeoTIFF or PNG/JPEG + world file; GPS is projected with its CRS (GeoTIFF or .prj, via "
      "PROJ; EPSG:4326 maps in local metres) or a geo.json origin beside it. Writes traced.gpx, traced.geojson "
      "(per-fix model and effective sample size), report.json");
  cmd->add_option("--aerial", args->aerial, "Aerial map: GeoTIFF, or PNG/JPEG + world file (+ .prj)")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--gps", args->gps,
                  "GPS track(s): GPX or CSV (lat,lon,time), WGS84, timed points. Several tracks "
                  "of one map (--gps a.gpx b.gpx ...) are traced on the map registered to all of "
                  "their GPS (--register-map), each into its own folder")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--dynamics", args->dynamics, "Particle dynamics: gps or texture")
      ->capture_default_str();
  cmd->add_option("--models", args->models, "Road models: m1 (dark), m2 (bright), or both")
      ->capture_default_str();
  cmd->add_option("--particles", o.particles, "Particles")->capture_default_str();
  cmd->add_option("--road-width", o.road_width_m, "Road width m, metres (λ2)")
      ->capture_default_str();
  cmd->add_option("--gps-sigma", o.gps_sigma_m, "GPS likelihood sigma, m")->capture_default_str();
  cmd->add_option("--gps-dmax", o.gps_dmax_m, "GPS likelihood bound d_max, m")
      ->capture_default_str();
  cmd->add_option("--gps-correlation-time", o.gps_correlation_time_s,
                  "Correlation time of the GPS error, s: particles carry an AR(1) GPS bias "
                  "(0 = independent fixes, the thesis's GPS term)")
      ->capture_default_str();
  cmd->add_option("--gps-white-sigma", o.gps_white_sigma_m,
                  "GPS noise about the modelled bias, m (with --gps-correlation-time)")
      ->capture_default_str();
  cmd->add_option("--min-evidence", o.min_evidence,
                  "Road evidence the output must stand on; below it the point is the robust "
                  "GPS and says fallback (< -10 = off)")
      ->capture_default_str();
  cmd->add_option("--evidence", args->evidence,
                  "Road evidence: gabor (the §3.2.2 Gabor/NCC bank, M1/M2) or learned (P(road "
                  "centreline) from a small net, resources/models/roads.onnx)")
      ->check(CLI::IsMember({"gabor", "learned"}))
      ->capture_default_str();
  cmd->add_option("--road-model", o.road_model, "Learned road model (ONNX; default roads.onnx)");
  cmd->add_option("--track-min-gain", o.track_min_gain,
                  "Learned: the whole track falls back to GPS unless the trace's mean P beats the "
                  "GPS's by this (< -10 = off)")
      ->capture_default_str();
  cmd->add_option("--track-max-correction", o.track_max_correction_m,
                  "The whole track falls back to GPS when the median correction exceeds this, m "
                  "(0 = off)")
      ->capture_default_str();
  cmd->add_option("--resolution", o.working_resolution_m,
                  "Tracer working resolution, m/px: finer maps are read decimated to about this "
                  "(§3.2.5 works at 1 m/px; 0 = full resolution)")
      ->capture_default_str();
  cmd->add_option("--map-offset", args->map_offset,
                  "The map's registration offset E N, metres, when known: its image is moved by "
                  "this before tracing, and no registration runs")
      ->expected(2);
  cmd->add_option("--register-map", args->register_rounds,
                  "With several --gps tracks: rounds of registering the map to their GPS (the "
                  "offset that moves the image's roads under the mean of the tracks; 0 = off)")
      ->capture_default_str();
  cmd->add_option("--register-prior", args->registration.prior_sigma_m,
                  "Map registration: prior spread of the map's offset per axis, m")
      ->capture_default_str();
  cmd->add_option("--track-max-ambiguity", o.track_max_ambiguity,
                  "Learned: the whole track falls back to GPS when a parallel road the map "
                  "supports as well has posterior odds above this against the traced one (0 = off)")
      ->capture_default_str();
  cmd->add_option("--truth", args->truth,
                  "True track(s) (GPX), one per --gps in the same order, to report the error against");
  cmd->add_option("--seed", o.seed, "Random seed: same seed, same track")->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->callback([args, &globals] { runTrace(*args, globals); });
}

// --- guide ------------------------------------------------------------------------------------

struct GuideArgs {
  std::string aerial;
  std::string at;
  std::string route;
  double heading = std::numeric_limits<double>::quiet_NaN();
  std::string out;
  aerial::GuideOptions options;
};

void runGuide(const GuideArgs& args, const Globals& globals) {
  aerial::GuideOptions opt = args.options;
  if (std::isfinite(args.heading)) opt.heading_deg = args.heading;
  opt.Check();
  cv::Point2d at;
  {
    const auto comma = args.at.find(',');
    char* end = nullptr;
    bool ok = comma != std::string::npos;
    if (ok) {
      at.x = std::strtod(args.at.c_str(), &end);
      ok = end == args.at.c_str() + comma;
      const std::string ys = args.at.substr(comma + 1);
      at.y = std::strtod(ys.c_str(), &end);
      ok = ok && !ys.empty() && *end == 0 && std::isfinite(at.x) && std::isfinite(at.y);
    }
    if (!ok) throw OptionError("at", "--at must be X,Y in map metres (e.g. 1250.5,880)");
  }
  const aerial::AerialMap map = aerial::loadTracerMap(args.aerial, opt.tracer.working_resolution_m);
  std::vector<cv::Point2d> route;
  if (!args.route.empty()) {
    io::FeatureCollection fc = io::readGeoJson(args.route);
    aerial::featuresToMapMetres(fc, map, args.route);  // an RFC 7946 (lon/lat) route
    for (const auto& f : fc.features) {
      for (const auto& l : f.lines) route.insert(route.end(), l.begin(), l.end());
      if (!route.empty()) break;
    }
    if (route.size() < 2)
      throw InputError(args.route, "the route needs a LineString with at least 2 points");
  }
  CliJob job(globals, "guide");
  const aerial::GuidePlan plan = aerial::guideAhead(map, at, route, opt, job.context());
  const bool traced = plan.mode == aerial::GuidePlan::Mode::Traced;
  StagedDirectory staged(args.out);
  json coords = json::array();
  for (const auto& p : plan.waypoints) coords.push_back({p.x, p.y});
  json features = json::array();
  features.push_back({{"type", "Feature"},
                      {"geometry", {{"type", "LineString"}, {"coordinates", coords}}},
                      {"properties",
                       {{"kind", traced ? "road_ahead" : "back_to_corridor"},
                        {"length_m", plan.length_m},
                        {"distance_to_route_m", plan.distance_to_route_m}}}});
  for (std::size_t i = 0; i < plan.models.size(); ++i)
    features.push_back({{"type", "Feature"},
                        {"geometry", {{"type", "Point"}, {"coordinates", coords[i]}}},
                        {"properties", {{"step", i}, {"model", plan.models[i] == 1 ? "M1" : "M2"}}}});
  json fc = {{"type", "FeatureCollection"}, {"features", features}};
  // RFC 7946 when the map is georeferenced; a map without CRS or geo.json leaves map metres.
  const bool guideLonLat = aerial::geoJsonToWgs84(fc, &map, std::string(), args.aerial);
  writeJson(staged.tempPath() / "guide.geojson", fc);
  bool gpx = true;
  try {
    io::writeGpx(staged.tempPath() / "guide.gpx",
                 {aerial::polylineGpx(plan.waypoints, map, "facadelab guide")});
  } catch (const InputError&) {
    gpx = false;  // no CRS / geo.json: metres only
  }
  json report = {{"command", "guide"},
                 {"mode", traced ? "traced" : "back_to_corridor"},
                 {"coordinates", guideLonLat ? "lon/lat (WGS84)" : "map metres (no CRS)"},
                 {"at", {at.x, at.y}},
                 {"waypoints", plan.waypoints.size()},
                 {"length_m", plan.length_m},
                 {"distance_to_route_m", plan.distance_to_route_m},
                 {"files", gpx ? json{"guide.geojson", "guide.gpx", "report.json"}
                               : json{"guide.geojson", "report.json"}}};
  writeJson(staged.tempPath() / "report.json", report);
  staged.commit();
  job.finish();
  report["out"] = fs::absolute(args.out).string();
  emitReport(globals, report,
             "guide: " + std::string(traced ? "road ahead " : "back to the corridor ") +
                 fmt("%.1f", plan.length_m) + " m, " + std::to_string(plan.waypoints.size()) +
                 " waypoints -> " + args.out);
}

void registerGuide(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<GuideArgs>();
  auto& o = args->options;
  auto* cmd = app.add_subcommand(
      "guide",
      "Guidance (§3.2.4): the predicted road ahead of a position, traced forward on the aerial "
      "map within the route corridor; a straight plan back when outside it. Writes "
      "guide.geojson (waypoints, per-step model), guide.gpx, report.json");
  cmd->add_option("--aerial", args->aerial, "Aerial map: GeoTIFF, or PNG/JPEG + world file")
      ->required()->check(CLI::ExistingFile);
  cmd->add_option("--at", args->at, "Current position X,Y in map metres")->required();
  cmd->add_option("--route", args->route, "Route corridor centreline (GeoJSON LineString)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--heading", args->heading,
                  "Heading at the start, degrees clockwise from north (default: along the route, "
                  "else the strongest road orientation)");
  cmd->add_option("--steps", o.steps, "Tracer iterations ahead")->capture_default_str();
  cmd->add_option("--step", o.step_m, "Metres per iteration")->capture_default_str();
  cmd->add_option("--corridor", o.corridor_m, "Corridor half-width, m")->capture_default_str();
  cmd->add_option("--particles", o.tracer.particles, "Particles")->capture_default_str();
  cmd->add_option("--seed", o.tracer.seed, "Random seed")->capture_default_str();
  cmd->add_option("--out", args->out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->callback([args, &globals] { runGuide(*args, globals); });
}

}  // namespace

void registerAerialCommands(CLI::App& app, const Globals& globals) {
  registerPlan(app, globals);
  registerTrace(app, globals);
  registerGuide(app, globals);
}

}  // namespace fl::cli
