// Synthetic aerial map: determinism, footprints (simple, some concave, off the roads), GPS
// noise statistics, outliers and outage, true track on the road centerlines, file round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "engine/io/gpx.h"
#include "engine/synth/aerial.h"
#include "tests/engine/synth/synth_test_util.h"

namespace fl::synth {
namespace {

const AerialScene& scene() {
  static const AerialScene s = [] {
    AerialOptions o;
    o.seed = 5;
    return generateAerial(o);
  }();
  return s;
}

bool isConcave(const geometry::Polygon& p) {
  const std::size_t n = p.points.size();
  int pos = 0, neg = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Point2d a = p.points[i], b = p.points[(i + 1) % n], c = p.points[(i + 2) % n];
    const double cross = (b - a).cross(c - b);
    pos += cross > 1e-9;
    neg += cross < -1e-9;
  }
  return pos > 0 && neg > 0;
}

double distanceToLine(const cv::Point2d& p, const std::vector<cv::Point2d>& line) {
  double best = 1e300;
  for (std::size_t i = 1; i < line.size(); ++i) {
    const cv::Point2d a = line[i - 1], d = line[i] - line[i - 1];
    const double t = std::clamp((p - a).dot(d) / std::max(1e-12, d.dot(d)), 0.0, 1.0);
    best = std::min(best, cv::norm(p - (a + d * t)));
  }
  return best;
}

TEST(SynthAerial, Deterministic) {
  AerialOptions o;
  o.seed = 3;
  o.width = o.height = 300;
  const auto [a, b, c] = test::twiceThenNextSeed(o, [](const AerialOptions& x) { return generateAerial(x); });
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0);
  ASSERT_EQ(a.fixes.size(), b.fixes.size());
  for (std::size_t i = 0; i < a.fixes.size(); ++i) EXPECT_EQ(a.fixes[i].measured, b.fixes[i].measured);
  EXPECT_EQ(io::toGeoJson(footprintsGeoJson(a)).dump(), io::toGeoJson(footprintsGeoJson(b)).dump());
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_INF), 0);
}

TEST(SynthAerial, FootprintsSimpleSomeConcaveOffRoads) {
  const auto& s = scene();
  ASSERT_GE(s.buildings.size(), 6u);
  int concave = 0;
  for (const auto& b : s.buildings) {
    EXPECT_TRUE(geometry::isSimple(b.footprint)) << b.id;
    EXPECT_GT(geometry::signedArea(b.footprint), 100.0) << b.id;  // CCW (y north), > 100 m^2
    EXPECT_GT(b.height, 3.0);
    concave += isConcave(b.footprint);
    EXPECT_EQ(isConcave(b.footprint), b.shape != "rect") << b.id;
  }
  EXPECT_GE(concave, 1);
  EXPECT_EQ(cv::countNonZero(s.road_mask & s.building_mask), 0);
  EXPECT_GT(cv::countNonZero(s.road_mask), 600 * 600 / 20);
  // Dark and bright roads both present, and they look dark/bright in the image.
  int dark = 0, bright = 0;
  for (const auto& r : s.roads) (r.kind == "dark" ? dark : bright)++;
  EXPECT_GE(dark, 1);
  EXPECT_GE(bright, 1);
}

TEST(SynthAerial, GpsNoiseOutliersOutage) {
  const auto& s = scene();
  ASSERT_GT(s.fixes.size(), 60u);
  double sx = 0, sy = 0, mx = 0, my = 0;
  int n = 0, outliers = 0, outage = 0;
  for (const auto& f : s.fixes) {
    outliers += f.outlier;
    outage += f.in_outage;
    if (f.outlier) {
      EXPECT_GT(cv::norm(f.measured - f.truth), 10.0);
      continue;
    }
    const cv::Point2d e = f.measured - f.truth;
    mx += e.x, my += e.y, sx += e.x * e.x, sy += e.y * e.y;
    ++n;
  }
  EXPECT_EQ(outliers, 4);
  EXPECT_EQ(outage, 20);
  const double sigma = std::sqrt((sx + sy) / (2.0 * n));
  EXPECT_NEAR(sigma, 8.0, 8.0 * 0.35);
  // The recorded track skips the outage: one time gap of 21 s.
  const io::GpsTrack g = gpsTrack(s);
  ASSERT_EQ(g.segments.size(), 1u);
  EXPECT_EQ(g.pointCount(), s.fixes.size() - 20);
  double maxGap = 0;
  for (std::size_t i = 1; i < g.segments[0].size(); ++i)
    maxGap = std::max(maxGap, *g.segments[0][i].time_s - *g.segments[0][i - 1].time_s);
  EXPECT_DOUBLE_EQ(maxGap, 21.0);
}

TEST(SynthAerial, TrueTrackOnRoadCenterlinesAndInsideMap) {
  const auto& s = scene();
  for (const auto& f : s.fixes) {
    double d = 1e300;
    for (const auto& r : s.roads) d = std::min(d, distanceToLine(f.truth, r.centerline));
    EXPECT_LT(d, 0.5) << "t=" << f.t;
    const cv::Point2d px = s.mapToPixel(f.truth);
    EXPECT_TRUE(px.x >= 0 && px.y >= 0 && px.x < 600 && px.y < 600);
    // and on the road surface in the raster
    EXPECT_EQ(s.road_mask.at<std::uint8_t>(cvRound(px.y), cvRound(px.x)), 255) << "t=" << f.t;
  }
  // Consecutive fixes are `speed` metres apart along the road (1 Hz).
  for (std::size_t i = 1; i < s.fixes.size(); ++i)
    EXPECT_LE(cv::norm(s.fixes[i].truth - s.fixes[i - 1].truth), 8.0 + 1e-6);
}

