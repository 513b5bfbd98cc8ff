// GPS error measurement (engine/aerial/gps_error) on traces with a known error: the synthetic
// noise of engine/synth/gps_noise driven along a road grid must come back as its parameters.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/aerial/gps_error.h"
#include "engine/synth/gps_noise.h"

namespace fl::aerial {
namespace {

// A 5 x 5 grid of 400 m blocks, each road split into 50 m edges (shape vertices of degree 2).
RoadGraph grid() {
  RoadGraph g;
  auto vid = [&](const cv::Point2d& p) {
    for (int i = 0; i < static_cast<int>(g.vertices.size()); ++i)
      if (cv::norm(g.vertices[static_cast<std::size_t>(i)] - p) < 1e-6) return i;
    g.vertices.push_back(p);
    return static_cast<int>(g.vertices.size()) - 1;
  };
  for (int k = 0; k <= 4; ++k)
    for (int s = 0; s < 32; ++s) {
      g.edges.emplace_back(vid({s * 50.0, k * 400.0}), vid({(s + 1) * 50.0, k * 400.0}));
      g.edges.emplace_back(vid({k * 400.0, s * 50.0}), vid({k * 400.0, (s + 1) * 50.0}));
    }
  return g;
}

// Drives east or north along a grid road at 5 m/s, 1 Hz, for 300 s, with the given noise.
std::vector<GpsTrace> drive(const synth::GpsNoiseOptions& noise, int tracks) {
  std::vector<GpsTrace> out;
  for (int k = 0; k < tracks; ++k) {
    const auto e = synth::sampleGpsNoise(300, noise, 100 + static_cast<std::uint64_t>(k));
    GpsTrace tr;
    for (int i = 0; i < 300; ++i) {
      if (e[static_cast<std::size_t>(i)].dropped) continue;
      const bool east = k % 2 == 0;
      const cv::Point2d truth = east ? cv::Point2d(50 + 5.0 * i, 400 + 400 * (k % 3))
                                     : cv::Point2d(400 + 400 * (k % 3), 50 + 5.0 * i);
      tr.time_s.push_back(1000.0 * k + i);
      tr.position.push_back(truth + e[static_cast<std::size_t>(i)].error);
    }
    out.push_back(tr);
  }
  return out;
}

// The measured model with its fast part switched off: one slow error of `sigma_m` metres and
// correlation time `slow_time_s`, so the measured correlation time has a single expected value.
synth::GpsNoiseOptions slowErrorOnly(double sigma_m, double slow_time_s) {
  synth::GpsNoiseOptions n = synth::GpsNoiseOptions::measured();
  n.sigma_m = sigma_m;
  n.fast_fraction = 0.0;
  n.slow_time_s = slow_time_s;
  return n;
}

TEST(GpsError, RecoversSigmaAndCorrelationTimeOfAnAr1Error) {
  synth::GpsNoiseOptions n = slowErrorOnly(4.0, 20.0);
  n.outlier_rate = 0.0;
  n.outages_per_hour = 0.0;
  GpsErrorOptions o;
  const GpsErrorStats s = measureGpsError(grid(), drive(n, 60), o);
  EXPECT_GT(s.matched, 10000);
  EXPECT_NEAR(s.sigma_m, 4.0, 0.5);
  EXPECT_NEAR(s.mean_offset_m, 0.0, 0.6);
  // Tracks of 300 s underestimate a long correlation a little (the mean is removed).
  EXPECT_NEAR(s.correlation_time_s, 20.0, 6.0);
  EXPECT_NEAR(s.median_interval_s, 1.0, 1e-9);
  EXPECT_EQ(s.outages, 0);
  EXPECT_LT(s.outlier_rate, 0.002);
}

TEST(GpsError, CountsOutliersAndOutages) {
  synth::GpsNoiseOptions n = slowErrorOnly(3.0, 5.0);
  n.outlier_rate = 0.03;
  n.outlier_min_m = 40;
  n.outlier_max_m = 60;
  n.outages_per_hour = 60.0;
  n.outage_mean_s = 10.0;
  const GpsErrorStats s = measureGpsError(grid(), drive(n, 80), GpsErrorOptions());
  EXPECT_NEAR(s.correlation_time_s, 5.0, 2.0);
  // Only the cross-track part of an outlier shows: one 40-60 m off in a random direction is
  // more than 20 m across the road about 3/4 of the time.
  EXPECT_NEAR(s.outlier_rate, 0.03 * 0.74, 0.008);
  EXPECT_GT(s.outlier_median_m, 30.0);
  EXPECT_GT(s.outages, 10);
  EXPECT_NEAR(s.outages_per_hour, 60.0, 25.0);
  EXPECT_GT(s.outage_mean_s, 5.0);
}

TEST(GpsError, OldAr1ModelStaysSelectableAndShort) {
  synth::GpsNoiseOptions n;  // Ar1, rho 0.6: correlation time -1/ln 0.6 = 1.96 s
  n.sigma_m = 5.0;
  const GpsErrorStats s = measureGpsError(grid(), drive(n, 40), GpsErrorOptions());
  EXPECT_NEAR(s.correlation_time_s, 1.96, 0.6);
  EXPECT_NEAR(s.sigma_m, 5.0, 0.6);
  EXPECT_TRUE(synth::sampleGpsNoise(50, n, 1)[10].error == synth::sampleGpsNoise(50, n, 1)[10].error);
}

TEST(GpsError, BadGraphIsAnError) {
  RoadGraph g;
  g.vertices = {{0, 0}};
  g.edges = {{0, 3}};
  EXPECT_THROW(measureGpsError(g, {}, GpsErrorOptions()), std::exception);
  GpsErrorOptions o;
  o.outage_factor = 0.5;
  EXPECT_THROW(o.Check(), std::exception);
}

}  // namespace
}  // namespace fl::aerial
