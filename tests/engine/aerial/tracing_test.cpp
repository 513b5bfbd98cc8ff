// Road tracing (§3.2) on a synthetic 1 m/px aerial map with dark and bright roads, houses and
// distractor streets; GPS with σ = 8 m, outliers and a 20 s outage. Also maps/world files and
// bad inputs.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgproc.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/map_registration.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/aerial/road_filters.h"
#include "engine/aerial/road_tracer.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/gpx.h"
#include "engine/io/image_io.h"
#include "engine/synth/gps_noise.h"
#include "tests/engine/test_util.h"

namespace fl::aerial {
namespace {

namespace fs = std::filesystem;

struct RoadScene {
  AerialMap map;
  std::vector<cv::Point2d> route;  // true route, world metres
  std::vector<int> segmentModel;   // 1 dark / 2 bright per route segment
  std::vector<TrackFix> truth;     // true positions at 1 Hz
  std::vector<TrackFix> gps;       // noisy fixes (outliers, outage)
  std::vector<std::vector<cv::Point2d>> roads;  // every drawn road's centreline, world metres
};

cv::Point toPx(const AerialMap& m, const cv::Point2d& w) {
  const cv::Point2d p = m.worldToPixel(w);
  return {static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y))};
}

void drawRoad(cv::Mat& img, const AerialMap& m, cv::Point2d a, cv::Point2d b, bool dark) {
  // 10 m wide; dark asphalt with bright 1 px edge lines (M1) or a bright road (M2).
  const cv::Point pa = toPx(m, a), pb = toPx(m, b);
  cv::line(img, pa, pb, cv::Scalar::all(dark ? 210 : 150), 13, cv::LINE_8);
  cv::line(img, pa, pb, cv::Scalar::all(dark ? 65 : 195), 10, cv::LINE_8);
}

// `gpsNoise` (optional): the GPS error of engine/synth instead of white σ = 8 m + 5 % outliers.
RoadScene makeScene(std::uint64_t seed, const synth::GpsNoiseOptions* gpsNoise = nullptr) {
  RoadScene s;
  const int W = 700, H = 700;
  s.map.transform = {1.0, 0.0, 0.0, -1.0, 5000.5, 9000.5};
  Rng rng(seed);
  cv::Mat img(H, W, CV_8UC3);
  cv::Mat noise(H, W, CV_32F);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) noise.at<float>(y, x) = static_cast<float>(rng.normal(115, 35));
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  cv::Mat g8;
  noise.convertTo(g8, CV_8U);
  cv::cvtColor(g8, img, cv::COLOR_GRAY2BGR);
  // Houses (bright and dark roofs): road-like clutter.
  for (int i = 0; i < 260; ++i) {
    const int x = rng.uniformInt(0, W - 1), y = rng.uniformInt(0, H - 1);
    const int w = rng.uniformInt(8, 22), h = rng.uniformInt(8, 22);
    cv::rectangle(img, cv::Rect(x, y, w, h), cv::Scalar::all(rng.uniformInt(50, 210)), cv::FILLED);
  }
  auto P = [&](double col, double row) { return s.map.transform.pixelToWorld({col, row}); };
  const auto drawRoad = [&](cv::Mat& im, const AerialMap& m, cv::Point2d a, cv::Point2d b, bool dark) {
    aerial::drawRoad(im, m, a, b, dark);  // the file's helper; the centreline is kept
    s.roads.push_back({a, b});
  };
  // The route: dark, bright, dark, bright segments with right-angle and oblique turns.
  s.route = {P(60, 80), P(600, 80), P(600, 380), P(250, 560), P(250, 660)};
  s.segmentModel = {1, 2, 1, 2};
  // Distractors: a parallel street 45 m away, cross streets through the corners.
  drawRoad(img, s.map, P(60, 125), P(540, 125), false);
  drawRoad(img, s.map, P(330, 10), P(330, 300), true);
  drawRoad(img, s.map, P(600, 10), P(600, 80), true);
  drawRoad(img, s.map, P(600, 380), P(690, 380), true);
  drawRoad(img, s.map, P(100, 300), P(450, 300), false);
  for (std::size_t i = 0; i + 1 < s.route.size(); ++i)
    drawRoad(img, s.map, s.route[i], s.route[i + 1], s.segmentModel[i] == 1);
  s.map.image = img;
  // Truth at 10 m/s, 1 Hz; GPS σ = 8 m per axis, 5% outliers of 30–60 m, a 20 s outage.
  const double v = 10.0;
  double t = 1000.0, carry = 0.0;
  for (std::size_t i = 0; i + 1 < s.route.size(); ++i) {
    const cv::Point2d a = s.route[i], d = s.route[i + 1] - a;
    const double len = std::hypot(d.x, d.y);
    double u = carry;
    for (; u < len; u += v) {
      s.truth.push_back({t, a + d * (u / len)});
      t += 1.0;
    }
    carry = u - len;
  }
  const double outageStart = 1000.0 + 60.0;
  if (gpsNoise) {
    const auto e = synth::sampleGpsNoise(static_cast<int>(s.truth.size()), *gpsNoise, seed + 77);
    for (std::size_t i = 0; i < s.truth.size(); ++i) {
      const auto& f = s.truth[i];
      if (e[i].dropped || (f.time_s >= outageStart && f.time_s < outageStart + 20.0)) continue;
      s.gps.push_back(TrackFix{f.time_s, f.position + e[i].error});
    }
    return s;
  }
  for (const auto& f : s.truth) {
    if (f.time_s >= outageStart && f.time_s < outageStart + 20.0) continue;
    cv::Point2d p = f.position + cv::Point2d(rng.normal(0, 8), rng.normal(0, 8));
    if (rng.bernoulli(0.05)) {
      const double a = rng.uniform(0, 6.283), r = rng.uniform(30, 60);
      p += cv::Point2d(r * std::cos(a), r * std::sin(a));
    }
    s.gps.push_back({f.time_s, p});
  }
  return s;
}

