#include "engine/aerial/map.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <vector>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal.h>
#include <ogr_spatialref.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/io/json_depth.h"

namespace fs = std::filesystem;

namespace fl::aerial {

namespace {
constexpr double kEarthRadius = 6378137.0;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string readText(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw InputError(p.string(), "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

cv::Point2d WorldTransform::pixelToWorld(const cv::Point2d& px) const {
  return {a * px.x + b * px.y + c, d * px.x + e * px.y + f};
}

cv::Point2d WorldTransform::worldToPixel(const cv::Point2d& w) const {
  const double det = a * e - b * d;
  const double x = w.x - c, y = w.y - f;
  return {(e * x - b * y) / det, (-d * x + a * y) / det};
}

cv::Point2d WorldTransform::worldDirToPixel(const cv::Point2d& dir) const {
  const double det = a * e - b * d;
  return {(e * dir.x - b * dir.y) / det, (-d * dir.x + a * dir.y) / det};
}

double WorldTransform::metresPerPixel() const { return std::sqrt(std::abs(a * e - b * d)); }

std::string WorldTransform::toText() const {
  std::ostringstream ss;
  ss.precision(17);
  ss << a << "\n" << d << "\n" << b << "\n" << e << "\n" << c << "\n" << f << "\n";
  return ss.str();
}

WorldTransform parseWorldFile(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  std::vector<double> v;
  std::string line;
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    try {
      std::size_t used = 0;
      const double x = std::stod(line.substr(first), &used);
      if (!std::isfinite(x)) throw std::invalid_argument("nan");
      v.push_back(x);
    } catch (const std::exception&) {
      throw InputError(where, "line " + std::to_string(lineNo) + ": \"" + line +
                                  "\" is not a number (a world file holds 6 numbers A D B E C F)");
    }
  }
  if (v.size() != 6)
    throw InputError(where, "a world file holds 6 numbers (A D B E C F), found " +
                                std::to_string(v.size()));
  WorldTransform t{v[0], v[1], v[2], v[3], v[4], v[5]};
  if (std::abs(t.a * t.e - t.b * t.d) < 1e-18)
    throw InputError(where, "world transform is singular (pixel size 0)");
  return t;
}

WorldTransform readWorldFile(const fs::path& path) {
  return parseWorldFile(readText(path), path.string());
}

fs::path findWorldFile(const fs::path& image) {
  std::string ext = image.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  std::vector<std::string> exts;
  if (ext.size() >= 3) {
    // .png -> .pgw (first and last letter + w), .pngw.
    exts.push_back(std::string(".") + ext[1] + ext.back() + "w");
    exts.push_back(ext + "w");
  }
  exts.insert(exts.end(), {".wld", ".pgw", ".jgw", ".tfw"});
  for (const auto& e : exts) {
    for (const auto& cand : {fs::path(image).replace_extension(e),
                             fs::path(image.string() + e)}) {
      std::error_code ec;
      if (fs::is_regular_file(cand, ec)) return cand;
      std::string upper = e;
      for (auto& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
      fs::path up = fs::path(image).replace_extension(upper);  // not const: returned by move
      if (fs::is_regular_file(up, ec)) return up;
    }
  }
  return {};
}

cv::Point2d LocalProjection::toMap(double lat, double lon) const {
  const double east = kEarthRadius * (lon - lon0) * kDeg * std::cos(lat0 * kDeg);
  const double north = kEarthRadius * (lat - lat0) * kDeg;
  return {x0 + east, y0 + north};
}

void LocalProjection::toLatLon(const cv::Point2d& p, double& lat, double& lon) const {
  lat = lat0 + (p.y - y0) / kEarthRadius / kDeg;
  lon = lon0 + (p.x - x0) / (kEarthRadius * std::cos(lat0 * kDeg)) / kDeg;
}

LocalProjection readGeoJsonOrigin(const fs::path& path) {
  const std::string where = path.string();
  const std::string text = readText(path);
  io::checkJsonDepth(text, where);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(where, std::string("not valid JSON: ") + e.what());
  }
  LocalProjection p;
  auto num = [&](const nlohmann::json& obj, const char* key, const std::string& field,
                 double& out, bool required) {
    if (!obj.contains(key)) {
      if (required) throw InputError(where, "field \"" + field + "\" is missing");
      return;
    }
    if (!obj[key].is_number()) throw InputError(where, "field \"" + field + "\" is not a number");
    out = obj[key].get<double>();
  };
  if (j.is_object() && j.contains("origin") && j["origin"].is_object()) {
    const auto& o = j["origin"];
    num(o, "lat", "origin.lat", p.lat0, true);
    num(o, "lon", "origin.lon", p.lon0, true);
    num(o, "x", "origin.x", p.x0, false);
    num(o, "y", "origin.y", p.y0, false);
  } else if (j.is_object()) {
    num(j, "origin_lat", "origin_lat", p.lat0, true);
    num(j, "origin_lon", "origin_lon", p.lon0, true);
    num(j, "origin_x", "origin_x", p.x0, false);
    num(j, "origin_y", "origin_y", p.y0, false);
  } else {
    throw InputError(where, "expected a JSON object with an \"origin\"");
  }
  if (std::abs(p.lat0) > 89.0 || std::abs(p.lon0) > 180.0)
    throw InputError(where, "origin lat/lon out of range");
  return p;
}

bool AerialMap::containsWorld(const cv::Point2d& w, double marginPx) const {
  const cv::Point2d px = worldToPixel(w);
  const cv::Size sz = pixelSize();
  return px.x >= -0.5 + marginPx && px.y >= -0.5 + marginPx &&
         px.x <= sz.width - 0.5 - marginPx && px.y <= sz.height - 0.5 - marginPx;
}

cv::Rect2d AerialMap::worldBounds() const {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  const cv::Size sz = pixelSize();
  for (const cv::Point2d px : {cv::Point2d(-0.5, -0.5), cv::Point2d(sz.width - 0.5, -0.5),
                               cv::Point2d(-0.5, sz.height - 0.5),
                               cv::Point2d(sz.width - 0.5, sz.height - 0.5)}) {
    const cv::Point2d w = pixelToWorld(px);
    x0 = std::min(x0, w.x), y0 = std::min(y0, w.y);
    x1 = std::max(x1, w.x), y1 = std::max(y1, w.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

cv::Point2d AerialMap::gpsToMap(double lat, double lon) const {
  if (projection) return projection->toMap(lat, lon);
  if (crs_transform) return crs_transform->fromWgs84(lat, lon);
  throw InputError(source.string(),
                   "the map has no CRS (no .prj, no GeoTIFF CRS) and no geo.json origin: GPS "
                   "(WGS84) cannot be placed on it");
}

void AerialMap::mapToGps(const cv::Point2d& p, double& lat, double& lon) const {
  if (projection) return projection->toLatLon(p, lat, lon);
  if (crs_transform) return crs_transform->toWgs84(p, lat, lon);
  throw InputError(source.string(),
                   "the map has no CRS and no geo.json origin to convert its metres to WGS84");
}

// --- PROJ through OGR ----------------------------------------------------------------------

struct CrsTransform::Impl {
  OGRSpatialReference wgs84, crs;
  std::unique_ptr<OGRCoordinateTransformation> forward, inverse;
  std::mutex mutex;  // PROJ objects are not reentrant
};

CrsTransform::CrsTransform(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CrsTransform::~CrsTransform() = default;

std::shared_ptr<const CrsTransform> CrsTransform::create(const std::string& text,
                                                         const std::string& where) {
  auto impl = std::make_unique<Impl>();
  impl->wgs84.SetWellKnownGeogCS("WGS84");
  impl->wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);  // x = lon, y = lat
  CPLPushErrorHandler(CPLQuietErrorHandler);
  const OGRErr err = impl->crs.SetFromUserInput(text.c_str());
  CPLPopErrorHandler();
  if (err != OGRERR_NONE)
    throw InputError(where, "the CRS \"" + text.substr(0, 80) + "\" is not understood by PROJ");
  impl->crs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  impl->forward.reset(OGRCreateCoordinateTransformation(&impl->wgs84, &impl->crs));
  impl->inverse.reset(OGRCreateCoordinateTransformation(&impl->crs, &impl->wgs84));
  if (!impl->forward || !impl->inverse)
    throw InputError(where, "PROJ has no transformation between WGS84 and the map's CRS");
  return std::shared_ptr<const CrsTransform>(new CrsTransform(std::move(impl)));
}

bool CrsTransform::isGeographic() const { return impl_->crs.IsGeographic() != 0; }

std::string CrsTransform::name() const {
  const char* n = impl_->crs.GetName();
  return n ? n : "";
}

cv::Point2d CrsTransform::fromWgs84(double lat, double lon) const {
  double x = lon, y = lat;
  std::lock_guard lock(impl_->mutex);
  if (!impl_->forward->Transform(1, &x, &y))
    throw InputError("GPS", "PROJ cannot transform lat " + std::to_string(lat) + ", lon " +
                                std::to_string(lon) + " into the map's CRS");
  return {x, y};
}

void CrsTransform::toWgs84(const cv::Point2d& p, double& lat, double& lon) const {
  double x = p.x, y = p.y;
  std::lock_guard lock(impl_->mutex);
  if (!impl_->inverse->Transform(1, &x, &y))
    throw InputError("map", "PROJ cannot transform a map point to WGS84");
  lon = x;
  lat = y;
}

// --- rasters through GDAL -------------------------------------------------------------------

void MapLoadOptions::Check() const {
  require(max_pixels >= 1, "max_pixels", "must be >= 1");
  require(std::isfinite(target_metres_per_pixel) && target_metres_per_pixel >= 0,
          "target_metres_per_pixel", "must be >= 0 m/px");
}

namespace {

struct DatasetCloser {
  void operator()(void* ds) const {
    if (ds) GDALClose(static_cast<GDALDatasetH>(ds));
  }
};
using Dataset = std::unique_ptr<void, DatasetCloser>;

Dataset openRaster(const fs::path& image) {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
  std::error_code ec;
  if (!fs::is_regular_file(image, ec)) throw InputError(image.string(), "no such file");
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
  Dataset ds(GDALOpen(image.string().c_str(), GA_ReadOnly));
  const std::string msg = CPLGetLastErrorMsg();
  CPLPopErrorHandler();
  if (!ds)
    throw InputError(image.string(), "not a readable raster image" +
                                         (msg.empty() ? std::string() : " (GDAL: " + msg + ")"));
  if (GDALGetRasterCount(static_cast<GDALDatasetH>(ds.get())) < 1)
    throw InputError(image.string(), "the raster has no bands");
  return ds;
}

// The 2 % and 98 % percentiles of a band (over the whole band, from GDAL's approximate
// histogram, so every window of a map gets the same stretch; the nodata value is left out).
// False when the band is constant or GDAL cannot give a histogram.
bool percentileRange(GDALRasterBandH band, double lowQ, double highQ, double& lo, double& hi) {
  double mm[2] = {0.0, 0.0};
  if (GDALComputeRasterMinMax(band, TRUE, mm) != CE_None || !(mm[1] > mm[0])) return false;
  constexpr int kBuckets = 4096;
  std::vector<GUIntBig> hist(kBuckets, 0);
  const double w = (mm[1] - mm[0]) / kBuckets;
  if (GDALGetRasterHistogramEx(band, mm[0], mm[1] + 1e-9 * (mm[1] - mm[0]), kBuckets,
                               hist.data(), FALSE, TRUE, GDALDummyProgress, nullptr) != CE_None)
    return false;
  int hasNodata = 0;
  const double nodata = GDALGetRasterNoDataValue(band, &hasNodata);
  if (hasNodata && nodata >= mm[0] && nodata <= mm[1])
    hist[static_cast<std::size_t>(std::min(kBuckets - 1.0, std::floor((nodata - mm[0]) / w)))] = 0;
  double total = 0.0;
  for (const auto h : hist) total += static_cast<double>(h);
  if (!(total > 0)) return false;
  double acc = 0.0;
  int b = 0;
  for (; b < kBuckets - 1 && acc + static_cast<double>(hist[static_cast<std::size_t>(b)]) < lowQ * total; ++b)
    acc += static_cast<double>(hist[static_cast<std::size_t>(b)]);
  lo = mm[0] + b * w;
  for (; b < kBuckets - 1 && acc + static_cast<double>(hist[static_cast<std::size_t>(b)]) < highQ * total; ++b)
    acc += static_cast<double>(hist[static_cast<std::size_t>(b)]);
  hi = mm[0] + (b + 1) * w;
  return hi > lo;
}

// Window `win` of the file into a w×h BGR image (GDAL resamples / uses overviews when smaller).
// Bands that are not 8-bit (11-bit pan or multispectral in uint16, float) are stretched per
// band from its 2–98 % percentiles to 0..255 (a few hot or black pixels no longer squash the
// rest); a constant band falls back to its min..max.
// What GDAL allocates on our behalf while it reads is sized by the file's own layout, not by
// our output: one strip or tile goes into its block cache whole, and a decimating read
// (RasterIOResampled) works through source chunks of at least one block, in a working type of
// up to 8 bytes a sample. A header may claim any layout (the GeoTIFF fuzz target found a
// 704662861 x 1 px strip, a 2.1 GB allocation, in a 2 kB file), so the block is checked against
// this budget before GDAL reads a pixel. Real GeoTIFFs use tiles of 256-1024 px or strips of
// a few rows: 8 Mpx blocks are far above them.
constexpr std::int64_t kMaxGdalBlockBytes = std::int64_t{64} << 20;

void checkBlockLayout(GDALDatasetH ds, const std::string& where) {
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  int bx = 0, by = 0;
  GDALGetBlockSize(band, &bx, &by);
  const std::int64_t bands = GDALGetRasterCount(ds);
  const std::int64_t elem = std::max(1, GDALGetDataTypeSizeBytes(GDALGetRasterDataType(band)));
  const char* il = GDALGetMetadataItem(ds, "INTERLEAVE", "IMAGE_STRUCTURE");
  const bool pixelInterleaved = il != nullptr && std::strcmp(il, "PIXEL") == 0;
  const std::int64_t perPixel = std::max<std::int64_t>(8, elem * (pixelInterleaved ? bands : 1));
  const std::int64_t block = std::int64_t{std::max(bx, 1)} * std::max(by, 1) * perPixel;
  if (block > kMaxGdalBlockBytes) {
    std::ostringstream ss;
    ss << "the file stores its pixels in blocks (strips or tiles) of " << bx << " x " << by
       << " px; reading one would take " << ((block + (1 << 20) - 1) >> 20) << " MB at once, more than the "
       << (kMaxGdalBlockBytes >> 20) << " MB budget; re-save it tiled (gdal_translate -co TILED=YES)";
    throw InputError(where, ss.str());
  }
}

cv::Mat readRaster(GDALDatasetH ds, const cv::Rect& win, cv::Size out, const std::string& where) {
  const int bands = GDALGetRasterCount(ds);
  int map[3] = {3, 2, 1};  // B, G, R from bands 3, 2, 1
  if (bands < 3) map[0] = map[1] = map[2] = 1;  // gray (or gray + alpha)
  const bool byte = GDALGetRasterDataType(GDALGetRasterBand(ds, 1)) == GDT_Byte;
  checkBlockLayout(ds, where);
  cv::Mat buf(out, byte ? CV_8UC3 : CV_32FC3);
  GDALRasterIOExtraArg extra;
  INIT_RASTERIO_EXTRA_ARG(extra);
  extra.eResampleAlg = (out.width < win.width) ? GRIORA_Average : GRIORA_NearestNeighbour;
  CPLPushErrorHandler(CPLQuietErrorHandler);
  const int elem = byte ? 1 : 4;
  const CPLErr err = GDALDatasetRasterIOEx(ds, GF_Read, win.x, win.y, win.width, win.height,
                                           buf.data, out.width, out.height,
                                           byte ? GDT_Byte : GDT_Float32, 3, map, 3 * elem,
                                           static_cast<GSpacing>(buf.step[0]), elem, &extra);
  const std::string msg = CPLGetLastErrorMsg();
  double lo[3] = {0, 0, 0}, hi[3] = {255, 255, 255};
  if (!byte && err == CE_None)
    for (int c = 0; c < 3; ++c) {
      GDALRasterBandH band = GDALGetRasterBand(ds, map[c]);
      if (!percentileRange(band, 0.02, 0.98, lo[c], hi[c])) {
        double mm[2] = {0.0, 255.0};
        GDALComputeRasterMinMax(band, TRUE, mm);
        lo[c] = mm[0], hi[c] = mm[1] > mm[0] ? mm[1] : mm[0] + 1.0;
      }
    }
  CPLPopErrorHandler();
  if (err != CE_None) throw InputError(where, "cannot read the pixels (GDAL: " + msg + ")");
  if (byte) return buf;
  std::vector<cv::Mat> ch;
  cv::split(buf, ch);
  for (int c = 0; c < 3; ++c) {
    const double range = hi[c] - lo[c];
    ch[static_cast<std::size_t>(c)].convertTo(ch[static_cast<std::size_t>(c)], CV_8U,
                                              255.0 / range, -255.0 * lo[c] / range);
  }
  cv::Mat bgr;
  cv::merge(ch, bgr);
  return bgr;
}

// A georeference the rest of facadelab can compute with: six finite numbers, a finite non-zero
// pixel area, and finite world coordinates at the four image corners. GDAL hands back whatever
// the GeoTIFF tags (ModelPixelScale x ModelTiepoint, or ModelTransformation) multiply out to, so
// a malformed file gives an infinite or NaN origin here (found by the GeoTIFF fuzz target:
// pixel scale ~1e306 times a tie point ~1e306); a world file's six finite numbers can still
// overflow in the determinant or at the far corner. `what` names the source in the message.
void checkGeoreference(const WorldTransform& t, cv::Size size, const std::string& where,
                       const std::string& what) {
  const double v[6] = {t.a, t.d, t.b, t.e, t.c, t.f};
  const char* names[6] = {"A (x pixel size)", "D (rotation)", "B (rotation)",
                          "E (y pixel size)", "C (x origin)", "F (y origin)"};
  for (int i = 0; i < 6; ++i)
    if (!std::isfinite(v[i])) {
      std::ostringstream ss;
      ss << what << " has a non-finite " << names[i] << " (" << v[i] << ")";
      throw InputError(where, ss.str());
    }
  const double det = t.a * t.e - t.b * t.d;
  if (!std::isfinite(det))
    throw InputError(where, what + " has a pixel size too large to compute with");
  if (std::abs(det) < 1e-24) throw InputError(where, what + " is singular (pixel size 0)");
  for (const cv::Point2d px : {cv::Point2d(0, 0), cv::Point2d(size.width, 0),
                               cv::Point2d(0, size.height), cv::Point2d(size.width, size.height)}) {
    const cv::Point2d w = t.pixelToWorld(px);
    if (!std::isfinite(w.x) || !std::isfinite(w.y)) {
      std::ostringstream ss;
      ss << what << " puts the image corner (" << px.x << ", " << px.y
         << ") at a non-finite world position";
      throw InputError(where, ss.str());
    }
  }
}

bool isTiff(const fs::path& p) {
  std::string ext = p.extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext == ".tif" || ext == ".tiff";
}

AerialMap loadMap(const fs::path& image, bool pixels, const MapLoadOptions& options) {
  options.Check();
  AerialMap map;
  map.source = image;
  const std::string where = image.string();
  Dataset dsHolder = openRaster(image);
  auto* ds = static_cast<GDALDatasetH>(dsHolder.get());
  map.size = {GDALGetRasterXSize(ds), GDALGetRasterYSize(ds)};

  // Georeference: a world file beside the image, else the raster's own (GeoTIFF tags).
  const fs::path wf = findWorldFile(image);
  double gt[6] = {0, 1, 0, 0, 0, 1};
  const bool hasGt = GDALGetGeoTransform(ds, gt) == CE_None &&
                     !(gt[0] == 0 && gt[1] == 1 && gt[2] == 0 && gt[3] == 0 && gt[4] == 0 &&
                       std::abs(gt[5]) == 1);
  if (!wf.empty()) {
    map.transform = readWorldFile(wf);
    checkGeoreference(map.transform, map.size, where, "the world file " + wf.filename().string());
  } else if (hasGt) {
    // GDAL's geotransform is pixel-corner based; ours is pixel-centre based.
    map.transform = {gt[1], gt[4], gt[2], gt[5], gt[0] + 0.5 * gt[1] + 0.5 * gt[2],
                     gt[3] + 0.5 * gt[4] + 0.5 * gt[5]};
    checkGeoreference(map.transform, map.size, where,
                      "the GeoTIFF's geotransform (ModelPixelScale/ModelTiepoint/"
                      "ModelTransformation tags)");
  } else {
    throw InputError(where,
                     "no world file (.pgw/.jgw/.wld/.tfw) beside the image and no GeoTIFF "
                     "georeference — the map is not georeferenced");
  }
  std::error_code ec;
  for (const fs::path& prj : {fs::path(image).replace_extension(".prj"),
                             image.parent_path() / "crs.txt"}) {
    if (fs::is_regular_file(prj, ec)) {
      map.crs = readText(prj);
      while (!map.crs.empty() && std::isspace(static_cast<unsigned char>(map.crs.back())))
        map.crs.pop_back();
      break;
    }
  }
  if (map.crs.empty()) {
    const char* wkt = GDALGetProjectionRef(ds);
    if (wkt && *wkt) map.crs = wkt;
  }
  const fs::path geo = image.parent_path() / "geo.json";
  if (fs::is_regular_file(geo, ec)) map.projection = readGeoJsonOrigin(geo);
  if (!map.crs.empty() && !map.projection) {
    map.crs_transform = CrsTransform::create(map.crs, where);
    if (map.crs_transform->isGeographic()) {
      // Degrees are not metres: work in a local tangent plane about the map centre (§3.2.1's
      // dynamics and the planner's distances are metric). Equirectangular is affine in
      // lon/lat, so the world transform stays affine.
      const cv::Point2d centre = map.transform.pixelToWorld(
          {0.5 * (map.size.width - 1), 0.5 * (map.size.height - 1)});  // (lon, lat)
      LocalProjection lp;
      lp.lon0 = centre.x;
      lp.lat0 = centre.y;
      if (std::abs(lp.lat0) > 89.0)
        throw InputError(where, "a geographic map this close to a pole is not supported");
      // The raster's outer edges (pixel centres are integers, so the edges sit at -0.5 and
      // size - 0.5): a whole-world map reaches exactly lat +-90.
      const double w = map.size.width - 0.5, h = map.size.height - 0.5;
      for (const cv::Point2d px : {cv::Point2d(-0.5, -0.5), cv::Point2d(w, -0.5),
                                   cv::Point2d(-0.5, h), cv::Point2d(w, h)}) {
        const cv::Point2d ll = map.transform.pixelToWorld(px);
        if (std::abs(ll.y) > 90.0 + 1e-9 || std::abs(ll.x) > 540.0) {
          std::ostringstream ss;
          ss << "the map's CRS is geographic but its corner (" << px.x << ", " << px.y
             << ") lies at lon " << ll.x << ", lat " << ll.y << ": not a lon/lat position";
          throw InputError(where, ss.str());
        }
      }
      const double kx = kEarthRadius * kDeg * std::cos(lp.lat0 * kDeg), ky = kEarthRadius * kDeg;
      WorldTransform& t = map.transform;
      t = {kx * t.a, ky * t.d, kx * t.b, ky * t.e, kx * (t.c - lp.lon0), ky * (t.f - lp.lat0)};
      map.projection = lp;
      map.crs_transform.reset();
      map.local_frame = true;
    }
  }
  if (!pixels) return map;

  // The decimated raster keeps at least 1 px a side (`out` below), so count it that way: a
  // 1 x 10^9 strip must be decimated along its length too (found reading the GeoTIFF fuzz target).
  int k = 1;
  while (std::max<std::int64_t>(1, map.size.width / k) *
             std::max<std::int64_t>(1, map.size.height / k) >
         options.max_pixels)
    ++k;
  if (options.target_metres_per_pixel > 0) {
    // A fine orthophoto for a tool that works at a coarser resolution (the tracer, §3.2.5).
    const double r = options.target_metres_per_pixel / map.transform.metresPerPixel();
    const std::int64_t side = std::max(map.size.width, map.size.height);
    k = std::max<int>(k, static_cast<int>(std::clamp<double>(std::round(r), 1.0, static_cast<double>(side))));
  }
  if (k == 1 && !isTiff(image)) {
    map.image = io::loadImage(image);  // PNG/JPEG as the rest of facadelab reads them
  } else {
    const cv::Size out(std::max(1, map.size.width / k), std::max(1, map.size.height / k));
    map.image = readRaster(ds, cv::Rect(0, 0, map.size.width, map.size.height), out, where);
    if (k > 1) {
      // Decimated pixel centre i sits at file pixel-centre coordinate (i + 0.5)·k − 0.5.
      const double kx = static_cast<double>(map.size.width) / out.width;
      const double ky = static_cast<double>(map.size.height) / out.height;
      WorldTransform& t = map.transform;
      const double c = t.c + t.a * (0.5 * kx - 0.5) + t.b * (0.5 * ky - 0.5);
      const double f = t.f + t.d * (0.5 * kx - 0.5) + t.e * (0.5 * ky - 0.5);
      t = {t.a * kx, t.d * kx, t.b * ky, t.e * ky, c, f};
    }
  }
  map.size = map.image.size();
  map.decimation = k;
  return map;
}

}  // namespace

AerialMap loadAerialMap(const fs::path& image, const MapLoadOptions& options) {
  return loadMap(image, true, options);
}
AerialMap readAerialMapInfo(const fs::path& image) { return loadMap(image, false, {}); }

cv::Mat readMapWindow(const fs::path& image, const cv::Rect& window, int decimation) {
  require(decimation >= 1, "decimation", "must be >= 1");
  Dataset ds = openRaster(image);
  auto* h = static_cast<GDALDatasetH>(ds.get());
  const cv::Rect win = window & cv::Rect(0, 0, GDALGetRasterXSize(h), GDALGetRasterYSize(h));
  if (win.empty())
    throw InputError(image.string(), "the window lies outside the raster");
  const cv::Size out(std::max(1, win.width / decimation), std::max(1, win.height / decimation));
  return readRaster(h, win, out, image.string());
}

namespace {
template <class F>
void forEachVertex(io::FeatureCollection& fc, F&& f) {
  for (auto& feat : fc.features) {
    for (auto& poly : feat.polygons)
      for (auto& p : poly.points) f(p);
    for (auto& line : feat.lines)
      for (auto& p : line) f(p);
  }
}
}  // namespace

bool isLonLat(const io::FeatureCollection& fc) {
  if (!fc.crs.empty()) {
    std::string u = fc.crs;
    for (auto& ch : u) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    if (u.find("CRS84") != std::string::npos || u == "EPSG:4326" ||
        u.find("EPSG::4326") != std::string::npos)
      return true;
    OGRSpatialReference srs;
    CPLPushErrorHandler(CPLQuietErrorHandler);
    const bool ok = srs.SetFromUserInput(fc.crs.c_str()) == OGRERR_NONE;
    CPLPopErrorHandler();
    return ok && srs.IsGeographic();
  }
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  bool any = false;
  forEachVertex(const_cast<io::FeatureCollection&>(fc), [&](const cv::Point2d& p) {
    any = true;
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  });
  return any && x0 >= -180 && x1 <= 180 && y0 >= -90 && y1 <= 90 && x1 - x0 < 0.5 &&
         y1 - y0 < 0.5;
}

bool featuresToMapMetres(io::FeatureCollection& fc, const AerialMap& map, const std::string& where) {
  if (!isLonLat(fc)) return false;
  if (!map.projection && !map.crs_transform)
    throw InputError(where, "the features are in lon/lat but the map (" + map.source.string() +
                                ") has no CRS or geo.json origin to place them on");
  forEachVertex(fc, [&](cv::Point2d& p) { p = map.gpsToMap(p.y, p.x); });
  fc.crs = map.local_frame ? std::string() : map.crs;
  return true;
}

std::optional<LocalProjection> featuresToLocalMetres(io::FeatureCollection& fc) {
  if (!isLonLat(fc)) return std::nullopt;
  double sx = 0, sy = 0;
  std::size_t n = 0;
  forEachVertex(fc, [&](const cv::Point2d& p) { sx += p.x, sy += p.y, ++n; });
  LocalProjection lp;
  lp.lon0 = sx / static_cast<double>(n);
  lp.lat0 = sy / static_cast<double>(n);
  forEachVertex(fc, [&](cv::Point2d& p) { p = lp.toMap(p.y, p.x); });
  fc.crs.clear();
  return lp;
}

}  // namespace fl::aerial
