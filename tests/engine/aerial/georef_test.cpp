// Maps through GDAL/PROJ: GeoTIFFs written here with GDAL (UTM 17N, EPSG:4326, no CRS, none at
// all), PNG + world file + .prj, decimated reads of large rasters, windows; GPS (WGS84) into
// the map's metres compared with known points; CSV GPS tracks.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>
#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "engine/geometry/polygon.h"
#include "engine/io/geojson.h"
#include "engine/io/gps_csv.h"
#include "engine/io/image_io.h"
#include "tests/engine/aerial/aerial_test_util.h"
#include "tests/engine/test_util.h"

namespace {

namespace fs = std::filesystem;
using namespace fl::aerial;

using fl::test::TempDir;
using fl::test::writeText;

// A w×h RGB GeoTIFF whose pixel (x, y) has R = x mod 256, G = y mod 256, B = 77.
void writeGeoTiff(const fs::path& p, int w, int h, const double gt[6], const char* epsg) {
  GDALAllRegister();
  GDALDriverH drv = GDALGetDriverByName("GTiff");
  ASSERT_NE(drv, nullptr);
  GDALDatasetH ds = GDALCreate(drv, p.string().c_str(), w, h, 3, GDT_Byte, nullptr);
  ASSERT_NE(ds, nullptr);
  if (gt) GDALSetGeoTransform(ds, const_cast<double*>(gt));
  if (epsg) fl::aerial::test::setEpsg(ds, epsg);
  std::vector<unsigned char> band(static_cast<std::size_t>(w) * h);
  for (int b = 1; b <= 3; ++b) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        band[static_cast<std::size_t>(y) * w + x] =
            static_cast<unsigned char>(b == 1 ? x % 256 : b == 2 ? y % 256 : 77);
    ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, b), GF_Write, 0, 0, w, h, band.data(), w, h,
                           GDT_Byte, 0, 0),
              CE_None);
  }
  GDALClose(ds);
}

TEST(Georef, UtmGeoTiffCrsAndKnownPoints) {
  TempDir dir;
  // 200 × 100 px at 0.5 m, top-left corner at E 500000, N 4760000 (UTM 17N, central meridian 81°W).
  const double gt[6] = {500000.0, 0.5, 0.0, 4760000.0, 0.0, -0.5};
  writeGeoTiff(dir / "utm.tif", 200, 100, gt, "EPSG:32617");
  const AerialMap m = loadAerialMap(dir / "utm.tif");
  ASSERT_EQ(m.image.cols, 200);
  ASSERT_EQ(m.image.rows, 100);
  // BGR: blue band = 77, red = x.
  EXPECT_EQ(m.image.at<cv::Vec3b>(10, 33)[0], 77);
  EXPECT_EQ(m.image.at<cv::Vec3b>(10, 33)[2], 33);
  EXPECT_EQ(m.image.at<cv::Vec3b>(10, 33)[1], 10);
  EXPECT_NEAR(m.metresPerPixel(), 0.5, 1e-12);
  // Pixel centre (0, 0) is half a pixel inside the corner.
  const cv::Point2d c0 = m.pixelToWorld({0, 0});
  EXPECT_NEAR(c0.x, 500000.25, 1e-9);
  EXPECT_NEAR(c0.y, 4759999.75, 1e-9);
  ASSERT_TRUE(m.crs_transform);
  EXPECT_FALSE(m.local_frame);
  EXPECT_NE(m.crs_transform->name().find("UTM zone 17N"), std::string::npos);
  // Known points: on the central meridian the easting is the false easting exactly, the
  // equator is northing 0, and 0.01° of latitude at 43° is 1110.6 m of meridian arc (× k0).
  const cv::Point2d a = m.gpsToMap(43.0, -81.0);
  const cv::Point2d b = m.gpsToMap(43.01, -81.0);
  EXPECT_NEAR(a.x, 500000.0, 1e-3);
  EXPECT_NEAR(m.gpsToMap(0.0, -81.0).y, 0.0, 1e-3);
  EXPECT_NEAR(b.y - a.y, 1110.6 * 0.9996, 1.0);
  // On the central meridian the UTM northing is k0 × the meridian arc (WGS84 series formula).
  const double ax = 6378137.0, f = 1 / 298.257223563, e2 = f * (2 - f), e4 = e2 * e2, e6 = e4 * e2;
  const double phi = 43.0 * M_PI / 180.0;
  const double arc = ax * ((1 - e2 / 4 - 3 * e4 / 64 - 5 * e6 / 256) * phi -
                           (3 * e2 / 8 + 3 * e4 / 32 + 45 * e6 / 1024) * std::sin(2 * phi) +
                           (15 * e4 / 256 + 45 * e6 / 1024) * std::sin(4 * phi) -
                           (35 * e6 / 3072) * std::sin(6 * phi));
  EXPECT_NEAR(a.y, 0.9996 * arc, 0.01);
  // Round trip map metres -> WGS84 -> map metres.
  double lat = 0, lon = 0;
  m.mapToGps({500123.4, 4759950.6}, lat, lon);
  const cv::Point2d back = m.gpsToMap(lat, lon);
  EXPECT_NEAR(back.x, 500123.4, 1e-4);
  EXPECT_NEAR(back.y, 4759950.6, 1e-4);
  EXPECT_TRUE(m.containsWorld({500050.0, 4759980.0}));
  EXPECT_FALSE(m.containsWorld({500200.0, 4759980.0}));
}

