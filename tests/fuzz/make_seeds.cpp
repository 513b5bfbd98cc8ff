// Writes a seed corpus for the fuzz targets into OUT/<target>/, made by our own generators and
// writers: a synthetic facade (engine/synth) saved in every format and depth the loader takes,
// GeoJSON/GPX/project files written by engine/io, GeoTIFFs and GPS CSV of the synth aerial
// scene, lattice constraints and grammar JSON through engine/lattice and engine/grammar.
// Usage: fuzz_make_seeds OUT
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <charconv>

#include <gdal.h>

#include "engine/grammar/parser.h"
#include "engine/grammar/split_grammar.h"
#include "engine/io/geojson.h"
#include "engine/io/gpx.h"
#include "engine/io/image_io.h"
#include "engine/io/project.h"
#include "engine/lattice/lattice.h"
#include "engine/synth/aerial.h"
#include "engine/synth/facade.h"
#include "tests/engine/aerial/aerial_test_util.h"  // setEpsg
#include "tests/fuzz/fuzz_common.h"

namespace fs = std::filesystem;

namespace {

void images(const fs::path& dir) {
  fl::synth::FacadeOptions o;
  o.rows = 2;
  o.cols = 2;
  o.pixels_per_metre = 5.0;  // the generator's minimum
  o.seed = 7;
  cv::Mat full, bgr;
  fl::synth::generateFacade(o).image.convertTo(full, CV_8UC3);
  // A few dozen pixels a side: small seeds, fast executions.
  cv::resize(full, bgr, cv::Size(32, std::max(8, 32 * full.rows / full.cols)), 0, 0,
             cv::INTER_AREA);
  cv::Mat gray, bgra, gray16, bgr16, float1;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  gray.convertTo(gray16, CV_16U, 257.0);
  bgr.convertTo(bgr16, CV_16UC3, 257.0);
  gray.convertTo(float1, CV_32F, 1.0 / 255.0);
  fl::io::writeImage(dir / "bgr8.png", bgr);
  fl::io::writeImage(dir / "gray8.png", gray);
  fl::io::writeImage(dir / "bgra8.png", bgra);
  fl::io::writeImage(dir / "gray16.png", gray16);
  fl::io::writeImage(dir / "bgr8.tif", bgr);
  fl::io::writeImage(dir / "bgr16.tif", bgr16);
  fl::io::writeImage(dir / "float32.tif", float1);
  fl::io::writeImage(dir / "bgr8.jpg", bgr);
  fl::io::writeImage(dir / "gray8.jpg", gray);
  cv::imwrite((dir / "bgr8.bmp").string(), bgr);
  cv::imwrite((dir / "gray8.bmp").string(), gray);
  cv::imwrite((dir / "lossless.webp").string(), bgr, {cv::IMWRITE_WEBP_QUALITY, 101});
  cv::imwrite((dir / "lossy.webp").string(), bgr, {cv::IMWRITE_WEBP_QUALITY, 60});
}

void geojson(const fs::path& dir) {
  fl::io::FeatureCollection fc;
  fc.crs = "EPSG:32618";
  fl::io::Feature a;
  a.id = "b1";
  a.polygons.push_back({{{0, 0}, {20, 0}, {20, 12}, {0, 12}}});
  a.properties["height"] = 14.5;
  fl::io::Feature b;
  b.id = "b2";
  b.polygons.push_back({{{30, 0}, {42, 0}, {42, 9}, {36, 15}, {30, 9}}});
  b.polygons.push_back({{{50, 0}, {55, 0}, {55, 5}}});
  fl::io::Feature road;
  road.id = "road-1";
  road.lines.push_back({{-10, -5}, {60, -5}, {80, 10}});
  fc.features = {a, b, road};
  fl::io::writeGeoJson(dir / "footprints.geojson", fc);
  fc.crs.clear();
  fc.features = {road};
  fl::io::writeGeoJson(dir / "roads.geojson", fc);
}

void gpx(const fs::path& dir) {
  fl::io::GpsTrack t;
  t.name = "drive";
  std::vector<fl::io::GpsPoint> seg;
  for (int i = 0; i < 5; ++i) {
    fl::io::GpsPoint p;
    p.lat = 40.7128 + 1e-4 * i;
    p.lon = -74.006 + 2e-4 * i;
    if (i % 2 == 0) p.ele = 10.0 + i;
    p.time_s = 1714557600.0 + 0.25 * i;
    seg.push_back(p);
  }
  t.segments = {seg, {seg.front()}};
  fl::io::writeGpx(dir / "track.gpx", {t});
}

void project(const fs::path& dir) {
  fl::io::Project p;
  p.name = "Main street";
  p.sequence_folder = dir / "frames";
  p.sequence_files = {dir / "frames" / "a.png", dir / "b.png"};
  p.facade_image = dir / "facade.png";
  p.aerial_image = "/elsewhere/aerial.tif";
  p.footprints = dir / "fp.geojson";
  p.gps_track = dir / "track.gpx";
  p.options["mosaic"] = {{"detector", "orb"}, {"features", 2000}};
  p.corrections["sequence"] = {{"mask_strokes", nlohmann::json::array({{1, 2, 3}})}};
  p.extra["future_member"] = {{"kept", true}};
  p.save(dir / "project.facadelab");
}

void sequence(const fs::path& dir) {
  fl::fuzz::writeFile(dir / "names.txt",
                      "frame_1.png\nframe_10.png\nframe_2.PNG\nframe_02.png\n.hidden.png\n"
                      "sub.png/\nnotes.txt\nIMG_0001.JPG\na01.tif\na1.tif\nA1.TIFF\nx.webp\n");
}

// The synthetic aerial scene (engine/synth/aerial), cut to 24x24 px, as GeoTIFFs: a UTM one
// with its geotransform and CRS, a rotated one, a WGS84 one (the editor's local frame), and one
// whose geotransform is missing (refused). Seeds for fuzz_geotiff.
void writeTiff(const fs::path& p, const cv::Mat& bgr, const double* gt, const char* crs) {
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.string().c_str(), bgr.cols,
                               bgr.rows, 3, GDT_Byte, nullptr);
  FUZZ_CHECK(ds != nullptr);
  if (gt) GDALSetGeoTransform(ds, const_cast<double*>(gt));
  if (crs) fl::aerial::test::setEpsg(ds, crs);
  std::vector<unsigned char> band(bgr.total());
  for (int b = 0; b < 3; ++b) {
    for (int y = 0; y < bgr.rows; ++y)
      for (int x = 0; x < bgr.cols; ++x)
        band[static_cast<std::size_t>(y * bgr.cols + x)] = bgr.at<cv::Vec3b>(y, x)[2 - b];
    FUZZ_CHECK(GDALRasterIO(GDALGetRasterBand(ds, b + 1), GF_Write, 0, 0, bgr.cols, bgr.rows,
                            band.data(), bgr.cols, bgr.rows, GDT_Byte, 0, 0) == CE_None);
  }
  GDALClose(ds);
}

