#include "engine/synth/aerial.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "engine/aerial/map.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/synth/render.h"

namespace fl::synth {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr int kSuper = 2;  // supersampled drawing
// Map placement (pixel centre of the top-left pixel): a spot in UTM zone 17N (western
// Pennsylvania, ~40.85 N 79.45 W).
constexpr double kEastingTopLeft = 631000.5;
constexpr double kNorthingTopLeft = 4522999.5;
constexpr double kStartTime = 1780315200.0;  // 2026-06-01T12:00:00Z

constexpr const char* kUtm17nWkt =
    "PROJCS[\"WGS 84 / UTM zone 17N\",GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\",SPHEROID[\"WGS "
    "84\",6378137,298.257223563]],PRIMEM[\"Greenwich\",0],UNIT[\"degree\",0.0174532925199433]],"
    "PROJECTION[\"Transverse_Mercator\"],PARAMETER[\"latitude_of_origin\",0],PARAMETER["
    "\"central_meridian\",-81],PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\","
    "500000],PARAMETER[\"false_northing\",0],UNIT[\"metre\",1],AUTHORITY[\"EPSG\",\"32617\"]]";

using Polyline = std::vector<cv::Point2d>;

// Point -> 2x canvas fixed-point coordinates (pixel centres at integers at 1x).
constexpr int kShift = 4;
cv::Point fx(const cv::Point2d& p) {
  const double s = kSuper * (1 << kShift);
  return {static_cast<int>(std::lround((p.x + 0.5) * s - 0.5 * (1 << kShift))),
          static_cast<int>(std::lround((p.y + 0.5) * s - 0.5 * (1 << kShift)))};
}

void drawPolyline(cv::Mat& img, const Polyline& line, double width, const cv::Scalar& color) {
  std::vector<cv::Point> pts;
  for (const auto& p : line) pts.push_back(fx(p));
  const int t = std::max(1, static_cast<int>(std::lround(width * kSuper)));
  cv::polylines(img, std::vector<std::vector<cv::Point>>{pts}, false, color, t, cv::LINE_8, kShift);
  // Round joins/caps (polylines draws them for thick lines already, but keep ends clean).
}

void fillPoly(cv::Mat& img, const std::vector<cv::Point2d>& poly, const cv::Scalar& color) {
  std::vector<cv::Point> pts;
  pts.reserve(poly.size());
  for (const auto& p : poly) pts.push_back(fx(p));
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{pts}, color, cv::LINE_8, kShift);
}

Polyline sampleLine(cv::Point2d a, cv::Point2d b, double step) {
  const int n = std::max(1, static_cast<int>(std::ceil(cv::norm(b - a) / step)));
  Polyline out;
  for (int i = 0; i <= n; ++i) out.push_back(a + (b - a) * (static_cast<double>(i) / n));
  return out;
}

Polyline sampleBezier(cv::Point2d a, cv::Point2d c, cv::Point2d b, double step) {
  const double len = cv::norm(c - a) + cv::norm(b - c);
  const int n = std::max(2, static_cast<int>(std::ceil(len / step)));
  Polyline out;
  for (int i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;
    out.push_back(a * ((1 - t) * (1 - t)) + c * (2 * (1 - t) * t) + b * (t * t));
  }
  return out;
}

// Part of a polyline between the points nearest to `from` and `to` (in travel order).
Polyline subPath(const Polyline& line, const cv::Point2d& from, const cv::Point2d& to) {
  auto nearest = [&](const cv::Point2d& p) {
    std::size_t best = 0;
    double bd = 1e300;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const double d = cv::norm(line[i] - p);
      if (d < bd) bd = d, best = i;
    }
    return best;
  };
  const std::size_t i = nearest(from), j = nearest(to);
  Polyline out;
  if (i <= j) {
    for (std::size_t k = i; k <= j; ++k) out.push_back(line[k]);
  } else {
    for (std::size_t k = i + 1; k-- > j;) out.push_back(line[k]);
  }
  return out;
}

