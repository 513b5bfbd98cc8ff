#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/model/building.h"
#include "engine/model/export.h"
#include "tests/engine/test_util.h"

namespace fs = std::filesystem;
using namespace fl::model;

namespace {

fl::geometry::Polygon rect(double w, double d) { return {{{0, 0}, {w, 0}, {w, d}, {0, d}}}; }
// An L-shaped (concave) footprint, given clockwise to exercise the reversal.
fl::geometry::Polygon ell() {
  return {{{0, 0}, {0, 10}, {4, 10}, {4, 4}, {12, 4}, {12, 0}}};
}
// A U-shape with a collinear point on the bottom edge (7 edges, 2 reflex corners).
fl::geometry::Polygon you() {
  return {{{0, 0}, {5, 0}, {10, 0}, {10, 10}, {7, 10}, {7, 3}, {3, 3}, {3, 10}, {0, 10}}};
}

using fl::test::TempDir;

void expectClosedOutward(const BuildingModel& m, double area) {
  const MeshStats s = meshStats(m);
  EXPECT_TRUE(s.watertight()) << "boundary " << s.boundary_edges << " nonmanifold "
                              << s.nonmanifold_edges << " misoriented " << s.misoriented_edges;
  EXPECT_NEAR(s.volume, area * m.height, 1e-6 * area * m.height);  // positive: outward
  const int n = static_cast<int>(m.facades.size());
  EXPECT_EQ(s.triangles, 2 * n + 2 * (n - 2));
  // Facade normals point away from the footprint: a point just outside the edge midpoint is
  // outside the polygon, one just inside is inside.
  for (const auto& t : m.triangles) {
    const cv::Point3d nrm = triangleNormal(m, t);
    if (t.group == m.roofGroup()) { EXPECT_NEAR(nrm.z, 1.0, 1e-9); continue; }
    if (t.group == m.floorGroup()) { EXPECT_NEAR(nrm.z, -1.0, 1e-9); continue; }
    const Facade& f = m.facades[static_cast<std::size_t>(t.group)];
    EXPECT_NEAR(nrm.x, f.normal.x, 1e-9);
    EXPECT_NEAR(nrm.y, f.normal.y, 1e-9);
    const cv::Point2d mid = (f.a + f.b) * 0.5, out(f.normal.x * 1e-3, f.normal.y * 1e-3);
    EXPECT_FALSE(fl::geometry::contains(m.footprint, mid + out)) << "facade " << t.group;
    EXPECT_TRUE(fl::geometry::contains(m.footprint, mid - out)) << "facade " << t.group;
  }
}

cv::Mat testTexture(int w, int h) {
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(40, 90, 200));  // brick orange-red (BGR)
  cv::rectangle(img, {0, 0, w / 4, h / 4}, cv::Scalar(255, 0, 0), cv::FILLED);  // blue TL mark
  return img;
}

// A minimal OBJ reader: counts and the faces' index triples (1-based, as written).
struct Obj {
  std::vector<cv::Point3d> v;
  std::vector<cv::Point2d> vt;
  std::vector<std::array<std::array<int, 3>, 3>> f;
  std::vector<std::string> usemtl_per_face;
  std::string mtllib;
};
Obj readObj(const fs::path& p) {
  Obj o;
  std::ifstream in(p);
  std::string line, mtl;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag == "v") { cv::Point3d q; s >> q.x >> q.y >> q.z; o.v.push_back(q); }
    else if (tag == "vt") { cv::Point2d q; s >> q.x >> q.y; o.vt.push_back(q); }
    else if (tag == "usemtl") s >> mtl;
    else if (tag == "mtllib") s >> o.mtllib;
    else if (tag == "f") {
      std::array<std::array<int, 3>, 3> face{};
      for (auto& c : face) {
        std::string tok;
        s >> tok;
        char slash;
        std::istringstream ts(tok);
        ts >> c[0] >> slash >> c[1] >> slash >> c[2];
      }
      o.f.push_back(face);
      o.usemtl_per_face.push_back(mtl);
    }
  }
  return o;
}

}  // namespace

