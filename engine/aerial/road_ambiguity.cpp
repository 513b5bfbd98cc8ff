#include "engine/aerial/road_ambiguity.h"
#include "engine/core/stats.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "engine/aerial/road_likelihood.h"

namespace fl::aerial {

void ambiguityTest(const AerialMap& map, const cv::Mat& prob, const TracerOptions& o,
                   TraceResult& r) {
  std::vector<cv::Point2d> pos, gps;
  for (const auto& tp : r.points)
    if (tp.has_fix) pos.push_back(tp.position), gps.push_back(tp.gps);
  const int n = static_cast<int>(pos.size());
  if (n < 4) return;
  // The normal of the traced path (right of its direction over ±3 fixes) and the cross-track
  // GPS residual per fix.
  std::vector<cv::Point2d> nrm(static_cast<std::size_t>(n));
  std::vector<double> cross;
  for (int i = 0; i < n; ++i) {
    const cv::Point2d d = pos[static_cast<std::size_t>(std::min(n - 1, i + 3))] -
                          pos[static_cast<std::size_t>(std::max(0, i - 3))];
    const double l = std::hypot(d.x, d.y);
    if (!(l > 1e-6)) continue;
    nrm[static_cast<std::size_t>(i)] = {d.y / l, -d.x / l};  // x east, y north: right of d
    cross.push_back(nrm[static_cast<std::size_t>(i)].dot(gps[static_cast<std::size_t>(i)] -
                                                         pos[static_cast<std::size_t>(i)]));
  }
  if (cross.size() < 4) return;
  const double bias = upperMedian(cross);  // the track's cross-track GPS bias if the trace is right
  const double step = map.metresPerPixel();
  const int R = static_cast<int>(std::ceil(o.ambiguity_radius_m / step));
  std::vector<double> E(static_cast<std::size_t>(2 * R + 1), 0.0);
  // At most 400 fixes (evenly): the mean P of a path does not need every metre.
  const int stride = (n + 399) / 400;
  for (int u = -R; u <= R; ++u) {
    double sum = 0.0;
    int m = 0;
    for (int i = 0; i < n; i += stride) {
      const cv::Point2d& q = nrm[static_cast<std::size_t>(i)];
      if (q.x == 0 && q.y == 0) continue;
      const cv::Point2d c = map.worldToPixel(pos[static_cast<std::size_t>(i)] + (u * step) * q);
      sum += sampleBilinear(prob, c.x, c.y, 0.0f);
      ++m;
    }
    E[static_cast<std::size_t>(u + R)] = m ? sum / m : 0.0;
  }
  // The trace's own evidence: the best offset within a lane of it.
  double e0 = 0.0;
  const int r0 = std::max(1, static_cast<int>(std::lround(2.0 / step)));
  for (int u = -r0; u <= r0; ++u) e0 = std::max(e0, E[static_cast<std::size_t>(u + R)]);
  if (!(e0 > 0)) return;
  const double s2 = 2.0 * o.ambiguity_bias_sigma_m * o.ambiguity_bias_sigma_m;
  for (int u = -R + 1; u < R; ++u) {
    const double e = E[static_cast<std::size_t>(u + R)];
    const double v = u * step;
    if (e < o.ambiguity_evidence_ratio * e0 || std::abs(v) < o.ambiguity_min_separation_m) continue;
    if (e < E[static_cast<std::size_t>(u + R - 1)] || e < E[static_cast<std::size_t>(u + R + 1)])
      continue;  // not a peak
    const double odds = std::exp(-((bias - v) * (bias - v) - bias * bias) / s2);
    if (odds > r.ambiguity) {
      r.ambiguity = odds;
      r.alternative_offset_m = {v, 0.0};
      r.alternative_evidence = e / e0;
    }
  }
}

}  // namespace fl::aerial
