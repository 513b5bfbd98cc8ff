#include "engine/aerial/planner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <thread>

#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::aerial {

namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
constexpr double kInf = std::numeric_limits<double>::infinity();

// Arc-length position of (edge, u) along a building's perimeter.
struct Perimeter {
  std::vector<double> start;  // cumulative length at each vertex
  double total = 0.0;
  explicit Perimeter(const geometry::Polygon& poly) {
    const auto& p = poly.points;
    for (std::size_t i = 0; i < p.size(); ++i) {
      start.push_back(total);
      const cv::Point2d d = p[(i + 1) % p.size()] - p[i];
      total += std::hypot(d.x, d.y);
    }
  }
  double at(int edge, double u) const {
    const std::size_t e = static_cast<std::size_t>(edge);
    const double next = e + 1 < start.size() ? start[e + 1] : total;
    return start[e] + u * (next - start[e]);
  }
};

// Sparse per-bucket goodness a sample would deposit.
struct SampleRays {
  cv::Point2d q;
  std::vector<std::pair<int, double>> deposits;  // (bucket, summed goodness), bucket-sorted
};

template <class F>
void parallelFor(int n, F&& f) {
  const unsigned nThreads = std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int i = next++; i < n; i = next++) f(i);
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < nThreads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
}

}  // namespace

void PlanOptions::Check() const {
  view.Check();
  require(grid > 0.1, "grid", "sample grid cell must be > 0.1 m");
  require(bucket > 0.01, "bucket", "bucket width must be > 0.01 m");
  require(bucket_threshold > 0, "threshold", "bucket threshold must be > 0");
  require(max_guards >= 1, "max_guards", "max_guards must be >= 1");
  require(vertex_offset > 0, "vertex_offset", "vertex offset must be > 0");
  require(smoothing_samples >= 1, "smoothing_samples", "smoothing samples must be >= 1");
  require(particles >= 1, "particles", "particles must be >= 1");
  require(particle_variance > 0, "particle_variance", "particle variance must be > 0");
  require(stuck_steps >= 1, "stuck_steps", "stuck steps must be >= 1");
}

double pathLength(const std::vector<int>& order, const std::vector<std::vector<double>>& dist) {
  double len = 0.0;
  for (std::size_t k = 1; k < order.size(); ++k)
    len += dist[static_cast<std::size_t>(order[k - 1])][static_cast<std::size_t>(order[k])];
  return len;
}

double polylineLength(const std::vector<cv::Point2d>& pts) {
  double len = 0.0;
  for (std::size_t k = 1; k < pts.size(); ++k)
    len += std::hypot(pts[k].x - pts[k - 1].x, pts[k].y - pts[k - 1].y);
  return len;
}