// The geographic map of the two tests below, written as dir/wgs84.tif and loaded: EPSG:4326,
// 300 × 200 px of 1e-5° (≈ 0.8 m east × 1.1 m north at 43.66°N), top-left corner at
// 79.4°W 43.66°N.
AerialMap writeAndLoadWgs84Map(const TempDir& dir) {
  const double gt[6] = {-79.4, 1e-5, 0.0, 43.66, 0.0, -1e-5};
  writeGeoTiff(dir / "wgs84.tif", 300, 200, gt, "EPSG:4326");
  return loadAerialMap(dir / "wgs84.tif");
}

TEST(Georef, GeographicGeoTiffWorksInLocalMetres) {
  TempDir dir;
  const AerialMap m = writeAndLoadWgs84Map(dir);
  EXPECT_TRUE(m.local_frame);
  ASSERT_TRUE(m.projection);
  // A GPS fix at a pixel corner lands on that pixel (centre coordinates −0.5).
  const cv::Point2d px = m.worldToPixel(m.gpsToMap(43.66 - 100e-5, -79.4 + 150e-5));
  EXPECT_NEAR(px.x, 149.5, 1e-6);
  EXPECT_NEAR(px.y, 99.5, 1e-6);
  // Distances are metres: 100 px east = 1e-3° of longitude at the map's latitude.
  const double east = cv::norm(m.pixelToWorld({100, 100}) - m.pixelToWorld({0, 100}));
  const double expected = 6378137.0 * 1e-3 * M_PI / 180.0 * std::cos(43.659 * M_PI / 180.0);
  EXPECT_NEAR(east, expected, expected * 1e-4);
  const double north = cv::norm(m.pixelToWorld({0, 100}) - m.pixelToWorld({0, 0}));
  EXPECT_NEAR(north, 6378137.0 * 1e-3 * M_PI / 180.0, 0.01);
  double lat = 0, lon = 0;
  m.mapToGps(m.pixelToWorld({20, 30}), lat, lon);
  EXPECT_NEAR(lon, -79.4 + 20.5e-5, 1e-9);
  EXPECT_NEAR(lat, 43.66 - 30.5e-5, 1e-9);
}

