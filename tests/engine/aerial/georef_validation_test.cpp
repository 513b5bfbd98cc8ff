// A georeference the engine cannot compute with is refused with a clear error, never a crash:
// non-finite GeoTIFF geotransforms (the fuzz_geotiff finding), world files whose pixel area
// overflows, and "geographic" maps whose corners are not lon/lat positions.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>
#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "tests/engine/aerial/aerial_test_util.h"
#include "tests/engine/test_util.h"

namespace {

namespace fs = std::filesystem;
using namespace fl::aerial;

using fl::test::TempDir;

// The message of the fl::InputError that `f` throws ("" and a test failure when it does not).
template <class F>
std::string inputError(F&& f) {
  return fl::test::errorOf<fl::InputError>(std::forward<F>(f));
}

void writeGray(const fs::path& p, int w, int h, const double gt[6], const char* crs) {
  GDALAllRegister();
  GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.string().c_str(), w, h, 1,
                               GDT_Byte, nullptr);
  ASSERT_NE(ds, nullptr);
  ASSERT_EQ(GDALSetGeoTransform(ds, const_cast<double*>(gt)), CE_None);
  if (crs) fl::aerial::test::setEpsg(ds, crs);
  std::vector<unsigned char> px(static_cast<std::size_t>(w) * h, 90);
  ASSERT_EQ(GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, w, h, px.data(), w, h,
                         GDT_Byte, 0, 0),
            CE_None);
  GDALClose(ds);
}

bool has(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }

// A fuzz finding kept under tests/fuzz/regressions/geotiff/, copied into `dir` as map.tif (no
// world file or geo.json beside it, as the fuzz target writes it).
fs::path regressionInput(const TempDir& dir, const char* name) {
  const fs::path input = fs::path(FACADELAB_SOURCE_DIR) / "tests/fuzz/regressions/geotiff" / name;
  EXPECT_TRUE(fs::is_regular_file(input)) << input;
  const fs::path file = dir / "map.tif";
  fs::copy_file(input, file);
  return file;
}

