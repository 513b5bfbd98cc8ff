#pragma once
// GPS error for synthetic tracks, per fix at 1 Hz:
//  - Ar1: the model the tracer tests used first — AR(1) with coefficient `rho` per fix
//    (0.6: the error forgets itself in about 2 s), stationary std `sigma_m` per axis;
//  - Measured: what `facadelab-cli eval gps` measured on the real Chicago shuttle-bus traces
//    (../shared/data/chicago_gps_traces against their OSM graph; numbers in
//    docs/benchmarks.md): the sum of a fast and a slow AR(1) process (the measured
//    autocorrelation drops fast, then decays over minutes), the measured sigma and outlier
//    rate, and outages drawn as a Poisson process with the measured rate and length.
// Real receivers' errors stay correlated for tens of seconds, which is the persistent bias the
// tracer exists to remove (§3.2).
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::synth {

enum class GpsNoiseModel { Ar1, Measured };

struct GpsNoiseOptions {
  GpsNoiseModel model = GpsNoiseModel::Ar1;
  double sigma_m = 8.0;             // per axis, stationary
  double rho = 0.6;                 // Ar1: coefficient between 1 Hz fixes
  // Measured: variance share and correlation times of the fast and the slow component.
  double fast_fraction = 0.0;
  double fast_time_s = 10.0;
  double slow_time_s = 60.0;
  double outlier_rate = 0.0;        // Measured: fraction of fixes displaced
  double outlier_min_m = 30.0, outlier_max_m = 80.0;
  double outages_per_hour = 0.0;    // Measured: Poisson rate of outages
  double outage_mean_s = 0.0;       // Measured: exponential length (at least 2 s)
  void Check() const;
  // The error's autocorrelation at `lag_s` seconds (outliers aside).
  double correlationAt(double lag_s) const;
  // The Measured model with the numbers measured on the Chicago traces.
  static GpsNoiseOptions measured();
};

struct GpsNoiseSample {
  cv::Point2d error;      // metres (east, north), outlier displacement included
  bool outlier = false;
  bool dropped = false;   // inside a modelled outage
};

// `n` consecutive 1 Hz fixes; same seed, same errors.
std::vector<GpsNoiseSample> sampleGpsNoise(int n, const GpsNoiseOptions& options,
                                           std::uint64_t seed);

}  // namespace fl::synth
