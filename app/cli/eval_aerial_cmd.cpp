// facadelab-cli eval gps: the error statistics of real GPS traces against their road graph
// (engine/aerial/gps_error.h) — the numbers engine/synth's Measured GPS model is built from.
// facadelab-cli eval trace: the road tracer (§3.2) on real georeferenced tiles with their true
// centrelines (SpaceNet layout: a GeoTIFF and a GeoJSON of LineStrings per folder), GPS
// simulated along routes of those centrelines with the measured error model.
// The dataset layout is the map-construction benchmark's (Ahmed et al. 2015): trips/trip_N.txt
// with "x y t" lines, and *_vertices_*.txt ("id,x,y") + *_edges_*.txt ("id,from,to,flag") in
// the same projected metres.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "app/cli/cli_common.h"
#include "app/cli/gps_noise_args.h"
#include "engine/aerial/gps_error.h"
#include "engine/aerial/map.h"
#include "engine/aerial/map_registration.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/aerial/road_tracer.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/geojson.h"
#include "engine/synth/gps_noise.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace fl::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

fs::path findOne(const fs::path& dir, const std::string& part) {
  std::vector<fs::path> hits;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename().string().find(part) != std::string::npos)
      hits.push_back(e.path());
  std::sort(hits.begin(), hits.end());
  if (hits.empty())
    throw InputError(dir.string(), "no file named *" + part + "* (the vertex and edge lists)");
  return hits.front();
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string tok; std::getline(ss, tok, ',');) out.push_back(tok);
  return out;
}

double number(const std::string& s, const fs::path& file, int line) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || !std::isfinite(v))
    throw InputError(file.string(), "line " + std::to_string(line) + ": \"" + s + "\" is not a number");
  return v;
}

aerial::RoadGraph readGraph(const fs::path& dir) {
  aerial::RoadGraph g;
  std::unordered_map<long long, int> index;
  const fs::path vf = findOne(dir, "_vertices_"), ef = findOne(dir, "_edges_");
  std::ifstream vin(vf);
  int lineNo = 0;
  for (std::string line; std::getline(vin, line);) {
    ++lineNo;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto t = splitCsv(line);
    if (t.size() < 3) throw InputError(vf.string(), "line " + std::to_string(lineNo) + ": expected id,x,y");
    index[static_cast<long long>(number(t[0], vf, lineNo))] = static_cast<int>(g.vertices.size());
    g.vertices.emplace_back(number(t[1], vf, lineNo), number(t[2], vf, lineNo));
  }
  std::ifstream ein(ef);
  lineNo = 0;
  for (std::string line; std::getline(ein, line);) {
    ++lineNo;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto t = splitCsv(line);
    if (t.size() < 3)
      throw InputError(ef.string(), "line " + std::to_string(lineNo) + ": expected id,from,to");
    const auto a = index.find(static_cast<long long>(number(t[1], ef, lineNo)));
    const auto b = index.find(static_cast<long long>(number(t[2], ef, lineNo)));
    if (a == index.end() || b == index.end())
      throw InputError(ef.string(), "line " + std::to_string(lineNo) + ": unknown vertex id");
    g.edges.emplace_back(a->second, b->second);
  }
  if (g.edges.empty()) throw InputError(ef.string(), "no edges");
  return g;
}

std::vector<aerial::GpsTrace> readTrips(const fs::path& dir, int limit) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".txt") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(dir.string(), "no trip_N.txt files");
  if (limit > 0 && static_cast<int>(files.size()) > limit) files.resize(static_cast<std::size_t>(limit));
  std::vector<aerial::GpsTrace> out;
  for (const auto& f : files) {
    aerial::GpsTrace tr;
    std::ifstream in(f);
    int lineNo = 0;
    for (std::string line; std::getline(in, line);) {
      ++lineNo;
      std::istringstream ss(line);
      double x = 0, y = 0, t = 0;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      if (!(ss >> x >> y >> t))
        throw InputError(f.string(), "line " + std::to_string(lineNo) + ": expected \"x y t\"");
      if (!tr.time_s.empty() && t < tr.time_s.back())
        throw InputError(f.string(), "line " + std::to_string(lineNo) + ": time goes backwards");
      tr.time_s.push_back(t);
      tr.position.emplace_back(x, y);
    }
    out.push_back(std::move(tr));
  }
  return out;
}

struct GpsEvalArgs {
  std::string dataset;
  int limit = 0;
  aerial::GpsErrorOptions options;
};