std::vector<int> mstTraversal(const std::vector<std::vector<double>>& dist) {
  const int n = static_cast<int>(dist.size());
  if (n == 0) return {};
  // Prim's MST on the complete graph R*.
  std::vector<int> parent(static_cast<std::size_t>(n), -1);
  std::vector<double> key(static_cast<std::size_t>(n), kInf);
  std::vector<char> in(static_cast<std::size_t>(n), 0);
  key[0] = 0;
  std::vector<std::vector<std::pair<int, double>>> adj(static_cast<std::size_t>(n));
  for (int it = 0; it < n; ++it) {
    int u = -1;
    for (int v = 0; v < n; ++v)
      if (!in[static_cast<std::size_t>(v)] && (u < 0 || key[static_cast<std::size_t>(v)] < key[static_cast<std::size_t>(u)])) u = v;
    in[static_cast<std::size_t>(u)] = 1;
    if (parent[static_cast<std::size_t>(u)] >= 0) {
      const int p = parent[static_cast<std::size_t>(u)];
      const double w = dist[static_cast<std::size_t>(u)][static_cast<std::size_t>(p)];
      adj[static_cast<std::size_t>(u)].push_back({p, w});
      adj[static_cast<std::size_t>(p)].push_back({u, w});
    }
    for (int v = 0; v < n; ++v) {
      const double w = dist[static_cast<std::size_t>(u)][static_cast<std::size_t>(v)];
      if (!in[static_cast<std::size_t>(v)] && w < key[static_cast<std::size_t>(v)]) {
        key[static_cast<std::size_t>(v)] = w;
        parent[static_cast<std::size_t>(v)] = u;
      }
    }
  }
  // Height of the subtree hanging from v when entered from `from` (weighted).
  std::function<double(int, int)> height = [&](int v, int from) {
    double h = 0.0;
    for (const auto& [c, w] : adj[static_cast<std::size_t>(v)])
      if (c != from) h = std::max(h, w + height(c, v));
    return h;
  };
  int root = 0;
  double bestH = -1.0;
  for (int v = 0; v < n; ++v) {
    const double h = height(v, -1);
    if (h > bestH + 1e-9) bestH = h, root = v;
  }
  std::vector<int> order;
  std::function<void(int, int)> visit = [&](int v, int from) {
    order.push_back(v);
    std::vector<std::pair<double, int>> kids;
    for (const auto& [c, w] : adj[static_cast<std::size_t>(v)])
      if (c != from) kids.push_back({w + height(c, v), c});
    std::sort(kids.begin(), kids.end());  // shortest subtree first, tallest last
    for (const auto& k : kids) visit(k.second, v);
  };
  visit(root, -1);
  return order;
}

std::vector<int> twoOpt(std::vector<int> order, const std::vector<std::vector<double>>& dist) {
  const int n = static_cast<int>(order.size());
  auto d = [&](int a, int b) {
    return dist[static_cast<std::size_t>(order[static_cast<std::size_t>(a)])]
               [static_cast<std::size_t>(order[static_cast<std::size_t>(b)])];
  };
  bool improved = true;
  while (improved) {
    improved = false;
    // Reverse order[i..j]; an open path has no edge before 0 or after n-1.
    for (int i = 0; i < n - 1; ++i)
      for (int j = i + 1; j < n; ++j) {
        double before = 0.0, after = 0.0;
        if (i > 0) before += d(i - 1, i), after += d(i - 1, j);
        if (j < n - 1) before += d(j, j + 1), after += d(i, j + 1);
        if (after < before - 1e-9) {
          std::reverse(order.begin() + i, order.begin() + j + 1);
          improved = true;
        }
      }
  }
  return order;
}

std::vector<cv::Point2d> catmullRom(const std::vector<cv::Point2d>& pts, int samples) {
  if (pts.size() < 3) return pts;
  std::vector<cv::Point2d> out;
  const std::size_t n = pts.size();
  auto knot = [](double t, const cv::Point2d& a, const cv::Point2d& b) {
    return t + std::max(std::sqrt(std::hypot(b.x - a.x, b.y - a.y)), 1e-6);  // centripetal
  };
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const cv::Point2d p1 = pts[i], p2 = pts[i + 1];
    const cv::Point2d p0 = i > 0 ? pts[i - 1] : 2 * p1 - p2;
    const cv::Point2d p3 = i + 2 < n ? pts[i + 2] : 2 * p2 - p1;
    const double t0 = 0, t1 = knot(t0, p0, p1), t2 = knot(t1, p1, p2), t3 = knot(t2, p2, p3);
    for (int s = 0; s < samples; ++s) {
      const double t = t1 + (t2 - t1) * s / samples;
      const cv::Point2d a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1;
      const cv::Point2d a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2;
      const cv::Point2d a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3;
      const cv::Point2d b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2;
      const cv::Point2d b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3;
      out.push_back((t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2);
    }
  }
  out.push_back(pts.back());
  return out;
}

namespace {

// The visibility roadmap R (§3.1.4): guards and outward-offset building vertices, edges between
// mutually visible nodes, all-pairs shortest paths by Floyd–Warshall.
struct Roadmap {
  std::vector<cv::Point2d> nodes;  // guards first
  std::vector<std::vector<double>> dist;
  std::vector<std::vector<int>> next;

