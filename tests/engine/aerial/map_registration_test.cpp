// Registration of a map to GPS (engine/aerial/map_registration.h): synthetic traces that sit on
// a misregistered map's roads, GPS with one zero-mean bias per track — the estimate finds the
// map's offset from the GPS alone, ignores outliers and fallen-back tracks, and shrinks to the
// prior without tracks.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/aerial/map_registration.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::aerial {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A straight track of `n` fixes heading `headingDeg` (clockwise from north); the trace lies on
// the map's road, which the map shows `mapError` away from the true road; the GPS carries one
// bias for the whole track plus 1 m of white noise.
TraceResult syntheticTrace(Rng& rng, double headingDeg, int n, const cv::Point2d& mapError,
                           const cv::Point2d& bias) {
  TraceResult r;
  const double th = headingDeg * kPi / 180.0;
  const cv::Point2d dir(std::sin(th), std::cos(th));
  const cv::Point2d start(rng.uniform(-200, 200), rng.uniform(-200, 200));
  for (int i = 0; i < n; ++i) {
    const cv::Point2d truth = start + 10.0 * i * dir;
    TracedPoint p;
    p.time_s = i;
    p.heading_deg = headingDeg;
    p.position = truth + mapError + cv::Point2d(rng.normal(0, 0.3), rng.normal(0, 0.3));
    p.gps = truth + bias + cv::Point2d(rng.normal(0, 1.0), rng.normal(0, 1.0));
    r.points.push_back(p);
  }
  return r;
}

TEST(MapRegistration, FindsTheMapsOffsetFromTheGpsOfManyTracks) {
  Rng rng(11);
  const cv::Point2d mapError(1.8, -0.6);  // the map shows roads 1.8 m east, 0.6 m south
  std::vector<TraceResult> traces;
  for (int k = 0; k < 60; ++k) {
    const double heading = k % 3 == 0 ? 90.0 : k % 3 == 1 ? 0.0 : 45.0 + rng.uniform(-10, 10);
    traces.push_back(syntheticTrace(rng, heading + (k % 2 ? 180.0 : 0.0), 25, mapError,
                                    {rng.normal(0, 4.5), rng.normal(0, 4.5)}));
  }
  // A trace on the parallel road 20 m away and a track that fell back: neither may move it.
  traces.push_back(syntheticTrace(rng, 0.0, 25, mapError + cv::Point2d(20, 0), {0, 0}));
  TraceResult fell = syntheticTrace(rng, 90.0, 25, {9, 9}, {0, 0});
  fell.track_fallback = true;
  traces.push_back(fell);
  std::vector<const TraceResult*> ptrs;
  for (const auto& t : traces) ptrs.push_back(&t);
  const MapOffset o = estimateMapOffset(ptrs, {0, 0}, MapRegistrationOptions{});
  // A few tracks' GPS bias exceeds the residual bound as well (|N(0, 4.5)| > 8 m: ~8 %).
  EXPECT_GE(o.tracks, 50);
  EXPECT_LE(o.tracks, 60);
  EXPECT_LT(o.sd.x, 1.0);
  EXPECT_LT(o.sd.y, 1.0);
  EXPECT_NEAR(o.offset.x, -mapError.x, 3 * o.sd.x);
  EXPECT_NEAR(o.offset.y, -mapError.y, 3 * o.sd.y);

  // Traces made on the map already shifted by `current` give the same total offset.
  std::vector<TraceResult> again;
  for (int k = 0; k < 60; ++k) {
    const double heading = k % 3 == 0 ? 90.0 : k % 3 == 1 ? 0.0 : 45.0;
    again.push_back(syntheticTrace(rng, heading, 25, mapError + o.offset,
                                   {rng.normal(0, 4.5), rng.normal(0, 4.5)}));
  }
  std::vector<const TraceResult*> ptrs2;
  for (const auto& t : again) ptrs2.push_back(&t);
  const MapOffset o2 = estimateMapOffset(ptrs2, o.offset, MapRegistrationOptions{});
  EXPECT_NEAR(o2.offset.x, -mapError.x, 3 * o2.sd.x);
  EXPECT_NEAR(o2.offset.y, -mapError.y, 3 * o2.sd.y);
}

TEST(MapRegistration, OneTrackIsShrunkTowardTheMapAndNoTrackKeepsIt) {
  Rng rng(5);
  // One N–S track whose GPS bias equals the map's error: alone it cannot tell the two apart,
  // so the prior (3 m against the track's 4.5 m) keeps most of the map's georeference.
  const TraceResult one = syntheticTrace(rng, 0.0, 30, {3.0, 0.0}, {0, 0});
  const MapOffset o = estimateMapOffset({&one}, {0, 0}, MapRegistrationOptions{});
  EXPECT_EQ(o.tracks, 1);
  EXPECT_LT(std::abs(o.offset.x), 0.5 * 3.0);
  EXPECT_GT(o.offset.x, -3.0);
  EXPECT_NEAR(o.offset.y, 0.0, 1e-9);  // a N–S road says nothing about north
  const MapOffset none = estimateMapOffset({}, {1.0, 2.0}, MapRegistrationOptions{});
  EXPECT_EQ(none.tracks, 0);
  EXPECT_EQ(none.offset, cv::Point2d(1.0, 2.0));
  EXPECT_NEAR(none.sd.x, 3.0, 1e-9);
  MapRegistrationOptions bad;
  bad.prior_sigma_m = 0;
  EXPECT_THROW(bad.Check(), OptionError);
}

TEST(MapRegistration, ShiftedMapMovesPixelsNotTheGpsFrame) {
  AerialMap m;
  m.transform = {1.2, 0.0, 0.0, -1.2, 500.0, 900.0};
  m.image = cv::Mat(20, 30, CV_8UC3, cv::Scalar::all(0));
  m.projection = LocalProjection{36.2, -115.17, 0.0, 0.0};
  const AerialMap s = shiftedMap(m, {1.8, -0.6});
  const cv::Point2d q(510.0, 890.0);
  const cv::Point2d a = m.worldToPixel(q), b = s.worldToPixel(q + cv::Point2d(1.8, -0.6));
  EXPECT_NEAR(a.x, b.x, 1e-9);
  EXPECT_NEAR(a.y, b.y, 1e-9);
  EXPECT_EQ(s.gpsToMap(36.2, -115.17), m.gpsToMap(36.2, -115.17));
  EXPECT_EQ(s.image.data, m.image.data);  // pixels shared
}

}  // namespace
}  // namespace fl::aerial
