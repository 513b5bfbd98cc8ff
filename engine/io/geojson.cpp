#include "engine/io/geojson.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <regex>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/json_depth.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace fl::io {

namespace {

std::string readTextFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), "file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path.string(), "is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open file for reading");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path.string(), "read error");
  return text;
}

// Parses one feature's geometry into `f`. `ctx` is "feature 3 (id B7)" for messages.
class FeatureReader {
 public:
  FeatureReader(std::string where, const GeoJsonReadOptions& options)
      : where_(std::move(where)), options_(options) {}

  Feature readFeature(const json& j, std::size_t index) {
    Feature f;
    ctx_ = "feature " + std::to_string(index);
    if (!j.is_object()) fail("must be a JSON object");
    if (j.contains("type") && j["type"] != "Feature") fail("\"type\" must be \"Feature\"");
    if (j.contains("properties")) {
      const json& props = j["properties"];
      if (props.is_object()) {
        f.properties = props;
      } else if (!props.is_null()) {
        fail("\"properties\" must be an object or null");
      }
    }
    // properties.id wins over the feature id: footprint tools write the building id there.
    if (f.properties.contains("id")) {
      f.id = idText(f.properties["id"], "properties.id");
    } else if (j.contains("id")) {
      f.id = idText(j["id"], "id");
    }
    if (!f.id.empty()) ctx_ += " (id " + f.id + ")";
    if (f.properties.contains("height")) {
      const json& h = f.properties["height"];
      if (!h.is_null() && !h.is_number()) fail("properties.height must be a number (metres)");
      if (h.is_number() && !(h.get<double>() >= 0.0))
        fail("properties.height must not be negative");
    }
    if (!j.contains("geometry")) fail("has no \"geometry\" member");
    readGeometry(j["geometry"], f);
    return f;
  }

  void readGeometry(const json& g, Feature& f) {
    if (g.is_null()) return;  // RFC 7946 §3.2: an unlocated feature
    if (!g.is_object()) fail("geometry must be an object or null");
    if (!g.contains("type") || !g["type"].is_string()) fail("geometry has no \"type\"");
    const std::string type = g["type"].get<std::string>();
    if (type == "GeometryCollection") {
      if (!g.contains("geometries") || !g["geometries"].is_array())
        fail("GeometryCollection has no \"geometries\" array");
      for (const json& sub : g["geometries"]) readGeometry(sub, f);
      return;
    }
    if (!g.contains("coordinates")) fail(type + " has no \"coordinates\"");
    const json& c = g["coordinates"];
    if (type == "Polygon") {
      readPolygon(c, f);
    } else if (type == "MultiPolygon") {
      if (!c.is_array()) fail("MultiPolygon coordinates must be an array");
      for (const json& p : c) readPolygon(p, f);
    } else if (type == "LineString") {
      f.lines.push_back(readLine(c));
    } else if (type == "MultiLineString") {
      if (!c.is_array()) fail("MultiLineString coordinates must be an array");
      for (const json& l : c) f.lines.push_back(readLine(l));
    } else if (type == "Point" || type == "MultiPoint") {
      // Points carry no footprint or road; accepted so mixed files load, then ignored.
    } else {
      fail("unsupported geometry type \"" + type + "\"");
    }
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(where_, ctx_ + ": " + what);
  }

  std::string idText(const json& v, const char* field) const {
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number()) return v.dump();
    fail(std::string(field) + " must be a string or a number");
  }

  cv::Point2d position(const json& p) const {
    if (!p.is_array() || p.size() < 2 || !p[0].is_number() || !p[1].is_number())
      fail("a position must be an array of at least 2 numbers, got " + p.dump());
    return {p[0].get<double>(), p[1].get<double>()};
  }

  // Holes are dropped: a footprint is used for its outline (visibility, view planning), and
  // courtyards are invisible from the street.
  void readPolygon(const json& rings, Feature& f) const {
    if (!rings.is_array() || rings.empty())
      fail("Polygon coordinates must be a non-empty array of rings");
    const json& outer = rings[0];
    if (!outer.is_array()) fail("polygon ring must be an array of positions");
    geometry::Polygon poly;
    for (const json& p : outer) poly.points.push_back(position(p));
    poly = geometry::cleaned(poly);
    if (poly.points.size() < 3)
      fail("polygon ring has " + std::to_string(poly.points.size()) +
           " distinct points (at least 3 needed)");
    if (!geometry::isSimple(poly)) {
      if (!options_.allow_invalid) fail("polygon is self-intersecting");
      f.valid = false;
    }
    f.polygons.push_back(std::move(poly));
  }

  std::vector<cv::Point2d> readLine(const json& c) const {
    if (!c.is_array()) fail("LineString coordinates must be an array of positions");
    std::vector<cv::Point2d> line;
    for (const json& p : c) {
      const cv::Point2d q = position(p);
      if (!line.empty() && line.back() == q) continue;  // repeated vertices add nothing
      line.push_back(q);
    }
    if (line.size() < 2)
      fail("line has " + std::to_string(line.size()) + " distinct points (at least 2 needed)");
    return line;
  }

  std::string where_;
  const GeoJsonReadOptions& options_;
  std::string ctx_;
};

// "urn:ogc:def:crs:EPSG::32618" / "EPSG:32618" -> "EPSG:32618"; others kept as written.
std::string normaliseCrs(const std::string& name) {
  static const std::regex kUrn(R"(^urn:ogc:def:crs:EPSG:[0-9.]*:([0-9]+)$)", std::regex::icase);
  static const std::regex kShort(R"(^EPSG:+([0-9]+)$)", std::regex::icase);
  std::smatch m;
  if (std::regex_match(name, m, kUrn) || std::regex_match(name, m, kShort))
    return "EPSG:" + m[1].str();
  return name;
}