  std::vector<int> pathNodes(int a, int b) const {
    std::vector<int> p{a};
    while (a != b) {
      a = next[static_cast<std::size_t>(a)][static_cast<std::size_t>(b)];
      if (a < 0) return {};
      p.push_back(a);
    }
    return p;
  }
};

Roadmap buildRoadmap(const Scene& scene, const std::vector<cv::Point2d>& guards,
                     const cv::Rect2d& region, double offset, const JobContext& ctx) {
  Roadmap rm;
  rm.nodes = guards;
  const auto& bs = scene.buildings();
  for (int bi = 0; bi < static_cast<int>(bs.size()); ++bi) {
    if ((scene.buildingBounds(bi) & region).empty()) continue;
    const auto& p = bs[static_cast<std::size_t>(bi)].footprint.points;
    const std::size_t n = p.size();
    for (std::size_t i = 0; i < n; ++i) {
      const cv::Point2d prev = p[(i + n - 1) % n], cur = p[i], nxt = p[(i + 1) % n];
      auto normal = [](const cv::Point2d& a, const cv::Point2d& b) {
        const cv::Point2d e = b - a;
        const double l = std::hypot(e.x, e.y);
        return cv::Point2d(e.y / l, -e.x / l);
      };
      cv::Point2d dir = normal(prev, cur) + normal(cur, nxt);
      const double l = std::hypot(dir.x, dir.y);
      if (l < 1e-9) continue;
      dir *= 1.0 / l;
      // Convex corners point along the bisector; reflex corners too (both normals face out).
      const cv::Point2d node = cur + offset * dir;
      if (scene.buildingAt(node) >= 0) continue;
      if (!region.contains(node)) continue;
      rm.nodes.push_back(node);
    }
  }
  const int n = static_cast<int>(rm.nodes.size());
  rm.dist.assign(static_cast<std::size_t>(n), std::vector<double>(static_cast<std::size_t>(n), kInf));
  rm.next.assign(static_cast<std::size_t>(n), std::vector<int>(static_cast<std::size_t>(n), -1));
  parallelFor(n, [&](int i) {
    const std::size_t si = static_cast<std::size_t>(i);
    rm.dist[si][si] = 0;
    rm.next[si][si] = i;
    for (int j = i + 1; j < n; ++j) {
      const std::size_t sj = static_cast<std::size_t>(j);
      if (scene.segmentBlocked(rm.nodes[si], rm.nodes[sj])) continue;
      const double w = std::hypot(rm.nodes[si].x - rm.nodes[sj].x, rm.nodes[si].y - rm.nodes[sj].y);
      rm.dist[si][sj] = w;
      rm.next[si][sj] = j;
    }
  });
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const std::size_t si = static_cast<std::size_t>(i), sj = static_cast<std::size_t>(j);
      rm.dist[sj][si] = rm.dist[si][sj];
      rm.next[sj][si] = rm.next[si][sj] >= 0 ? i : -1;
    }
  ctx.throwIfCancelled();
  for (int k = 0; k < n; ++k) {
    const std::size_t sk = static_cast<std::size_t>(k);
    for (int i = 0; i < n; ++i) {
      const std::size_t si = static_cast<std::size_t>(i);
      const double dik = rm.dist[si][sk];
      if (dik == kInf) continue;
      for (int j = 0; j < n; ++j) {
        const std::size_t sj = static_cast<std::size_t>(j);
        const double nd = dik + rm.dist[sk][sj];
        if (nd < rm.dist[si][sj]) {
          rm.dist[si][sj] = nd;
          rm.next[si][sj] = rm.next[si][sk];
        }
      }
    }
  }
  return rm;
}

bool polylineBlocked(const Scene& scene, const std::vector<cv::Point2d>& pts, std::size_t from,
                     std::size_t to) {
  for (std::size_t k = from; k < to && k + 1 < pts.size(); ++k)
    if (scene.segmentBlocked(pts[k], pts[k + 1])) return true;
  return false;
}

