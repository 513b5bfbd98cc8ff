#include "engine/aerial/export.h"

#include <cmath>
#include <functional>
#include <mutex>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_spatialref.h>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"

namespace fl::aerial {

using nlohmann::json;

namespace {
json lineJson(const std::vector<cv::Point2d>& pts) {
  json c = json::array();
  for (const auto& p : pts) c.push_back({p.x, p.y});
  return {{"type", "LineString"}, {"coordinates", c}};
}
json featureCollection(json features, const std::string& crs) {
  json fc = {{"type", "FeatureCollection"}, {"features", std::move(features)}};
  if (!crs.empty()) fc["facadelab:crs"] = crs;
  return fc;
}
}  // namespace

json planGeoJson(const std::vector<BuildingPlan>& plans, const std::string& crs) {
  json features = json::array();
  for (const auto& p : plans) {
    for (std::size_t i = 0; i < p.tour.order.size(); ++i) {
      const auto& g = p.guards[static_cast<std::size_t>(p.tour.order[i])];
      features.push_back(
          {{"type", "Feature"},
           {"geometry", {{"type", "Point"}, {"coordinates", {g.position.x, g.position.y}}}},
           {"properties",
            {{"kind", "guard"}, {"building", p.id}, {"tour_index", i}, {"pick", g.pick},
             {"heading_deg", g.heading_deg}, {"goodness", g.goodness},
             {"window_goodness", g.window_goodness}, {"gain", g.gain}}}});
    }
    auto tourFeature = [&](const char* kind, const std::vector<cv::Point2d>& pts, double len) {
      features.push_back({{"type", "Feature"},
                          {"geometry", lineJson(pts)},
                          {"properties", {{"kind", kind}, {"building", p.id}, {"length_m", len}}}});
    };
    tourFeature("tour", p.tour.path, p.tour.length);
    tourFeature("tour_smoothed", p.tour.smoothed, p.tour.smoothed_length);
    tourFeature("tour_2opt", p.tour_2opt.path, p.tour_2opt.length);
    tourFeature("tour_2opt_smoothed", p.tour_2opt.smoothed, p.tour_2opt.smoothed_length);
  }
  return featureCollection(features, crs);
}

json coverageJson(const std::vector<BuildingPlan>& plans, const std::string& method) {
  json out = json::array();
  for (const auto& p : plans)
    out.push_back({{"id", p.id},
                   {"fraction_covered", p.fraction_covered},
                   {"fraction_visible_covered", p.fraction_visible_covered},
                   {"blocked_length_m", p.blocked_length_m},
                   {"perimeter_m", p.bucket_width * static_cast<double>(p.buckets.size())},
                   {"buckets", p.buckets},
                   {"bucket_width_m", p.bucket_width},
                   {"threshold", p.threshold},
                   {"guards", p.guards.size()},
                   {"samples", p.samples},
                   {"tour_length_m", p.tour.length},
                   {"tour_length_2opt_m", p.tour_2opt.length},
                   {"tour_smoothed_length_m", p.tour.smoothed_length},
                   {"smoothing_fallbacks", p.tour.smoothing_fallbacks},
                   {"method", method},
                   {"stuck_escapes", p.stuck_escapes},
                   {"seconds", p.seconds_guards + p.seconds_tour}});
  return out;
}

json traceGeoJson(const std::vector<TracedPoint>& points, const std::string& crs) {
  json features = json::array();
  std::vector<cv::Point2d> line;
  for (const auto& p : points) {
    line.push_back(p.position);
    const double d = std::hypot(p.position.x - p.gps.x, p.position.y - p.gps.y);
    features.push_back(
        {{"type", "Feature"},
         {"geometry", {{"type", "Point"}, {"coordinates", {p.position.x, p.position.y}}}},
         {"properties",
          {{"time", io::formatIsoTime(p.time_s)}, {"model", p.model == 1 ? "M1" : "M2"},
           {"ess", p.ess}, {"has_fix", p.has_fix}, {"heading_deg", p.heading_deg},
           {"road_width_m", p.road_width_m}, {"shift_m", p.has_fix ? json(d) : json(nullptr)},
           {"gps", {p.gps.x, p.gps.y}}, {"evidence", p.evidence},
           {"fallback", p.fallback}}}});
  }
  json traced = {{"type", "Feature"}, {"geometry", lineJson(line)},
                 {"properties", {{"kind", "traced"}}}};
  features.insert(features.begin(), traced);
  return featureCollection(features, crs);
}

io::GpsTrack traceGpx(const std::vector<TracedPoint>& points, const AerialMap& map) {
  io::GpsTrack trk;
  trk.name = "facadelab traced";
  trk.segments.emplace_back();
  for (const auto& p : points) {
    io::GpsPoint g;
    map.mapToGps(p.position, g.lat, g.lon);
    g.time_s = p.time_s;
    trk.segments.back().push_back(g);
  }
  return trk;
}

io::GpsTrack polylineGpx(const std::vector<cv::Point2d>& pts, const AerialMap& map,
                         const std::string& name) {
  io::GpsTrack trk;
  trk.name = name;
  trk.segments.emplace_back();
  for (const auto& p : pts) {
    io::GpsPoint g;
    map.mapToGps(p, g.lat, g.lon);
    trk.segments.back().push_back(g);
  }
  return trk;
}

namespace {
using ToLonLat = std::function<cv::Point2d(const cv::Point2d&)>;  // (x, y) -> (lon, lat)

// A GeoJSON coordinate array of any depth: [x, y], [[x, y], …], [[[x, y], …], …].
void mapCoordinates(json& c, const ToLonLat& f) {
  if (!c.is_array() || c.empty()) return;
  if (c[0].is_number()) {
    if (c.size() < 2 || !c[1].is_number()) return;
    const cv::Point2d q = f({c[0].get<double>(), c[1].get<double>()});
    c[0] = q.x;
    c[1] = q.y;
    return;
  }
  for (auto& e : c) mapCoordinates(e, f);
}

void toLonLat(json& fc, const ToLonLat& f, json plannedIn) {
  if (!fc.contains("features")) return;
  for (auto& feat : fc["features"]) {
    if (feat.contains("geometry") && feat["geometry"].is_object() &&
        feat["geometry"].contains("coordinates"))
      mapCoordinates(feat["geometry"]["coordinates"], f);
    if (feat.contains("properties") && feat["properties"].is_object() &&
        feat["properties"].contains("gps"))
      mapCoordinates(feat["properties"]["gps"], f);
  }
  fc.erase("facadelab:crs");
  fc["facadelab:planned_in"] = std::move(plannedIn);
}

json frameJson(const LocalProjection& p) {
  return {{"kind", "local_tangent_plane"},
          {"description",
           "metres east/north of the origin on a sphere of radius 6378137 m (equirectangular); "
           "coordinates here are WGS84 lon/lat, lengths metres"},
          {"origin", {{"lat", p.lat0}, {"lon", p.lon0}, {"x", p.x0}, {"y", p.y0}}}};
}
}  // namespace

void geoJsonToLonLat(json& fc, const LocalProjection& frame) {
  toLonLat(fc, [&](const cv::Point2d& p) {
    double lat = 0, lon = 0;
    frame.toLatLon(p, lat, lon);
    return cv::Point2d(lon, lat);
  }, frameJson(frame));
}

void geoJsonToLonLat(json& fc, const AerialMap& map) {
  json in;
  if (map.projection) {
    in = frameJson(*map.projection);
  } else {
    in = {{"kind", "map_crs"}, {"crs", map.crs},
          {"description", "metres of the map's projected CRS; coordinates here are WGS84 "
                          "lon/lat, lengths metres"}};
  }
  toLonLat(fc, [&](const cv::Point2d& p) {
    double lat = 0, lon = 0;
    map.mapToGps(p, lat, lon);
    return cv::Point2d(lon, lat);
  }, std::move(in));
}

void geoJsonToLonLat(json& fc, const CrsTransform& crs, const std::string& crsText) {
  json in = {{"kind", "crs"}, {"crs", crsText}, {"name", crs.name()},
             {"description", "metres of the inputs' projected CRS; coordinates here are WGS84 "
                             "lon/lat (reprojected with PROJ), lengths metres"}};
  toLonLat(fc, [&](const cv::Point2d& p) {
    double lat = 0, lon = 0;
    crs.toWgs84(p, lat, lon);
    return cv::Point2d(lon, lat);
  }, std::move(in));
}

bool geoJsonToWgs84(json& fc, const AerialMap* map, const std::string& crs,
                    const std::string& where) {
  if (map && (map->projection || map->crs_transform)) {
    geoJsonToLonLat(fc, *map);
    return true;
  }
  if (crs.empty()) return false;
  const auto t = CrsTransform::create(crs, where);
  if (t->isGeographic()) {
    // Already lon/lat (RFC 7946's own CRS): only the member goes.
    fc.erase("facadelab:crs");
    return true;
  }
  geoJsonToLonLat(fc, *t, crs);
  return true;
}

WorldTransform transformToLonLat(const WorldTransform& t, const LocalProjection& frame) {
  const auto ll = [&](double col, double row) {
    double lat = 0, lon = 0;
    frame.toLatLon(t.pixelToWorld({col, row}), lat, lon);
    return cv::Point2d(lon, lat);
  };
  const cv::Point2d o = ll(0, 0), ex = ll(1, 0) - o, ey = ll(0, 1) - o;
  return {ex.x, ex.y, ey.x, ey.y, o.x, o.y};
}

std::string wgs84Wkt() {
  OGRSpatialReference srs;
  srs.importFromEPSG(4326);
  char* wkt = nullptr;
  srs.exportToWkt(&wkt);
  std::string out = wkt ? wkt : "EPSG:4326";
  CPLFree(wkt);
  return out;
}

void writeGeoTiff(const std::filesystem::path& path, const cv::Mat& raster,
                  const WorldTransform& t, const std::string& crs) {
  const std::string where = path.string();
  GDALDataType type = GDT_Unknown;
  switch (raster.type()) {
    case CV_8UC1: type = GDT_Byte; break;
    case CV_16UC1: type = GDT_UInt16; break;
    case CV_32FC1: type = GDT_Float32; break;
    default: throw InputError(where, "a GeoTIFF raster here is one band of 8/16-bit or float");
  }
  if (raster.empty()) throw InputError(where, "the raster is empty");
  std::string wkt;
  if (!crs.empty()) {
    OGRSpatialReference srs;
    CPLPushErrorHandler(CPLQuietErrorHandler);
    const OGRErr err = srs.SetFromUserInput(crs.c_str());
    CPLPopErrorHandler();
    if (err != OGRERR_NONE)
      throw InputError(where, "the CRS \"" + crs.substr(0, 80) + "\" is not understood by PROJ");
    char* out = nullptr;
    srs.exportToWkt(&out);
    wkt = out ? out : "";
    CPLFree(out);
  }
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
  GDALDriverH drv = GDALGetDriverByName("GTiff");
  if (!drv) throw InputError(where, "GDAL has no GTiff driver");
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
  char* opts[] = {const_cast<char*>("COMPRESS=DEFLATE"), nullptr};
  GDALDatasetH ds = GDALCreate(drv, where.c_str(), raster.cols, raster.rows, 1, type, opts);
  bool ok = ds != nullptr;
  if (ok) {
    // Ours is pixel-centre based (world files); GDAL's geotransform is pixel-corner based.
    double gt[6] = {t.c - 0.5 * t.a - 0.5 * t.b, t.a, t.b, t.f - 0.5 * t.d - 0.5 * t.e, t.d, t.e};
    ok = GDALSetGeoTransform(ds, gt) == CE_None;
    if (ok && !wkt.empty()) ok = GDALSetProjection(ds, wkt.c_str()) == CE_None;
    const cv::Mat c = raster.isContinuous() ? raster : raster.clone();
    if (ok)
      ok = GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, c.cols, c.rows,
                        const_cast<uchar*>(c.data), c.cols, c.rows, type, 0, 0) == CE_None;
    GDALClose(ds);  // flushes; an error here shows in CPLGetLastErrorType below
  }
  const std::string msg = CPLGetLastErrorMsg();
  const bool failed = !ok || CPLGetLastErrorType() >= CE_Failure;
  CPLPopErrorHandler();
  if (failed)
    throw InputError(where, "GDAL cannot write the GeoTIFF" +
                                (msg.empty() ? std::string() : " (" + msg + ")"));
}

void writeJsonFile(const std::filesystem::path& path, const json& j) {
  atomicWriteFile(path, j.dump(1) + "\n");
}

}  // namespace fl::aerial