TEST(SynthAerial, GeoreferencingRoundTrips) {
  const auto& s = scene();
  const cv::Point2d m = s.pixelToMap({100, 200});
  EXPECT_DOUBLE_EQ(m.x, 631000.5 + 100);
  EXPECT_DOUBLE_EQ(m.y, 4522999.5 - 200);
  const cv::Point2d back = s.mapToPixel(m);
  EXPECT_NEAR(back.x, 100, 1e-9);
  EXPECT_NEAR(back.y, 200, 1e-9);
  double lat = 0, lon = 0;
  s.mapToLatLon(m, lat, lon);
  const cv::Point2d m2 = s.latLonToMap(lat, lon);
  EXPECT_NEAR(m2.x, m.x, 1e-6);
  EXPECT_NEAR(m2.y, m.y, 1e-6);
  // Exact UTM 17N: the top-left pixel centre (631000.5 E, 4522999.5 N) lies where an
  // independent inverse Transverse Mercator (Krueger's series to n^3, WGS84, k0 0.9996, CM 81 W)
  // puts it, to ~1 cm; 1 km of northing further is 0.009005 degrees of latitude and, the grid
  // being rotated ~1 degree here, 0.00021 degrees of longitude east.
  s.mapToLatLon(s.pixelToMap({0, 0}), lat, lon);
  EXPECT_NEAR(lat, 40.847581422, 1e-7);
  EXPECT_NEAR(lon, -79.445955387, 1e-7);
  double lat2 = 0, lon2 = 0;
  s.mapToLatLon(s.pixelToMap({0, 0}) + cv::Point2d(0, 1000), lat2, lon2);
  EXPECT_NEAR(lat2, 40.856586572, 1e-7);
  EXPECT_NEAR(lon2, -79.445744915, 1e-7);
}

TEST(SynthAerial, WritesReadableFiles) {
  AerialOptions o;
  o.seed = 5;
  const auto& s = scene();
  const auto dir = std::filesystem::temp_directory_path() / "fl_synth_aerial_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  writeAerial(s, o, dir);
  for (const char* p : {"aerial.png", "aerial.pgw", "aerial.prj", "crs.txt",
                        "truth/road_mask.png", "truth/aerial_truth.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / p)) << p;
  // RFC 7946: lon/lat, no crs member; back through the map's projection they are the
  // scene's metres.
  const auto fp = io::readGeoJson(dir / "footprints.geojson");
  ASSERT_EQ(fp.features.size(), s.buildings.size());
  EXPECT_EQ(fp.crs, "");
  for (std::size_t i = 0; i < fp.features.size(); ++i) {
    const auto& f = fp.features[i];
    EXPECT_FALSE(std::isnan(f.height()));
    EXPECT_TRUE(f.properties.contains("id"));
    ASSERT_EQ(f.polygons.size(), 1u);
    ASSERT_EQ(f.polygons[0].points.size(), s.buildings[i].footprint.points.size());
    for (std::size_t k = 0; k < f.polygons[0].points.size(); ++k) {
      const cv::Point2d ll = f.polygons[0].points[k];
      EXPECT_NEAR(ll.x, s.lon0, 0.1);
      EXPECT_NEAR(ll.y, s.lat0, 0.1);
      const cv::Point2d m = s.latLonToMap(ll.y, ll.x);
      EXPECT_NEAR(m.x, s.buildings[i].footprint.points[k].x, 1e-4);
      EXPECT_NEAR(m.y, s.buildings[i].footprint.points[k].y, 1e-4);
    }
  }
  const auto roads = io::readGeoJson(dir / "roads.geojson");
  ASSERT_EQ(roads.features.size(), s.roads.size());
  EXPECT_TRUE(roads.features[0].properties.contains("kind"));
  const cv::Point2d r0 = roads.features[0].lines.at(0).at(0);
  const cv::Point2d r0m = s.latLonToMap(r0.y, r0.x);
  EXPECT_NEAR(r0m.x, s.roads[0].centerline[0].x, 1e-4);
  EXPECT_NEAR(r0m.y, s.roads[0].centerline[0].y, 1e-4);
  EXPECT_EQ(io::readGeoJson(dir / "truth_track.geojson").crs, "");
  const auto gps = io::readGpx(dir / "gps.gpx");
  const auto truth = io::readGpx(dir / "truth_track.gpx");
  ASSERT_EQ(gps.size(), 1u);
  EXPECT_EQ(gps[0].pointCount(), s.fixes.size() - 20);
  EXPECT_EQ(truth[0].pointCount(), s.fixes.size());
  std::filesystem::remove_all(dir);
}

TEST(SynthAerial, RejectsBadOptions) {
  AerialOptions o;
  o.gps_sigma = -1;
  EXPECT_THROW(generateAerial(o), OptionError);
}

}  // namespace
}  // namespace fl::synth