TEST(Triangulate, ConcaveAndCollinear) {
  for (const auto& poly : {rect(10, 6), you()}) {
    const auto tris = triangulate(poly, "test");
    ASSERT_EQ(tris.size(), poly.points.size() - 2);
    double area = 0;
    for (const auto& t : tris) {
      const auto& a = poly.points[static_cast<std::size_t>(t[0])];
      const auto& b = poly.points[static_cast<std::size_t>(t[1])];
      const auto& c = poly.points[static_cast<std::size_t>(t[2])];
      const double ta = 0.5 * ((b - a).x * (c - a).y - (b - a).y * (c - a).x);
      EXPECT_GE(ta, -1e-12);
      // Every triangle's centroid lies inside the polygon (no triangle covers the notch).
      if (ta > 1e-9) {
        EXPECT_TRUE(fl::geometry::contains(poly, (a + b + c) * (1.0 / 3)));
      }
      area += ta;
    }
    EXPECT_NEAR(area, fl::geometry::signedArea(poly), 1e-9);
  }
}

TEST(Extrude, ConvexRectangle) {
  const BuildingModel m = extrudeFootprint(rect(10, 6), 12.0, "test");
  EXPECT_EQ(m.facades.size(), 4u);
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_NEAR(m.facades[0].width, 10.0, 1e-12);
  EXPECT_NEAR(m.facades[1].width, 6.0, 1e-12);
  EXPECT_NEAR(m.origin.x, 5.0, 1e-12);
  expectClosedOutward(m, 60.0);
}

TEST(Extrude, ConcaveClockwiseL) {
  const BuildingModel m = extrudeFootprint(ell(), 7.5, "test");
  EXPECT_EQ(m.facades.size(), 6u);
  EXPECT_GT(fl::geometry::signedArea(m.footprint), 0.0);  // reoriented counter-clockwise
  expectClosedOutward(m, 10 * 4 + 8 * 4);
}

TEST(Extrude, ConcaveUWithCollinearPoint) {
  const BuildingModel m = extrudeFootprint(you(), 20.0, "test");
  EXPECT_EQ(m.facades.size(), 9u);
  expectClosedOutward(m, 100 - 4 * 7);
}

TEST(Extrude, BadInputIsReported) {
  EXPECT_THROW(extrudeFootprint(rect(10, 6), 0.0, "b"), fl::InputError);
  EXPECT_THROW(extrudeFootprint(rect(10, 6), NAN, "b"), fl::InputError);
  EXPECT_THROW(extrudeFootprint({{{0, 0}, {1, 1}}}, 3.0, "b"), fl::InputError);
  // Bow tie: self-intersecting.
  EXPECT_THROW(extrudeFootprint({{{0, 0}, {4, 4}, {4, 0}, {0, 4}}}, 3.0, "b"), fl::InputError);
  try {
    extrudeFootprint(rect(1, 1), -2.0, "footprints.geojson: building 'B7'");
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("B7"), std::string::npos);
  }
}

TEST(Texture, FullImageAndRectangleCornersMapToFacadeCorners) {
  BuildingModel m = extrudeFootprint(rect(10, 6), 12.0, "test");
  assignTexture(m, 0, {testTexture(400, 300), {}, ""});
  auto uv = facadeUvs(m, 0);  // BL, BR, TR, TL
  EXPECT_EQ(uv[0], cv::Point2d(0, 0));
  EXPECT_EQ(uv[2], cv::Point2d(1, 1));
  // Corners TL (40,30) TR (360,30) BR (360,270) BL (40,270): UVs pick that rectangle.
  assignTexture(m, 2, {testTexture(400, 300), {{40, 30}, {360, 30}, {360, 270}, {40, 270}}, ""});
  uv = facadeUvs(m, 2);
  EXPECT_NEAR(uv[0].x, 0.1, 1e-12);   EXPECT_NEAR(uv[0].y, 0.1, 1e-12);   // BL
  EXPECT_NEAR(uv[1].x, 0.9, 1e-12);   EXPECT_NEAR(uv[1].y, 0.1, 1e-12);   // BR
  EXPECT_NEAR(uv[2].x, 0.9, 1e-12);   EXPECT_NEAR(uv[2].y, 0.9, 1e-12);   // TR
  EXPECT_NEAR(uv[3].x, 0.1, 1e-12);   EXPECT_NEAR(uv[3].y, 0.9, 1e-12);   // TL
  EXPECT_EQ(m.textures.at(2).name, "facade_2");
  EXPECT_EQ(m.textures.at(2).image.size(), cv::Size(400, 300));  // not resampled
  // Untextured facades keep the default UVs; facade 1 has no texture.
  EXPECT_EQ(m.textures.count(1), 0u);
}