void runEvalGps(const GpsEvalArgs& a, const Globals& globals) {
  a.options.Check();
  const fs::path dir = a.dataset;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(a.dataset, "not a folder");
  const fs::path trips = fs::is_directory(dir / "trips", ec) ? dir / "trips" : dir;
  const aerial::RoadGraph graph = readGraph(dir);
  const auto traces = readTrips(trips, a.limit);
  CliJob job(globals, "eval gps");
  const aerial::GpsErrorStats s = aerial::measureGpsError(graph, traces, a.options, job.context());
  job.finish();
  json acf = json::array();
  for (const auto& l : s.autocorrelation)
    acf.push_back({{"lag_s", l.lag_s}, {"r", l.r}, {"pairs", l.pairs}});
  json report = {{"command", "eval gps"},
                 {"dataset", fs::absolute(dir).string()},
                 {"graph", {{"vertices", graph.vertices.size()}, {"edges", graph.edges.size()}}},
                 {"traces", s.traces},
                 {"fixes", s.fixes},
                 {"moving_fixes", s.moving},
                 {"matched_fixes", s.matched},
                 {"median_interval_s", s.median_interval_s},
                 {"cross_track",
                  {{"mean_offset_m", s.mean_offset_m},
                   {"sigma_robust_m", s.sigma_m},
                   {"std_m", s.std_m},
                   {"p50_abs_m", s.p50_abs_offset_m},
                   {"p95_abs_m", s.p95_abs_offset_m}}},
                 {"correlation_time_s", s.correlation_time_s},
                 {"ar1_rho_1hz", s.rho_1hz},
                 {"two_component_fit", {{"fast_fraction", s.fast_fraction},
                                        {"fast_time_s", s.fast_time_s},
                                        {"slow_time_s", s.slow_time_s},
                                        {"rms", s.fit_rms}}},
                 {"autocorrelation", acf},
                 {"outliers", {{"count", s.outliers}, {"rate", s.outlier_rate},
                               {"median_distance_m", s.outlier_median_m}}},
                 {"outages",
                  {{"count", s.outages}, {"per_hour", s.outages_per_hour},
                   {"mean_s", s.outage_mean_s}, {"p50_s", s.outage_p50_s},
                   {"p95_s", s.outage_p95_s}, {"max_s", s.outage_max_s}}},
                 {"hours", s.hours}};
  char buf[1024];
  std::snprintf(buf, sizeof buf,
                "eval gps: %d traces, %lld fixes (%lld moving, %lld matched), fix every %.1f s\n"
                "  cross-track offset: mean %+.2f m (lane), sigma %.2f m robust (std %.2f m), "
                "|offset| p50 %.2f m p95 %.2f m\n"
                "  correlation time %.1f s (AR(1) rho %.3f per 1 Hz fix); fit %.2f x exp(-t/%.1f s) + "
                "%.2f x exp(-t/%.0f s), rms %.3f\n"
                "  outliers %.2f %% (%lld, median %.1f m from any edge)\n"
                "  outages %lld (%.2f per hour; mean %.1f s, p50 %.1f s, p95 %.1f s, max %.0f s)",
                s.traces, s.fixes, s.moving, s.matched, s.median_interval_s, s.mean_offset_m,
                s.sigma_m, s.std_m, s.p50_abs_offset_m, s.p95_abs_offset_m, s.correlation_time_s,
                s.rho_1hz, s.fast_fraction, s.fast_time_s, 1 - s.fast_fraction, s.slow_time_s,
                s.fit_rms, 100 * s.outlier_rate, s.outliers, s.outlier_median_m, s.outages,
                s.outages_per_hour, s.outage_mean_s, s.outage_p50_s, s.outage_p95_s, s.outage_max_s);
  std::string text = buf;
  text += "\n  autocorrelation:";
  for (const auto& l : s.autocorrelation) {
    if (static_cast<int>(l.lag_s) % 15 > 2 && l.lag_s > 10) continue;
    std::snprintf(buf, sizeof buf, " %.0fs %.2f", l.lag_s, l.r);
    text += buf;
  }
  emitReport(globals, report, text);
}

// --- eval trace -------------------------------------------------------------------------------

struct Tile {
  std::string name;
  fs::path image, roads;
};

std::vector<Tile> findTiles(const fs::path& dir) {
  std::vector<fs::path> dirs{dir};
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory()) dirs.push_back(e.path());
  std::sort(dirs.begin() + 1, dirs.end());
  std::vector<Tile> out;
  for (const auto& d : dirs) {
    std::vector<fs::path> tifs, geo;
    for (const auto& e : fs::directory_iterator(d)) {
      if (!e.is_regular_file()) continue;
      const std::string n = e.path().filename().string(), x = e.path().extension().string();
      // A folder may hold the raster mask of its roads beside the image (SpaceNet's
      // *_raster_mask.tif): not the map.
      if ((x == ".tif" || x == ".tiff") && n.find("_mask.tif") == std::string::npos) tifs.push_back(e.path());
      // A PNG with its world file (synth aerial's layout) is a georeferenced map as well.
      std::error_code wec;
      if (x == ".png" && fs::is_regular_file(fs::path(e.path()).replace_extension(".pgw"), wec))
        tifs.push_back(e.path());
      if (x == ".geojson") geo.push_back(e.path());
    }
    if (tifs.size() != 1) continue;
    std::sort(geo.begin(), geo.end());
    for (const auto& g : geo) {
      const io::FeatureCollection fc = io::readGeoJson(g);
      bool lines = false;
      for (const auto& f : fc.features) lines = lines || !f.lines.empty();
      if (lines) {
        out.push_back({d.filename().string(), tifs.front(), g});
        break;
      }
    }
  }
  return out;
}

struct RoadLine {
  std::vector<cv::Point2d> pts;  // map metres
  double speed = 8.0;            // m/s
  std::string type;
};

double polylineLength(const std::vector<cv::Point2d>& p) {
  double l = 0;
  for (std::size_t i = 1; i < p.size(); ++i) l += cv::norm(p[i] - p[i - 1]);
  return l;
}

