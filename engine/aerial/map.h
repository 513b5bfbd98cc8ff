#pragma once
// Aerial maps (read through GDAL): an image plus the affine world transform of its world file
// (.pgw/.jgw/.wld/.tfw) or of its GeoTIFF georeference, the CRS (.prj / crs.txt text, else the
// GeoTIFF's WKT), and the projection that takes WGS84 GPS fixes into the map's metres (§3.2.1
// works in metres, UTM in the thesis):
//  - a `geo.json` origin beside the map (synthetic maps written before they carried a .prj) wins: its local tangent plane;
//  - else a projected CRS: PROJ (through OGR) WGS84 -> CRS;
//  - a geographic CRS (EPSG:4326 GeoTIFFs): the map is re-expressed in metres of a local
//    tangent plane about its centre (the world transform becomes metric, `local_frame`).
// Large rasters are read decimated through GDAL overviews (MapLoadOptions::max_pixels), and
// windows of the full resolution with readMapWindow().
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "engine/io/geojson.h"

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

// WGS84 <-> a CRS through PROJ (OGR). Thread-safe (a mutex around the PROJ object).
class CrsTransform {
 public:
  // `crs`: WKT, PROJ string or "EPSG:n". Throws InputError(where, ...) if PROJ cannot use it.
  static std::shared_ptr<const CrsTransform> create(const std::string& crs,
                                                    const std::string& where);
  ~CrsTransform();
  bool isGeographic() const;
  std::string name() const;  // "WGS 84 / UTM zone 17N"
  cv::Point2d fromWgs84(double lat, double lon) const;  // CRS x (easting), y (northing)
  void toWgs84(const cv::Point2d& p, double& lat, double& lon) const;

 private:
  struct Impl;
  explicit CrsTransform(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct AerialMap {
  cv::Mat image;  // CV_8UC3 (BGR); empty after readAerialMapInfo
  WorldTransform transform;
  std::string crs;                           // .prj text or GeoTIFF WKT (kept as text), may be empty
  std::optional<LocalProjection> projection;  // geo.json origin, or the local frame (geographic CRS)
  std::shared_ptr<const CrsTransform> crs_transform;  // projected CRS via PROJ, if known
  bool local_frame = false;  // geographic CRS re-expressed in local metres (see the header)
  cv::Size size;             // pixel size of `image` (also known without the pixels)
  int decimation = 1;        // `image` is the file at 1/decimation (overview); transform matches
  std::filesystem::path source;

  cv::Size pixelSize() const { return image.empty() ? size : image.size(); }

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

struct MapLoadOptions {
  // Rasters larger than this are read decimated (GDAL picks the overview): whole orthophotos
  // of tens of thousands of pixels square never land in memory at full resolution.
  std::int64_t max_pixels = 64'000'000;
  // Read at about this resolution (metres per pixel) when the file is finer: decimated by
  // round(target / the file's m/px) through GDAL (area average; its overviews when present).
  // 0 = full resolution (within max_pixels). The tracer uses 1 m/px (§3.2.5).
  double target_metres_per_pixel = 0.0;
  void Check() const;
};

// Loads an image and its georeference (required: "map.png: no world file (.pgw/.wld) beside
// the image and no GeoTIFF georeference — the map is not georeferenced"), CRS and geo.json.
AerialMap loadAerialMap(const std::filesystem::path& image, const MapLoadOptions& options = {});
// The same georeference without reading the pixels (`image` stays empty, `size` set): cheap
// enough for the GUI thread when a map is opened.
AerialMap readAerialMapInfo(const std::filesystem::path& image);
// A window of the file at full resolution (pixel rect of the file, clipped), or decimated by
// `decimation` (the window's pixels / decimation, read through overviews). CV_8UC3 BGR.
cv::Mat readMapWindow(const std::filesystem::path& image, const cv::Rect& window,
                      int decimation = 1);

// Footprints / roads given in lon/lat (GeoJSON's RFC 7946 default, and what SpaceNet ships):
// true when the collection's CRS is a geographic one (EPSG:4326, OGC CRS84, a geographic WKT),
// or when it names none and every coordinate lies within ±180 × ±90 over a span below 0.5 —
// no metric building file is that small.
bool isLonLat(const io::FeatureCollection& fc);
// Lon/lat features to the map's metres (through its GPS projection: the PROJ CRS, or the local
// frame of an EPSG:4326 map); others are left as they are. Returns whether it converted; throws
// InputError(where) when the features are lon/lat but the map cannot place WGS84.
bool featuresToMapMetres(io::FeatureCollection& fc, const AerialMap& map, const std::string& where);
// Without a map: lon/lat features to metres of a local frame around their centroid
// (LocalProjection, x0 = y0 = 0). Returns the frame, or nothing when they are not lon/lat.
std::optional<LocalProjection> featuresToLocalMetres(io::FeatureCollection& fc);

}  // namespace fl::aerial