TEST(Texture, QuadrilateralIsRectifiedToTheFacadeAspect) {
  BuildingModel m = extrudeFootprint(rect(10, 6), 5.0, "test");
  cv::Mat img(400, 600, CV_8UC3, cv::Scalar(128, 128, 128));
  // A perspective quadrilateral; its top-left corner region is painted blue, bottom-right green.
  const std::vector<cv::Point2d> q = {{100, 50}, {520, 90}, {540, 330}, {80, 370}};
  cv::circle(img, {100, 50}, 15, cv::Scalar(255, 0, 0), cv::FILLED);
  cv::circle(img, {540, 330}, 15, cv::Scalar(0, 255, 0), cv::FILLED);
  assignTexture(m, 0, {img, q, "front"});
  const FacadeTexture& t = m.textures.at(0);
  EXPECT_NEAR(static_cast<double>(t.image.cols) / t.image.rows, 10.0 / 5.0, 0.02);
  const auto uv = facadeUvs(m, 0);
  EXPECT_EQ(uv[0], cv::Point2d(0, 0));
  EXPECT_EQ(uv[2], cv::Point2d(1, 1));
  const cv::Vec3b tl = t.image.at<cv::Vec3b>(3, 3);
  const cv::Vec3b br = t.image.at<cv::Vec3b>(t.image.rows - 4, t.image.cols - 4);
  EXPECT_GT(tl[0], 200);  EXPECT_LT(tl[1], 60);
  EXPECT_GT(br[1], 200);  EXPECT_LT(br[0], 60);
  const cv::Vec3b mid = t.image.at<cv::Vec3b>(t.image.rows / 2, t.image.cols / 2);
  EXPECT_EQ(mid, cv::Vec3b(128, 128, 128));
}

TEST(Texture, BadAssignmentsAreReported) {
  BuildingModel m = extrudeFootprint(rect(10, 6), 5.0, "test");
  EXPECT_THROW(assignTexture(m, 4, {testTexture(10, 10), {}, ""}), fl::InputError);
  EXPECT_THROW(assignTexture(m, 0, {cv::Mat(), {}, ""}), fl::InputError);
  EXPECT_THROW(assignTexture(m, 0, {testTexture(10, 10), {{0, 0}, {20, 0}, {10, 10}, {0, 10}}, ""}),
               fl::InputError);  // outside
  EXPECT_THROW(assignTexture(m, 0, {testTexture(10, 10), {{0, 0}, {10, 10}, {10, 0}, {0, 10}}, ""}),
               fl::InputError);  // bow tie
}

TEST(Export, ObjReimportsWithSameCountsMaterialsAndTextures) {
  TempDir tmp;
  BuildingModel m = extrudeFootprint(ell(), 9.0, "test");
  m.id = "B1";
  assignTexture(m, 1, {testTexture(256, 128), {}, ""});
  assignTexture(m, 3, {testTexture(300, 200), {{10, 10}, {290, 10}, {280, 190}, {20, 190}}, "back"});
  const auto t0 = std::chrono::steady_clock::now();
  const ExportResult r = writeObj(m, tmp / "out" / "b1.obj");
  std::cout << "[ timing ] OBJ export "
            << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()
            << " ms\n";
  ASSERT_EQ(r.files.size(), 4u);  // obj, mtl, 2 textures
  for (const auto& f : r.files) EXPECT_TRUE(fs::exists(f)) << f;

  const Obj o = readObj(tmp / "out" / "b1.obj");
  EXPECT_EQ(o.mtllib, "b1.mtl");
  EXPECT_EQ(o.v.size(), m.vertices.size());
  EXPECT_EQ(o.vt.size(), m.uvs.size());
  ASSERT_EQ(o.f.size(), m.triangles.size());
  // Faces index the same positions (1-based) and y-up coordinates are (x, z, -y).
  for (std::size_t i = 0; i < o.f.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(o.f[i][static_cast<std::size_t>(k)][0], m.triangles[i].v[static_cast<std::size_t>(k)] + 1);
      EXPECT_EQ(o.f[i][static_cast<std::size_t>(k)][1], m.triangles[i].t[static_cast<std::size_t>(k)] + 1);
    }
  EXPECT_NEAR(o.v[m.vertices.size() - 1].y, 9.0, 1e-9);
  EXPECT_NEAR(o.v[1].z, -m.vertices[1].y, 1e-9);
  std::set<std::string> used(o.usemtl_per_face.begin(), o.usemtl_per_face.end());
  EXPECT_EQ(used, (std::set<std::string>{"wall", "roof", "floor", "facade_1", "back"}));

  std::ifstream mtl(tmp / "out" / "b1.mtl");
  std::stringstream ms;
  ms << mtl.rdbuf();
  EXPECT_NE(ms.str().find("map_Kd b1_facade_1.png"), std::string::npos);
  EXPECT_NE(ms.str().find("map_Kd b1_back.png"), std::string::npos);
  const cv::Mat back = cv::imread((tmp / "out" / "b1_back.png").string());
  EXPECT_EQ(back.size(), m.textures.at(3).image.size());
  const cv::Mat tex1 = cv::imread((tmp / "out" / "b1_facade_1.png").string());
  EXPECT_EQ(cv::norm(tex1, m.textures.at(1).image, cv::NORM_INF), 0.0);
}