// A drive along the centrelines: from a line, on through lines that share an end (within
// 3 m), never straight back, until `target` metres or a dead end.
std::vector<cv::Point2d> randomRoute(const std::vector<RoadLine>& lines, int first, bool reversed,
                                     double target, Rng& rng, double& speed) {
  std::vector<cv::Point2d> route = lines[static_cast<std::size_t>(first)].pts;
  if (reversed) std::reverse(route.begin(), route.end());
  speed = lines[static_cast<std::size_t>(first)].speed;
  int last = first;
  for (int hops = 0; hops < 20 && polylineLength(route) < target; ++hops) {
    const cv::Point2d end = route.back();
    std::vector<std::pair<int, bool>> next;
    for (int k = 0; k < static_cast<int>(lines.size()); ++k) {
      if (k == last) continue;
      const auto& p = lines[static_cast<std::size_t>(k)].pts;
      if (cv::norm(p.front() - end) < 3.0) next.emplace_back(k, false);
      else if (cv::norm(p.back() - end) < 3.0) next.emplace_back(k, true);
    }
    if (next.empty()) break;
    const auto [k, rev] = next[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(next.size()) - 1))];
    std::vector<cv::Point2d> p = lines[static_cast<std::size_t>(k)].pts;
    if (rev) std::reverse(p.begin(), p.end());
    route.insert(route.end(), p.begin() + 1, p.end());
    speed = std::min(speed, lines[static_cast<std::size_t>(k)].speed);
    last = k;
  }
  return route;
}

// Points every `step` metres along the polyline, from `offset`.
std::vector<cv::Point2d> sampleAlong(const std::vector<cv::Point2d>& p, double step, double offset) {
  std::vector<cv::Point2d> out;
  double at = offset, walked = 0;
  for (std::size_t i = 1; i < p.size(); ++i) {
    const double l = cv::norm(p[i] - p[i - 1]);
    while (at <= walked + l) {
      const double u = l > 0 ? (at - walked) / l : 0.0;
      out.push_back(p[i - 1] + u * (p[i] - p[i - 1]));
      at += step;
    }
    walked += l;
  }
  return out;
}