std::vector<cv::Point2d> positions(const std::vector<TracedPoint>& pts, bool fixesOnly) {
  std::vector<cv::Point2d> out;
  for (const auto& p : pts)
    if (!fixesOnly || p.has_fix) out.push_back(p.position);
  return out;
}

TEST(RoadFilters, KernelIsZeroMeanUnitNormAndOriented) {
  const cv::Mat k = gaborRoadKernel(10.0, 0.0, 0.4);
  EXPECT_NEAR(cv::mean(k)[0], 0.0, 1e-6);
  EXPECT_NEAR(cv::norm(k), 1.0, 1e-5);
  const int h = k.rows / 2;
  // Horizontal road direction: the bar runs along x (row h is the centre line).
  EXPECT_GT(k.at<float>(h, h + 5), k.at<float>(h + 5, h));
  // A bright horizontal bar responds most at the matching orientation, the dark-road model
  // (negated response) on a dark bar.
  cv::Mat img(120, 120, CV_8U, cv::Scalar(100));
  cv::rectangle(img, cv::Rect(0, 55, 120, 10), cv::Scalar(200), cv::FILLED);
  RoadFilterBank bank(img, 1.0, GaborBankOptions{});
  const int along = bank.orientationBin(1, 0), across = bank.orientationBin(0, 1);
  EXPECT_EQ(along, 0);
  EXPECT_EQ(across, 5);
  const float on = bank.response(RoadFilterBank::Road, along, 60, 59.5);
  // The bar covers the central 40% of λ2, so a uniform 10 px road correlates only partly.
  EXPECT_GT(on, 0.3);
  EXPECT_GT(on, bank.response(RoadFilterBank::Road, across, 60, 59.5) + 0.2);
  EXPECT_GT(on, bank.response(RoadFilterBank::Road, along, 60, 30) + 0.3);
  cv::Mat dark = 300 - img;
  RoadFilterBank darkBank(dark, 1.0, GaborBankOptions{});
  EXPECT_LT(darkBank.response(RoadFilterBank::Road, along, 60, 59.5), -0.3);
  EXPECT_GT(bank.tilesComputed(), 0);
}