TEST(Export, GlbIsValidGltf2WithEmbeddedTextures) {
  TempDir tmp;
  BuildingModel m = extrudeFootprint(rect(10, 6), 12.0, "test");
  m.id = "A";
  assignTexture(m, 0, {testTexture(128, 64), {}, ""});
  const auto t0 = std::chrono::steady_clock::now();
  writeModel(m, tmp / "a.glb");
  std::cout << "[ timing ] GLB export "
            << std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count()
            << " ms\n";
  std::ifstream in(tmp / "a.glb", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GE(bytes.size(), 28u);
  auto u32 = [&](std::size_t off) { std::uint32_t v; std::memcpy(&v, bytes.data() + off, 4); return v; };
  EXPECT_EQ(u32(0), 0x46546C67u);
  EXPECT_EQ(u32(4), 2u);
  EXPECT_EQ(u32(8), bytes.size());
  const std::uint32_t jlen = u32(12);
  EXPECT_EQ(u32(16), 0x4E4F534Au);
  EXPECT_EQ(jlen % 4, 0u);
  const auto j = nlohmann::json::parse(bytes.substr(20, jlen));
  const std::uint32_t blen = u32(20 + jlen);
  EXPECT_EQ(u32(24 + jlen), 0x004E4942u);
  EXPECT_EQ(j["buffers"][0]["byteLength"].get<std::uint32_t>(), blen);
  EXPECT_EQ(20 + jlen + 8 + blen, bytes.size());
  // Triangles: sum of index counts / 3 equals the model's; one image, decodable from the buffer.
  std::size_t tris = 0;
  for (const auto& p : j["meshes"][0]["primitives"])
    tris += j["accessors"][p["indices"].get<std::size_t>()]["count"].get<std::size_t>() / 3;
  EXPECT_EQ(tris, m.triangles.size());
  ASSERT_EQ(j["images"].size(), 1u);
  const auto& view = j["bufferViews"][j["images"][0]["bufferView"].get<std::size_t>()];
  const std::size_t off = 28 + jlen + view["byteOffset"].get<std::size_t>();
  std::vector<unsigned char> png(bytes.begin() + static_cast<long>(off),
                                 bytes.begin() + static_cast<long>(off + view["byteLength"].get<std::size_t>()));
  const cv::Mat img = cv::imdecode(png, cv::IMREAD_COLOR);
  EXPECT_EQ(img.size(), cv::Size(128, 64));
  for (const auto& bv : j["bufferViews"])
    EXPECT_LE(bv["byteOffset"].get<std::size_t>() + bv["byteLength"].get<std::size_t>(), blen);
  EXPECT_THROW(writeModel(m, tmp / "a.stl"), fl::InputError);
}

TEST(Export, BuildingFromFootprintsById) {
  fl::io::FeatureCollection fc;
  fl::io::Feature f;
  f.id = "B2";
  f.polygons.push_back(rect(8, 8));
  f.properties["height"] = 15.0;
  fc.features.push_back(f);
  const BuildingModel m = buildingFromFootprints(fc, "B2", NAN, "f.geojson");
  EXPECT_EQ(m.height, 15.0);
  EXPECT_EQ(buildingFromFootprints(fc, "B2", 4.0, "f.geojson").height, 4.0);
  try {
    buildingFromFootprints(fc, "B9", NAN, "f.geojson");
    FAIL();
  } catch (const fl::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("B2"), std::string::npos);  // lists the ids
  }
}
