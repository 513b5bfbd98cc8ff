// Reads what `facadelab-cli plan` and `trace` wrote back with GDAL/OGR — as QGIS or ogrinfo
// would — and checks that every output lands on its input: plan.geojson and traced.geojson are
// RFC 7946 (WGS84 lon/lat, no crs member), goodness.tiff carries its CRS inside.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <gdal.h>
#include <ogr_api.h>
#include <ogr_spatialref.h>
#include <ogrsf_frmts.h>
#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;
const fs::path kWork = fs::path(FACADELAB_CLI_WORK) / "gis";
const std::string kCli = FACADELAB_CLI;

int run(const std::string& args) {
  const std::string cmd = "\"" + kCli + "\" -q " + args + " > \"" + (kWork / "last.log").string() +
                          "\" 2>&1";
  return std::system(cmd.c_str());
}

nlohmann::json readJson(const fs::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  return nlohmann::json::parse(in);
}

// Same CRS, whatever axis order each side's data uses.
bool sameCrs(const OGRSpatialReference& a, const OGRSpatialReference& b) {
  const char* const opts[] = {"IGNORE_DATA_AXIS_TO_SRS_AXIS_MAPPING=YES", nullptr};
  return a.IsSame(&b, opts);
}

struct Pt {
  double x, y;
};

// Three rectangles of a suburban block in UTM 16N (Atlanta, where the SpaceNet tile is).
std::vector<std::vector<Pt>> utmFootprints() {
  const double x0 = 733500, y0 = 3737000;
  std::vector<std::vector<Pt>> out;
  for (int k = 0; k < 3; ++k) {
    const double x = x0 + 40.0 * k, y = y0 + 7.0 * k;
    out.push_back({{x, y}, {x + 18, y}, {x + 18, y + 12}, {x, y + 12}, {x, y}});
  }
  return out;
}

std::unique_ptr<OGRCoordinateTransformation> transform(int from, int to) {
  OGRSpatialReference a, b;
  a.importFromEPSG(from);
  b.importFromEPSG(to);
  a.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  b.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return std::unique_ptr<OGRCoordinateTransformation>(OGRCreateCoordinateTransformation(&a, &b));
}

void writeFootprints(const fs::path& p, bool lonLat) {
  auto toLl = transform(32616, 4326);
  nlohmann::json features = nlohmann::json::array();
  int id = 0;
  for (auto ring : utmFootprints()) {
    nlohmann::json c = nlohmann::json::array();
    for (auto& q : ring) {
      if (lonLat) {
        ASSERT_TRUE(toLl->Transform(1, &q.x, &q.y));
      }
      c.push_back({q.x, q.y});
    }
    features.push_back({{"type", "Feature"},
                        {"properties", {{"id", "b" + std::to_string(++id)}}},
                        {"geometry", {{"type", "Polygon"}, {"coordinates", {c}}}}});
  }
  nlohmann::json fc = {{"type", "FeatureCollection"}, {"features", features}};
  // How SpaceNet names its UTM labels' CRS (the legacy GeoJSON 2008 member).
  if (!lonLat)
    fc["crs"] = {{"type", "name"}, {"properties", {{"name", "urn:ogc:def:crs:EPSG::32616"}}}};
  std::ofstream(p) << fc.dump(1);
}

double distanceToFootprints(double x, double y) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& ring : utmFootprints())
    for (std::size_t k = 1; k < ring.size(); ++k) {
      const double ax = ring[k - 1].x, ay = ring[k - 1].y;
      const double dx = ring[k].x - ax, dy = ring[k].y - ay;
      double t = ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy);
      t = std::max(0.0, std::min(1.0, t));
      best = std::min(best, std::hypot(x - ax - t * dx, y - ay - t * dy));
    }
  return best;
}

struct Dataset {
  GDALDatasetH h = nullptr;
  explicit Dataset(const fs::path& p, unsigned flags)
      : h(GDALOpenEx(p.string().c_str(), flags, nullptr, nullptr, nullptr)) {}
  ~Dataset() {
    if (h) GDALClose(h);
  }
};