void runTrace(const RoadScene& s, const TracerOptions& opt, const char* label,
              double* meanErr, double* gpsErr, double* modeOk) {
  const auto t0 = std::chrono::steady_clock::now();
  const TraceResult r = traceRoad(s.map, s.gps, opt, JobContext());
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<cv::Point2d> raw;
  for (const auto& f : s.gps) raw.push_back(f.position);
  *meanErr = meanDistanceToPolyline(positions(r.points, true), s.route);
  *gpsErr = meanDistanceToPolyline(raw, s.route);
  const double allErr = meanDistanceToPolyline(positions(r.points, false), s.route);
  // Mode: the dominant model against the model of the true road segment nearest the truth.
  int ok = 0, total = 0;
  double alongErr = 0.0;
  for (const auto& p : r.points) {
    if (!p.has_fix) continue;
    const TrackFix* truth = nullptr;
    for (const auto& f : s.truth)
      if (std::abs(f.time_s - p.time_s) < 1e-6) truth = &f;
    if (!truth) continue;
    alongErr += std::hypot(p.position.x - truth->position.x, p.position.y - truth->position.y);
    int seg = 0;
    double best = 1e300;
    for (std::size_t i = 0; i + 1 < s.route.size(); ++i) {
      const double d = distanceToPolyline(truth->position, {s.route[i], s.route[i + 1]});
      if (d < best) best = d, seg = static_cast<int>(i);
    }
    // Skip fixes within 15 m of a model change (the corner itself is ambiguous).
    bool nearChange = false;
    for (std::size_t i = 1; i + 1 < s.route.size(); ++i)
      if (std::hypot(truth->position.x - s.route[i].x, truth->position.y - s.route[i].y) < 15)
        nearChange = true;
    if (nearChange) continue;
    ++total;
    ok += p.model == s.segmentModel[static_cast<std::size_t>(seg)] ? 1 : 0;
  }
  *modeOk = total ? static_cast<double>(ok) / total : 0.0;
  std::printf("[trace %s] %d iterations, %zu fixes: mean distance to true road %.2f m (all steps "
              "incl. outage %.2f m; to the true position at the same time %.2f m), raw GPS "
              "%.2f m (%.1fx lower), mode right %.1f%%, %d resamplings, %lld tiles; %.3f s = "
              "%.0f Hz (%.2f ms/iteration), filter-only %.0f Hz, NCC tiles %.3f s\n",
              label, r.iterations, s.gps.size(), *meanErr, allErr,
              alongErr / std::max<std::size_t>(1, s.gps.size()), *gpsErr,
              *gpsErr / std::max(*meanErr, 1e-9), 100 * *modeOk, r.resamplings,
              static_cast<long long>(r.tiles), secs, r.iterationsPerSecond(),
              1000.0 / std::max(r.iterationsPerSecond(), 1e-9), r.filterIterationsPerSecond(),
              r.seconds_filtering);
}

TEST(RoadTracer, CorrectsNoisyGpsOnSyntheticRoads) {
  const RoadScene s = makeScene(3);
  TracerOptions opt;
  opt.seed = 1;
  double err = 0, gpsErr = 0, mode = 0;
  runTrace(s, opt, "texture", &err, &gpsErr, &mode);
  EXPECT_LE(err, 2.0);
  EXPECT_LE(3.0 * err, gpsErr);
  EXPECT_GE(mode, 0.9);
  TracerOptions g = opt;
  g.dynamics = Dynamics::Gps;
  runTrace(s, g, "gps-driven", &err, &gpsErr, &mode);  // printed for comparison only
}

