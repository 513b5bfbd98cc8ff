#pragma once
// Aerial maps: an image plus the affine world transform of its world file (.pgw/.jgw/.wld/.tfw),
// the projected CRS text of a .prj if present, and the local projection that takes WGS84 GPS
// fixes into the map's metres. GeoTIFF (GDAL) and real CRS transformations (PROJ) come later;
// for now GPS is projected with the same local tangent-plane projection engine/synth uses for
// its synthetic maps, whose origin is stored beside the map in `geo.json` (§3.2.1 works in
// metres, UTM in the thesis).
#include <filesystem>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace fl::aerial {

// World file parameters in file order: A D B E C F. (C, F) is the centre of the top-left pixel:
//   X = A·col + B·row + C,  Y = D·col + E·row + F.
struct WorldTransform {
  double a = 1.0, d = 0.0, b = 0.0, e = -1.0, c = 0.0, f = 0.0;
  cv::Point2d pixelToWorld(const cv::Point2d& px) const;
  cv::Point2d worldToPixel(const cv::Point2d& w) const;
  // Pixel-space direction of a world-space direction (linear part of the inverse).
  cv::Point2d worldDirToPixel(const cv::Point2d& dir) const;
  double metresPerPixel() const;  // sqrt(|det|)
  std::string toText() const;     // world file text (6 lines)
};

// Parses the 6 numbers of a world file; errors name `where` and the line.
WorldTransform parseWorldFile(const std::string& text, const std::string& where);
WorldTransform readWorldFile(const std::filesystem::path& path);
// The world file beside `image` (map.pgw, map.pngw, map.wld, map.png.wld, ...), or empty.
std::filesystem::path findWorldFile(const std::filesystem::path& image);

// Local tangent-plane (equirectangular) projection around an origin: east/north metres on a
// sphere of radius 6378137 m. Accurate to < 0.1% over a few km, which is the size of the
// maps the thesis works with (2.5 × 2.5 km, §3.2.2).
struct LocalProjection {
  double lat0 = 0.0, lon0 = 0.0;  // degrees
  double x0 = 0.0, y0 = 0.0;      // map metres of the origin
  cv::Point2d toMap(double lat, double lon) const;
  void toLatLon(const cv::Point2d& p, double& lat, double& lon) const;
};
// Reads `geo.json` ({"origin": {"lat": .., "lon": .., "x": .., "y": ..}} or flat
// "origin_lat"/"origin_lon"); errors name the file and field.
LocalProjection readGeoJsonOrigin(const std::filesystem::path& path);

struct AerialMap {
  cv::Mat image;  // CV_8UC3
  WorldTransform transform;
  std::string crs;                           // .prj text (kept as text), may be empty
  std::optional<LocalProjection> projection;  // from geo.json, if present
  std::filesystem::path source;

  cv::Point2d pixelToWorld(const cv::Point2d& px) const { return transform.pixelToWorld(px); }
  cv::Point2d worldToPixel(const cv::Point2d& w) const { return transform.worldToPixel(w); }
  double metresPerPixel() const { return transform.metresPerPixel(); }
  bool containsWorld(const cv::Point2d& w, double marginPx = 0.0) const;
  // World bounding box of the image.
  cv::Rect2d worldBounds() const;
  // GPS fix to map metres; throws InputError if the map has no projection (no geo.json).
  cv::Point2d gpsToMap(double lat, double lon) const;
  // Map metres back to WGS84 (exports); same requirement.
  void mapToGps(const cv::Point2d& p, double& lat, double& lon) const;
};

// Loads an image and its world file (required: "map.png: no world file (.pgw/.wld) beside the
// image — the map is not georeferenced"), .prj and geo.json when present.
AerialMap loadAerialMap(const std::filesystem::path& image);
// The same georeference without reading the pixels (`image` stays empty): cheap enough for the
// GUI thread when a map is opened.
AerialMap readAerialMapInfo(const std::filesystem::path& image);

}  // namespace fl::aerial
