#include "engine/synth/gps_noise.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::synth {

void GpsNoiseOptions::Check() const {
  require(sigma_m >= 0 && sigma_m <= 100, "sigma_m", "must be in [0, 100] metres");
  require(rho >= 0 && rho < 1, "rho", "must be in [0, 1)");
  require(fast_fraction >= 0 && fast_fraction <= 1, "fast_fraction", "must be in [0, 1]");
  require(fast_time_s > 0 && fast_time_s <= 3600 && slow_time_s > 0 && slow_time_s <= 36000,
          "correlation_time", "correlation times must be in (0, 3600] / (0, 36000] s");
  require(outlier_rate >= 0 && outlier_rate <= 0.5, "outlier_rate", "must be in [0, 0.5]");
  require(outlier_min_m >= 0 && outlier_max_m >= outlier_min_m, "outlier_min_m",
          "need 0 <= outlier_min_m <= outlier_max_m");
  require(outages_per_hour >= 0 && outages_per_hour <= 3600, "outages_per_hour",
          "must be in [0, 3600]");
  require(outage_mean_s >= 0 && outage_mean_s <= 600, "outage_mean_s", "must be in [0, 600] s");
}

double GpsNoiseOptions::correlationAt(double lag_s) const {
  if (model == GpsNoiseModel::Ar1) return std::pow(rho, lag_s);
  return fast_fraction * std::exp(-lag_s / fast_time_s) +
         (1 - fast_fraction) * std::exp(-lag_s / slow_time_s);
}

GpsNoiseOptions GpsNoiseOptions::measured() {
  // `facadelab-cli eval gps --dataset ../shared/data/chicago_gps_traces` (889 trips, 118,360
  // fixes, 78,925 matched): robust cross-track sigma 4.54 m; autocorrelation 0.92 at 3 s, 0.53
  // at 30 s, 0.40 at 60 s, 0.27 at 120 s, fitted as 0.40·exp(−t/15.2 s) + 0.60·exp(−t/126 s)
  // (see docs/benchmarks.md for the fit the command prints); 1.8 % of moving fixes farther
  // than 20 m from every OSM edge (median 29 m) — only the cross-track part of an outlier
  // shows, so the rate of isotropic 25–50 m displacements is set a little higher; outages
  // (gaps > 9 s) 49 per hour, mean 17.8 s (the data splits trips at 30 s gaps).
  GpsNoiseOptions o;
  o.model = GpsNoiseModel::Measured;
  o.sigma_m = 4.5;
  o.fast_fraction = 0.40;
  o.fast_time_s = 15.2;
  o.slow_time_s = 126.0;
  o.outlier_rate = 0.025;
  o.outlier_min_m = 25.0;
  o.outlier_max_m = 50.0;
  o.outages_per_hour = 49.0;
  o.outage_mean_s = 15.0;
  return o;
}

std::vector<GpsNoiseSample> sampleGpsNoise(int n, const GpsNoiseOptions& o, std::uint64_t seed) {
  o.Check();
  require(n >= 0 && n <= 10'000'000, "n", "fix count must be in [0, 1e7]");
  Rng rng(seed);
  std::vector<GpsNoiseSample> out(static_cast<std::size_t>(n));
  if (o.model == GpsNoiseModel::Ar1) {
    const double rho = o.rho, innov = std::sqrt(1 - rho * rho);
    cv::Point2d err(rng.normal(0, o.sigma_m), rng.normal(0, o.sigma_m));
    for (int i = 0; i < n; ++i) {
      if (i > 0)
        err = err * rho + cv::Point2d(rng.normal(0, o.sigma_m), rng.normal(0, o.sigma_m)) * innov;
      out[static_cast<std::size_t>(i)].error = err;
    }
    return out;
  }
  // Two AR(1) components, each stationary from the first fix.
  const double sf = o.sigma_m * std::sqrt(o.fast_fraction);
  const double ss = o.sigma_m * std::sqrt(1 - o.fast_fraction);
  const double rf = std::exp(-1.0 / o.fast_time_s), rs = std::exp(-1.0 / o.slow_time_s);
  const double inf = std::sqrt(1 - rf * rf), ins = std::sqrt(1 - rs * rs);
  cv::Point2d fast(rng.normal(0, sf), rng.normal(0, sf)), slow(rng.normal(0, ss), rng.normal(0, ss));
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      fast = fast * rf + cv::Point2d(rng.normal(0, sf), rng.normal(0, sf)) * inf;
      slow = slow * rs + cv::Point2d(rng.normal(0, ss), rng.normal(0, ss)) * ins;
    }
    out[static_cast<std::size_t>(i)].error = fast + slow;
  }
  for (auto& s : out) {
    if (!rng.bernoulli(o.outlier_rate)) continue;
    const double a = rng.uniform(0, 2 * std::numbers::pi);
    const double d = rng.uniform(o.outlier_min_m, o.outlier_max_m);
    s.error += cv::Point2d(d * std::cos(a), d * std::sin(a));
    s.outlier = true;
  }
  // Outages: a Poisson process of starts, exponential lengths of 2 to 30 s (the measured
  // traces show none longer). The first and last fix stay, so a track keeps its ends.
  const double perFix = o.outages_per_hour / 3600.0;
  for (int i = 1; i + 1 < n; ++i) {
    if (!rng.bernoulli(perFix)) continue;
    const double len = std::clamp(-o.outage_mean_s * std::log(1.0 - rng.uniform()), 2.0, 30.0);
    const int end = std::min(n - 1, i + static_cast<int>(std::lround(len)));
    for (int k = i; k < end; ++k) out[static_cast<std::size_t>(k)].dropped = true;
    i = end;
  }
  for (auto& s : out)
    if (s.dropped) s.outlier = false;
  return out;
}

}  // namespace fl::synth