// The measured GPS error (correlated for tens of seconds, as real receivers' is): a bias that
// persists along whole road segments. Modelling it (particles carry the bias) lets the texture
// pull the estimate onto the road; the independent-fix GPS term follows the bias instead.
TEST(RoadTracer, RemovesPersistentBiasOfMeasuredGpsError) {
  synth::GpsNoiseOptions noise = synth::GpsNoiseOptions::measured();
  noise.sigma_m = 8.0;  // the issue's receiver: sigma 8 m, long correlation
  double sumErr = 0, sumGps = 0, sumPlain = 0;
  for (const std::uint64_t seed : {3, 4, 5}) {
    const RoadScene s = makeScene(seed, &noise);
    TracerOptions opt;
    opt.seed = 1;
    opt.gps_correlation_time_s = 30.0;
    double err = 0, gpsErr = 0, mode = 0;
    runTrace(s, opt, "texture, GPS bias modelled", &err, &gpsErr, &mode);
    EXPECT_LT(err, gpsErr) << "seed " << seed;
    TracerOptions plain = opt;
    plain.gps_correlation_time_s = 0;
    double errPlain = 0;
    runTrace(s, plain, "texture, independent fixes", &errPlain, &gpsErr, &mode);
    sumErr += err, sumGps += gpsErr, sumPlain += errPlain;
  }
  EXPECT_LE(sumErr, 0.5 * sumGps);
  EXPECT_LT(sumErr, sumPlain);
}

// Where the map shows no road (a blank field) the tracer must not invent one: with
// min_evidence set, every point falls back to its fix and the output is the raw GPS.
TEST(RoadTracer, FallsBackToGpsWhereTheMapShowsNoRoad) {
  RoadScene s = makeScene(3);
  cv::Mat blank(s.map.image.size(), CV_8UC3);
  Rng rng(9);
  for (int y = 0; y < blank.rows; ++y)
    for (int x = 0; x < blank.cols; ++x)
      blank.at<cv::Vec3b>(y, x) = cv::Vec3b::all(static_cast<uchar>(std::clamp(rng.normal(120, 6), 0.0, 255.0)));
  s.map.image = blank;
  TracerOptions opt;
  opt.particles = 300;
  opt.seed = 1;
  opt.min_evidence = 0.5;
  const TraceResult r = traceRoad(s.map, s.gps, opt, JobContext());
  EXPECT_EQ(r.fallback_points, static_cast<int>(r.points.size()));
  for (const auto& p : r.points) {
    EXPECT_TRUE(p.fallback);
    EXPECT_EQ(p.position, p.gps);
  }
  // On the road map the same threshold keeps most traced points (corners and the outage,
  // where the heading is off the road, fall back).
  const RoadScene road = makeScene(3);
  const TraceResult t = traceRoad(road.map, road.gps, opt, JobContext());
  EXPECT_LT(t.fallback_points, static_cast<int>(t.points.size()) / 3);
}

TEST(RoadTracer, SameSeedSameTrack) {
  const RoadScene s = makeScene(5);
  TracerOptions opt;
  opt.particles = 300;
  opt.seed = 11;
  const TraceResult a = traceRoad(s.map, s.gps, opt, JobContext());
  const TraceResult b = traceRoad(s.map, s.gps, opt, JobContext());
  ASSERT_EQ(a.points.size(), b.points.size());
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    EXPECT_EQ(a.points[i].position, b.points[i].position);
    EXPECT_EQ(a.points[i].model, b.points[i].model);
  }
  // The outage is bridged by steps without a fix (20 s at 1 Hz).
  int bridged = 0;
  for (const auto& p : a.points) bridged += p.has_fix ? 0 : 1;
  EXPECT_EQ(bridged, 20);
}

TEST(RoadTracer, BadTracksAreErrors) {
  const RoadScene s = makeScene(3);
  TracerOptions opt;
  opt.particles = 50;
  std::vector<TrackFix> far = s.gps;
  for (auto& f : far) f.position += cv::Point2d(5000, 0);
  try {
    traceRoad(s.map, far, opt, JobContext());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("outside the map"), std::string::npos) << e.what();
  }
  std::vector<TrackFix> back = s.gps;
  std::swap(back[3].time_s, back[4].time_s);
  EXPECT_THROW(traceRoad(s.map, back, opt, JobContext()), InputError);
  std::vector<TrackFix> nan = s.gps;
  nan[2].position.x = NAN;
  EXPECT_THROW(traceRoad(s.map, nan, opt, JobContext()), InputError);
  EXPECT_THROW(traceRoad(s.map, {s.gps[0]}, opt, JobContext()), InputError);
  TracerOptions none = opt;
  none.model_dark = none.model_bright = false;
  EXPECT_THROW(none.Check(), OptionError);
}