void geotiff(const fs::path& dir) {
  GDALAllRegister();
  fl::synth::AerialOptions o;
  o.width = o.height = 200;  // the generator's minimum (AerialOptions::Check)
  const fl::synth::AerialScene scene = fl::synth::generateAerial(o);
  cv::Mat small;
  cv::resize(scene.image, small, cv::Size(24, 24), 0, 0, cv::INTER_AREA);
  const double utm[6] = {500000.0, 4.0, 0.0, 4760000.0, 0.0, -4.0};
  const double rotated[6] = {500000.0, 3.9, 0.5, 4760000.0, 0.5, -3.9};
  const double wgs84[6] = {-74.01, 1e-4, 0.0, 40.71, 0.0, -1e-4};
  writeTiff(dir / "utm.tif", small, utm, "EPSG:32618");
  writeTiff(dir / "rotated.tif", small, rotated, "EPSG:32618");
  writeTiff(dir / "wgs84.tif", small, wgs84, "EPSG:4326");
  writeTiff(dir / "no_georef.tif", small, nullptr, nullptr);
}

std::string num(double v) {
  char buf[64];
  return {buf, std::to_chars(buf, buf + sizeof buf, v).ptr};
}

// The synthetic drive's GPS fixes (engine/synth/aerial) as CSV, with and without a header.
void gpscsv(const fs::path& dir) {
  fl::synth::AerialOptions o;
  o.width = o.height = 200;
  const fl::io::GpsTrack t = fl::synth::gpsTrack(fl::synth::generateAerial(o));
  std::string plain, header = "timestamp;lat;lon;hdop\n";
  int n = 0;
  for (const auto& seg : t.segments)
    for (const fl::io::GpsPoint& p : seg) {
      if (++n > 8) break;
      plain += num(p.lat) + "," + num(p.lon) + "," + (p.time_s ? num(*p.time_s) : "") + "\n";
      header += (p.time_s ? num(*p.time_s) : "") + ";" + num(p.lat) + ";" + num(p.lon) + ";1.2\n";
    }
  fl::fuzz::writeFile(dir / "synth_plain.csv", plain);
  fl::fuzz::writeFile(dir / "synth_header.csv", header);
}

// Lattice constraints and grammar JSON through our own writers (toJson).
void lattice(const fs::path& dir) {
  fl::lattice::LatticeConstraints c;
  c.pinned = {{0, 1, fl::lattice::Dir::Right}};
  c.forbidden = {{1, 2, fl::lattice::Dir::Up}};
  c.added_nodes = {{cv::Point2d(1, 1), cv::Point2d(1, 9), cv::Point2d(7, 9), cv::Point2d(7, 1)}};
  c.deleted_nodes = {3};
  fl::fuzz::writeFile(dir / "written.json", c.toJson().dump());
}

void grammar(const fs::path& dir) {
  std::vector<fl::grammar::Production> d(3);
  d[0] = {"0", fl::grammar::SplitOp::VSplit, 0.25, 0.02};
  d[1] = {"0/1", fl::grammar::SplitOp::HSplit, 0.5, 0.03};
  d[2] = {"0/1/0", fl::grammar::SplitOp::VSplit, 0.6, 0.0};
  const std::string tree = fl::grammar::treeFromDerivation(d).toJson().dump();
  fl::fuzz::writeFile(dir / "written_tree.json", std::string(1, '\0') + tree);
  fl::grammar::ParseConstraints c;
  c.fixed = {d[0]};
  c.leaves = {"0/0"};
  fl::fuzz::writeFile(dir / "written_constraints.json", std::string(1, '\1') + c.toJson().dump());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds OUT\n");
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* t : {"image", "geojson", "gpx", "project", "sequence", "geotiff", "gpscsv",
                        "lattice", "grammar"})
    fs::create_directories(out / t);
  images(out / "image");
  geojson(out / "geojson");
  gpx(out / "gpx");
  project(out / "project");
  sequence(out / "sequence");
  geotiff(out / "geotiff");
  gpscsv(out / "gpscsv");
  lattice(out / "lattice");
  grammar(out / "grammar");
  std::printf("seeds written to %s\n", out.c_str());
  return 0;
}
