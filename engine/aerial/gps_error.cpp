#include "engine/aerial/gps_error.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <unordered_map>

#include "engine/core/error.h"

namespace fl::aerial {

void GpsErrorOptions::Check() const {
  require(max_match_m > 0, "max_match_m", "must be > 0");
  require(heading_tolerance_deg > 0 && heading_tolerance_deg < 90, "heading_tolerance_deg",
          "must be in (0, 90) degrees");
  require(junction_clearance_m >= 0, "junction_clearance_m", "must be >= 0");
  require(min_speed_mps >= 0, "min_speed_mps", "must be >= 0");
  require(outlier_min_m > 0 && outlier_sigmas > 0, "outlier_min_m", "outlier bounds must be > 0");
  require(outage_factor > 1, "outage_factor", "must be > 1");
  require(max_lag_s > 0 && max_lag_s <= 3600, "max_lag_s", "must be in (0, 3600] s");
}

namespace {

// Edges bucketed on a square grid so the nearest-edge queries stay local.
class EdgeIndex {
 public:
  EdgeIndex(const RoadGraph& g, double cell) : cell_(cell) {
    for (int e = 0; e < static_cast<int>(g.edges.size()); ++e) {
      const cv::Point2d a = g.vertices[static_cast<std::size_t>(g.edges[static_cast<std::size_t>(e)].first)];
      const cv::Point2d b = g.vertices[static_cast<std::size_t>(g.edges[static_cast<std::size_t>(e)].second)];
      const long long x0 = key(std::min(a.x, b.x)), x1 = key(std::max(a.x, b.x));
      const long long y0 = key(std::min(a.y, b.y)), y1 = key(std::max(a.y, b.y));
      for (long long x = x0; x <= x1; ++x)
        for (long long y = y0; y <= y1; ++y) cells_[pack(x, y)].push_back(e);
    }
  }
  // Calls f(edge) for the edges in the cells within `r` of p (an edge may come twice).
  template <class F>
  void near(const cv::Point2d& p, double r, F&& f) const {
    for (long long x = key(p.x - r); x <= key(p.x + r); ++x)
      for (long long y = key(p.y - r); y <= key(p.y + r); ++y) {
        const auto it = cells_.find(pack(x, y));
        if (it != cells_.end())
          for (const int e : it->second) f(e);
      }
  }