// Catmull–Rom through the raw path; a span whose curve enters a building is refined by
// inserting the raw segment's midpoint (up to 3 times), then kept straight (§3.1.4: the
// smoothed path must stay drivable).
std::vector<cv::Point2d> smoothPath(const Scene& scene, std::vector<cv::Point2d> ctrl,
                                    int samples, int& fallbacks) {
  fallbacks = 0;
  if (ctrl.size() < 3) return ctrl;
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<cv::Point2d> curve = catmullRom(ctrl, samples);  // not const: returned by move
    std::vector<char> bad(ctrl.size() - 1, 0);
    bool any = false;
    for (std::size_t i = 0; i + 1 < ctrl.size(); ++i) {
      const std::size_t a = i * static_cast<std::size_t>(samples);
      if (polylineBlocked(scene, curve, a, a + static_cast<std::size_t>(samples))) bad[i] = 1, any = true;
    }
    if (!any) return curve;
    if (pass == 3) {
      // Straight fallback for spans still entering a building.
      std::vector<cv::Point2d> out;
      for (std::size_t i = 0; i + 1 < ctrl.size(); ++i) {
        const std::size_t a = i * static_cast<std::size_t>(samples);
        if (bad[i]) {
          ++fallbacks;
          out.push_back(ctrl[i]);
        } else {
          for (int s = 0; s < samples; ++s) out.push_back(curve[a + static_cast<std::size_t>(s)]);
        }
      }
      out.push_back(ctrl.back());
      // Joins between straight and curved spans are at control points (on the raw path), so
      // only re-check the curved spans' neighbours: a last safety pass on the whole curve.
      for (std::size_t k = 0; k + 1 < out.size(); ++k)
        if (scene.segmentBlocked(out[k], out[k + 1])) return ctrl;  // raw path is visible
      return out;
    }
    std::vector<cv::Point2d> refined;
    for (std::size_t i = 0; i + 1 < ctrl.size(); ++i) {
      refined.push_back(ctrl[i]);
      if (bad[i]) refined.push_back(0.5 * (ctrl[i] + ctrl[i + 1]));
    }
    refined.push_back(ctrl.back());
    ctrl = std::move(refined);
  }
  return ctrl;
}

Tour makeTour(const Scene& scene, const Roadmap& rm, const std::vector<int>& order, int samples) {
  Tour t;
  t.order = order;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (k == 0) {
      t.path.push_back(rm.nodes[static_cast<std::size_t>(order[0])]);
      continue;
    }
    std::vector<int> p = rm.pathNodes(order[k - 1], order[k]);
    if (p.empty()) p = {order[k - 1], order[k]};  // disconnected: straight hop (warned)
    for (std::size_t m = 1; m < p.size(); ++m) t.path.push_back(rm.nodes[static_cast<std::size_t>(p[m])]);
  }
  // Drop consecutive duplicates (coincident nodes).
  std::vector<cv::Point2d> clean;
  for (const auto& p : t.path)
    if (clean.empty() || std::hypot(p.x - clean.back().x, p.y - clean.back().y) > 1e-6)
      clean.push_back(p);
  t.path = clean;
  t.length = polylineLength(t.path);
  t.smoothed = smoothPath(scene, t.path, samples, t.smoothing_fallbacks);
  t.smoothed_length = polylineLength(t.smoothed);
  return t;
}

}  // namespace

std::vector<std::pair<int, double>> bucketDeposits(const Scene& scene, int building,
                                                   const cv::Point2d& q, const ViewOptions& view,
                                                   int buckets) {
  require(building >= 0 && building < static_cast<int>(scene.buildings().size()), "building",
          "building index out of range");
  require(buckets >= 1, "buckets", "must be >= 1");
  const Perimeter perim(scene.buildings()[static_cast<std::size_t>(building)].footprint);
  const double width = perim.total / buckets;
  std::map<int, double> acc;
  for (int k = 0; k < view.rays; ++k) {
    const RayGoodness g = rayGoodness(scene, building, q, rayDirection(k, view.rays), view);
    if (g.total <= 0) continue;
    const int b = std::min(buckets - 1, static_cast<int>(perim.at(g.hit.edge, g.hit.edgeParam) / width));
    acc[b] += g.total;
  }
  return {acc.begin(), acc.end()};
}