double pct(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

struct TraceEvalArgs {
  std::string dataset;
  int routes_per_line = 2;
  double route_length = 350.0;
  double min_route = 80.0;
  GpsNoiseArgs gps{"measured"};
  std::uint64_t seed = 1;
  aerial::TracerOptions tracer;
  // gabor (§3.2.2), learned (a model that never saw the tile), oracle (the tile's own true
  // centrelines as P: what the tracer does with perfect evidence — a diagnosis, not a result).
  std::string evidence = "gabor";
  std::string road_model;  // "{tile}" is replaced by the tile's folder name
  // tile: one held-out model per tile (roads_without_<tile>); region:N (2 or 4): spatial folds
  // inside the tile, every pixel's P from the model that never trained near its region.
  std::string folds = "tile";
  std::string draw;        // folder for one PNG per tile: route, raw GPS, traced
  std::string dump;        // folder for the training rasters (scripts/train_roads.py)
  // Rounds of registering each tile's map to its tracks' GPS (engine/aerial/map_registration.h)
  // before the tracks are scored; 0 = the map's georeference as it is.
  int register_rounds = 3;
  aerial::MapRegistrationOptions registration;
  bool dump_tracks = false;  // per-track points and route in the JSON report
};

// The held-out road model of a tile: --road-model with {tile} replaced, else
// roads_without_<tile>.onnx beside the default model (resources/models).
fs::path heldOutModel(const std::string& pattern, const std::string& tile) {
  if (!pattern.empty()) {
    std::string p = pattern;
    for (auto at = p.find("{tile}"); at != std::string::npos; at = p.find("{tile}"))
      p.replace(at, 6, tile);
    return p;
  }
  const fs::path def = aerial::defaultRoadModel();
  const fs::path dir = def.empty() ? fs::path() : def.parent_path();
  const fs::path held = dir / ("roads_without_" + tile + ".onnx");
  std::error_code ec;
  if (dir.empty() || !fs::is_regular_file(held, ec))
    throw InputError(tile, "no road model that was trained without this tile (roads_without_" +
                               tile + ".onnx; eval trace never scores a tile with a model that "
                               "saw it): give --road-model with {tile}");
  return held;
}

// Regions of the spatial folds on a rows x cols working grid — the same rule as
// scripts/train_roads.py region_index(): N = 2 left/right half, N = 4 quadrants.
int regionOf(int y, int x, int rows, int cols, int n) {
  return n == 2 ? (x >= cols / 2 ? 1 : 0) : 2 * (y >= rows / 2 ? 1 : 0) + (x >= cols / 2 ? 1 : 0);
}

int regionFolds(const std::string& folds) {
  if (folds == "tile") return 0;
  if (folds == "region:2") return 2;
  if (folds == "region:4") return 4;
  throw InputError("--folds", "\"" + folds + "\": expected tile, region:2 or region:4");
}

// The learned P of a tile that no model saw in training. Tile folds: the tile's held-out model.
// Region folds: each region's pixels from roads_without_<tile>_region<N>_<k> (trained on the
// other tiles and the tile's other regions, every crop outside region k and a guard band around
// it: scripts/train_roads.py), so every P comes from a model that never trained on a pixel near
// it; a tile without its region models uses the tile's held-out model (stricter) and says so.
cv::Mat heldOutProbability(const cv::Mat& work, const TraceEvalArgs& a, const std::string& tile,
                           std::string& used) {
  const int n = regionFolds(a.folds);
  if (n > 0) {
    std::vector<fs::path> models;
    std::error_code ec;
    for (int k = 0; k < n; ++k) {
      const std::string name = tile + "_region" + std::to_string(n) + "_" + std::to_string(k);
      fs::path m;
      if (!a.road_model.empty()) {
        m = heldOutModel(a.road_model, name);
      } else {
        const fs::path def = aerial::defaultRoadModel();
        if (!def.empty()) m = def.parent_path() / ("roads_without_" + name + ".onnx");
      }
      if (m.empty() || !fs::is_regular_file(m, ec)) {
        models.clear();
        break;
      }
      models.push_back(m);
    }
    if (!models.empty()) {
      cv::Mat prob(work.size(), CV_32F, cv::Scalar(0));
      used = "region:" + std::to_string(n) + " folds:";
      for (int k = 0; k < n; ++k) {
        const cv::Mat pk = aerial::roadProbability(work, models[static_cast<std::size_t>(k)]);
        for (int y = 0; y < prob.rows; ++y)
          for (int x = 0; x < prob.cols; ++x)
            if (regionOf(y, x, prob.rows, prob.cols, n) == k) prob.at<float>(y, x) = pk.at<float>(y, x);
        used += " " + models[static_cast<std::size_t>(k)].filename().string();
      }
      return prob;
    }
    used = "tile fold (no region models for this tile): ";
  }
  const fs::path m = heldOutModel(a.road_model, tile);
  used += m.string();
  return aerial::roadProbability(work, m);
}

void runEvalTrace(const TraceEvalArgs& a, const Globals& globals) {
  regionFolds(a.folds);
  a.tracer.Check();
  a.registration.Check();
  const synth::GpsNoiseOptions noise = gpsNoiseFromArgs(a.gps);
  require(a.routes_per_line >= 1 && a.routes_per_line <= 100, "routes-per-line", "must be in [1, 100]");
  require(a.min_route > 0 && a.route_length >= a.min_route, "route-length", "need 0 < min <= length");
  std::error_code ec;
  if (!fs::is_directory(a.dataset, ec)) throw InputError(a.dataset, "not a folder");
  const auto tiles = findTiles(a.dataset);
  if (tiles.empty())
    throw InputError(a.dataset, "no folder with one GeoTIFF and a GeoJSON of road LineStrings");

  CliJob job(globals, "eval trace");
  const JobContext& ctx = job.context();
  Rng rng(a.seed);
  json tracks = json::array(), tileReports = json::array();
  std::vector<double> rawAll, tracedAll, rawMeans, tracedMeans;
  int worse = 0, fallbacks = 0, iterations = 0, trackFallbacks = 0, trackAmbiguous = 0;
  std::string tileText;
  const auto meanOf = [](const std::vector<double>& v) {
    double s = 0;
    for (const double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  double seconds = 0;
  for (std::size_t ti = 0; ti < tiles.size(); ++ti) {
    const Tile& tile = tiles[ti];
    const aerial::AerialMap map = aerial::loadTracerMap(tile.image, a.tracer.working_resolution_m);
    io::FeatureCollection fc = io::readGeoJson(tile.roads);
    aerial::featuresToMapMetres(fc, map, tile.roads.string());
    std::vector<RoadLine> lines;
    for (const auto& f : fc.features)
      for (const auto& l : f.lines) {
        if (l.size() < 2) continue;
        RoadLine r;
        r.pts = l;
        const auto& sp = f.properties.contains("speed_mph") ? f.properties["speed_mph"] : json();
        if (sp.is_number()) r.speed = std::clamp(sp.get<double>() * 0.44704, 4.0, 15.0);
        const auto& rt = f.properties.contains("road_type") ? f.properties["road_type"] : json();
        r.type = rt.is_string() ? rt.get<std::string>() : rt.is_number() ? std::to_string(rt.get<int>()) : "";
        lines.push_back(std::move(r));
      }
    // The tracer's working map (traceRoad decimates the same way, so this is its grid).
    const aerial::AerialMap work = aerial::mapForTracer(map, a.tracer.working_resolution_m);
    std::vector<std::vector<cv::Point2d>> linesPx;
    for (const auto& l : lines) {
      std::vector<cv::Point2d> px;
      for (const auto& q : l.pts) px.push_back(work.worldToPixel(q));
      linesPx.push_back(std::move(px));
    }
    cv::Mat prob;
    std::string modelUsed;
    if (a.evidence == "oracle") {
      prob = aerial::centrelineProbability(work.pixelSize(), linesPx, 1.5 / work.metresPerPixel());
      modelUsed = "oracle: the tile's true centrelines, sigma 1.5 m";
    } else if (a.evidence == "learned") {
      prob = heldOutProbability(work.image, a, tile.name, modelUsed);
    }
    if (!a.dump.empty()) {
      // Training rasters at the working grid: gray map and distance to the true centrelines
      // (0.1 px per level, 255 = 25.5 px or more).
      fs::create_directories(a.dump);
      cv::Mat gray;
      cv::cvtColor(work.image, gray, cv::COLOR_BGR2GRAY);
      cv::imwrite((fs::path(a.dump) / (tile.name + "_gray.pgm")).string(), gray);
      // The net's input exactly as the engine makes it (roadNetInput), 16 bits:
      // value = 32768 + 1000 · input.
      cv::Mat in16;
      aerial::roadNetInput(work.image).convertTo(in16, CV_16U, 1000.0, 32768.0);
      cv::imwrite((fs::path(a.dump) / (tile.name + "_input.pgm")).string(), in16);
      const cv::Mat c = aerial::centrelineProbability(work.pixelSize(), linesPx, 1.0);
      cv::Mat d(c.size(), CV_8U);
      for (int y = 0; y < c.rows; ++y)
        for (int x = 0; x < c.cols; ++x) {
          const float v = c.at<float>(y, x);
          const double dist = v > 0 ? std::sqrt(-2.0 * std::log(v)) : 1e9;
          d.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::min(255.0, std::round(10 * dist)));
        }
      cv::imwrite((fs::path(a.dump) / (tile.name + "_centre_dist.pgm")).string(), d);
    }
    cv::Mat canvas;
    if (!a.draw.empty()) {
      canvas = work.image.clone();
      if (!prob.empty()) {
        // The evidence the tracer used, as a red tint.
        cv::Mat p8;
        prob.convertTo(p8, CV_8U, 255.0);
        std::vector<cv::Mat> ch;
        cv::split(canvas, ch);
        cv::max(ch[2], p8, ch[2]);
        cv::merge(ch, canvas);
      }
      cv::resize(canvas, canvas, cv::Size(), 3.0, 3.0, cv::INTER_CUBIC);
    }
    // Paths are drawn on the registered map (world point q at the image pixel of q − offset),
    // so the traces lie on the P they were traced on.
    cv::Point2d drawOffset(0, 0);
    const auto drawPath = [&](const std::vector<cv::Point2d>& pts, const cv::Scalar& colour, int w) {
      std::vector<cv::Point> px;
      for (const auto& q : pts) px.push_back(3.0 * work.worldToPixel(q - drawOffset) + cv::Point2d(1, 1));
      cv::polylines(canvas, px, false, colour, w, cv::LINE_AA);
    };
    std::vector<double> tileRaw, tileTraced;
    int tileWorse = 0;
    int made = 0;
    // The tile's tracks first (routes and GPS draw from `rng` in the same order as before),
    // then the tracing, so that the map can be registered to all of the tile's GPS and the
    // tracks traced again on the registered map.
    struct TrackRun {
      int line = 0;
      double speed = 8.0;
      std::vector<cv::Point2d> route, raw;
    };
    std::vector<TrackRun> runs;
    std::vector<aerial::RegisteredTrack> regs;  // the same tracks, for the registration
    int tracedBefore = static_cast<int>(tracks.size());
    for (int li = 0; li < static_cast<int>(lines.size()); ++li) {
      for (int rep = 0; rep < a.routes_per_line; ++rep) {
        ctx.throwIfCancelled();
        TrackRun run;
        aerial::RegisteredTrack reg;
        run.line = li;
        run.route = randomRoute(lines, li, rep % 2 == 1, a.route_length, rng, run.speed);
        if (polylineLength(run.route) < a.min_route) continue;
        const auto truth = sampleAlong(run.route, run.speed, rng.uniform(0, run.speed));
        if (truth.size() < 8) continue;
        const auto err = synth::sampleGpsNoise(static_cast<int>(truth.size()), noise, rng.split());
        for (std::size_t i = 0; i < truth.size(); ++i) {
          if (err[i].dropped) continue;
          reg.fixes.push_back({1.3e9 + static_cast<double>(i), truth[i] + err[i].error});
          run.raw.push_back(reg.fixes.back().position);
        }
        if (reg.fixes.size() < 4) continue;
        reg.options = a.tracer;
        reg.options.seed = a.tracer.seed + static_cast<std::uint64_t>(tracedBefore);
        if (a.evidence != "gabor") reg.options.evidence = aerial::RoadEvidence::Learned;
        // The first trace (the registration's when it runs: aerial::registrationTracerOptions).
        try {
          reg.result = aerial::traceRoad(
              map, reg.fixes,
              a.register_rounds > 0 ? aerial::registrationTracerOptions(reg.options) : reg.options,
              JobContext(JobSinks{}, ctx.stopToken()), {}, nullptr, prob);
          reg.ok = true;
          ++tracedBefore;
        } catch (const InputError&) {
          // A route that leaves the tile for most of its length: not a tracer result.
          continue;
        }
        runs.push_back(std::move(run));
        regs.push_back(std::move(reg));
      }
      ctx.setProgress((ti + 0.5 * static_cast<double>(li + 1) / lines.size()) / tiles.size(),
                      "tracing on " + tile.name);
    }
    // Registration of the map to the tile's GPS (engine/aerial/map_registration.h): the offset
    // from all traces, then every track traced again on the shifted map (P moves with it) —
    // the same rounds `trace` runs over a user's tracks. Per-track warnings stay quiet here.
    const aerial::MapOffset offset = aerial::registerAndRetrace(
        map, regs, a.register_rounds, a.registration, JobContext(JobSinks{}, ctx.stopToken()), prob);
    ctx.setProgress((ti + 1.0) / tiles.size(), "traced " + tile.name);
    drawOffset = offset.offset;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const TrackRun& run = runs[k];
      if (!regs[k].ok) continue;
      const aerial::TraceResult& r = regs[k].result;
      const auto& route = run.route;
      const auto& raw = run.raw;
      const int li = run.line;
      std::vector<double> dr, dt;
      for (const auto& p : raw) dr.push_back(aerial::distanceToPolyline(p, route));
      int fb = 0;
      double evidence = 0;
      for (const auto& p : r.points) evidence += p.evidence / static_cast<double>(r.points.size());
      for (const auto& p : r.points) {
        if (!p.has_fix) continue;
        dt.push_back(aerial::distanceToPolyline(p.position, route));
        fb += p.fallback ? 1 : 0;
      }
      double mr = 0, mt = 0;
      for (const double d : dr) mr += d;
      for (const double d : dt) mt += d;
      mr /= static_cast<double>(dr.size());
      mt /= static_cast<double>(std::max<std::size_t>(1, dt.size()));
      rawAll.insert(rawAll.end(), dr.begin(), dr.end());
      tracedAll.insert(tracedAll.end(), dt.begin(), dt.end());
      rawMeans.push_back(mr);
      tracedMeans.push_back(mt);
      worse += mt > mr ? 1 : 0;
      tileWorse += mt > mr ? 1 : 0;
      trackFallbacks += r.track_fallback ? 1 : 0;
      trackAmbiguous += r.ambiguous ? 1 : 0;
      tileRaw.insert(tileRaw.end(), dr.begin(), dr.end());
      tileTraced.insert(tileTraced.end(), dt.begin(), dt.end());
      if (!canvas.empty() && made % 3 == 0) {
        std::vector<cv::Point2d> traced;
        for (const auto& p : r.points) traced.push_back(p.position);
        drawPath(route, cv::Scalar(0, 255, 0), 2);
        drawPath(raw, cv::Scalar(0, 0, 255), 1);
        drawPath(traced, cv::Scalar(255, 160, 0), 2);
      }
      fallbacks += fb > 0 ? 1 : 0;
      iterations += r.iterations;
      seconds += r.seconds;
      tracks.push_back({{"tile", tile.name}, {"line", li}, {"road_type", lines[static_cast<std::size_t>(li)].type},
                        {"length_m", polylineLength(route)}, {"speed_mps", run.speed},
                        {"fixes", regs[k].fixes.size()}, {"raw_mean_m", mr}, {"traced_mean_m", mt},
                        {"raw_p95_m", pct(dr, 0.95)}, {"traced_p95_m", pct(dt, 0.95)},
                        {"fallback_fixes", fb}, {"reinitialisations", r.reinitialisations},
                        {"mean_evidence", evidence}, {"track_fallback", r.track_fallback},
                        {"evidence_traced", r.evidence_traced}, {"evidence_gps", r.evidence_gps},
                        {"median_correction_m", r.median_correction_m},
                        {"ambiguity", r.ambiguity},
                        {"alternative_offset_m", {r.alternative_offset_m.x, r.alternative_offset_m.y}},
                        {"alternative_evidence", r.alternative_evidence},
                        {"ambiguous", r.ambiguous}, {"fallback_reason", r.fallback_reason}});
      if (a.dump_tracks) {
        json pts = json::array();
        for (const auto& p : r.points)
          pts.push_back({p.time_s - 1.3e9, p.position.x, p.position.y, p.gps.x, p.gps.y,
                         p.heading_deg, p.has_fix, p.fallback});
        json rt = json::array();
        for (const auto& q : route) rt.push_back({q.x, q.y});
        tracks.back()["points"] = pts;  // t, x, y, gps x, gps y, heading, has fix, fallback
        tracks.back()["route"] = rt;
      }
      ++made;
    }
    const double tr = meanOf(tileRaw), tt = meanOf(tileTraced);
    tileReports.push_back({{"tile", tile.name}, {"image", tile.image.string()},
                           {"roads", tile.roads.string()}, {"lines", lines.size()},
                           {"tracks", made}, {"map_metres_per_pixel", map.metresPerPixel()},
                           {"evidence", modelUsed.empty() ? std::string("gabor") : modelUsed},
                           {"raw", {{"mean_m", tr}, {"p95_m", pct(tileRaw, 0.95)}}},
                           {"traced", {{"mean_m", tt}, {"p95_m", pct(tileTraced, 0.95)}}},
                           {"ratio_traced_to_raw", tr > 0 ? tt / tr : 0.0},
                           {"tracks_worse_than_raw", tileWorse},
                           {"map_registration",
                            {{"rounds", a.register_rounds},
                             {"offset_m", {offset.offset.x, offset.offset.y}},
                             {"sd_m", {offset.sd.x, offset.sd.y}},
                             {"tracks", offset.tracks}, {"fixes", offset.fixes}}}});
    char line[300];
    std::snprintf(line, sizeof line, "\n  %-16s %3d tracks  raw mean %.2f p95 %.2f m  traced mean %.2f p95 %.2f m  (%.2fx)  worse %d",
                  tile.name.c_str(), made, tr, pct(tileRaw, 0.95), tt, pct(tileTraced, 0.95),
                  tr > 0 ? tt / tr : 0.0, tileWorse);
    tileText += line;
    if (a.register_rounds > 0) {
      std::snprintf(line, sizeof line, "; map registered to the GPS: offset %+.2f E %+.2f N m (sd %.2f, %.2f; %d tracks)",
                    offset.offset.x, offset.offset.y, offset.sd.x, offset.sd.y, offset.tracks);
    } else {
      line[0] = 0;
    }
    tileText += line;
    if (!canvas.empty()) {
      fs::create_directories(a.draw);
      cv::imwrite((fs::path(a.draw) / (tile.name + "_trace.png")).string(), canvas);
    }
  }
  job.finish();
  if (tracks.empty()) throw InputError(a.dataset, "no route long enough to trace");
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (const double x : v) s += x;
    return v.empty() ? 0.0 : s / static_cast<double>(v.size());
  };
  const double rawMean = mean(rawAll), tracedMean = mean(tracedAll);
  std::vector<double> rawLow, tracedLow;  // the tracks whose raw GPS is within 8 m on average
  for (std::size_t i = 0; i < rawMeans.size(); ++i)
    if (rawMeans[i] <= 8.0) rawLow.push_back(rawMeans[i]), tracedLow.push_back(tracedMeans[i]);
  json report = {
      {"command", "eval trace"},
      {"dataset", fs::absolute(a.dataset).string()},
      {"gps_model", {{"model", a.gps.model}, {"sigma_m", noise.sigma_m},
                     {"correlation_1s", noise.correlationAt(1)},
                     {"correlation_30s", noise.correlationAt(30)}, {"outlier_rate", noise.outlier_rate},
                     {"outages_per_hour", noise.outages_per_hour}}},
      {"tiles", tileReports},
      {"tracks", tracks.size()},
      {"fixes", rawAll.size()},
      {"raw", {{"mean_m", rawMean}, {"p95_m", pct(rawAll, 0.95)}}},
      {"traced", {{"mean_m", tracedMean}, {"p95_m", pct(tracedAll, 0.95)}}},
      {"ratio_traced_to_raw", rawMean > 0 ? tracedMean / rawMean : 0.0},
      {"tracks_worse_than_raw", worse},
      {"tracks_with_fallback", fallbacks},
      {"tracks_fallen_back_whole", trackFallbacks},
      {"tracks_fallen_back_ambiguous", trackAmbiguous},
      {"evidence", a.evidence},
      {"folds", a.folds},
      {"raw_le_8m", {{"tracks", rawLow.size()}, {"raw_mean_m", mean(rawLow)},
                     {"traced_mean_m", mean(tracedLow)}}},
      {"iterations_per_second", seconds > 0 ? iterations / seconds : 0.0},
      {"per_track", tracks}};
  char buf[1024];
  std::snprintf(buf, sizeof buf,
                "eval trace: %zu tracks on %zu tiles, %zu fixes (GPS %s, sigma %.1f m, r(30 s) %.2f)\n"
                "  raw GPS   mean %.2f m  p95 %.2f m\n"
                "  traced    mean %.2f m  p95 %.2f m  (%.2fx raw)\n"
                "  tracks worse than raw: %d; with a fallback to GPS: %d (whole track: %d, of "
                "them ambiguous: %d)\n"
                "  tracks with raw <= 8 m: %zu, raw %.2f m -> traced %.2f m; %.0f iterations/s",
                tracks.size(), tiles.size(), rawAll.size(), a.gps.model.c_str(), noise.sigma_m,
                noise.correlationAt(30), rawMean, pct(rawAll, 0.95), tracedMean, pct(tracedAll, 0.95),
                rawMean > 0 ? tracedMean / rawMean : 0.0, worse, fallbacks, trackFallbacks, trackAmbiguous,
                rawLow.size(),
                mean(rawLow), mean(tracedLow), seconds > 0 ? iterations / seconds : 0.0);
  emitReport(globals, report, std::string(buf) + tileText);
}

}  // namespace