 private:
  long long key(double v) const { return static_cast<long long>(std::floor(v / cell_)); }
  static long long pack(long long x, long long y) { return x * 1'000'003LL + y; }
  double cell_;
  std::unordered_map<long long, std::vector<int>> cells_;
};

struct Projection {
  double distance = 0.0;   // unsigned
  double t = 0.0;          // along the edge, 0..1
  cv::Point2d dir;         // unit a -> b
  cv::Point2d foot;
};

Projection project(const cv::Point2d& p, const cv::Point2d& a, const cv::Point2d& b) {
  Projection r;
  const cv::Point2d d = b - a;
  const double l2 = d.dot(d);
  r.t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  r.foot = a + r.t * d;
  r.distance = cv::norm(p - r.foot);
  r.dir = l2 > 0 ? d / std::sqrt(l2) : cv::Point2d(1, 0);
  return r;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

struct Matched {
  double t = 0.0;
  double offset = 0.0;  // signed, right of travel
  cv::Point2d dir;      // edge direction oriented along travel
};

}  // namespace

GpsErrorStats measureGpsError(const RoadGraph& graph, const std::vector<GpsTrace>& traces,
                              const GpsErrorOptions& o, const JobContext& ctx) {
  o.Check();
  for (const auto& [a, b] : graph.edges)
    if (a < 0 || b < 0 || a >= static_cast<int>(graph.vertices.size()) ||
        b >= static_cast<int>(graph.vertices.size()))
      throw InputError("road graph", "an edge names a vertex that does not exist");
  GpsErrorStats s;
  s.traces = static_cast<int>(traces.size());
  // Junctions: vertices of degree >= 3 (degree-2 vertices only shape a road's polyline).
  std::vector<int> degree(graph.vertices.size(), 0);
  for (const auto& [a, b] : graph.edges) ++degree[static_cast<std::size_t>(a)], ++degree[static_cast<std::size_t>(b)];
  const EdgeIndex index(graph, 50.0);
  const double cosTol = std::cos(o.heading_tolerance_deg * std::numbers::pi / 180.0);

  std::vector<double> intervals;
  for (const auto& tr : traces)
    for (std::size_t i = 1; i < tr.time_s.size(); ++i)
      if (tr.time_s[i] > tr.time_s[i - 1]) intervals.push_back(tr.time_s[i] - tr.time_s[i - 1]);
  s.median_interval_s = quantile(intervals, 0.5);
  const double outageGap = o.outage_factor * std::max(s.median_interval_s, 1e-9);

  std::vector<std::vector<Matched>> perTrace(traces.size());
  std::vector<double> offsets, nearestOfMoving, outages;
  for (std::size_t k = 0; k < traces.size(); ++k) {
    if (k % 32 == 0) {
      ctx.throwIfCancelled();
      ctx.setProgress(0.8 * static_cast<double>(k) / traces.size(), "matching fixes");
    }
    const auto& tr = traces[k];
    const std::size_t n = std::min(tr.time_s.size(), tr.position.size());
    s.fixes += static_cast<long long>(n);
    if (n >= 2) s.hours += (tr.time_s[n - 1] - tr.time_s[0]) / 3600.0;
    for (std::size_t i = 1; i < n; ++i) {
      const double gap = tr.time_s[i] - tr.time_s[i - 1];
      if (gap > outageGap) outages.push_back(gap);
    }
    for (std::size_t i = 1; i + 1 < n; ++i) {
      // Travel direction from the neighbours (a held fix repeats its predecessor: skipped).
      const double dt = tr.time_s[i + 1] - tr.time_s[i - 1];
      const cv::Point2d v = tr.position[i + 1] - tr.position[i - 1];
      if (!(dt > 0) || cv::norm(v) / dt < o.min_speed_mps ||
          cv::norm(tr.position[i] - tr.position[i - 1]) < 0.1)
        continue;
      // The neighbours straddle a gap: no reliable direction.
      if (dt > 2 * outageGap) continue;
      ++s.moving;
      const cv::Point2d heading = v / cv::norm(v);
      const cv::Point2d p = tr.position[i];
      double nearestAny = 1e300, best = 1e300;
      Projection bestP;
      int bestEdge = -1;
      const double reach = std::max(o.max_match_m, std::max(o.outlier_min_m, 200.0));
      index.near(p, reach, [&](int e) {
        const auto& ed = graph.edges[static_cast<std::size_t>(e)];
        const Projection pr = project(p, graph.vertices[static_cast<std::size_t>(ed.first)],
                                      graph.vertices[static_cast<std::size_t>(ed.second)]);
        nearestAny = std::min(nearestAny, pr.distance);
        if (std::abs(pr.dir.dot(heading)) >= cosTol && pr.distance < best)
          best = pr.distance, bestP = pr, bestEdge = e;
      });
      nearestOfMoving.push_back(nearestAny);
      if (bestEdge < 0 || best > o.max_match_m) continue;
      // Near a junction the nearest parallel edge may be the crossing road's neighbour.
      const auto& ed = graph.edges[static_cast<std::size_t>(bestEdge)];
      const cv::Point2d a = graph.vertices[static_cast<std::size_t>(ed.first)];
      const cv::Point2d b = graph.vertices[static_cast<std::size_t>(ed.second)];
      if ((degree[static_cast<std::size_t>(ed.first)] >= 3 && cv::norm(bestP.foot - a) < o.junction_clearance_m) ||
          (degree[static_cast<std::size_t>(ed.second)] >= 3 && cv::norm(bestP.foot - b) < o.junction_clearance_m))
        continue;
      const cv::Point2d dir = bestP.dir.dot(heading) >= 0 ? bestP.dir : -bestP.dir;
      // Right of travel in x-east, y-north metres: the cross product dir × (p - foot) < 0.
      const cv::Point2d rel = p - bestP.foot;
      const double signedOffset = -(dir.x * rel.y - dir.y * rel.x);
      perTrace[k].push_back({tr.time_s[i], signedOffset, dir});
    }
  }

  // Robust centre and spread of the matched offsets.
  for (const auto& m : perTrace)
    for (const auto& f : m) offsets.push_back(f.offset);
  s.matched = static_cast<long long>(offsets.size());
  if (!offsets.empty()) {
    const double med = quantile(offsets, 0.5);
    std::vector<double> dev;
    for (const double v : offsets) dev.push_back(std::abs(v - med));
    s.sigma_m = 1.4826 * quantile(dev, 0.5);
  }
  const double outlierAt = std::max(o.outlier_min_m, o.outlier_sigmas * s.sigma_m);
  std::vector<double> kept, absOff, outlierDist;
  for (const double v : offsets)
    if (std::abs(v) <= outlierAt) kept.push_back(v);
  for (const double d : nearestOfMoving)
    if (d > outlierAt) outlierDist.push_back(d);
  s.outliers = static_cast<long long>(outlierDist.size());
  s.outlier_rate = s.moving ? static_cast<double>(s.outliers) / static_cast<double>(s.moving) : 0.0;
  s.outlier_median_m = quantile(outlierDist, 0.5);
  double mean = 0.0, var = 0.0;
  for (const double v : kept) mean += v;
  mean = kept.empty() ? 0.0 : mean / static_cast<double>(kept.size());
  for (const double v : kept) var += (v - mean) * (v - mean), absOff.push_back(std::abs(v));
  var = kept.size() > 1 ? var / static_cast<double>(kept.size() - 1) : 0.0;
  s.mean_offset_m = mean;
  s.std_m = std::sqrt(var);
  s.p50_abs_offset_m = quantile(absOff, 0.5);
  s.p95_abs_offset_m = quantile(absOff, 0.95);

  // Autocorrelation of the offset about the mean, lags in whole median intervals.
  ctx.setProgress(0.85, "autocorrelation");
  const double step = std::max(s.median_interval_s, 1e-9);
  const int lags = std::max(1, static_cast<int>(o.max_lag_s / step));
  std::vector<double> num(static_cast<std::size_t>(lags) + 1, 0.0), den0(num.size(), 0.0),
      den1(num.size(), 0.0);
  std::vector<long long> cnt(num.size(), 0);
  for (const auto& m : perTrace) {
    for (std::size_t i = 0; i < m.size(); ++i) {
      if (std::abs(m[i].offset) > outlierAt) continue;
      for (std::size_t j = i; j < m.size(); ++j) {
        const double lag = m[j].t - m[i].t;
        if (lag > o.max_lag_s + 0.5 * step) break;
        const int b = static_cast<int>(std::lround(lag / step));
        if (b > lags || std::abs(m[j].offset) > outlierAt) continue;
        if (m[i].dir.dot(m[j].dir) < cosTol) continue;  // another road: offsets not comparable
        const double x = m[i].offset - mean, y = m[j].offset - mean;
        num[static_cast<std::size_t>(b)] += x * y;
        den0[static_cast<std::size_t>(b)] += x * x;
        den1[static_cast<std::size_t>(b)] += y * y;
        ++cnt[static_cast<std::size_t>(b)];
      }
    }
  }
  double prevLag = 0.0, prevR = 1.0;
  bool found = false;
  for (int b = 0; b <= lags; ++b) {
    const auto u = static_cast<std::size_t>(b);
    if (cnt[u] < 30) continue;
    const double r = num[u] / std::sqrt(std::max(den0[u] * den1[u], 1e-300));
    s.autocorrelation.push_back({b * step, r, cnt[u]});
    if (!found && b > 0 && r < std::exp(-1.0)) {
      const double e = std::exp(-1.0);
      s.correlation_time_s = prevLag + (prevR - e) / std::max(prevR - r, 1e-12) * (b * step - prevLag);
      found = true;
    }
    if (b > 0 || cnt[u] > 0) prevLag = b * step, prevR = r;
  }
  if (!found) s.correlation_time_s = o.max_lag_s;  // beyond the lags measured (a lower bound)
  s.rho_1hz = s.correlation_time_s > 0 ? std::exp(-1.0 / s.correlation_time_s) : 0.0;
  // Two-component fit on a log grid (a handful of lags: a grid search is exact enough).
  double bestErr = 1e300;
  for (double t1 = 0.5; t1 <= 120.0; t1 *= 1.05)
    for (double t2 = t1 * 1.5; t2 <= 3000.0; t2 *= 1.05)
      for (double a = 0.0; a <= 1.0 + 1e-9; a += 0.01) {
        double err = 0.0;
        for (const auto& l : s.autocorrelation) {
          if (l.lag_s <= 0) continue;
          const double m = a * std::exp(-l.lag_s / t1) + (1 - a) * std::exp(-l.lag_s / t2);
          err += (m - l.r) * (m - l.r);
        }
        if (err < bestErr) bestErr = err, s.fast_fraction = a, s.fast_time_s = t1, s.slow_time_s = t2;
      }
  if (s.autocorrelation.size() > 1)
    s.fit_rms = std::sqrt(bestErr / static_cast<double>(s.autocorrelation.size() - 1));

  s.outages = static_cast<long long>(outages.size());
  if (!outages.empty()) {
    double sum = 0.0;
    for (const double g : outages) sum += g;
    s.outage_mean_s = sum / static_cast<double>(outages.size());
    s.outage_p50_s = quantile(outages, 0.5);
    s.outage_p95_s = quantile(outages, 0.95);
    s.outage_max_s = *std::max_element(outages.begin(), outages.end());
  }
  s.outages_per_hour = s.hours > 0 ? static_cast<double>(s.outages) / s.hours : 0.0;
  ctx.setProgress(1.0, "done");
  return s;
}

}  // namespace fl::aerial