BuildingPlan planBuilding(const Scene& scene, int building, const PlanOptions& options,
                          const JobContext& ctx) {
  options.Check();
  require(building >= 0 && building < static_cast<int>(scene.buildings().size()), "building",
          "building index out of range");
  const auto t0 = Clock::now();
  const Building& B = scene.buildings()[static_cast<std::size_t>(building)];
  BuildingPlan plan;
  plan.id = B.id;
  plan.building = building;
  plan.threshold = options.bucket_threshold;

  const Perimeter perim(B.footprint);
  const int nb = std::max(1, static_cast<int>(std::ceil(perim.total / options.bucket - 1e-9)));
  plan.bucket_width = perim.total / nb;
  plan.buckets.assign(static_cast<std::size_t>(nb), 0.0);

  // Uniform samples: one per grid cell (jittered inside it), outside every building and
  // within d_max of B (§3.1.3, §3.1.5).
  ctx.setProgress(0.0, "sampling viewing positions");
  const double dmax = options.view.d_max;
  const cv::Rect2d box = scene.buildingBounds(building);
  const cv::Rect2d region(box.x - dmax, box.y - dmax, box.width + 2 * dmax, box.height + 2 * dmax);
  const int gx = static_cast<int>(std::ceil(region.width / options.grid));
  const int gy = static_cast<int>(std::ceil(region.height / options.grid));
  Rng rng(options.seed);
  std::vector<SampleRays> samples;
  for (int iy = 0; iy < gy; ++iy)
    for (int ix = 0; ix < gx; ++ix) {
      // Draw both jitters for every cell so the pattern does not depend on rejections.
      const double jx = rng.uniform(), jy = rng.uniform();
      const cv::Point2d q(region.x + (ix + jx) * options.grid, region.y + (iy + jy) * options.grid);
      if (scene.buildingAt(q) >= 0) continue;
      if (scene.distanceToBuilding(q, building) > dmax) continue;
      samples.push_back({q, {}});
    }
  plan.samples = static_cast<int>(samples.size());

  // Each sample's ray goodnesses toward B, binned into perimeter buckets.
  ctx.setProgress(0.05, "casting rays");
  std::atomic<bool> stop{false};
  auto castDeposits = [&](SampleRays& s) {
    s.deposits = bucketDeposits(scene, building, s.q, options.view, nb);
  };
  parallelFor(static_cast<int>(samples.size()), [&](int i) {
    if (stop) return;
    if ((i & 63) == 0 && ctx.stopRequested()) stop = true;
    castDeposits(samples[static_cast<std::size_t>(i)]);
  });
  ctx.throwIfCancelled();

  // GOODNESSGREEDY (§3.1.3): pick the sample adding the most unmet goodness until every
  // bucket meets its threshold or no sample adds anything.
  ctx.setProgress(0.5, "GOODNESSGREEDY");
  bool anyView = false;
  for (const auto& s : samples) anyView = anyView || !s.deposits.empty();
  if (!anyView)
    throw InputError(B.id, "no reachable view: no position outside the buildings within d_max = " +
                               std::to_string(dmax) + " m sees this footprint (check d_min/d_max, "
                               "FOV, neighbours)");
  std::vector<char> used(samples.size(), 0);
  const double thr = options.bucket_threshold;
  auto gainOf = [&](const SampleRays& sr) {
    double gain = 0.0;
    for (const auto& [b, g] : sr.deposits)
      gain += std::min(g, std::max(0.0, thr - plan.buckets[static_cast<std::size_t>(b)]));
    return gain;
  };
  auto addGuard = [&](const SampleRays& sr, double gain) {
    for (const auto& [b, g] : sr.deposits) plan.buckets[static_cast<std::size_t>(b)] += g;
    Guard guard;
    guard.position = sr.q;
    guard.gain = gain;
    guard.pick = static_cast<int>(plan.guards.size());
    guard.deposits = sr.deposits;
    plan.guards.push_back(guard);
    bool allMet = true;
    for (const double v : plan.buckets) allMet = allMet && v >= thr - 1e-9;
    return allMet;
  };
  if (options.method == PlanMethod::Particle) {
    // Online planner (§3.1.4): Gaussian samples around the current position; the one with the
    // best positional (unmet) goodness becomes the next guard and the robot moves there.
    ctx.setStage("particle planner");
    Rng prng(options.seed ^ 0x5bd1e995ULL);
    std::vector<int> seeing;
    for (std::size_t i = 0; i < samples.size(); ++i)
      if (!samples[i].deposits.empty()) seeing.push_back(static_cast<int>(i));
    cv::Point2d cur = samples[static_cast<std::size_t>(
        seeing[static_cast<std::size_t>(prng.uniformInt(0, static_cast<int>(seeing.size()) - 1))])].q;
    const double sigma = std::sqrt(options.particle_variance);
    int stuck = 0;
    bool done = false;
    while (!done && static_cast<int>(plan.guards.size()) < options.max_guards) {
      ctx.throwIfCancelled();
      std::vector<SampleRays> cand;
      for (int i = 0; i < options.particles; ++i) {
        const cv::Point2d q(cur.x + prng.normal(0, sigma), cur.y + prng.normal(0, sigma));
        if (scene.buildingAt(q) >= 0 || scene.distanceToBuilding(q, building) > dmax) continue;
        if (scene.segmentBlocked(cur, q)) continue;  // reachable by a straight move
        cand.push_back({q, {}});
      }
      parallelFor(static_cast<int>(cand.size()), [&](int i) { castDeposits(cand[static_cast<std::size_t>(i)]); });
      double bestGain = 1e-9;
      int best = -1;
      for (std::size_t i = 0; i < cand.size(); ++i) {
        const double g = gainOf(cand[i]);
        if (g > bestGain) bestGain = g, best = static_cast<int>(i);
      }
      if (best >= 0) {
        done = addGuard(cand[static_cast<std::size_t>(best)], bestGain);
        cur = cand[static_cast<std::size_t>(best)].q;
        stuck = 0;
        continue;
      }
      ++plan.random_steps;
      if (++stuck < options.stuck_steps) {
        // Random walk to a neighbouring sample.
        if (!cand.empty()) cur = cand[static_cast<std::size_t>(prng.uniformInt(0, static_cast<int>(cand.size()) - 1))].q;
        continue;
      }
      // Stuck: jump to the uniform sample with the most unmet goodness, if any remains.
      double g0 = 1e-9;
      int j = -1;
      for (std::size_t i = 0; i < samples.size(); ++i) {
        const double g = gainOf(samples[i]);
        if (g > g0) g0 = g, j = static_cast<int>(i);
      }
      if (j < 0) break;  // nothing left that any position can add
      ++plan.stuck_escapes;
      done = addGuard(samples[static_cast<std::size_t>(j)], g0);
      cur = samples[static_cast<std::size_t>(j)].q;
      stuck = 0;
    }
  }
  while (options.method == PlanMethod::Greedy &&
         static_cast<int>(plan.guards.size()) < options.max_guards) {
    ctx.throwIfCancelled();
    double bestGain = 1e-9;
    int best = -1;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (used[i]) continue;
      double gain = 0.0;
      for (const auto& [b, g] : samples[i].deposits)
        gain += std::min(g, std::max(0.0, thr - plan.buckets[static_cast<std::size_t>(b)]));
      if (gain > bestGain) bestGain = gain, best = static_cast<int>(i);
    }
    if (best < 0) break;
    used[static_cast<std::size_t>(best)] = 1;
    if (addGuard(samples[static_cast<std::size_t>(best)], bestGain)) break;
  }
  int covered = 0;
  for (const double v : plan.buckets) covered += v >= thr - 1e-9 ? 1 : 0;
  plan.fraction_covered = static_cast<double>(covered) / nb;
  // What every candidate together could deposit: the most any plan could reach per bucket.
  std::vector<double> reach(static_cast<std::size_t>(nb), 0.0);
  for (const auto& sr : samples)
    for (const auto& [b, g] : sr.deposits) reach[static_cast<std::size_t>(b)] += g;
  plan.reachable.assign(static_cast<std::size_t>(nb), 0);
  int reachable = 0, reachedCovered = 0;
  for (int b = 0; b < nb; ++b) {
    const bool r = reach[static_cast<std::size_t>(b)] >= thr - 1e-9;
    plan.reachable[static_cast<std::size_t>(b)] = r ? 1 : 0;
    reachable += r ? 1 : 0;
    reachedCovered += r && plan.buckets[static_cast<std::size_t>(b)] >= thr - 1e-9 ? 1 : 0;
  }
  plan.fraction_visible_covered = reachable ? static_cast<double>(reachedCovered) / reachable : 0.0;
  plan.blocked_length_m = (nb - reachable) * plan.bucket_width;
  // Headings and goodness of the chosen guards.
  for (auto& g : plan.guards) {
    std::vector<double> rays(static_cast<std::size_t>(options.view.rays));
    double sum = 0.0;
    for (int k = 0; k < options.view.rays; ++k) {
      rays[static_cast<std::size_t>(k)] =
          rayGoodness(scene, building, g.position, rayDirection(k, options.view.rays), options.view).total;
      sum += rays[static_cast<std::size_t>(k)];
    }
    g.goodness = sum / options.view.rays;
    g.heading_deg = bestHeading(rays, options.view, &g.window_goodness);
  }
  plan.seconds_guards = secondsSince(t0);

  // Tour (§3.1.4).
  ctx.setProgress(0.7, "roadmap and tour");
  const auto t1 = Clock::now();
  std::vector<cv::Point2d> gp;
  for (const auto& g : plan.guards) gp.push_back(g.position);
  const cv::Rect2d rmRegion(region.x - options.grid, region.y - options.grid,
                            region.width + 2 * options.grid, region.height + 2 * options.grid);
  const Roadmap rm = buildRoadmap(scene, gp, rmRegion, options.vertex_offset, ctx);
  const int ng = static_cast<int>(gp.size());
  std::vector<std::vector<double>> dg(static_cast<std::size_t>(ng), std::vector<double>(static_cast<std::size_t>(ng)));
  // Guards not connected to the first guard's component (e.g. in a closed courtyard) are
  // reached by a straight hop costed as 10× its length, so the order is still defined; such
  // hops are flagged by the path's straight segment.
  for (int i = 0; i < ng; ++i)
    for (int j = 0; j < ng; ++j) {
      const double d = rm.dist[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
      dg[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] =
          d < kInf ? d : 10.0 * std::hypot(gp[static_cast<std::size_t>(i)].x - gp[static_cast<std::size_t>(j)].x,
                                            gp[static_cast<std::size_t>(i)].y - gp[static_cast<std::size_t>(j)].y);
    }
  for (int j = 1; j < ng; ++j)
    if (rm.dist[0][static_cast<std::size_t>(j)] == kInf) {
      ctx.warn("building " + B.id + ": some guards are not connected outside the buildings; "
               "the tour hops straight between them");
      break;
    }
  std::vector<int> order;
  if (options.method == PlanMethod::Particle) {
    // The online planner's path visits the guards in the order it found them.
    for (int i = 0; i < ng; ++i) order.push_back(i);
  } else {
    order = mstTraversal(dg);
  }
  plan.tour = makeTour(scene, rm, order, options.smoothing_samples);
  plan.tour_2opt = makeTour(scene, rm, twoOpt(order, dg), options.smoothing_samples);
  plan.tour.length = pathLength(order, dg);
  plan.tour_2opt.length = pathLength(plan.tour_2opt.order, dg);
  plan.seconds_tour = secondsSince(t1);
  ctx.setProgress(1.0, "plan done");
  return plan;
}

}  // namespace fl::aerial