// Lon/lat GeoJSON footprints (RFC 7946 default; SpaceNet ships them so) over an EPSG:4326
// GeoTIFF: converted into the map's local metres, vertex for vertex, with the area kept.
TEST(Georef, LonLatFootprintsOverAGeographicMap) {
  TempDir dir;
  const AerialMap m = writeAndLoadWgs84Map(dir);
  ASSERT_TRUE(m.local_frame);
  // A 30 × 20 m rectangle in map metres around the map's centre, written as lon/lat.
  const cv::Point2d c = m.pixelToWorld({150, 100});
  const std::vector<cv::Point2d> metres = {c + cv::Point2d(-15, -10), c + cv::Point2d(15, -10),
                                           c + cv::Point2d(15, 10), c + cv::Point2d(-15, 10)};
  auto write = [&](const fs::path& p, const std::string& crsMember) {
    std::string ring;
    for (std::size_t i = 0; i <= metres.size(); ++i) {
      double lat = 0, lon = 0;
      m.mapToGps(metres[i % metres.size()], lat, lon);
      char buf[96];
      std::snprintf(buf, sizeof buf, "%s[%.10f, %.10f]", i ? ", " : "", lon, lat);
      ring += buf;
    }
    std::ofstream(p) << "{\"type\": \"FeatureCollection\", " << crsMember
                     << "\"features\": [{\"type\": \"Feature\", \"properties\": {\"id\": \"a\", "
                        "\"height\": 9}, \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [["
                     << ring << "]]}}]}";
  };
  write(dir / "plain.geojson", "");
  write(dir / "crs84.geojson",
        "\"crs\": {\"type\": \"name\", \"properties\": {\"name\": "
        "\"urn:ogc:def:crs:OGC:1.3:CRS84\"}}, ");
  for (const char* name : {"plain.geojson", "crs84.geojson"}) {
    fl::io::FeatureCollection fc = fl::io::readGeoJson(dir / name);
    ASSERT_TRUE(isLonLat(fc)) << name;
    ASSERT_TRUE(featuresToMapMetres(fc, m, name)) << name;
    ASSERT_EQ(fc.features.size(), 1u);
    const auto& pts = fc.features[0].polygons.at(0).points;
    ASSERT_GE(pts.size(), 4u) << name;
    for (std::size_t i = 0; i < 4; ++i) {
      double best = 1e300;
      for (const auto& q : pts) best = std::min(best, cv::norm(q - metres[i]));
      EXPECT_LT(best, 1e-3) << name << " vertex " << i;
    }
    EXPECT_NEAR(std::abs(fl::geometry::signedArea(fc.features[0].polygons[0])), 600.0, 0.1) << name;
    // Converted once: the result is metres and is left alone.
    EXPECT_FALSE(featuresToMapMetres(fc, m, name)) << name;
  }
  // No map: a local frame around the centroid, same area.
  fl::io::FeatureCollection fc = fl::io::readGeoJson(dir / "plain.geojson");
  const auto frame = featuresToLocalMetres(fc);
  ASSERT_TRUE(frame);
  EXPECT_NEAR(std::abs(fl::geometry::signedArea(fc.features[0].polygons[0])), 600.0, 0.6);
  // A map without any CRS cannot place lon/lat footprints: a clear error.
  const double gt2[6] = {1000.0, 1.0, 0.0, 2000.0, 0.0, -1.0};
  writeGeoTiff(dir / "nocrs.tif", 20, 10, gt2, nullptr);
  fl::io::FeatureCollection again = fl::io::readGeoJson(dir / "plain.geojson");
  try {
    featuresToMapMetres(again, loadAerialMap(dir / "nocrs.tif"), "plain.geojson");
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lon/lat"), std::string::npos) << e.what();
  }
}

TEST(Georef, GeoTiffWithoutCrsOrGeoreferenceIsExplained) {
  TempDir dir;
  const double gt[6] = {1000.0, 1.0, 0.0, 2000.0, 0.0, -1.0};
  writeGeoTiff(dir / "nocrs.tif", 20, 10, gt, nullptr);
  const AerialMap m = loadAerialMap(dir / "nocrs.tif");
  EXPECT_NEAR(m.pixelToWorld({0, 0}).x, 1000.5, 1e-9);
  try {
    m.gpsToMap(43.0, -79.0);
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no CRS"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nocrs.tif"), std::string::npos) << e.what();
  }
  writeGeoTiff(dir / "bare.tif", 20, 10, nullptr, nullptr);
  try {
    loadAerialMap(dir / "bare.tif");
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not georeferenced"), std::string::npos) << e.what();
  }
  writeText(dir / "junk.tif", "not a tiff at all");
  EXPECT_THROW(loadAerialMap(dir / "junk.tif"), fl::InputError);
  writeGeoTiff(dir / "badcrs.tif", 20, 10, gt, nullptr);
  writeText(dir / "badcrs.prj", "GEOGCS[garbage");
  try {
    loadAerialMap(dir / "badcrs.tif");
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not understood"), std::string::npos) << e.what();
  }
}