// Every vertex of every feature of the GeoJSON, as OGR reads it (its layer CRS must be WGS84),
// taken to UTM 16N by OGR.
std::vector<Pt> ogrVerticesInUtm(const fs::path& p, const char* kind) {
  Dataset ds(p, GDAL_OF_VECTOR);
  EXPECT_NE(ds.h, nullptr) << p;
  if (!ds.h) return {};
  auto* layer = GDALDataset::FromHandle(ds.h)->GetLayer(0);
  const OGRSpatialReference* srs = layer->GetSpatialRef();
  EXPECT_NE(srs, nullptr);
  OGRSpatialReference wgs;
  wgs.importFromEPSG(4326);
  if (srs) {
    EXPECT_TRUE(sameCrs(*srs, wgs)) << p << ": OGR reads the layer as not WGS84";
  }
  auto toUtm = transform(4326, 32616);
  std::vector<Pt> out;
  for (auto& f : *layer) {
    if (kind && std::string(f->GetFieldAsString("kind")) != kind) continue;
    const OGRGeometry* g = f->GetGeometryRef();
    if (!g) continue;
    std::vector<Pt> pts;
    if (wkbFlatten(g->getGeometryType()) == wkbPoint) {
      const auto* q = g->toPoint();
      pts.push_back({q->getX(), q->getY()});
    } else if (wkbFlatten(g->getGeometryType()) == wkbLineString) {
      for (const auto& q : *g->toLineString()) pts.push_back({q.getX(), q.getY()});
    }
    for (auto& q : pts) {
      EXPECT_TRUE(std::abs(q.x) <= 180 && std::abs(q.y) <= 90) << p << ": not lon/lat";
      EXPECT_TRUE(toUtm->Transform(1, &q.x, &q.y));
      out.push_back(q);
    }
  }
  return out;
}

class GisOutputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    GDALAllRegister();
    fs::remove_all(kWork);
    fs::create_directories(kWork);
  }
};

TEST_F(GisOutputs, ProjectedFootprintsGiveLonLatPlanAndGeoTiffInTheirCrs) {
  writeFootprints(kWork / "utm.geojson", false);
  ASSERT_EQ(run("plan --footprints \"" + (kWork / "utm.geojson").string() +
                "\" --height 12 --out \"" + (kWork / "plan_utm").string() + "\""), 0)
      << std::ifstream(kWork / "last.log").rdbuf();
  const fs::path plan = kWork / "plan_utm" / "plan.geojson";
  const nlohmann::json j = readJson(plan);
  EXPECT_FALSE(j.contains("crs"));
  EXPECT_FALSE(j.contains("facadelab:crs"));
  const auto guards = ogrVerticesInUtm(plan, "guard");
  ASSERT_GE(guards.size(), 3u);
  // Guards stand outside the buildings within the viewing range (d_max 50 m by default).
  for (const auto& g : guards) {
    const double d = distanceToFootprints(g.x, g.y);
    EXPECT_GT(d, 0.5) << g.x << ", " << g.y;
    EXPECT_LT(d, 52.0) << g.x << ", " << g.y;
  }
  for (const auto& q : ogrVerticesInUtm(plan, "tour")) EXPECT_LT(distanceToFootprints(q.x, q.y), 60.0);

  // gdalinfo sees EPSG:32616 inside the GeoTIFF, and its extent covers the footprints.
  Dataset r(kWork / "plan_utm" / "goodness.tiff", GDAL_OF_RASTER);
  ASSERT_NE(r.h, nullptr);
  EXPECT_FALSE(fs::exists(kWork / "plan_utm" / "goodness.prj"));
  OGRSpatialReference got(GDALGetProjectionRef(r.h)), utm;
  utm.importFromEPSG(32616);
  EXPECT_TRUE(sameCrs(got, utm)) << GDALGetProjectionRef(r.h);
  double gt[6];
  ASSERT_EQ(GDALGetGeoTransform(r.h, gt), CE_None);
  const double x1 = gt[0] + gt[1] * GDALGetRasterXSize(r.h);
  const double y1 = gt[3] + gt[5] * GDALGetRasterYSize(r.h);
  EXPECT_LT(gt[0], 733500);
  EXPECT_GT(x1, 733500 + 80 + 18);
  EXPECT_GT(gt[3], 3737000 + 14 + 12);
  EXPECT_LT(y1, 3737000);
  // The goodness peaks beside the buildings, not off somewhere else in the raster.
  const int w = GDALGetRasterXSize(r.h), h = GDALGetRasterYSize(r.h);
  std::vector<float> v(static_cast<std::size_t>(w) * h);
  ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(r.h, 1), GF_Read, 0, 0, w, h, v.data(), w, h,
                         GDT_Float32, 0, 0), CE_None);
  std::size_t best = 0;
  for (std::size_t k = 0; k < v.size(); ++k) best = v[k] > v[best] ? k : best;
  const double bx = gt[0] + gt[1] * (best % w + 0.5), by = gt[3] + gt[5] * (best / w + 0.5);
  EXPECT_LT(distanceToFootprints(bx, by), 50.0);
}

