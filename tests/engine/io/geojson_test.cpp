#include "engine/io/geojson.h"

#include <gtest/gtest.h>

#include <cmath>

#include "engine/core/error.h"
#include "tests/engine/test_util.h"

namespace fs = std::filesystem;
using fl::InputError;
using fl::test::errorOf;
using fl::test::TempDir;
using fl::test::writeText;

namespace {

const char* kFootprints = R"({
  "type": "FeatureCollection",
  "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32618"}},
  "features": [
    {"type": "Feature", "properties": {"id": "A1", "height": 12.5, "use": "house"},
     "geometry": {"type": "Polygon",
                  "coordinates": [[[0,0],[10,0],[10,8],[0,8],[0,0]],
                                  [[2,2],[3,2],[3,3],[2,2]]]}},
    {"type": "Feature", "id": 42, "properties": {"height": 30},
     "geometry": {"type": "MultiPolygon",
                  "coordinates": [[[[20,0],[30,0],[30,5],[25,5],[25,10],[20,10]]],
                                  [[[40,0],[45,0],[45,5],[40,0]]]]}},
    {"type": "Feature", "properties": {"id": 7, "kind": "road"},
     "geometry": {"type": "LineString", "coordinates": [[0,-5],[50,-5],[50,-5],[60,-3]]}},
    {"type": "Feature", "properties": {"kind": "roads"},
     "geometry": {"type": "MultiLineString", "coordinates": [[[0,20],[10,20]], [[10,20],[10,30],[12,31]]]}},
    {"type": "Feature", "properties": null, "geometry": null}
  ]
})";

}  // namespace

TEST(GeoJson, ReadsPolygonsLinesPropertiesIdsAndCrs) {
  const fl::io::FeatureCollection fc = fl::io::parseGeoJson(kFootprints, "fp.geojson");
  EXPECT_EQ(fc.crs, "EPSG:32618");
  ASSERT_EQ(fc.features.size(), 5u);
  const auto& a = fc.features[0];
  EXPECT_EQ(a.id, "A1");
  EXPECT_DOUBLE_EQ(a.height(), 12.5);
  EXPECT_EQ(a.properties["use"], "house");
  ASSERT_EQ(a.polygons.size(), 1u);  // the hole is dropped
  EXPECT_EQ(a.polygons[0].points.size(), 4u);  // closing duplicate dropped
  EXPECT_DOUBLE_EQ(fl::geometry::signedArea(a.polygons[0]), 80.0);

  const auto& b = fc.features[1];
  EXPECT_EQ(b.id, "42");  // numeric feature id, as text
  EXPECT_DOUBLE_EQ(b.height(), 30.0);
  ASSERT_EQ(b.polygons.size(), 2u);
  EXPECT_EQ(b.polygons[0].points.size(), 6u);  // concave L-shape, open ring kept open
  EXPECT_EQ(b.polygons[1].points.size(), 3u);

  EXPECT_EQ(fc.features[2].id, "7");  // properties.id as a number
  ASSERT_EQ(fc.features[2].lines.size(), 1u);
  EXPECT_EQ(fc.features[2].lines[0].size(), 3u);  // the repeated vertex is dropped
  EXPECT_TRUE(std::isnan(fc.features[2].height()));
  EXPECT_EQ(fc.features[3].lines.size(), 2u);
  EXPECT_TRUE(fc.features[4].polygons.empty());
  EXPECT_TRUE(fc.features[4].lines.empty());
}

TEST(GeoJson, WriteThenReadRoundTrips) {
  TempDir dir;
  fl::io::FeatureCollection fc = fl::io::parseGeoJson(kFootprints, "fp.geojson");
  fc.features[0].polygons[0].points[1].x = 10.123456789012345;  // full double precision kept
  const fs::path p = dir / "out" / "fp.geojson";
  fl::io::writeGeoJson(p, fc);
  const fl::io::FeatureCollection back = fl::io::readGeoJson(p);
  EXPECT_EQ(back.crs, fc.crs);
  ASSERT_EQ(back.features.size(), fc.features.size());
  for (std::size_t i = 0; i < fc.features.size(); ++i) {
    const auto& f = fc.features[i];
    const auto& g = back.features[i];
    EXPECT_EQ(g.id, f.id) << i;
    EXPECT_EQ(g.properties, f.properties) << i;
    ASSERT_EQ(g.polygons.size(), f.polygons.size()) << i;
    for (std::size_t k = 0; k < f.polygons.size(); ++k)
      EXPECT_EQ(g.polygons[k].points, f.polygons[k].points) << i;
    EXPECT_EQ(g.lines, f.lines) << i;
  }
  // Rings on disk are closed: first position repeated (RFC 7946 §3.1.6).
  const nlohmann::json j = nlohmann::json::parse(fl::test::readText(p));
  const auto& ring = j["features"][0]["geometry"]["coordinates"][0];
  EXPECT_EQ(ring.size(), 5u);
  EXPECT_EQ(ring.front(), ring.back());
  EXPECT_EQ(j["facadelab:crs"], "EPSG:32618");
}