using fl::test::TempDir;
using fl::test::writeText;

TEST(AerialMap, WorldFileRoundTripAndGps) {
  TempDir dir;
  const RoadScene s = makeScene(3);
  io::writeImage(dir / "map.png", s.map.image);
  writeText(dir / "map.pgw", s.map.transform.toText());
  writeText(dir / "map.prj", "PROJCS[\"local\"]\n");
  writeText(dir / "geo.json", R"({"origin": {"lat": 41.88, "lon": -87.63, "x": 5000, "y": 9000}})");
  const AerialMap m = loadAerialMap(dir / "map.png");
  EXPECT_EQ(m.crs, "PROJCS[\"local\"]");
  EXPECT_NEAR(m.metresPerPixel(), 1.0, 1e-12);
  const cv::Point2d w = m.pixelToWorld({10, 20});
  EXPECT_NEAR(w.x, 5010.5, 1e-9);
  EXPECT_NEAR(w.y, 8980.5, 1e-9);
  const cv::Point2d px = m.worldToPixel(w);
  EXPECT_NEAR(px.x, 10, 1e-9);
  EXPECT_NEAR(px.y, 20, 1e-9);
  ASSERT_TRUE(m.projection.has_value());
  EXPECT_NEAR(m.gpsToMap(41.88, -87.63).x, 5000.0, 1e-9);
  // 0.001° of latitude ≈ 111.3 m north; the inverse projection round-trips.
  const cv::Point2d n = m.gpsToMap(41.881, -87.63);
  EXPECT_NEAR(n.y - 9000.0, 111.32, 0.05);
  double lat = 0, lon = 0;
  m.projection->toLatLon({5300, 8800}, lat, lon);
  const cv::Point2d back = m.gpsToMap(lat, lon);
  EXPECT_NEAR(back.x, 5300, 1e-6);
  EXPECT_NEAR(back.y, 8800, 1e-6);
  // GPX in WGS84 through the projection gives the same trace input.
  io::GpsTrack trk;
  trk.segments.emplace_back();
  for (const auto& f : s.gps) {
    io::GpsPoint p;
    m.projection->toLatLon(f.position, p.lat, p.lon);
    p.time_s = f.time_s;
    trk.segments.back().push_back(p);
  }
  const std::vector<TrackFix> fixes = fixesFromGpx({trk}, m, "t.gpx");
  ASSERT_EQ(fixes.size(), s.gps.size());
  EXPECT_NEAR(fixes[5].position.x, s.gps[5].position.x, 1e-6);
  // Time going backwards in the GPX names the point.
  std::swap(trk.segments[0][7].time_s, trk.segments[0][8].time_s);
  try {
    fixesFromGpx({trk}, m, "t.gpx");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("point 8: time goes backwards"), std::string::npos)
        << e.what();
  }
  trk.segments[0][8].lat = NAN;
  EXPECT_THROW(fixesFromGpx({trk}, m, "t.gpx"), InputError);
}

TEST(AerialMap, MissingOrBadGeoreferenceIsAnError) {
  TempDir dir;
  cv::Mat img(20, 20, CV_8UC3, cv::Scalar::all(100));
  io::writeImage(dir / "bare.png", img);
  try {
    loadAerialMap(dir / "bare.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not georeferenced"), std::string::npos) << e.what();
  }
  writeText(dir / "bare.wld", "1\n0\n0\n-1\n100\n");
  EXPECT_THROW(loadAerialMap(dir / "bare.png"), InputError);  // 5 numbers
  writeText(dir / "bare.wld", "1\n0\nabc\n-1\n100\n200\n");
  EXPECT_THROW(loadAerialMap(dir / "bare.png"), InputError);
  writeText(dir / "bare.wld", "0.5\n0\n0\n-0.5\n100\n200\n");
  const AerialMap m = loadAerialMap(dir / "bare.png");
  EXPECT_NEAR(m.metresPerPixel(), 0.5, 1e-12);
  EXPECT_FALSE(m.projection.has_value());
  EXPECT_THROW(m.gpsToMap(41.0, -87.0), InputError);  // no geo.json: cannot project GPS
}

}  // namespace
}  // namespace fl::aerial

