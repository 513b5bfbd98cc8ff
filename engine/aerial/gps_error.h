#pragma once
// The error of real GPS traces measured against a road graph (what the particle filter's GPS
// term and the synthetic tracks of engine/synth should look like, §3.2.1, §3.2.5). The true
// position of a fix is unknown; its offset across the road it drives on is not: each moving fix
// is matched to the nearest graph edge whose direction agrees with the direction of travel, away
// from junctions, and the signed cross-track offset (positive = right of travel) is the observed
// error. Along-track error is invisible this way; the model takes the error to be isotropic.
//  - sigma: robust (1.4826 · MAD) spread of the offset about its mean — the mean itself is the
//    lane offset of a vehicle that keeps to the right, reported apart;
//  - autocorrelation: of the offset at lags of whole fix intervals, over pairs of fixes on
//    parallel edges of the same trip; the correlation time is where it falls to 1/e;
//  - outliers: moving fixes farther than max(outlier_min_m, outlier_sigmas · sigma) from every edge;
//  - outages: gaps between consecutive fixes longer than outage_factor × the median interval.
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::aerial {

struct RoadGraph {
  std::vector<cv::Point2d> vertices;  // metres
  std::vector<std::pair<int, int>> edges;
};

struct GpsTrace {
  std::vector<double> time_s;
  std::vector<cv::Point2d> position;  // same metres as the graph
};

struct GpsErrorOptions {
  double max_match_m = 30.0;           // a fix farther than this from a parallel edge: unmatched
  double heading_tolerance_deg = 20.0; // travel direction vs edge direction (mod 180°)
  double junction_clearance_m = 15.0;  // skip fixes projecting this close to a junction vertex
  double min_speed_mps = 2.0;          // below: no travel direction (and held fixes) — skipped
  double outlier_min_m = 20.0;
  double outlier_sigmas = 5.0;
  double outage_factor = 3.0;          // gap > factor × median interval = outage
  double max_lag_s = 120.0;            // autocorrelation up to this lag
  void Check() const;
};

struct GpsErrorStats {
  int traces = 0;
  long long fixes = 0;
  long long moving = 0;           // fixes with a travel direction
  long long matched = 0;          // moving fixes matched to a parallel edge away from junctions
  long long outliers = 0;
  double median_interval_s = 0.0;
  double mean_offset_m = 0.0;     // signed, right of travel (lane offset)
  double sigma_m = 0.0;           // robust std of the offset about the mean
  double std_m = 0.0;             // plain std (outliers excluded), for comparison
  double p50_abs_offset_m = 0.0, p95_abs_offset_m = 0.0;  // |offset|, matched fixes
  struct Lag {
    double lag_s = 0.0;
    double r = 0.0;
    long long pairs = 0;
  };
  std::vector<Lag> autocorrelation;
  double correlation_time_s = 0.0;  // lag where r falls to 1/e (interpolated)
  // Real autocorrelations drop fast and then decay slowly (receiver noise plus a bias that
  // stays for minutes): least-squares fit of a·exp(−t/τ_fast) + (1−a)·exp(−t/τ_slow).
  double fast_fraction = 0.0, fast_time_s = 0.0, slow_time_s = 0.0, fit_rms = 0.0;
  double rho_1hz = 0.0;             // exp(-1 / correlation_time): the AR(1) coefficient at 1 Hz
  double outlier_rate = 0.0;        // outliers / moving fixes
  double outlier_median_m = 0.0;    // distance of outliers to the nearest edge
  long long outages = 0;
  double outage_mean_s = 0.0, outage_p50_s = 0.0, outage_p95_s = 0.0, outage_max_s = 0.0;
  double hours = 0.0;             // total time covered by the traces (gaps included)
  double outages_per_hour = 0.0;
};

GpsErrorStats measureGpsError(const RoadGraph& graph, const std::vector<GpsTrace>& traces,
                              const GpsErrorOptions& options, const JobContext& ctx = JobContext());

}  // namespace fl::aerial