TEST(GeoJson, SingleFeatureAndOurCrsMember) {
  const auto fc = fl::io::parseGeoJson(
      R"({"type":"Feature","id":"B7","facadelab:crs":"EPSG:4326","properties":{},
          "geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}})",
      "one.geojson");
  ASSERT_EQ(fc.features.size(), 1u);
  EXPECT_EQ(fc.features[0].id, "B7");
  const auto fc2 = fl::io::parseGeoJson(
      R"({"type":"FeatureCollection","facadelab:crs":"EPSG:2056","features":[]})", "x");
  EXPECT_EQ(fc2.crs, "EPSG:2056");
}

TEST(GeoJson, SelfIntersectingPolygonNamesFileFeatureAndId) {
  TempDir dir;
  const fs::path p = dir / "footprints.geojson";
  writeText(p, R"({"type":"FeatureCollection","features":[
    {"type":"Feature","properties":{"id":"A"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}},
    {"type":"Feature","properties":{"id":"B"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}},
    {"type":"Feature","properties":{"id":"C"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[1,0],[1,1]]]}},
    {"type":"Feature","properties":{"id":"B7"},"geometry":{"type":"Polygon",
      "coordinates":[[[0,0],[10,10],[10,0],[0,10],[0,0]]]}}]})");
  const std::string msg = errorOf<InputError>([&] { fl::io::readGeoJson(p); });
  EXPECT_EQ(msg, p.string() + ": feature 3 (id B7): polygon is self-intersecting");
  fl::io::GeoJsonReadOptions keep;
  keep.allow_invalid = true;
  const auto fc = fl::io::readGeoJson(p, keep);
  ASSERT_EQ(fc.features.size(), 4u);
  EXPECT_TRUE(fc.features[0].valid);
  EXPECT_FALSE(fc.features[3].valid);
}

TEST(GeoJson, DegenerateRingsAndLinesAreRejected) {
  std::string msg = errorOf<InputError>([] {
    fl::io::parseGeoJson(R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{},
      "geometry":{"type":"Polygon","coordinates":[[[0,0],[1,1],[1,1],[0,0]]]}}]})",
                         "fp.geojson");
  });
  EXPECT_EQ(msg, "fp.geojson: feature 0: polygon ring has 2 distinct points (at least 3 needed)");
  msg = errorOf<InputError>([] {
    fl::io::parseGeoJson(R"({"type":"Feature","properties":{},
      "geometry":{"type":"LineString","coordinates":[[0,0],[0,0]]}})",
                         "roads.geojson");
  });
  EXPECT_NE(msg.find("roads.geojson: feature 0: line has 1 distinct points"), std::string::npos)
      << msg;
}

TEST(GeoJson, MalformedInputNamesFileAndPlace) {
  TempDir dir;
  const fs::path p = dir / "broken.geojson";
  writeText(p, R"({"type":"FeatureCollection","features":[ {"type":"Feature",)");
  std::string msg = errorOf<InputError>([&] { fl::io::readGeoJson(p); });
  EXPECT_NE(msg.find(p.string() + ": not valid JSON (byte "), std::string::npos) << msg;

  const auto bad = [](const std::string& text) {
    return errorOf<InputError>([&] { fl::io::parseGeoJson(text, "in.geojson"); });
  };
  EXPECT_NE(bad("[1,2,3]").find("in.geojson: not GeoJSON"), std::string::npos);
  EXPECT_NE(bad(R"({"type":"FeatureCollection"})").find("no \"features\" array"), std::string::npos);
  msg = bad(R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{"id":"X"},
      "geometry":{"type":"Polygon","coordinates":[[[0,0],["a",1],[1,1]]]}}]})");
  EXPECT_NE(msg.find("feature 0 (id X): a position must be an array of at least 2 numbers"),
            std::string::npos)
      << msg;
  msg = bad(R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{},
      "geometry":{"type":"Circle","coordinates":[0,0]}}]})");
  EXPECT_NE(msg.find("unsupported geometry type \"Circle\""), std::string::npos) << msg;
  msg = bad(R"({"type":"FeatureCollection","features":[{"type":"Feature","properties":{"height":"tall"},
      "geometry":null}]})");
  EXPECT_NE(msg.find("feature 0: properties.height must be a number"), std::string::npos) << msg;
  EXPECT_NE(errorOf<InputError>([&] { fl::io::readGeoJson(dir / "none.geojson"); }).find("none.geojson"),
            std::string::npos);
}