// The input fuzz_geotiff aborted on (CI fuzz stage, 2026-12-18): ModelPixelScale ~1.4e306 times a
// ModelTiepoint raster coordinate ~1.4e306 gives GDAL an infinite x origin, which the loader used
// to accept. Both public entry points now refuse it, naming the file and the bad value.
TEST(Georef, NonFiniteGeoreferenceIsAClearError) {
  TempDir dir;
  const fs::path file = regressionInput(dir, "nonfinite_origin_huge_scale_times_tiepoint.tif");
  for (const std::string& msg : {inputError([&] { readAerialMapInfo(file); }),
                                inputError([&] { loadAerialMap(file); })}) {
    EXPECT_TRUE(has(msg, "map.tif")) << msg;
    EXPECT_TRUE(has(msg, "GeoTIFF's geotransform")) << msg;
    EXPECT_TRUE(has(msg, "non-finite")) << msg;
    EXPECT_TRUE(has(msg, "x origin")) << msg;
  }

  // The same through our own writer: an origin of 1e308 plus half a pixel of 1e308 overflows.
  const double huge = std::numeric_limits<double>::max();
  const double gtInf[6] = {huge, huge, 0.0, 0.0, 0.0, -1.0};
  writeGray(dir / "inf.tif", 8, 8, gtInf, nullptr);
  const std::string inf = inputError([&] { loadAerialMap(dir / "inf.tif"); });
  EXPECT_TRUE(has(inf, "non-finite C (x origin)")) << inf;

  // Finite numbers whose pixel area overflows, and whose far corner overflows.
  const double gtDet[6] = {0.0, 1e200, 0.0, 0.0, 0.0, -1e200};
  writeGray(dir / "det.tif", 8, 8, gtDet, nullptr);
  const std::string det = inputError([&] { readAerialMapInfo(dir / "det.tif"); });
  EXPECT_TRUE(has(det, "pixel size too large")) << det;
  const double gtCorner[6] = {1.7e308, 1e307, 0.0, 0.0, 0.0, -1.0};
  writeGray(dir / "corner.tif", 64, 8, gtCorner, nullptr);
  const std::string corner = inputError([&] { readAerialMapInfo(dir / "corner.tif"); });
  EXPECT_TRUE(has(corner, "image corner")) << corner;

  // A world file: six finite numbers, but 1e200 x 1e200 m pixels.
  fl::io::writeImage(dir / "wf.png", cv::Mat(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ofstream(dir / "wf.pgw") << "1e200\n0\n0\n-1e200\n0\n0\n";
  const std::string wf = inputError([&] { loadAerialMap(dir / "wf.png"); });
  EXPECT_TRUE(has(wf, "world file wf.pgw")) << wf;
  EXPECT_TRUE(has(wf, "too large")) << wf;

  // A sane map next to them still loads (the checks refuse only the broken ones).
  const double gtOk[6] = {500000.0, 0.5, 0.0, 4760000.0, 0.0, -0.5};
  writeGray(dir / "ok.tif", 8, 8, gtOk, "EPSG:32617");
  EXPECT_NEAR(loadAerialMap(dir / "ok.tif").metresPerPixel(), 0.5, 1e-12);
}

// A map whose CRS is lon/lat must lie on the globe; a whole-world map (edges at exactly +-90)
// is fine, one whose south edge is at lat -100 is refused.
TEST(Georef, GeographicMapOffTheGlobeIsAClearError) {
  TempDir dir;
  const double gtWorld[6] = {-180.0, 1.0, 0.0, 90.0, 0.0, -1.0};  // 360 x 180 px, whole world
  writeGray(dir / "world.tif", 360, 180, gtWorld, "EPSG:4326");
  EXPECT_NO_THROW(readAerialMapInfo(dir / "world.tif"));
  const double gtOff[6] = {10.0, 1.0, 0.0, 60.0, 0.0, -1.0};  // lat 60 .. -100
  writeGray(dir / "off.tif", 20, 160, gtOff, "EPSG:4326");
  const std::string msg = inputError([&] { readAerialMapInfo(dir / "off.tif"); });
  EXPECT_TRUE(has(msg, "not a lon/lat position")) << msg;
  EXPECT_TRUE(has(msg, "lat -100")) << msg;
}

}  // namespace

// A header may claim any pixel layout: the fuzz target found a 2 kB GeoTIFF whose single strip
// is 704662861 x 1 px, so GDAL's decimating read asked for one 2.1 GB buffer. The loader checks
// the block against its budget before GDAL reads a pixel and says how to re-save the file; the
// cheap header read (the editor's first look at a map) still works.
TEST(Georef, OversizedStripIsAClearErrorBeforeGdalAllocates) {
  TempDir dir;
  const fs::path file = regressionInput(dir, "strip_704662861x1_px_2GB_block.tif");
  MapLoadOptions small;
  small.max_pixels = 1 << 16;
  const std::string msg = inputError([&] { loadAerialMap(file, small); });
  EXPECT_TRUE(has(msg, "map.tif")) << msg;
  EXPECT_TRUE(has(msg, "704662861 x 1 px")) << msg;
  EXPECT_TRUE(has(msg, "TILED=YES")) << msg;

  // Our own writer: one 4096 x 4096 tile (16 Mpx, 128 MB in the 8-byte working type) is
  // refused; the same pixels in GDAL's default strips load. (A single *strip* that large is
  // fine: GDAL reads it a line at a time and reports 1-line blocks.)
  GDALAllRegister();
  const double gt[6] = {500000.0, 0.5, 0.0, 4760000.0, 0.0, -0.5};
  for (const bool oneTile : {true, false}) {
    const fs::path p = dir / (oneTile ? "one_tile.tif" : "strips.tif");
    char tiled[] = "TILED=YES", bx[] = "BLOCKXSIZE=4096", by[] = "BLOCKYSIZE=4096";
    char deflate[] = "COMPRESS=DEFLATE";
    char* opts[] = {deflate, oneTile ? tiled : nullptr, bx, by, nullptr};
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GTiff"), p.string().c_str(), 4096, 4096,
                                 1, GDT_Byte, opts);
    ASSERT_NE(ds, nullptr);
    ASSERT_EQ(GDALSetGeoTransform(ds, const_cast<double*>(gt)), CE_None);
    GDALClose(ds);
    if (oneTile) {
      const std::string big = inputError([&] { loadAerialMap(p, small); });
      EXPECT_TRUE(has(big, "4096 x 4096 px")) << big;
    } else {
      EXPECT_EQ(loadAerialMap(p, small).decimation, 16);
    }
  }
}
