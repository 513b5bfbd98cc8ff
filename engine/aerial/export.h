#pragma once
// Plans, tours and traced tracks as files (shared by facadelab-cli and the editor): GeoJSON in
// map metres (with "facadelab:crs"), GPX in WGS84. Writers are atomic (engine/core/atomic_file).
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
// raw and smoothed) of every plan.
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
// A pixel -> local-metres transform of a raster (the goodness heat map) in lon/lat degrees
// instead: exact, the local frame being equirectangular (affine in lon/lat).
WorldTransform transformToLonLat(const WorldTransform& t, const LocalProjection& frame);
// WKT of WGS 84 (EPSG:4326), for a .prj beside a raster in lon/lat.
std::string wgs84Wkt();

void writeJsonFile(const std::filesystem::path& path, const nlohmann::json& j);

}  // namespace fl::aerial