// Resamples a path at equal arc-length spacing.
Polyline resample(const Polyline& path, double spacing) {
  Polyline out;
  if (path.empty()) return out;
  out.push_back(path.front());
  double carry = 0.0;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const cv::Point2d a = path[i - 1], b = path[i];
    const double len = cv::norm(b - a);
    double s = spacing - carry;
    while (s <= len) {
      out.push_back(a + (b - a) * (s / len));
      s += spacing;
    }
    carry = len - (s - spacing);
  }
  return out;
}

// Footprint outline in pixel coordinates around (0,0), before rotation.
std::vector<cv::Point2d> shapeOutline(const std::string& shape, double w, double h, Rng& rng) {
  if (shape == "L") {
    const double cw = w * rng.uniform(0.4, 0.6), ch = h * rng.uniform(0.4, 0.6);
    return {{-w / 2, -h / 2}, {w / 2, -h / 2}, {w / 2, -h / 2 + ch}, {-w / 2 + cw, -h / 2 + ch},
            {-w / 2 + cw, h / 2}, {-w / 2, h / 2}};
  }
  if (shape == "U") {
    const double nw = w * rng.uniform(0.3, 0.45), nh = h * rng.uniform(0.35, 0.6);
    return {{-w / 2, -h / 2}, {-nw / 2, -h / 2}, {-nw / 2, -h / 2 + nh}, {nw / 2, -h / 2 + nh},
            {nw / 2, -h / 2}, {w / 2, -h / 2}, {w / 2, h / 2}, {-w / 2, h / 2}};
  }
  return {{-w / 2, -h / 2}, {w / 2, -h / 2}, {w / 2, h / 2}, {-w / 2, h / 2}};
}

void addNoise(cv::Mat& img, const cv::Mat& mask, double cell, double amount, std::uint64_t seed) {
  const cv::Mat n = valueNoise(img.size(), cell, 3, seed);
  for (int y = 0; y < img.rows; ++y) {
    auto* p = img.ptr<cv::Vec3f>(y);
    const float* q = n.ptr<float>(y);
    const auto* m = mask.empty() ? nullptr : mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < img.cols; ++x)
      if (!m || m[x]) p[x] *= 1.0f + static_cast<float>(amount) * q[x];
  }
}

}  // namespace

void AerialOptions::Check() const {
  require(width >= 200 && width <= 4000, "width", "must be in [200, 4000]");
  require(height >= 200 && height <= 4000, "height", "must be in [200, 4000]");
  require(metres_per_pixel >= 0.25 && metres_per_pixel <= 4, "metres_per_pixel",
          "must be in [0.25, 4]");
  require(gps_sigma >= 0 && gps_sigma <= 100, "gps_sigma", "must be in [0, 100] metres");
  require(gps_correlation >= 0 && gps_correlation < 1, "gps_correlation", "must be in [0, 1)");
  require(gps_outliers >= 0 && gps_outliers <= 50, "gps_outliers", "must be in [0, 50]");
  require(outage_s >= 0 && outage_s <= 120, "outage_s", "must be in [0, 120] seconds");
  require(speed > 0.5 && speed <= 40, "speed", "must be in (0.5, 40] m/s");
  if (gps_model == GpsNoiseModel::Measured) {
    require(measured_noise.model == GpsNoiseModel::Measured, "measured_noise",
            "the measured GPS model needs measured noise parameters");
    measured_noise.Check();
  }
}

cv::Point2d AerialScene::pixelToMap(const cv::Point2d& px) const {
  return {world[0] * px.x + world[2] * px.y + world[4], world[1] * px.x + world[3] * px.y + world[5]};
}

cv::Point2d AerialScene::mapToPixel(const cv::Point2d& m) const {
  const double det = world[0] * world[3] - world[2] * world[1];
  const double dx = m.x - world[4], dy = m.y - world[5];
  return {(world[3] * dx - world[2] * dy) / det, (-world[1] * dx + world[0] * dy) / det};
}