json position(const cv::Point2d& p) { return json::array({p.x, p.y}); }

json ringJson(const geometry::Polygon& poly) {
  json ring = json::array();
  for (const cv::Point2d& p : poly.points) ring.push_back(position(p));
  // RFC 7946 §3.1.6: a linear ring is closed (first position repeated at the end).
  if (!poly.points.empty()) ring.push_back(position(poly.points.front()));
  return ring;
}

json lineJson(const std::vector<cv::Point2d>& line) {
  json out = json::array();
  for (const cv::Point2d& p : line) out.push_back(position(p));
  return out;
}

json geometryJson(const Feature& f) {
  std::vector<json> parts;
  if (f.polygons.size() == 1) {
    parts.push_back({{"type", "Polygon"}, {"coordinates", json::array({ringJson(f.polygons[0])})}});
  } else if (f.polygons.size() > 1) {
    json c = json::array();
    for (const geometry::Polygon& p : f.polygons) c.push_back(json::array({ringJson(p)}));
    parts.push_back({{"type", "MultiPolygon"}, {"coordinates", c}});
  }
  if (f.lines.size() == 1) {
    parts.push_back({{"type", "LineString"}, {"coordinates", lineJson(f.lines[0])}});
  } else if (f.lines.size() > 1) {
    json c = json::array();
    for (const auto& l : f.lines) c.push_back(lineJson(l));
    parts.push_back({{"type", "MultiLineString"}, {"coordinates", c}});
  }
  if (parts.empty()) return nullptr;
  if (parts.size() == 1) return parts[0];
  return {{"type", "GeometryCollection"}, {"geometries", parts}};
}

}  // namespace

double Feature::height() const {
  const auto it = properties.find("height");
  if (it == properties.end() || !it->is_number()) return std::numeric_limits<double>::quiet_NaN();
  return it->get<double>();
}

FeatureCollection parseGeoJson(const std::string& text, const std::string& where,
                               const GeoJsonReadOptions& options) {
  checkJsonDepth(text, where);
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    std::string reason = e.what();
    const std::size_t colon = reason.find(": ", reason.find("parse error"));
    if (colon != std::string::npos) reason = reason.substr(colon + 2);
    throw InputError(where, "not valid JSON (byte " + std::to_string(e.byte) + "): " + reason);
  } catch (const json::exception& e) {
    // E.g. out_of_range 406 for a coordinate like 1e400 (found by tests/fuzz).
    throw InputError(where, std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object() || !root.contains("type") || !root["type"].is_string())
    throw InputError(where, "not GeoJSON: the top level must be an object with a \"type\"");
  FeatureCollection fc;
  if (root.contains("facadelab:crs")) {
    if (!root["facadelab:crs"].is_string())
      throw InputError(where, "\"facadelab:crs\" must be a string");
    fc.crs = normaliseCrs(root["facadelab:crs"].get<std::string>());
  } else if (root.contains("crs") && root["crs"].is_object()) {
    // The 2008 GeoJSON "crs" member (dropped by RFC 7946, still written by GDAL/QGIS).
    const json& crs = root["crs"];
    if (crs.contains("properties") && crs["properties"].is_object() &&
        crs["properties"].contains("name") && crs["properties"]["name"].is_string())
      fc.crs = normaliseCrs(crs["properties"]["name"].get<std::string>());
  }
  FeatureReader reader(where, options);
  const std::string type = root["type"].get<std::string>();
  if (type == "FeatureCollection") {
    if (!root.contains("features") || !root["features"].is_array())
      throw InputError(where, "FeatureCollection has no \"features\" array");
    const json& features = root["features"];
    for (std::size_t i = 0; i < features.size(); ++i)
      fc.features.push_back(reader.readFeature(features[i], i));
  } else if (type == "Feature") {
    fc.features.push_back(reader.readFeature(root, 0));
  } else {
    // A bare geometry: one feature without properties.
    json feature = {{"type", "Feature"}, {"properties", nullptr}, {"geometry", root}};
    fc.features.push_back(reader.readFeature(feature, 0));
  }
  return fc;
}

FeatureCollection parseGeoJson(const std::string& text, const std::string& where) {
  return parseGeoJson(text, where, GeoJsonReadOptions{});
}

FeatureCollection readGeoJson(const fs::path& path, const GeoJsonReadOptions& options) {
  return parseGeoJson(readTextFile(path), path.string(), options);
}

FeatureCollection readGeoJson(const fs::path& path) {
  return readGeoJson(path, GeoJsonReadOptions{});
}

json toGeoJson(const FeatureCollection& fc) {
  json root = {{"type", "FeatureCollection"}};
  if (!fc.crs.empty()) {
    root["facadelab:crs"] = fc.crs;
    // Also the legacy member, so GDAL/QGIS place the layer without asking.
    std::string name = fc.crs;
    if (name.rfind("EPSG:", 0) == 0) name = "urn:ogc:def:crs:EPSG::" + name.substr(5);
    root["crs"] = {{"type", "name"}, {"properties", {{"name", name}}}};
  }
  json features = json::array();
  for (const Feature& f : fc.features) {
    json props = f.properties.is_object() ? f.properties : json::object();
    json jf = {{"type", "Feature"}};
    if (!f.id.empty() && !props.contains("id")) jf["id"] = f.id;
    jf["properties"] = props;
    jf["geometry"] = geometryJson(f);
    features.push_back(std::move(jf));
  }
  root["features"] = std::move(features);
  return root;
}

void writeGeoJson(const fs::path& path, const FeatureCollection& fc) {
  atomicWriteFile(path, toGeoJson(fc).dump(1) + "\n");
}

}  // namespace fl::io
