#include "engine/aerial/map.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/io/json_depth.h"

namespace fs = std::filesystem;

namespace fl::aerial {

namespace {
constexpr double kEarthRadius = 6378137.0;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw InputError(p.string(), "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

cv::Point2d WorldTransform::pixelToWorld(const cv::Point2d& px) const {
  return {a * px.x + b * px.y + c, d * px.x + e * px.y + f};
}

cv::Point2d WorldTransform::worldToPixel(const cv::Point2d& w) const {
  const double det = a * e - b * d;
  const double x = w.x - c, y = w.y - f;
  return {(e * x - b * y) / det, (-d * x + a * y) / det};
}

cv::Point2d WorldTransform::worldDirToPixel(const cv::Point2d& dir) const {
  const double det = a * e - b * d;
  return {(e * dir.x - b * dir.y) / det, (-d * dir.x + a * dir.y) / det};
}

double WorldTransform::metresPerPixel() const { return std::sqrt(std::abs(a * e - b * d)); }

std::string WorldTransform::toText() const {
  std::ostringstream ss;
  ss.precision(17);
  ss << a << "\n" << d << "\n" << b << "\n" << e << "\n" << c << "\n" << f << "\n";
  return ss.str();
}

WorldTransform parseWorldFile(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  std::vector<double> v;
  std::string line;
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    try {
      std::size_t used = 0;
      const double x = std::stod(line.substr(first), &used);
      if (!std::isfinite(x)) throw std::invalid_argument("nan");
      v.push_back(x);
    } catch (const std::exception&) {
      throw InputError(where, "line " + std::to_string(lineNo) + ": \"" + line +
                                  "\" is not a number (a world file holds 6 numbers A D B E C F)");
    }
  }
  if (v.size() != 6)
    throw InputError(where, "a world file holds 6 numbers (A D B E C F), found " +
                                std::to_string(v.size()));
  WorldTransform t{v[0], v[1], v[2], v[3], v[4], v[5]};
  if (std::abs(t.a * t.e - t.b * t.d) < 1e-18)
    throw InputError(where, "world transform is singular (pixel size 0)");
  return t;
}

WorldTransform readWorldFile(const fs::path& path) {
  return parseWorldFile(readText(path), path.string());
}

fs::path findWorldFile(const fs::path& image) {
  std::string ext = image.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  std::vector<std::string> exts;
  if (ext.size() >= 3) {
    // .png -> .pgw (first and last letter + w), .pngw.
    exts.push_back(std::string(".") + ext[1] + ext.back() + "w");
    exts.push_back(ext + "w");
  }
  exts.insert(exts.end(), {".wld", ".pgw", ".jgw", ".tfw"});
  for (const auto& e : exts) {
    for (const auto& cand : {fs::path(image).replace_extension(e),
                             fs::path(image.string() + e)}) {
      std::error_code ec;
      if (fs::is_regular_file(cand, ec)) return cand;
      std::string upper = e;
      for (auto& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      fs::path up = fs::path(image).replace_extension(upper);  // not const: returned by move
      if (fs::is_regular_file(up, ec)) return up;
    }
  }
  return {};
}

cv::Point2d LocalProjection::toMap(double lat, double lon) const {
  const double east = kEarthRadius * (lon - lon0) * kDeg * std::cos(lat0 * kDeg);
  const double north = kEarthRadius * (lat - lat0) * kDeg;
  return {x0 + east, y0 + north};
}

void LocalProjection::toLatLon(const cv::Point2d& p, double& lat, double& lon) const {
  lat = lat0 + (p.y - y0) / kEarthRadius / kDeg;
  lon = lon0 + (p.x - x0) / (kEarthRadius * std::cos(lat0 * kDeg)) / kDeg;
}

LocalProjection readGeoJsonOrigin(const fs::path& path) {
  const std::string where = path.string();
  const std::string text = readText(path);
  io::checkJsonDepth(text, where);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where, std::string("not valid JSON: ") + e.what());
  }
  LocalProjection p;
  auto num = [&](const nlohmann::json& obj, const char* key, const std::string& field,
                 double& out, bool required) {
    if (!obj.contains(key)) {
      if (required) throw InputError(where, "field \"" + field + "\" is missing");
      return;
    }
    if (!obj[key].is_number()) throw InputError(where, "field \"" + field + "\" is not a number");
    out = obj[key].get<double>();
  };
  if (j.is_object() && j.contains("origin") && j["origin"].is_object()) {
    const auto& o = j["origin"];
    num(o, "lat", "origin.lat", p.lat0, true);
    num(o, "lon", "origin.lon", p.lon0, true);
    num(o, "x", "origin.x", p.x0, false);
    num(o, "y", "origin.y", p.y0, false);
  } else if (j.is_object()) {
    num(j, "origin_lat", "origin_lat", p.lat0, true);
    num(j, "origin_lon", "origin_lon", p.lon0, true);
    num(j, "origin_x", "origin_x", p.x0, false);
    num(j, "origin_y", "origin_y", p.y0, false);
  } else {
    throw InputError(where, "expected a JSON object with an \"origin\"");
  }
  if (std::abs(p.lat0) > 89.0 || std::abs(p.lon0) > 180.0)
    throw InputError(where, "origin lat/lon out of range");
  return p;
}

bool AerialMap::containsWorld(const cv::Point2d& w, double marginPx) const {
  const cv::Point2d px = worldToPixel(w);
  return px.x >= -0.5 + marginPx && px.y >= -0.5 + marginPx &&
         px.x <= image.cols - 0.5 - marginPx && px.y <= image.rows - 0.5 - marginPx;
}

cv::Rect2d AerialMap::worldBounds() const {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d px : {cv::Point2d(-0.5, -0.5), cv::Point2d(image.cols - 0.5, -0.5),
                               cv::Point2d(-0.5, image.rows - 0.5),
                               cv::Point2d(image.cols - 0.5, image.rows - 0.5)}) {
    const cv::Point2d w = pixelToWorld(px);
    x0 = std::min(x0, w.x), y0 = std::min(y0, w.y);
    x1 = std::max(x1, w.x), y1 = std::max(y1, w.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

cv::Point2d AerialMap::gpsToMap(double lat, double lon) const {
  if (!projection)
    throw InputError(source.string(),
                     "the map has no geo.json origin to project GPS (WGS84) into its metres; "
                     "CRS transformations through PROJ are not implemented yet");
  return projection->toMap(lat, lon);
}

AerialMap loadAerialMap(const fs::path& image) {
  AerialMap map;
  map.source = image;
  const fs::path wf = findWorldFile(image);
  if (wf.empty())
    throw InputError(image.string(),
                     "no world file (.pgw/.jgw/.wld/.tfw) beside the image — the map is not "
                     "georeferenced (GeoTIFF tags are not read yet)");
  map.image = io::loadImage(image);
  map.transform = readWorldFile(wf);
  std::error_code ec;
  for (const fs::path& prj : {fs::path(image).replace_extension(".prj"),
                             image.parent_path() / "crs.txt"}) {
    if (fs::is_regular_file(prj, ec)) {
      map.crs = readText(prj);
      while (!map.crs.empty() && std::isspace(static_cast<unsigned char>(map.crs.back())))
        map.crs.pop_back();
      break;
    }
  }
  const fs::path geo = image.parent_path() / "geo.json";
  if (fs::is_regular_file(geo, ec)) map.projection = readGeoJsonOrigin(geo);
  return map;
}

}  // namespace fl::aerial