TEST(Georef, PngWorldFileAndPrjUsesProj) {
  TempDir dir;
  fl::io::writeImage(dir / "map.png", cv::Mat(50, 60, CV_8UC3, cv::Scalar(10, 20, 30)));
  writeText(dir / "map.pgw", "2\n0\n0\n-2\n500001\n4759999\n");
  writeText(dir / "map.prj", "EPSG:32617");
  const AerialMap info = readAerialMapInfo(dir / "map.png");
  EXPECT_TRUE(info.image.empty());
  EXPECT_EQ(info.size, cv::Size(60, 50));
  const AerialMap m = loadAerialMap(dir / "map.png");
  EXPECT_EQ(m.image.size(), cv::Size(60, 50));
  ASSERT_TRUE(m.crs_transform);
  EXPECT_NEAR(m.gpsToMap(43.0, -81.0).x, 500000.0, 1e-3);
  EXPECT_NEAR(m.metresPerPixel(), 2.0, 1e-12);
}

TEST(Georef, LargeRasterIsReadDecimatedAndInWindows) {
  TempDir dir;
  const double gt[6] = {500000.0, 1.0, 0.0, 4760000.0, 0.0, -1.0};
  writeGeoTiff(dir / "big.tif", 400, 300, gt, "EPSG:32617");
  MapLoadOptions o;
  o.max_pixels = 40000;  // 120000 px -> every 2nd pixel
  const AerialMap m = loadAerialMap(dir / "big.tif", o);
  EXPECT_EQ(m.decimation, 2);
  EXPECT_EQ(m.image.size(), cv::Size(200, 150));
  EXPECT_NEAR(m.metresPerPixel(), 2.0, 1e-12);
  // Decimated pixel centre 0 covers file pixels 0..1: its world point is 1 m inside the corner.
  EXPECT_NEAR(m.pixelToWorld({0, 0}).x, 500001.0, 1e-9);
  EXPECT_NEAR(m.pixelToWorld({0, 0}).y, 4759999.0, 1e-9);
  // The same world point is the same place in both resolutions (red = file column).
  const int red = m.image.at<cv::Vec3b>(10, 50)[2];  // file columns 100, 101 averaged
  EXPECT_NEAR(red, 100.5, 1.0);
  // A full-resolution window.
  const cv::Mat w = readMapWindow(dir / "big.tif", cv::Rect(300, 250, 61, 61));
  EXPECT_EQ(w.size(), cv::Size(61, 50));  // clipped at the bottom edge
  EXPECT_EQ(w.at<cv::Vec3b>(0, 0)[2], 300 % 256);
  EXPECT_EQ(w.at<cv::Vec3b>(0, 0)[1], 250);
  EXPECT_THROW(readMapWindow(dir / "big.tif", cv::Rect(500, 500, 10, 10)), fl::InputError);
}

TEST(Georef, SixteenBitPanchromaticIsStretched) {
  TempDir dir;
  GDALAllRegister();
  const fs::path p = dir / "pan.tif";
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.string().c_str(), 100, 10, 1,
                               GDT_UInt16, nullptr);
  ASSERT_NE(ds, nullptr);
  const double gt[6] = {500000.0, 0.5, 0.0, 4760000.0, 0.0, -0.5};
  GDALSetGeoTransform(ds, const_cast<double*>(gt));
  std::vector<unsigned short> v(1000);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 100; ++x) v[static_cast<std::size_t>(y * 100 + x)] = static_cast<unsigned short>(100 + 19 * x);
  ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, 100, 10, v.data(), 100, 10,
                         GDT_UInt16, 0, 0),
            CE_None);
  GDALClose(ds);
  // A ramp 100..1981 in steps of 19 (10 px each): its 2 % point is the 20th pixel (x = 1,
  // value 119), its 98 % point the 980th (x = 97, value 1943); gray in B=G=R.
  const AerialMap m = loadAerialMap(p);
  EXPECT_EQ(m.image.at<cv::Vec3b>(5, 0)[0], 0);
  EXPECT_EQ(m.image.at<cv::Vec3b>(5, 99)[1], 255);
  EXPECT_NEAR(m.image.at<cv::Vec3b>(5, 50)[2], 128.8, 1.5);
  EXPECT_NEAR(m.image.at<cv::Vec3b>(5, 10)[2], 255.0 * (290 - 119) / (1943.5 - 119), 1.5);
}

