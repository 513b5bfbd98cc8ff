#pragma once
// GeoJSON (RFC 7946) features with Polygon / MultiPolygon / LineString geometry: building
// footprints (properties.id, properties.height in metres) and road centerlines. Coordinates are
// kept as given (projected metres or lon/lat); the CRS, if the file names one, is kept too.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/geometry/polygon.h"

namespace fl::io {

struct Feature {
  std::string id;                         // properties.id (or the feature's "id"), as text
  std::vector<geometry::Polygon> polygons;    // outer rings (holes are dropped, see .cpp)
  std::vector<std::vector<cv::Point2d>> lines;  // LineString / MultiLineString parts
  nlohmann::json properties = nlohmann::json::object();
  // False only when read with allow_invalid and a polygon is not simple (self-intersecting).
  bool valid = true;
  double height() const;  // properties.height, NaN if missing
};

struct FeatureCollection {
  std::vector<Feature> features;
  std::string crs;  // e.g. "EPSG:32618" if given ("crs" member or our "facadelab:crs")
};

// Reads a FeatureCollection (or a single Feature, or a bare geometry). Errors name the file and
// the 0-based index of the feature in "features" (plus its id when it has one):
// "footprints.geojson: feature 3: polygon ring has 2 points". Self-intersecting footprints
// are rejected with that message (option `allow_invalid` keeps them, flagged).
struct GeoJsonReadOptions {
  bool allow_invalid = false;  // keep self-intersecting polygons (Feature::valid = false)
};
FeatureCollection readGeoJson(const std::filesystem::path& path);
FeatureCollection readGeoJson(const std::filesystem::path& path, const GeoJsonReadOptions& options);
FeatureCollection parseGeoJson(const std::string& text, const std::string& where);
FeatureCollection parseGeoJson(const std::string& text, const std::string& where,
                               const GeoJsonReadOptions& options);
// Writes atomically. Polygons are written closed (first point repeated, RFC 7946); one polygon
// is a Polygon, several a MultiPolygon; lines likewise; both kinds: a GeometryCollection. A
// non-empty crs is written as "facadelab:crs" and as the legacy "crs" member.
void writeGeoJson(const std::filesystem::path& path, const FeatureCollection& fc);
nlohmann::json toGeoJson(const FeatureCollection& fc);

}  // namespace fl::io
