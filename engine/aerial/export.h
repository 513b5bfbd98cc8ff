#pragma once
// Plans, tours and traced tracks as files (shared by facadelab-cli and the editor). The builders
// give GeoJSON in the working metres; what is written is RFC 7946 (WGS84 lon/lat, no crs member)
// after geoJsonToLonLat / geoJsonToWgs84, GPX in WGS84, rasters as GeoTIFF with the CRS inside.
// Writers are atomic (engine/core/atomic_file).
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/planner.h"
#include "engine/aerial/road_tracer.h"
#include "engine/io/gpx.h"

namespace fl::aerial {

// Guard Points (heading, goodness, tour index) and the tour LineStrings (raw, smoothed, 2-opt
// raw and smoothed) of every plan, in working metres (a non-empty `crs` is stated as the
// non-standard "facadelab:crs"; the writers take it away with the reprojection).
nlohmann::json planGeoJson(const std::vector<BuildingPlan>& plans, const std::string& crs);
// One entry per plan: fraction covered, buckets, tour lengths ... (coverage.json's "buildings").
nlohmann::json coverageJson(const std::vector<BuildingPlan>& plans, const std::string& method);
// The traced LineString followed by one Point per step (model, ESS, shift from the GPS).
nlohmann::json traceGeoJson(const std::vector<TracedPoint>& points, const std::string& crs);
// The traced positions back in WGS84 (the map's GPS projection).
io::GpsTrack traceGpx(const std::vector<TracedPoint>& points, const AerialMap& map);
// A polyline in map metres as GPX (the tour, for a navigation device).
io::GpsTrack polylineGpx(const std::vector<cv::Point2d>& pts, const AerialMap& map,
                         const std::string& name);

// Inputs that came in lon/lat (RFC 7946 GeoJSON, an EPSG:4326 map) get their outputs in lon/lat
// too: every geometry's coordinates (and a Point feature's "gps" property) of a collection
// written in map metres are taken to WGS84 lon/lat; "facadelab:crs" goes (RFC 7946: no crs
// member means WGS84 lon/lat) and "facadelab:planned_in" states the metric frame the work ran
// in (lengths in the properties stay metres). Through a local tangent-plane frame, or through
// the map's own GPS projection (its PROJ CRS, its local frame or its geo.json origin).
void geoJsonToLonLat(nlohmann::json& fc, const LocalProjection& frame);
void geoJsonToLonLat(nlohmann::json& fc, const AerialMap& map);
// The same through a projected CRS (footprints given in EPSG:32616 metres, say): PROJ via OGR.
// `crs` is the text the CRS came as (stated in "facadelab:planned_in").
void geoJsonToLonLat(nlohmann::json& fc, const CrsTransform& crs, const std::string& crsText);
// What every writer of a GeoJSON output calls: working metres -> RFC 7946 lon/lat through the
// first georeference that can place them — the map's GPS projection (`map` may be null), else
// the CRS the inputs named (`crs`, may be empty; a geographic one means the coordinates are
// already lon/lat). False, and `fc` untouched, when neither can: the caller says that the file
// is in unreferenced metres.
bool geoJsonToWgs84(nlohmann::json& fc, const AerialMap* map, const std::string& crs,
                    const std::string& where);
// A pixel -> local-metres transform of a raster (the goodness heat map) in lon/lat degrees
// instead: exact, the local frame being equirectangular (affine in lon/lat).
WorldTransform transformToLonLat(const WorldTransform& t, const LocalProjection& frame);
// WKT of WGS 84 (EPSG:4326), for a raster in lon/lat.
std::string wgs84Wkt();
// A single-band raster (CV_8U, CV_16U or CV_32F) as a GeoTIFF through GDAL: the geotransform
// from `t` (pixel-centre based, as world files are) and the CRS embedded (`crs`: WKT, PROJ
// string or "EPSG:n"; empty = none), so `gdalinfo` and QGIS place it without side files.
// Throws InputError(path) when GDAL cannot write it or does not understand `crs`.
void writeGeoTiff(const std::filesystem::path& path, const cv::Mat& raster,
                  const WorldTransform& t, const std::string& crs);

void writeJsonFile(const std::filesystem::path& path, const nlohmann::json& j);

}  // namespace fl::aerial