// 16-bit multispectral with hot pixels (65535) and dead ones (0): the 2-98 % percentile
// stretch spreads the real 1000..1200 range over 0..255, per band; a min..max stretch would
// squash it into 4..5 gray levels.
TEST(Georef, SixteenBitPercentileStretchIgnoresHotPixels) {
  TempDir dir;
  GDALAllRegister();
  const fs::path p = dir / "ms.tif";
  const int W = 200, H = 50;
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.string().c_str(), W, H, 3,
                               GDT_UInt16, nullptr);
  ASSERT_NE(ds, nullptr);
  const double gt[6] = {500000.0, 0.5, 0.0, 4760000.0, 0.0, -0.5};
  GDALSetGeoTransform(ds, const_cast<double*>(gt));
  for (int b = 1; b <= 3; ++b) {
    std::vector<unsigned short> v(static_cast<std::size_t>(W * H));
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        unsigned short val = static_cast<unsigned short>(1000 * b + x);  // band b: 1000b..1000b+199
        if ((x * 7 + y * 13) % 100 == 0) val = 65535;                  // 1 % hot
        if ((x * 11 + y * 3) % 100 == 1) val = 0;                      // 1 % dead
        v[static_cast<std::size_t>(y * W + x)] = val;
      }
    ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, b), GF_Write, 0, 0, W, H, v.data(), W, H,
                           GDT_UInt16, 0, 0),
              CE_None);
  }
  GDALClose(ds);
  const AerialMap m = loadAerialMap(p);
  // Find a row where pixel 100 is an ordinary one, in every band (the same pattern per band).
  int row = 0;
  while ((100 * 7 + row * 13) % 100 == 0 || (100 * 11 + row * 3) % 100 == 1) ++row;
  const cv::Vec3b mid = m.image.at<cv::Vec3b>(row, 100), lo = m.image.at<cv::Vec3b>(row, 5),
                  hi = m.image.at<cv::Vec3b>(row, 195);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(mid[c], 128, 12) << "channel " << c;  // the middle of 1000b..1000b+199
    EXPECT_LE(lo[c], 20) << "channel " << c;
    EXPECT_GE(hi[c], 235) << "channel " << c;
  }
}

TEST(GpsCsv, HeaderDetectionColumnsAndErrors) {
  auto t = fl::io::parseGpsCsv("time,speed,latitude,longitude\n"
                               "2024-05-01T10:00:00Z,3,43.1,-79.2\n"
                               "2024-05-01T10:00:01Z,3,43.1001,-79.2001\n",
                               "a.csv");
  ASSERT_EQ(t.size(), 1u);
  ASSERT_EQ(t[0].pointCount(), 2u);
  EXPECT_DOUBLE_EQ(t[0].segments[0][1].lat, 43.1001);
  EXPECT_DOUBLE_EQ(*t[0].segments[0][1].time_s - *t[0].segments[0][0].time_s, 1.0);
  t = fl::io::parseGpsCsv("43.1;-79.2;100\n43.2;-79.3;101.5\n", "b.csv");  // no header, ';'
  ASSERT_EQ(t[0].pointCount(), 2u);
  EXPECT_DOUBLE_EQ(*t[0].segments[0][1].time_s, 101.5);
  const auto err = [](const std::string& text) {
    try {
      fl::io::parseGpsCsv(text, "c.csv");
    } catch (const fl::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(err("lat,lon\n43,-79\n43,xyz\n").find("c.csv: line 3: longitude \"xyz\""),
            std::string::npos);
  EXPECT_NE(err("lat,lon\n95,-79\n").find("out of range"), std::string::npos);
  EXPECT_NE(err("foo,bar\n1,2\n").find("no latitude/longitude"), std::string::npos);
  EXPECT_NE(err("lat,lon\n").find("no GPS fixes"), std::string::npos);
  EXPECT_NE(err("lat,lon,time\n43,-79,yesterday\n").find("neither seconds nor ISO"),
            std::string::npos);
  EXPECT_NE(err("43,-79,nan\n").find("not finite"), std::string::npos);
}

}  // namespace