TEST_F(GisOutputs, LonLatFootprintsGiveLonLatPlanAndWgs84GeoTiff) {
  writeFootprints(kWork / "ll.geojson", true);
  ASSERT_EQ(run("plan --footprints \"" + (kWork / "ll.geojson").string() +
                "\" --height 12 --out \"" + (kWork / "plan_ll").string() + "\""), 0)
      << std::ifstream(kWork / "last.log").rdbuf();
  const fs::path plan = kWork / "plan_ll" / "plan.geojson";
  EXPECT_FALSE(readJson(plan).contains("facadelab:crs"));
  const auto guards = ogrVerticesInUtm(plan, "guard");
  ASSERT_GE(guards.size(), 3u);
  for (const auto& g : guards) {
    const double d = distanceToFootprints(g.x, g.y);
    EXPECT_GT(d, 0.5);
    EXPECT_LT(d, 52.0);
  }
  Dataset r(kWork / "plan_ll" / "goodness.tiff", GDAL_OF_RASTER);
  ASSERT_NE(r.h, nullptr);
  OGRSpatialReference got(GDALGetProjectionRef(r.h)), wgs;
  wgs.importFromEPSG(4326);
  EXPECT_TRUE(sameCrs(got, wgs)) << GDALGetProjectionRef(r.h);
  double gt[6];
  ASSERT_EQ(GDALGetGeoTransform(r.h, gt), CE_None);
  double cx = 733500 + 49, cy = 3737000 + 13;  // the block's centre, to lon/lat
  ASSERT_TRUE(transform(32616, 4326)->Transform(1, &cx, &cy));
  EXPECT_LT(gt[0], cx);
  EXPECT_GT(gt[0] + gt[1] * GDALGetRasterXSize(r.h), cx);
  EXPECT_GT(gt[3], cy);
  EXPECT_LT(gt[3] + gt[5] * GDALGetRasterYSize(r.h), cy);
}

TEST_F(GisOutputs, TracedGeoJsonLandsOnTheTrueTrack) {
  const fs::path s = kWork / "synth";
  ASSERT_EQ(run("synth aerial --seed 3 --out \"" + s.string() + "\""), 0)
      << std::ifstream(kWork / "last.log").rdbuf();
  const fs::path out = kWork / "trace";
  ASSERT_EQ(run("trace --aerial \"" + (s / "aerial.png").string() + "\" --gps \"" +
                (s / "gps.gpx").string() + "\" --particles 300 --seed 1 --out \"" +
                out.string() + "\""), 0)
      << std::ifstream(kWork / "last.log").rdbuf();
  EXPECT_FALSE(readJson(out / "traced.geojson").contains("facadelab:crs"));
  // The true track as GPX (WGS84 by definition), read by OGR's GPX driver.
  Dataset gpx(s / "truth_track.gpx", GDAL_OF_VECTOR);
  ASSERT_NE(gpx.h, nullptr);
  auto* layer = GDALDataset::FromHandle(gpx.h)->GetLayerByName("track_points");
  ASSERT_NE(layer, nullptr);
  auto toUtm = transform(4326, 32616);  // any metric frame will do for distances
  std::vector<Pt> truth;
  for (auto& f : *layer) {
    const auto* q = f->GetGeometryRef()->toPoint();
    Pt p{q->getX(), q->getY()};
    ASSERT_TRUE(toUtm->Transform(1, &p.x, &p.y));
    truth.push_back(p);
  }
  ASSERT_GE(truth.size(), 10u);
  const auto traced = ogrVerticesInUtm(out / "traced.geojson", "traced");
  ASSERT_GE(traced.size(), 10u);
  double sum = 0;
  for (const auto& p : traced) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 1; k < truth.size(); ++k) {
      const double ax = truth[k - 1].x, ay = truth[k - 1].y;
      const double dx = truth[k].x - ax, dy = truth[k].y - ay;
      const double l2 = dx * dx + dy * dy;
      double t = l2 > 0 ? ((p.x - ax) * dx + (p.y - ay) * dy) / l2 : 0.0;
      t = std::max(0.0, std::min(1.0, t));
      best = std::min(best, std::hypot(p.x - ax - t * dx, p.y - ay - t * dy));
    }
    sum += best;
  }
  // Metres, not degrees: a track put in the wrong place (UTM numbers read as lon/lat, a
  // swapped axis) would be kilometres off.
  EXPECT_LT(sum / traced.size(), 10.0);
}

}  // namespace