namespace fl::aerial {
namespace {

// The scene's true centrelines as P(road centreline) on the map's pixel grid: the learned
// likelihood's input format with perfect evidence (a trained net is not needed to test how the
// tracer uses it).
cv::Mat perfectRoadProbability(const RoadScene& s) {
  std::vector<std::vector<cv::Point2d>> px;
  for (const auto& r : s.roads) {
    px.emplace_back();
    for (const auto& q : r) px.back().push_back(s.map.worldToPixel(q));
  }
  return centrelineProbability(s.map.image.size(), px, 1.5);
}

TEST(RoadLikelihood, CentrelineRasterPeaksOnTheLine) {
  const cv::Mat p = centrelineProbability({40, 30}, {{{5.0, 10.0}, {35.0, 10.0}}}, 1.5);
  ASSERT_EQ(p.type(), CV_32F);
  EXPECT_NEAR(p.at<float>(10, 20), 1.0f, 1e-4);
  EXPECT_NEAR(p.at<float>(12, 20), std::exp(-4.0 / 4.5), 0.02);
  EXPECT_LT(p.at<float>(20, 20), 1e-4);
  EXPECT_NEAR(sampleBilinear(p, 20.0, 11.0, -1.0f), std::exp(-1.0 / 4.5), 0.02);
  EXPECT_EQ(sampleBilinear(p, -1.0, 5.0, -1.0f), -1.0f);
}

// The learned-evidence path under the measured (long-correlated) GPS error, with the GPS bias
// in the particle state: the road probability pulls the estimate across the bias.
TEST(RoadTracer, LearnedEvidenceWithBiasStateHalvesMeasuredGpsError) {
  synth::GpsNoiseOptions noise = synth::GpsNoiseOptions::measured();
  noise.sigma_m = 8.0;
  double sumErr = 0, sumGps = 0;
  for (const std::uint64_t seed : {3, 4, 5}) {
    const RoadScene s = makeScene(seed, &noise);
    TracerOptions opt;
    opt.seed = 1;
    opt.particles = 500;
    opt.evidence = RoadEvidence::Learned;
    opt.gps_correlation_time_s = 60.0;
    opt.gps_sigma_m = 8.0;
    opt.gps_white_sigma_m = 2.0;
    const TraceResult r = traceRoad(s.map, s.gps, opt, JobContext(), {}, nullptr,
                                    perfectRoadProbability(s));
    std::vector<cv::Point2d> raw;
    for (const auto& f : s.gps) raw.push_back(f.position);
    const double err = meanDistanceToPolyline(positions(r.points, true), s.route);
    const double gpsErr = meanDistanceToPolyline(raw, s.route);
    EXPECT_LT(err, gpsErr) << "seed " << seed;
    EXPECT_FALSE(r.track_fallback);
    EXPECT_GT(r.evidence_traced, r.evidence_gps);
    sumErr += err, sumGps += gpsErr;
  }
  EXPECT_LE(sumErr, 0.5 * sumGps);
}

// Where the evidence shows no road at all, the per-track fallback returns the GPS itself and
// says so; a probability raster of the wrong size is refused with a clear error.
TEST(RoadTracer, LearnedEvidenceFallsBackPerTrackWithoutRoads) {
  const RoadScene s = makeScene(3);
  TracerOptions opt;
  opt.seed = 1;
  opt.particles = 300;
  opt.evidence = RoadEvidence::Learned;
  opt.track_min_gain = 0.05;
  const cv::Mat none(s.map.image.size(), CV_32F, cv::Scalar(0.01f));
  const TraceResult r = traceRoad(s.map, s.gps, opt, JobContext(), {}, nullptr, none);
  EXPECT_TRUE(r.track_fallback);
  EXPECT_EQ(r.fallback_points, static_cast<int>(r.points.size()));
  for (const auto& p : r.points) EXPECT_EQ(p.position, p.gps);
  // With the true roads the same threshold keeps the trace.
  const TraceResult t = traceRoad(s.map, s.gps, opt, JobContext(), {}, nullptr, perfectRoadProbability(s));
  EXPECT_FALSE(t.track_fallback);
  // A correction longer than allowed falls back too.
  TracerOptions tight = opt;
  tight.track_max_correction_m = 0.5;
  EXPECT_TRUE(traceRoad(s.map, s.gps, tight, JobContext(), {}, nullptr, perfectRoadProbability(s)).track_fallback);
  EXPECT_THROW(traceRoad(s.map, s.gps, opt, JobContext(), {}, nullptr, cv::Mat(10, 10, CV_32F, cv::Scalar(0))),
               InputError);
  TracerOptions bad = opt;
  bad.learned_floor = 0.0;
  EXPECT_THROW(bad.Check(), OptionError);
}

// A misregistered map (its roads drawn 3 m east and 2 m south of where they are) pulls every
// trace onto the wrong place; registering it to the GPS of several tracks (each a different
// zero-mean bias) finds the offset, and the tracks traced again on the registered map are
// closer to the true road.
TEST(MapRegistration, RegisteredMapTracesCloserToTheTrueRoad) {
  // The measured error's correlation and outliers with a better receiver's spread (2.5 m), so
  // that a dozen tracks pin the offset down to about a metre.
  synth::GpsNoiseOptions noise = synth::GpsNoiseOptions::measured();
  noise.sigma_m = 2.5;
  MapRegistrationOptions reg;
  reg.track_sigma_m = 2.5;
  const RoadScene s0 = makeScene(3);
  const cv::Mat prob = perfectRoadProbability(s0);
  const cv::Point2d mapError(3.0, -2.0);
  const AerialMap bad = shiftedMap(s0.map, mapError);
  TracerOptions opt;
  opt.seed = 1;
  opt.particles = 200;
  opt.evidence = RoadEvidence::Learned;
  std::vector<std::vector<TrackFix>> tracks;
  for (std::uint64_t seed = 3; seed < 15; ++seed) tracks.push_back(makeScene(seed, &noise).gps);
  std::vector<TraceResult> before;
  for (const auto& g : tracks) before.push_back(traceRoad(bad, g, opt, JobContext(), {}, nullptr, prob));
  // As trace with several tracks and eval trace --register-map 3 do (traceRegistered): the
  // traces of each round stand on the map shifted by the previous estimate (the GPS term holds
  // a trace part of the way, so one round moves the map part of the way).
  std::vector<RegisteredTrack> runs;
  for (const auto& g : tracks) runs.push_back({g, opt, {}, false, {}});
  const MapOffset o = traceRegistered(bad, runs, 3, reg, JobContext(), prob);
  std::vector<TraceResult> after;
  for (const auto& t : runs) {
    ASSERT_TRUE(t.ok) << t.error;
    after.push_back(t.result);
  }
  EXPECT_GE(o.tracks, 10);
  EXPECT_NEAR(o.offset.x, -mapError.x, 1.5);
  EXPECT_NEAR(o.offset.y, -mapError.y, 1.5);
  double errBefore = 0, errAfter = 0;
  for (std::size_t k = 0; k < tracks.size(); ++k) {
    errBefore += meanDistanceToPolyline(positions(before[k].points, true), s0.route);
    errAfter += meanDistanceToPolyline(positions(after[k].points, true), s0.route);
  }
  std::printf("[map registration] offset %+.2f E %+.2f N m (sd %.2f, %.2f; truth %+.1f, %+.1f): "
              "mean error %.2f -> %.2f m\n", o.offset.x, o.offset.y, o.sd.x, o.sd.y, -mapError.x,
              -mapError.y, errBefore / tracks.size(), errAfter / tracks.size());
  EXPECT_LT(errAfter, 0.7 * errBefore);
}

// The ambiguity test (TracerOptions::track_max_ambiguity): two parallel roads 20 m apart in the
// evidence. GPS 1.5 m off road A: the trace is on A and no alternative has odds worth a word.
// GPS biased 10 m toward B (halfway): the map supports both roads equally and the GPS cannot
// choose — the odds are about even, and with the fallback on the output is the GPS, said so.
// With road A alone the same biased GPS has no alternative, and the bias is removed.
TEST(RoadTracer, AmbiguityBetweenParallelRoadsFallsBackToGps) {
  AerialMap map;
  map.transform = {1.0, 0.0, 0.0, -1.0, 1000.5, 2000.5};
  map.image = cv::Mat(300, 300, CV_8UC3, cv::Scalar::all(120));
  map.size = map.image.size();
  const double xA = 1100.0, xB = 1120.0, yTop = 1990.0, yBottom = 1710.0;
  const auto lineAt = [&](double x) {
    return std::vector<cv::Point2d>{map.worldToPixel({x, yBottom}), map.worldToPixel({x, yTop})};
  };
  const cv::Mat both = centrelineProbability(map.pixelSize(), {lineAt(xA), lineAt(xB)}, 1.5);
  const cv::Mat onlyA = centrelineProbability(map.pixelSize(), {lineAt(xA)}, 1.5);
  const std::vector<cv::Point2d> route{{xA, yBottom + 20}, {xA, yTop - 20}};
  const auto track = [&](double bias) {
    Rng rng(7);
    std::vector<TrackFix> f;
    for (int i = 0; i < 30; ++i)
      f.push_back({static_cast<double>(i),
                   {xA + bias + rng.normal(0, 0.5), yBottom + 20 + 8.0 * i + rng.normal(0, 0.5)}});
    return f;
  };
  TracerOptions opt;
  opt.seed = 3;
  opt.particles = 300;
  opt.evidence = RoadEvidence::Learned;
  const auto errorOf = [&](const TraceResult& r) {
    return meanDistanceToPolyline(positions(r.points, true), route);
  };
  const TraceResult nearA = traceRoad(map, track(1.5), opt, JobContext(), {}, nullptr, both);
  EXPECT_FALSE(nearA.track_fallback);
  EXPECT_LT(nearA.ambiguity, 0.01);
  EXPECT_LT(errorOf(nearA), 1.0);

  const TraceResult half = traceRoad(map, track(10.0), opt, JobContext(), {}, nullptr, both);
  std::printf("[ambiguity] GPS 1.5 m off: odds %.4f; halfway: odds %.2f, alternative %+.1f m\n",
              nearA.ambiguity, half.ambiguity, half.alternative_offset_m.x);
  EXPECT_GT(half.ambiguity, 0.3);
  EXPECT_NEAR(std::abs(half.alternative_offset_m.x), 20.0, 2.0);
  EXPECT_FALSE(half.track_fallback);  // off by default: only said
  TracerOptions fallback = opt;
  fallback.track_max_ambiguity = 0.1;
  const TraceResult fell = traceRoad(map, track(10.0), fallback, JobContext(), {}, nullptr, both);
  EXPECT_TRUE(fell.track_fallback);
  EXPECT_TRUE(fell.ambiguous);
  EXPECT_NE(fell.fallback_reason.find("ambiguous"), std::string::npos) << fell.fallback_reason;
  for (const auto& p : fell.points) EXPECT_EQ(p.position, p.gps);
  // The fallback does not touch the unambiguous track.
  EXPECT_FALSE(traceRoad(map, track(1.5), fallback, JobContext(), {}, nullptr, both).track_fallback);

  const TraceResult alone = traceRoad(map, track(10.0), fallback, JobContext(), {}, nullptr, onlyA);
  EXPECT_FALSE(alone.track_fallback);
  EXPECT_LT(alone.ambiguity, 0.01);
  EXPECT_LT(errorOf(alone), 2.0);  // raw: 10 m

  TracerOptions bad = opt;
  bad.track_max_ambiguity = -1;
  EXPECT_THROW(bad.Check(), OptionError);
  bad = opt;
  bad.ambiguity_min_separation_m = 30.0;  // beyond the radius
  EXPECT_THROW(bad.Check(), OptionError);
}

}  // namespace
}  // namespace fl::aerial
