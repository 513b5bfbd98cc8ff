#pragma once
// Synthetic aerial map with ground truth (thesis ch. 3): an orthophoto at ~1 m/px with dark
// asphalt and bright concrete roads (straight and curved, with intersections, sidewalks and lane
// markings), rectangular and concave (L/U-shaped) buildings with roofs and shadows, trees with
// shadows as clutter; the building footprints and road centerlines as vectors; a GPS track
// driving along the roads with noise, outliers and an outage, and the true track.
//
// Coordinates. Map metres are a projected CRS, nominally WGS 84 / UTM zone 17N (EPSG:32617;
// easting x, northing y, written to aerial.prj and crs.txt). The world file aerial.pgw maps
// pixel centres to those metres (north up). GPS latitude/longitude and the GeoJSON files are
// the exact WGS84 positions of those metres (PROJ's inverse UTM through fl::aerial::
// CrsTransform), so the map, its vectors and its tracks land on each other in a GIS as they do
// in facadelab. No geo.json is written: readers use aerial.prj.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/polygon.h"
#include "engine/io/geojson.h"
#include "engine/io/gpx.h"
#include "engine/synth/gps_noise.h"

namespace fl::aerial {
class CrsTransform;
}

namespace fl::synth {

struct AerialOptions {
  int width = 600;
  int height = 600;
  double metres_per_pixel = 1.0;  // thesis maps: 1 m/px (§3.2.5)
  double gps_sigma = 8.0;         // metres, per axis (stationary std of the GPS error)
  double gps_correlation = 0.6;   // AR(1) coefficient of the GPS error between 1 Hz fixes
  int gps_outliers = 4;           // fixes displaced by 30-80 m
  // Ar1: the three fields above. Measured: GpsNoiseOptions::measured() (the real Chicago
  // traces' sigma, correlation time, outlier rate and outages) instead of them; outage_s stays.
  GpsNoiseModel gps_model = GpsNoiseModel::Ar1;
  // The Measured model's parameters (the CLI's --gps-sigma / --correlation-time change them).
  GpsNoiseOptions measured_noise = GpsNoiseOptions::measured();
  double outage_s = 20.0;         // seconds without fixes, mid-track
  double speed = 8.0;             // m/s along the route; fixes at 1 Hz
  std::uint64_t seed = 1;
  void Check() const;
};

struct SynthRoad {
  std::string kind;                 // "dark" | "bright"
  double width = 0.0;               // metres
  std::vector<cv::Point2d> centerline;  // map metres
};

struct SynthBuilding {
  int id = 0;
  std::string shape;                // "rect" | "L" | "U"
  double height = 0.0;              // metres
  geometry::Polygon footprint;          // map metres, counter-clockwise (y north)
};

struct GpsFix {
  double t = 0.0;            // seconds since the start of the drive
  cv::Point2d truth;         // map metres, on a road centerline
  cv::Point2d measured;      // map metres (truth + error)
  bool outlier = false;
  bool in_outage = false;    // no fix was recorded (absent from gps.gpx)
};

struct AerialScene {
  cv::Mat image;          // CV_8UC3
  cv::Mat road_mask;      // CV_8U: 255 on road surface
  cv::Mat building_mask;  // CV_8U: 255 inside footprints
  // World file parameters A D B E C F (pixel centre -> map metres).
  double world[6] = {1, 0, 0, -1, 0, 0};
  std::string crs = "EPSG:32617";
  double lat0 = 0.0, lon0 = 0.0;   // WGS84 of the map centre (degrees) ...
  cv::Point2d origin;              // ... and its map metres
  std::shared_ptr<const aerial::CrsTransform> projection;  // `crs` <-> WGS84 (set by generateAerial)
  std::vector<SynthRoad> roads;
  std::vector<SynthBuilding> buildings;
  std::vector<GpsFix> fixes;       // every second of the drive (including the outage)
  double start_time = 0.0;         // Unix seconds of the first fix

  cv::Point2d pixelToMap(const cv::Point2d& px) const;
  cv::Point2d mapToPixel(const cv::Point2d& m) const;
  // Map metres <-> WGS84 through `projection` (exact UTM, see the header comment).
  void mapToLatLon(const cv::Point2d& m, double& lat, double& lon) const;
  cv::Point2d latLonToMap(double lat, double lon) const;
};

AerialScene generateAerial(const AerialOptions& options, const JobContext& ctx = JobContext());

io::FeatureCollection footprintsGeoJson(const AerialScene& scene);
io::FeatureCollection roadsGeoJson(const AerialScene& scene);
// Noisy track (fixes outside the outage, outliers included) and the true track, as GPX (WGS84).
io::GpsTrack gpsTrack(const AerialScene& scene);
io::GpsTrack truthTrack(const AerialScene& scene);

// Writes aerial.png, aerial.pgw, aerial.prj, crs.txt, footprints.geojson, roads.geojson,
// gps.gpx, truth_track.gpx, truth_track.geojson (the three GeoJSON files in WGS84 lon/lat per
// RFC 7946), truth/road_mask.png,
// truth/building_mask.png and truth/aerial_truth.json (outliers, outage, sigma) into `dir`.
void writeAerial(const AerialScene& scene, const AerialOptions& options,
                 const std::filesystem::path& dir);

}  // namespace fl::synth