void registerAerialEval(CLI::App& app, const Globals& globals) {
  CLI::App* eval = evalCommand(app);
  auto a = std::make_shared<GpsEvalArgs>();
  auto& o = a->options;
  auto* e = eval->add_subcommand(
      "gps",
      "GPS error statistics of real traces against their road graph (the model behind synth "
      "aerial --gps-model measured): cross-track sigma, autocorrelation time, outlier rate, "
      "outage lengths. DATASET holds trips/trip_N.txt (x y t) and *_vertices_*.txt / "
      "*_edges_*.txt (the map-construction benchmark layout, e.g. chicago_gps_traces)");
  e->add_option("--dataset", a->dataset, "Dataset folder")->required();
  e->add_option("--limit", a->limit, "Only the first N trips (0 = all)")->capture_default_str();
  e->add_option("--max-match", o.max_match_m, "Farthest match to a parallel edge, m")
      ->capture_default_str();
  e->add_option("--heading-tolerance", o.heading_tolerance_deg,
                "Travel vs edge direction, degrees")->capture_default_str();
  e->add_option("--junction-clearance", o.junction_clearance_m,
                "Skip fixes this close to a junction, m")->capture_default_str();
  e->add_option("--outage-factor", o.outage_factor, "Outage = gap > this x median interval")
      ->capture_default_str();
  e->add_option("--max-lag", o.max_lag_s, "Autocorrelation up to this lag, s")
      ->capture_default_str();
  e->callback([a, &globals] { runEvalGps(*a, globals); });

  auto t = std::make_shared<TraceEvalArgs>();
  auto* et = eval->add_subcommand(
      "trace",
      "Road tracing (§3.2) on real tiles: GPS simulated along routes of the true centrelines "
      "(every line starts routes in both directions) with the measured error model, traced, and "
      "scored against the route: mean / p95 error for traced and raw, tracks worse than raw. "
      "DATASET holds folders with one GeoTIFF and a GeoJSON of road LineStrings (SpaceNet)");
  et->add_option("--dataset", t->dataset, "Dataset folder (e.g. spacenet_samples)")->required();
  et->add_option("--routes-per-line", t->routes_per_line, "Routes started on every line")
      ->capture_default_str();
  et->add_option("--route-length", t->route_length, "Route length, m (shorter at dead ends)")
      ->capture_default_str();
  et->add_option("--min-route", t->min_route, "Shortest route traced, m")->capture_default_str();
  addGpsNoiseOptions(et, t->gps);
  et->add_option("--particles", t->tracer.particles, "Particles")->capture_default_str();
  et->add_option("--tracer-gps-sigma", t->tracer.gps_sigma_m, "Tracer: GPS sigma, m")
      ->capture_default_str();
  et->add_option("--tracer-correlation-time", t->tracer.gps_correlation_time_s,
                 "Tracer: GPS bias correlation time, s (0 = independent fixes)")
      ->capture_default_str();
  et->add_option("--tracer-white-sigma", t->tracer.gps_white_sigma_m,
                 "Tracer: GPS noise about the bias, m")->capture_default_str();
  et->add_option("--min-evidence", t->tracer.min_evidence,
                 "Tracer: road evidence below which it falls back to GPS (< -10 = off)")
      ->capture_default_str();
  et->add_option("--seed", t->seed, "Seed of the routes and their GPS")->capture_default_str();
  et->add_option("--evidence", t->evidence,
                 "Road evidence: gabor (§3.2.2 bank), learned (a model that never saw the tile: "
                 "roads_without_<tile>.onnx or --road-model), oracle (the tile's true centrelines: "
                 "a diagnosis of the tracer with perfect evidence)")
      ->check(CLI::IsMember({"gabor", "learned", "oracle"}))
      ->capture_default_str();
  et->add_option("--road-model", t->road_model,
                 "Learned road model per tile; {tile} is replaced by the tile's folder name");
  et->add_option("--folds", t->folds,
                 "Held-out scheme of --evidence learned: tile (roads_without_<tile>) or region:N "
                 "(N = 2 halves, 4 quadrants of each tile: every pixel's P from "
                 "roads_without_<tile>_region<N>_<k>, a model that never trained near it; a tile "
                 "without them uses its tile model)")
      ->capture_default_str();
  et->add_option("--learned-gain", t->tracer.learned_gain, "Tracer: weight exponent of P")
      ->capture_default_str();
  et->add_option("--learned-floor", t->tracer.learned_floor, "Tracer: P floor")
      ->capture_default_str();
  et->add_option("--track-min-gain", t->tracer.track_min_gain,
                 "Tracer: whole-track fallback to GPS unless the trace's mean P beats the GPS's by "
                 "this (< -10 = off)")
      ->capture_default_str();
  et->add_option("--track-max-correction", t->tracer.track_max_correction_m,
                 "Tracer: whole-track fallback to GPS when the median correction exceeds this, m "
                 "(0 = off)")->capture_default_str();
  et->add_option("--track-max-ambiguity", t->tracer.track_max_ambiguity,
                 "Tracer: whole-track fallback to GPS when a parallel road the map supports as "
                 "well has posterior odds above this against the traced one (0 = off)")
      ->capture_default_str();
  et->add_option("--ambiguity-bias-sigma", t->tracer.ambiguity_bias_sigma_m,
                 "Tracer: GPS bias spread per axis behind those odds, m")->capture_default_str();
  et->add_option("--fallback-median", t->tracer.fallback_median_fixes,
                 "Tracer: a track that falls back is the median of +-this many fixes (0 = the fixes)")
      ->capture_default_str();
  et->add_option("--register-map", t->register_rounds,
                 "Rounds of registering each tile's map to its tracks' GPS before scoring (the "
                 "offset that moves the image's roads under the mean of the GPS; 0 = off)")
      ->check(CLI::Range(0, 5))
      ->capture_default_str();
  et->add_option("--register-prior", t->registration.prior_sigma_m,
                 "Map registration: prior spread of the map's offset per axis, m")
      ->capture_default_str();
  et->add_option("--register-max-residual", t->registration.max_residual_m,
                 "Map registration: cross-track residuals beyond this are left out, m")
      ->capture_default_str();
  et->add_flag("--dump-tracks", t->dump_tracks,
               "Per-track points (t, x, y, GPS x, y, heading, fix, fallback) and route in the JSON report");
  et->add_option("--draw", t->draw, "Write <tile>_trace.png here (route green, GPS red, traced blue)");
  et->add_option("--dump", t->dump,
                 "Write the training rasters here: <tile>_gray.pgm, <tile>_centre_dist.pgm");
  et->callback([t, &globals] { runEvalTrace(*t, globals); });
}

}  // namespace fl::cli