// Exact UTM through PROJ, not a tangent-plane approximation: 1.5 degrees east of the central
// meridian the grid is rotated ~1 degree from true north, which a local equirectangular frame
// about a nominal origin turns into metres of error at the map's edges (and the origin it used
// was ~650 m from the UTM position of the map), so a GIS drew the vectors beside the map.
void AerialScene::mapToLatLon(const cv::Point2d& m, double& lat, double& lon) const {
  require(projection != nullptr, "AerialScene::projection", "not set (use generateAerial)");
  projection->toWgs84(m, lat, lon);
}

cv::Point2d AerialScene::latLonToMap(double lat, double lon) const {
  require(projection != nullptr, "AerialScene::projection", "not set (use generateAerial)");
  return projection->fromWgs84(lat, lon);
}

AerialScene generateAerial(const AerialOptions& o, const JobContext& ctx) {
  o.Check();
  Rng rng(o.seed);
  const double mpp = o.metres_per_pixel;
  const double W = o.width, H = o.height;
  AerialScene s;
  s.world[0] = mpp;
  s.world[3] = -mpp;
  s.world[4] = kEastingTopLeft;
  s.world[5] = kNorthingTopLeft;
  s.projection = aerial::CrsTransform::create(kUtm17nWkt, "synth aerial");
  s.origin = s.pixelToMap({(W - 1) / 2, (H - 1) / 2});
  s.mapToLatLon(s.origin, s.lat0, s.lon0);
  s.start_time = kStartTime;

  // 1. Road network in pixel coordinates (before a global rotation about the centre): two
  //    east-west roads, one north-south road crossing both, a curved road joining the
  //    north-south one (T junction) and a short spur north of the first road.
  ctx.throwIfCancelled();
  ctx.setProgress(0.0, "roads");
  const double ext = std::max(W, H);  // lines extend beyond the image before rotation
  const double yA = H * rng.uniform(0.25, 0.38), yB = H * rng.uniform(0.72, 0.82);
  const double xV = W * rng.uniform(0.55, 0.68), xS = W * rng.uniform(0.18, 0.32);
  const double yC = (yA + yB) / 2 + rng.uniform(-0.05, 0.05) * H;
  const double px = 1.0 / mpp;  // pixels per metre
  struct RoadPx {
    std::string kind;
    double width_px;
    Polyline line;
  };
  std::vector<RoadPx> roads;
  roads.push_back({"dark", rng.uniform(9, 12) * px, sampleLine({-ext, yA}, {W + ext, yA}, 2 * px)});
  roads.push_back({"bright", rng.uniform(10, 13) * px, sampleLine({xV, -ext}, {xV, H + ext}, 2 * px)});
  roads.push_back({"bright", rng.uniform(8, 10) * px, sampleLine({-ext, yB}, {W + ext, yB}, 2 * px)});
  roads.push_back({"dark", rng.uniform(7, 9) * px,
                   sampleBezier({-ext * 0.3, yC + 0.12 * H}, {W * 0.3, yC - 0.22 * H}, {xV, yC},
                                2 * px)});
  roads.push_back({"dark", rng.uniform(6, 8) * px, sampleLine({xS, -ext}, {xS, yA}, 2 * px)});

  // Route (pixel coords, before rotation): either H1 -> V -> H2, or the curve -> V -> H1.
  Polyline route;
  auto append = [&](const Polyline& part) {
    for (const auto& p : part)
      if (route.empty() || cv::norm(route.back() - p) > 1e-9) route.push_back(p);
  };
  if (rng.bernoulli(0.5)) {
    append(subPath(roads[0].line, {-ext, yA}, {xV, yA}));
    append(subPath(roads[1].line, {xV, yA}, {xV, yB}));
    append(subPath(roads[2].line, {xV, yB}, {W + ext, yB}));
  } else {
    append(subPath(roads[3].line, roads[3].line.front(), {xV, yC}));
    append(subPath(roads[1].line, {xV, yC}, {xV, yA}));
    append(subPath(roads[0].line, {xV, yA}, {W + ext, yA}));
  }
  // Global rotation of the network about the image centre.
  const double theta = rng.uniform(-18, 18) * kDeg;
  const cv::Point2d centre(W / 2, H / 2);
  auto rot = [&](const cv::Point2d& p) {
    const cv::Point2d d = p - centre;
    return centre + cv::Point2d(d.x * std::cos(theta) - d.y * std::sin(theta),
                                d.x * std::sin(theta) + d.y * std::cos(theta));
  };
  for (auto& r : roads)
    for (auto& p : r.line) p = rot(p);
  for (auto& p : route) p = rot(p);
  // Keep the parts inside the image (plus a small margin).
  auto inside = [&](const cv::Point2d& p, double m) {
    return p.x >= -m && p.y >= -m && p.x <= W - 1 + m && p.y <= H - 1 + m;
  };
  for (auto& r : roads) {
    Polyline kept;
    for (const auto& p : r.line)
      if (inside(p, 2)) kept.push_back(p);
    r.line = kept;
  }
  {
    // Longest contiguous run of the route inside the image with a 10 px margin.
    std::size_t bestBegin = 0, bestLen = 0;
    for (std::size_t i = 0; i < route.size();) {
      if (!inside(route[i], -10)) {
        ++i;
        continue;
      }
      std::size_t j = i;
      while (j < route.size() && inside(route[j], -10)) ++j;
      if (j - i > bestLen) bestLen = j - i, bestBegin = i;
      i = j;
    }
    route = Polyline(route.begin() + static_cast<long>(bestBegin),
                     route.begin() + static_cast<long>(bestBegin + bestLen));
  }

  // 2. Raster: ground, roads, buildings, trees (supersampled float canvas).
  ctx.throwIfCancelled();
  ctx.setProgress(0.2, "rendering");
  const cv::Size big(o.width * kSuper, o.height * kSuper);
  cv::Mat canvas(big, CV_32FC3);
  {
    const cv::Mat patches = valueNoise(big, 60.0 * kSuper * px, 3, rng.split());
    const cv::Vec3f grass(60, 120, 85), soil(90, 125, 140);
    for (int y = 0; y < big.height; ++y) {
      auto* p = canvas.ptr<cv::Vec3f>(y);
      const float* q = patches.ptr<float>(y);
      for (int x = 0; x < big.width; ++x) {
        const float t = std::clamp(0.5f + 0.8f * q[x], 0.0f, 1.0f);
        p[x] = grass * (1 - t) + soil * t;
      }
    }
    addNoise(canvas, {}, 2.0 * kSuper, 0.12, rng.split());
  }
  cv::Mat roadBig(big, CV_8U, cv::Scalar(0));
  for (const auto& r : roads) drawPolyline(canvas, r.line, r.width_px + 3.0 * px, {175, 180, 182});  // sidewalks
  for (const auto& r : roads) {
    const bool dark = r.kind == "dark";
    const cv::Scalar c = dark ? cv::Scalar(62, 64, 66) : cv::Scalar(190, 196, 198);
    drawPolyline(canvas, r.line, r.width_px, c);
    drawPolyline(roadBig, r.line, r.width_px, cv::Scalar(255));
  }
  addNoise(canvas, roadBig, 3.0 * kSuper, 0.08, rng.split());
  for (const auto& r : roads) {
    if (r.kind != "dark") continue;
    // Dashed centre line: 3 m dashes every 9 m.
    double acc = 0.0;
    for (std::size_t i = 1; i < r.line.size(); ++i) {
      acc += cv::norm(r.line[i] - r.line[i - 1]) * mpp;
      if (std::fmod(acc, 9.0) < 3.0)
        drawPolyline(canvas, {r.line[i - 1], r.line[i]}, 0.5 * px, {215, 225, 230});
    }
  }

  // Buildings: rejection sampling away from roads (setback) and each other.
  ctx.throwIfCancelled();
  ctx.setProgress(0.4, "buildings");
  cv::Mat occupied;
  {
    cv::Mat road1;
    cv::resize(roadBig, road1, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
    cv::dilate(road1 > 0, occupied,
               cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(1, 1) * (2 * static_cast<int>(6 * px) + 1)));
  }
  const std::vector<std::string> shapes = {"L", "U", "rect", "L", "rect", "U", "rect", "rect"};
  struct BuildingPx {
    std::string shape;
    double height;
    std::vector<cv::Point2d> poly;
  };
  std::vector<BuildingPx> bpx;
  const int target = std::clamp(static_cast<int>(W * H * mpp * mpp / 20000.0), 6, 60);
  for (int attempt = 0; attempt < 600 && static_cast<int>(bpx.size()) < target; ++attempt) {
    const std::string& shape = shapes[bpx.size() % shapes.size()];
    const double w = rng.uniform(16, 42) * px, h = rng.uniform(14, 34) * px;
    const cv::Point2d c(rng.uniform(0.06, 0.94) * W, rng.uniform(0.06, 0.94) * H);
    const double a = theta + (rng.bernoulli(0.5) ? 0.0 : std::numbers::pi / 2) + rng.uniform(-3, 3) * kDeg;
    Rng shapeRng(rng.split());
    std::vector<cv::Point2d> poly;
    for (const auto& p : shapeOutline(shape, w, h, shapeRng))
      poly.push_back(c + cv::Point2d(p.x * std::cos(a) - p.y * std::sin(a),
                                     p.x * std::sin(a) + p.y * std::cos(a)));
    bool ok = true;
    for (const auto& p : poly) ok = ok && inside(p, -3);
    if (!ok) continue;
    cv::Mat m(occupied.size(), CV_8U, cv::Scalar(0));
    std::vector<cv::Point> ip;
    ip.reserve(poly.size());
    for (const auto& p : poly) ip.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
    cv::fillPoly(m, std::vector<std::vector<cv::Point>>{ip}, cv::Scalar(255));
    if (cv::countNonZero(m & occupied) > 0) continue;
    cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(1, 1) * (2 * static_cast<int>(5 * px) + 1)));
    occupied |= m;
    bpx.push_back({shape, rng.uniform(6, 30), poly});
  }
  // Shadows (sun from the north-west: shadows fall to the south-east), then roofs.
  const cv::Point2d sun(0.55, 0.45);  // shadow direction (pixels per metre of height)
  for (const auto& b : bpx) {
    const int steps = 12;
    for (int k = 1; k <= steps; ++k) {
      std::vector<cv::Point2d> sh;
      for (const auto& p : b.poly) sh.push_back(p + sun * (b.height * px * k / steps));
      fillPoly(canvas, sh, cv::Scalar(38, 42, 40));
    }
  }
  cv::Mat buildingBig(big, CV_8U, cv::Scalar(0));
  for (const auto& b : bpx) {
    const std::vector<cv::Scalar> roofs = {{120, 120, 125}, {60, 70, 140}, {150, 150, 150},
                                           {70, 90, 110},   {200, 200, 195}};
    const cv::Scalar roof = roofs[rng.categorical(std::vector<double>(roofs.size(), 1.0))];
    fillPoly(canvas, b.poly, roof * 0.75);  // parapet / eaves
    // Inset roof surface.
    cv::Point2d c(0, 0);
    for (const auto& p : b.poly) c += p;
    c *= 1.0 / static_cast<double>(b.poly.size());
    fillPoly(buildingBig, b.poly, cv::Scalar(255));
    cv::Mat inner(big, CV_8U, cv::Scalar(0));
    fillPoly(inner, b.poly, cv::Scalar(255));
    cv::erode(inner, inner, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
    canvas.setTo(roof, inner);
    // Rooftop units (AC boxes) for texture.
    const int units = rng.uniformInt(0, 3);
    for (int u = 0; u < units; ++u) {
      const cv::Point2d q = b.poly[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(b.poly.size()) - 1))];
      const cv::Point2d p = c + (q - c) * rng.uniform(0.2, 0.5);
      const double sz = rng.uniform(2, 4) * px;
      std::vector<cv::Point2d> box = {p, p + cv::Point2d(sz, 0), p + cv::Point2d(sz, sz), p + cv::Point2d(0, sz)};
      bool in = true;
      for (const auto& v : box) in = in && geometry::contains(geometry::Polygon{b.poly}, v);
      if (in) fillPoly(canvas, box, roof * 1.25);
    }
  }
  addNoise(canvas, buildingBig, 2.0 * kSuper, 0.06, rng.split());

  // Trees: along the roads (clutter over the road edges) and scattered; shadows first.
  ctx.throwIfCancelled();
  ctx.setProgress(0.7, "trees");
  struct Tree {
    cv::Point2d c;
    double r;
  };
  std::vector<Tree> trees;
  cv::Mat bmask1;
  cv::resize(buildingBig, bmask1, cv::Size(o.width, o.height), 0, 0, cv::INTER_NEAREST);
  const int nTrees = std::clamp(static_cast<int>(W * H * mpp * mpp / 6000.0), 10, 200);
  for (int i = 0, tries = 0; i < nTrees && tries < 20 * nTrees; ++tries) {
    Tree t;
    t.r = rng.uniform(2.5, 6.0) * px;
    if (rng.bernoulli(0.6) && !roads.empty()) {
      const auto& r = roads[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(roads.size()) - 1))];
      if (r.line.size() < 2) continue;
      const std::size_t k = static_cast<std::size_t>(rng.uniformInt(1, static_cast<int>(r.line.size()) - 1));
      cv::Point2d d = r.line[k] - r.line[k - 1];
      d *= 1.0 / std::max(1e-9, cv::norm(d));
      const cv::Point2d n(-d.y, d.x);
      const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
      t.c = r.line[k] + n * (side * (r.width_px / 2 + rng.uniform(0.5, 4.0) * px));
    } else {
      t.c = {rng.uniform(0, W), rng.uniform(0, H)};
    }
    const cv::Point ic(static_cast<int>(std::lround(t.c.x)), static_cast<int>(std::lround(t.c.y)));
    if (!inside(t.c, 0) || bmask1.at<std::uint8_t>(ic) != 0) continue;
    trees.push_back(t);
    ++i;
  }
  for (const auto& t : trees) {
    const cv::Point2d sc = t.c + sun * (8.0 * px);
    cv::circle(canvas, fx(sc), static_cast<int>(std::lround(t.r * kSuper * (1 << kShift))),
               cv::Scalar(35, 45, 40), cv::FILLED, cv::LINE_8, kShift);
  }
  for (const auto& t : trees) {
    const cv::Scalar leaf(rng.uniform(30, 50), rng.uniform(85, 115), rng.uniform(40, 60));
    cv::circle(canvas, fx(t.c), static_cast<int>(std::lround(t.r * kSuper * (1 << kShift))), leaf,
               cv::FILLED, cv::LINE_8, kShift);
    cv::circle(canvas, fx(t.c - cv::Point2d(0.3, 0.3) * t.r),
               static_cast<int>(std::lround(t.r * 0.5 * kSuper * (1 << kShift))), leaf * 1.3,
               cv::FILLED, cv::LINE_8, kShift);
  }

  cv::Mat small;
  cv::resize(canvas, small, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  s.image = toBgr8(small);
  cv::Mat rm, bm;
  cv::resize(roadBig, rm, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  cv::resize(buildingBig, bm, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  s.road_mask = rm >= 128;
  s.building_mask = bm >= 128;

  // 3. Vectors in map metres.
  for (const auto& r : roads) {
    SynthRoad sr;
    sr.kind = r.kind;
    sr.width = r.width_px * mpp;
    for (const auto& p : r.line) sr.centerline.push_back(s.pixelToMap(p));
    if (sr.centerline.size() >= 2) s.roads.push_back(std::move(sr));
  }
  for (std::size_t i = 0; i < bpx.size(); ++i) {
    SynthBuilding b;
    b.id = static_cast<int>(i) + 1;
    b.shape = bpx[i].shape;
    b.height = std::round(bpx[i].height * 10) / 10;
    for (const auto& p : bpx[i].poly) b.footprint.points.push_back(s.pixelToMap(p));
    if (geometry::signedArea(b.footprint) < 0)
      std::reverse(b.footprint.points.begin(), b.footprint.points.end());
    s.buildings.push_back(std::move(b));
  }

  // 4. GPS: 1 Hz fixes along the route; AR(1) error with stationary std sigma per axis,
  //    outliers, and an outage in the middle.
  ctx.throwIfCancelled();
  ctx.setProgress(0.9, "gps");
  Polyline routeMap;
  for (const auto& p : route) routeMap.push_back(s.pixelToMap(p));
  const Polyline samples = resample(routeMap, o.speed);
  const double rho = o.gps_correlation, innov = std::sqrt(1 - rho * rho);
  cv::Point2d err(rng.normal(0, o.gps_sigma), rng.normal(0, o.gps_sigma));
  const double n = static_cast<double>(samples.size());
  const double outStart = std::floor(n * rng.uniform(0.4, 0.6));
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (i > 0)
      err = err * rho + cv::Point2d(rng.normal(0, o.gps_sigma), rng.normal(0, o.gps_sigma)) * innov;
    GpsFix f;
    f.t = static_cast<double>(i);
    f.truth = samples[i];
    f.measured = samples[i] + err;
    f.in_outage = o.outage_s > 0 && f.t >= outStart && f.t < outStart + o.outage_s;
    s.fixes.push_back(f);
  }
  if (o.gps_model == GpsNoiseModel::Measured) {
    // The measured model replaces the AR(1) error, the outlier count and adds its outages.
    const auto noise = sampleGpsNoise(static_cast<int>(s.fixes.size()), o.measured_noise,
                                      rng.split());
    for (std::size_t i = 0; i < s.fixes.size(); ++i) {
      auto& f = s.fixes[i];
      f.measured = f.truth + noise[i].error;
      f.outlier = noise[i].outlier && !f.in_outage;
      f.in_outage = f.in_outage || noise[i].dropped;
    }
  }
  for (int k = 0, tries = 0; o.gps_model == GpsNoiseModel::Ar1 && k < o.gps_outliers && tries < 1000; ++tries) {
    auto& f = s.fixes[static_cast<std::size_t>(rng.uniformInt(2, std::max(2, static_cast<int>(s.fixes.size()) - 3)))];
    if (f.outlier || f.in_outage) continue;
    const double a = rng.uniform(0, 2 * std::numbers::pi), d = rng.uniform(30, 80);
    f.measured += cv::Point2d(d * std::cos(a), d * std::sin(a));
    f.outlier = true;
    ++k;
  }
  ctx.setProgress(1.0, "done");
  return s;
}

io::FeatureCollection footprintsGeoJson(const AerialScene& s) {
  io::FeatureCollection fc;
  fc.crs = s.crs;
  for (const auto& b : s.buildings) {
    io::Feature f;
    f.id = std::to_string(b.id);
    f.polygons.push_back(b.footprint);
    f.properties = {{"id", b.id}, {"height", b.height}, {"shape", b.shape}};
    fc.features.push_back(std::move(f));
  }
  return fc;
}

io::FeatureCollection roadsGeoJson(const AerialScene& s) {
  io::FeatureCollection fc;
  fc.crs = s.crs;
  for (std::size_t i = 0; i < s.roads.size(); ++i) {
    io::Feature f;
    f.id = std::to_string(i + 1);
    f.lines.push_back(s.roads[i].centerline);
    f.properties = {{"id", static_cast<int>(i) + 1},
                    {"kind", s.roads[i].kind},
                    {"width", std::round(s.roads[i].width * 10) / 10}};
    fc.features.push_back(std::move(f));
  }
  return fc;
}

namespace {
io::GpsTrack track(const AerialScene& s, bool truth) {
  io::GpsTrack t;
  t.name = truth ? "true track" : "gps";
  t.segments.emplace_back();
  for (const auto& f : s.fixes) {
    if (!truth && f.in_outage) continue;
    io::GpsPoint p;
    s.mapToLatLon(truth ? f.truth : f.measured, p.lat, p.lon);
    p.time_s = s.start_time + f.t;
    t.segments.back().push_back(p);
  }
  return t;
}
}  // namespace

io::GpsTrack gpsTrack(const AerialScene& s) { return track(s, false); }
io::GpsTrack truthTrack(const AerialScene& s) { return track(s, true); }

void writeAerial(const AerialScene& s, const AerialOptions& o, const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  fs::create_directories(dir / "truth");
  io::writeImage(dir / "aerial.png", s.image);
  char buf[256];
  std::string world;
  for (double v : s.world) {
    std::snprintf(buf, sizeof buf, "%.6f\n", v);
    world += buf;
  }
  atomicWriteFile(dir / "aerial.pgw", world);
  atomicWriteFile(dir / "aerial.prj", std::string(kUtm17nWkt) + "\n");
  atomicWriteFile(dir / "crs.txt", s.crs + "\n");
  // RFC 7946: the files are WGS84 lon/lat (no crs member), the exact positions of the map's
  // metres in aerial.prj's CRS.
  const auto lonLat = [&s](io::FeatureCollection fc) {
    const auto conv = [&s](cv::Point2d& p) {
      double lat = 0, lon = 0;
      s.mapToLatLon(p, lat, lon);
      p = {lon, lat};
    };
    for (auto& f : fc.features) {
      for (auto& poly : f.polygons)
        for (auto& p : poly.points) conv(p);
      for (auto& l : f.lines)
        for (auto& p : l) conv(p);
    }
    fc.crs.clear();
    return fc;
  };
  io::writeGeoJson(dir / "footprints.geojson", lonLat(footprintsGeoJson(s)));
  io::writeGeoJson(dir / "roads.geojson", lonLat(roadsGeoJson(s)));
  io::writeGpx(dir / "gps.gpx", {gpsTrack(s)});
  io::writeGpx(dir / "truth_track.gpx", {truthTrack(s)});
  io::FeatureCollection tt;
  tt.crs = s.crs;
  io::Feature line;
  line.id = "truth";
  line.lines.emplace_back();
  for (const auto& f : s.fixes) line.lines.back().push_back(f.truth);
  line.properties = {{"id", "truth"}, {"speed", o.speed}, {"start_time", s.start_time}};
  tt.features.push_back(line);
  io::writeGeoJson(dir / "truth_track.geojson", lonLat(tt));
  io::writeImage(dir / "truth" / "road_mask.png", s.road_mask);
  io::writeImage(dir / "truth" / "building_mask.png", s.building_mask);
  nlohmann::json t;
  const bool measured = o.gps_model == GpsNoiseModel::Measured;
  t["gps_model"] = measured ? "measured" : "ar1";
  t["gps_sigma"] = measured ? o.measured_noise.sigma_m : o.gps_sigma;
  t["gps_correlation"] = measured ? o.measured_noise.correlationAt(1.0) : o.gps_correlation;
  t["speed"] = o.speed;
  t["start_time"] = s.start_time;
  nlohmann::json outliers = nlohmann::json::array(), outage = nlohmann::json::array();
  for (const auto& f : s.fixes) {
    if (f.outlier) outliers.push_back(f.t);
    if (f.in_outage) outage.push_back(f.t);
  }
  t["outlier_times"] = outliers;
  t["outage"] = outage.empty() ? nlohmann::json(nullptr)
                               : nlohmann::json({outage.front(), outage.back().get<double>() + 1});
  t["fixes"] = s.fixes.size();
  t["buildings"] = s.buildings.size();
  t["roads"] = s.roads.size();
  atomicWriteFile(dir / "truth" / "aerial_truth.json", t.dump(2) + "\n");
}

}  // namespace fl::synth
