#include "engine/lattice/model.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <unordered_map>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/geometry/polygon.h"

namespace fl::lattice {

void ModelOptions::Check() const {
  require(beta > 0, "beta", "must be > 0");
  require(gamma >= 0, "gamma", "must be >= 0");
  require(gamma_points >= 0, "gamma_points", "must be >= 0");
  require(missing_delta > 0 && missing_delta <= 1, "missing_delta", "must be in (0, 1]");
  require(sigma_col > 0, "sigma_col", "must be > 0");
  require(sigma_cr > 0, "sigma_cr", "must be > 0");
  require(sigma_xc > 0, "sigma_xc", "must be > 0");
  require(overlap_term > 0 && overlap_term <= 1, "overlap_term", "must be in (0, 1]");
  require(patch_size >= 3 && patch_size % 2 == 1, "patch_size", "must be odd and >= 3");
  require(min_pair_term >= 0 && min_pair_term < 1, "min_pair_term", "must be in [0, 1)");
  require(cone_half_angle_deg > 5 && cone_half_angle_deg <= 60, "cone_half_angle_deg",
          "must be in (5, 60]");
  require(neighbour_radius >= 0, "neighbour_radius", "must be >= 0 (0 = auto)");
  require(max_candidates >= 1, "max_candidates", "must be >= 1");
  require(vote_distance > 0 && vote_distance < 1, "vote_distance", "must be in (0, 1)");
  require(score_epsilon > 0, "score_epsilon", "must be > 0");
}

namespace {

inline double gauss(double x, double sigma) { return std::exp(-x * x / (2 * sigma * sigma)); }

inline double logDelta(const cv::Point2d& t1, const cv::Point2d& t2, double beta) {
  const double s = 0.5 * (std::hypot(t1.x, t1.y) + std::hypot(t2.x, t2.y));
  if (s < 1e-9) return 0.0;
  return -beta * std::hypot(t1.x - t2.x, t1.y - t2.y) / s;
}

double pointLineDistance(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& p) {
  // |det [a 1; b 1; p 1]| / |ab|: the collinearity area of §5.3.2 as a distance.
  const cv::Point2d d = b - a;
  const double len = std::hypot(d.x, d.y);
  if (len < 1e-9) return std::hypot(p.x - a.x, p.y - a.y);
  return std::abs(d.x * (p.y - a.y) - d.y * (p.x - a.x)) / len;
}

// Cross ratio of four (nearly) collinear points from their 1-D coordinates on the line.
double crossRatio(const std::array<cv::Point2d, 4>& x) {
  cv::Point2d d = x[3] - x[0];
  const double len = std::hypot(d.x, d.y);
  if (len < 1e-9) return 1.0;
  d /= len;
  std::array<double, 4> s;
  for (int k = 0; k < 4; ++k) s[static_cast<std::size_t>(k)] = (x[static_cast<std::size_t>(k)] - x[0]).dot(d);
  const double den = (s[0] - s[2]) * (s[1] - s[3]);
  if (std::abs(den) < 1e-9) return 1.0;
  return (s[0] - s[1]) * (s[2] - s[3]) / den;
}

std::vector<float> cornerPatches(const cv::Mat& padded, int half, const Token& t) {
  const int ps = 2 * half + 1, n = ps * ps;
  std::vector<float> out(static_cast<std::size_t>(4 * n), 0.f);
  for (int k = 0; k < 4; ++k) {
    const int cx = static_cast<int>(std::lround(t.quad[static_cast<std::size_t>(k)].x));
    const int cy = static_cast<int>(std::lround(t.quad[static_cast<std::size_t>(k)].y));
    float* p = out.data() + k * n;
    double mean = 0.0;
    for (int y = 0; y < ps; ++y)
      for (int x = 0; x < ps; ++x) {
        const int px = std::clamp(cx + x, 0, padded.cols - 1);
        const int py = std::clamp(cy + y, 0, padded.rows - 1);
        p[y * ps + x] = padded.at<float>(py, px);
        mean += p[y * ps + x];
      }
    mean /= n;
    double ss = 0.0;
    for (int i = 0; i < n; ++i) {
      p[i] = static_cast<float>(p[i] - mean);
      ss += static_cast<double>(p[i]) * p[i];
    }
    const double norm = std::sqrt(ss);
    for (int i = 0; i < n; ++i) p[i] = norm > 1e-6 ? static_cast<float>(p[i] / norm) : 0.f;
  }
  return out;
}

// A uniform grid over token centres: the spatial index for neighbour queries.
class GridIndex {
 public:
  GridIndex(const std::vector<Token>& tokens, double cell) : cell_(std::max(1.0, cell)) {
    for (std::size_t i = 0; i < tokens.size(); ++i)
      cells_[key(cellOf(tokens[i].center.x), cellOf(tokens[i].center.y))].push_back(static_cast<int>(i));
  }
  template <class F>
  void query(const cv::Point2d& c, double r, F&& f) const {
    const int x0 = cellOf(c.x - r), x1 = cellOf(c.x + r), y0 = cellOf(c.y - r), y1 = cellOf(c.y + r);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        auto it = cells_.find(key(x, y));
        if (it == cells_.end()) continue;
        for (int i : it->second) f(i);
      }
  }

 private:
  int cellOf(double v) const { return static_cast<int>(std::floor(v / cell_)); }
  static std::int64_t key(int x, int y) {
    return (static_cast<std::int64_t>(x) << 32) ^ static_cast<std::uint32_t>(y);
  }
  double cell_;
  std::unordered_map<std::int64_t, std::vector<int>> cells_;
};

}  // namespace

bool quadsOverlap(const Token& a, const Token& b) {
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      if (geometry::segmentsIntersect(a.quad[i], a.quad[(i + 1) % 4], b.quad[j], b.quad[(j + 1) % 4]))
        return true;
  geometry::Polygon pa, pb;
  pa.points.assign(a.quad.begin(), a.quad.end());
  pb.points.assign(b.quad.begin(), b.quad.end());
  return geometry::contains(pa, b.center) || geometry::contains(pb, a.center);
}

double pairTerm(const Token& a, const Token& b, Dir d, TokenKind kind, const ModelOptions& o,
                const std::vector<float>* patchA, const std::vector<float>* patchB) {
  if (kind == TokenKind::Point) return 1.0;  // §5.4: B is unity for dots
  // Lines that must be shared by the two windows: for a horizontal edge the tops (p0 p3) and
  // bottoms (p1 p2); for a vertical edge the left (p0 p1) and right (p3 p2) sides.
  const auto& p = a.quad;
  const auto& q = b.quad;
  const std::array<cv::Point2d, 4> lineA =
      d == Dir::Right ? std::array<cv::Point2d, 4>{p[0], p[3], q[0], q[3]}
                      : std::array<cv::Point2d, 4>{q[0], q[1], p[0], p[1]};
  const std::array<cv::Point2d, 4> lineB =
      d == Dir::Right ? std::array<cv::Point2d, 4>{p[1], p[2], q[1], q[2]}
                      : std::array<cv::Point2d, 4>{q[3], q[2], p[3], p[2]};
  // COL in units of 10% of the windows' mean extent across the shared lines (their height
  // for a horizontal edge, width for a vertical one), so that σ_col = 4 is scale-free.
  const double across = d == Dir::Right ? 0.5 * (tokenHeight(a) + tokenHeight(b))
                                        : 0.5 * (tokenWidth(a) + tokenWidth(b));
  const double unit = std::max(1e-6, 0.1 * across);
  const double col = (pointLineDistance(lineA[0], lineA[1], lineA[2]) +
                      pointLineDistance(lineA[0], lineA[1], lineA[3]) +
                      pointLineDistance(lineB[0], lineB[1], lineB[2]) +
                      pointLineDistance(lineB[0], lineB[1], lineB[3])) / unit;
  const double bCol = gauss(col, o.sigma_col);
  const double crA = crossRatio(lineA), crB = crossRatio(lineB);
  const double cr = std::abs(crB) > 1e-9 ? std::abs(1.0 - crA / crB) : 1.0;
  const double bCr = gauss(cr, o.sigma_cr);
  const double bDh = std::exp(std::min(logDelta(lineA[1] - lineA[0], lineA[3] - lineA[2], o.beta),
                                       logDelta(lineB[1] - lineB[0], lineB[3] - lineB[2], o.beta)));
  // The cheap factors first: a pair already below min_pair_term needs no overlap test or NCC.
  const double cheap = bCol * bCr * bDh;
  if (cheap < o.min_pair_term) return cheap;
  const double bOvl = quadsOverlap(a, b) ? o.overlap_term : 1.0;
  if (cheap * bOvl < o.min_pair_term) return cheap * bOvl;
  double bXc = 1.0;
  if (patchA && patchB && !patchA->empty() && patchA->size() == patchB->size()) {
    const std::size_t n = patchA->size() / 4;
    const float* pa = patchA->data();
    const float* pb = patchB->data();
    float xc = 0.f;
    for (std::size_t i = 0; i < 4 * n; ++i) xc += pa[i] * pb[i];
    bXc = gauss(1.0 - xc / 4.0, o.sigma_xc);
  }
  return bCol * bCr * bDh * bOvl * bXc;
}

const Candidate* LatticeGraph::findCandidate(int from, int to, Dir d) const {
  for (const auto& c : out[static_cast<std::size_t>(d)][static_cast<std::size_t>(from)])
    if (c.node == to) return &c;
  return nullptr;
}

double LatticeGraph::logPairTerm(int from, int to, Dir d) const {
  if (const Candidate* c = findCandidate(from, to, d)) return c->logB;
  const auto* pa = patches.empty() ? nullptr : &patches[static_cast<std::size_t>(from)];
  const auto* pb = patches.empty() ? nullptr : &patches[static_cast<std::size_t>(to)];
  const double b = pairTerm(tokens[static_cast<std::size_t>(from)], tokens[static_cast<std::size_t>(to)], d, kind, options, pa, pb);
  return std::log(std::max(b, 1e-300));
}

bool LatticeGraph::removeCandidate(int from, int to, Dir d) {
  auto& o = out[static_cast<std::size_t>(d)][static_cast<std::size_t>(from)];
  auto& i = in[static_cast<std::size_t>(d)][static_cast<std::size_t>(to)];
  const auto before = o.size();
  o.erase(std::remove_if(o.begin(), o.end(), [&](const Candidate& c) { return c.node == to; }), o.end());
  i.erase(std::remove_if(i.begin(), i.end(), [&](const Candidate& c) { return c.node == from; }), i.end());
  if (o.size() == before) return false;
  pools.reset();  // `out` no longer follows from the pools
  return true;
}

namespace {

cv::Mat paddedGray(const cv::Mat& image, int half) {
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  if (image.channels() == 4) cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  cv::Mat grayF, padded;
  gray.convertTo(grayF, CV_32F);
  cv::copyMakeBorder(grayF, padded, half, half, half, half, cv::BORDER_REPLICATE);
  return padded;
}

// The search radius of node k (see buildGraph).
double nodeRadius(const LatticeGraph& g, int k) {
  if (g.options.neighbour_radius > 0 || g.kind == TokenKind::Point) return g.radius;
  const Token& t = g.tokens[static_cast<std::size_t>(k)];
  return 4.0 * std::max(tokenWidth(t), tokenHeight(t));
}

// Candidate right/up neighbours of node k (§5.3.2, eq. 5.4) in three steps:
//  1. the pool: every token within r_k in the right (up) cone whose pair term B passes
//     min_pair_term, with its base score B / sqrt(dist + ε), best first (ties: lower id);
//  2. votes for the first 3 x max_candidates of the pool: the nodes near the line v_k v_l;
//  3. the candidates: those entries by E_score = base x (votes + 1), the best max_candidates.
// The pools (with their votes) are kept in the graph so that an edit can update them
// (updateGraph) instead of recomputing them. Reads only tokens, patches, radius and spacing,
// so nodes can be computed in parallel.
bool poolOrder(const PoolEntry& a, const PoolEntry& b) {
  return a.base > b.base || (a.base == b.base && a.node < b.node);
}

// 0 = right, 1 = up (image y down), -1 = neither, for the vector from a node to another.
int coneDir(const cv::Point2d& v, double tanCone) {
  if (v.x > 0 && std::abs(v.y) <= tanCone * v.x) return 0;
  if (v.y < 0 && std::abs(v.x) <= tanCone * -v.y) return 1;
  return -1;
}

// The pool entry of the pair k -> l if l is a candidate of k (false otherwise).
bool poolEntry(const LatticeGraph& g, int k, int l, double r, double tanCone, int& d, PoolEntry& e) {
  if (l == k) return false;
  const Token& tk = g.tokens[static_cast<std::size_t>(k)];
  const Token& tl = g.tokens[static_cast<std::size_t>(l)];
  const cv::Point2d v = tl.center - tk.center;
  const double dist = std::hypot(v.x, v.y);
  if (dist > r || dist < 1e-9) return false;
  d = coneDir(v, tanCone);
  if (d < 0) return false;
  const auto* pa = g.patches.empty() ? nullptr : &g.patches[static_cast<std::size_t>(k)];
  const auto* pb = g.patches.empty() ? nullptr : &g.patches[static_cast<std::size_t>(l)];
  const double b = pairTerm(tk, tl, static_cast<Dir>(d), g.kind, g.options, pa, pb);
  if (b < g.options.min_pair_term || b <= 0) return false;
  e.node = l;
  e.votes = -1;
  e.logB = std::log(b);
  e.base = b / std::sqrt(dist + g.options.score_epsilon);
  return true;
}

void computePool(const LatticeGraph& g, int k, const GridIndex& index, std::vector<PoolEntry> (&pool)[2]) {
  const double tanCone = std::tan(g.options.cone_half_angle_deg * CV_PI / 180.0);
  const double r = nodeRadius(g, k);
  pool[0].clear();
  pool[1].clear();
  index.query(g.tokens[static_cast<std::size_t>(k)].center, r, [&](int l) {
    int d = -1;
    PoolEntry e;
    if (poolEntry(g, k, l, r, tanCone, d, e)) pool[d].push_back(e);
  });
  for (auto& p : pool) std::sort(p.begin(), p.end(), poolOrder);
}

// votes(k, l) of eq. 5.4: the nodes within a threshold distance of the line through v_k and v_l.
// The threshold is absolute (vote_distance x the token spacing for points, x the tokens'
// smaller height/width for quads) and the line is taken within the search radius r of its
// midpoint, so that short and long candidate vectors are judged on the same nodes.
struct VoteLine {
  cv::Point2d mid, u;
  double thr = 0.0, r = 0.0;
  VoteLine(const LatticeGraph& g, int k, int l, int d, double radius) : r(radius) {
    const Token& tk = g.tokens[static_cast<std::size_t>(k)];
    const Token& tl = g.tokens[static_cast<std::size_t>(l)];
    const cv::Point2d v = tl.center - tk.center;
    u = v / std::hypot(v.x, v.y);
    mid = 0.5 * (tk.center + tl.center);
    const double scale = g.kind == TokenKind::Point
                             ? g.spacing
                             : (d == 0 ? std::min(tokenHeight(tk), tokenHeight(tl))
                                       : std::min(tokenWidth(tk), tokenWidth(tl)));
    thr = g.options.vote_distance * scale;
  }
  bool votes(const cv::Point2d& c) const {
    const cv::Point2d w = c - mid;
    return std::abs(w.x * u.y - w.y * u.x) < thr && std::abs(w.dot(u)) <= r;
  }
};

int countVotes(const LatticeGraph& g, int k, int l, int d, double r, const GridIndex& index) {
  const VoteLine line(g, k, l, d, r);
  int votes = 0;
  // Every voter lies within sqrt(r² + thr²) <= r + thr of the midpoint: the query covers them
  // all whatever the grid's cell size (the counts do not depend on the index).
  index.query(line.mid, r + line.thr, [&](int m) {
    if (m != k && m != l && line.votes(g.tokens[static_cast<std::size_t>(m)].center)) ++votes;
  });
  return votes;
}

// Steps 2 and 3: the votes the first 3 x max_candidates pool entries still lack (votes < 0),
// then g.out[d][k].
void finishCandidates(LatticeGraph& g, int k, std::vector<PoolEntry> (&pool)[2], const GridIndex& index) {
  const std::size_t prefilter = 3 * static_cast<std::size_t>(g.options.max_candidates);
  const double r = nodeRadius(g, k);
  for (int d = 0; d < 2; ++d) {
    auto& p = pool[d];
    const std::size_t pre = std::min(p.size(), prefilter);
    std::vector<Candidate> c(pre);
    for (std::size_t i = 0; i < pre; ++i) {
      if (p[i].votes < 0) p[i].votes = countVotes(g, k, p[i].node, d, r, index);
      c[i].node = p[i].node;
      c[i].logB = p[i].logB;
      c[i].escore = p[i].base * (p[i].votes + 1);
    }
    std::sort(c.begin(), c.end(), [](const Candidate& a, const Candidate& b) {
      return a.escore > b.escore || (a.escore == b.escore && a.node < b.node);
    });
    if (c.size() > static_cast<std::size_t>(g.options.max_candidates))
      c.resize(static_cast<std::size_t>(g.options.max_candidates));
    g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)] = std::move(c);
  }
}

void rebuildReverseLists(LatticeGraph& g) {
  const int n = g.size();
  for (int d = 0; d < 2; ++d) g.in[static_cast<std::size_t>(d)].assign(static_cast<std::size_t>(n), {});
  for (int k = 0; k < n; ++k)
    for (int d = 0; d < 2; ++d)
      for (const auto& c : g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)]) {
        Candidate rc = c;
        rc.node = k;
        g.in[static_cast<std::size_t>(d)][static_cast<std::size_t>(c.node)].push_back(rc);
      }
}

// Runs f(k, pool) for k in [0, count) in parallel (deterministic: each node writes only its own
// lists), polling the stop token every few nodes; throws Cancelled after the loop if stopped.
template <class F>
void parallelNodes(int count, const JobContext& ctx, F&& f) {
  std::atomic<bool> cancelled{false};
  cv::parallel_for_(cv::Range(0, count), [&](const cv::Range& range) {
    std::vector<PoolEntry> pool[2];
    for (int i = range.start; i < range.end; ++i) {
      if (i % 4 == 0 && ctx.stopRequested()) {
        cancelled = true;
        return;
      }
      f(i, pool);
    }
  });
  if (cancelled) ctx.throwIfCancelled();
}

// Candidates of the given nodes (all when `nodes` is null; then the pools are kept in the
// graph for updateGraph), then the reverse lists.
void computeAllCandidates(LatticeGraph& g, const std::vector<int>* nodes, const JobContext& ctx) {
  const GridIndex index(g.tokens, std::max(1.0, g.radius / 2));
  const int count = nodes ? static_cast<int>(nodes->size()) : g.size();
  std::shared_ptr<CandidatePools> pools;
  if (!nodes) {
    pools = std::make_shared<CandidatePools>();
    pools->tokens = g.tokens;
    for (auto& p : pools->pool) p.resize(static_cast<std::size_t>(g.size()));
  }
  parallelNodes(count, ctx, [&](int i, std::vector<PoolEntry> (&pool)[2]) {
    const int k = nodes ? (*nodes)[static_cast<std::size_t>(i)] : i;
    computePool(g, k, index, pool);
    finishCandidates(g, k, pool, index);
    if (pools)
      for (int d = 0; d < 2; ++d) pools->pool[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)] = pool[d];
  });
  rebuildReverseLists(g);
  g.pools = std::move(pools);
}

bool sameToken(const Token& a, const Token& b) {
  for (std::size_t k = 0; k < 4; ++k)
    if (a.quad[k] != b.quad[k]) return false;
  return a.center == b.center;
}

}  // namespace

LatticeGraph buildGraph(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                        const ModelOptions& options, const JobContext& ctx) {
  options.Check();
  LatticeGraph g;
  g.tokens = std::move(tokens);
  g.kind = kind;
  g.options = options;
  const int n = g.size();
  for (int d = 0; d < 2; ++d) {
    g.out[static_cast<std::size_t>(d)].assign(static_cast<std::size_t>(n), {});
    g.in[static_cast<std::size_t>(d)].assign(static_cast<std::size_t>(n), {});
  }
  if (n < 2) return g;

  if (kind == TokenKind::Quad && !image.empty()) {
    const int half = options.patch_size / 2;
    const cv::Mat padded = paddedGray(image, half);
    g.patches.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i)
      g.patches[static_cast<std::size_t>(i)] = cornerPatches(padded, half, g.tokens[static_cast<std::size_t>(i)]);
  }
  ctx.throwIfCancelled();

  // Search radius: for points, a few times the median nearest-neighbour spacing; for quads a
  // few times each token's size (windows need not touch, §5.1).
  double pointRadius = 0.0;
  {
    // Median nearest-neighbour distance through a coarse grid (cell = image extent / sqrt(n)).
    double minX = 1e300, maxX = -1e300, minY = 1e300, maxY = -1e300;
    for (const auto& t : g.tokens) {
      minX = std::min(minX, t.center.x); maxX = std::max(maxX, t.center.x);
      minY = std::min(minY, t.center.y); maxY = std::max(maxY, t.center.y);
    }
    const double extent = std::max({maxX - minX, maxY - minY, 1.0});
    const double cell = extent / std::sqrt(static_cast<double>(n));
    GridIndex coarse(g.tokens, cell);
    std::vector<double> nn;
    nn.reserve(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      double best = 1e300;
      for (double r = cell; best > r && r < 4 * extent; r *= 2)
        coarse.query(g.tokens[static_cast<std::size_t>(i)].center, r, [&](int j) {
          if (j != i) best = std::min(best, cv::norm(g.tokens[static_cast<std::size_t>(j)].center - g.tokens[static_cast<std::size_t>(i)].center));
        });
      if (best < 1e299) nn.push_back(best);
    }
    if (!nn.empty()) {
      std::nth_element(nn.begin(), nn.begin() + static_cast<long>(nn.size() / 2), nn.end());
      pointRadius = 3.0 * nn[nn.size() / 2];
    }
  }
  g.spacing = pointRadius / 3.0;
  double maxRadius = options.neighbour_radius;
  if (maxRadius <= 0) {
    if (kind == TokenKind::Point) {
      maxRadius = pointRadius;
    } else {
      maxRadius = 0.0;
      for (const auto& t : g.tokens) maxRadius = std::max(maxRadius, 4.0 * std::max(tokenWidth(t), tokenHeight(t)));
    }
  }
  g.radius = maxRadius;
  computeAllCandidates(g, nullptr, ctx);
  ctx.setProgress(1.0);
  return g;
}

void updateGraph(LatticeGraph& g, const std::vector<int>& changed, const std::vector<cv::Point2d>& oldCentres,
                 const cv::Mat& image, const JobContext& ctx) {
  const int n = g.size();
  for (int d = 0; d < 2; ++d) {
    g.out[static_cast<std::size_t>(d)].resize(static_cast<std::size_t>(n));
    g.in[static_cast<std::size_t>(d)].resize(static_cast<std::size_t>(n));
  }
  for (int v : changed) require(v >= 0 && v < n, "changed", "node out of range");
  // The pools describe the tokens they were computed on; with them the changed nodes are
  // found by comparing tokens (whatever `changed` says), otherwise `changed` is trusted.
  const std::shared_ptr<const CandidatePools> base = g.pools;
  const bool incremental = base && static_cast<int>(base->tokens.size()) <= n &&
                           base->tokens.size() >= 2 && base->pool[0].size() == base->tokens.size();
  std::vector<char> isChanged(static_cast<std::size_t>(n), 0);
  for (int v : changed) isChanged[static_cast<std::size_t>(v)] = 1;
  if (incremental)
    for (int k = 0; k < n; ++k)
      isChanged[static_cast<std::size_t>(k)] =
          k >= static_cast<int>(base->tokens.size()) ||
          !sameToken(g.tokens[static_cast<std::size_t>(k)], base->tokens[static_cast<std::size_t>(k)]);
  std::vector<int> C;
  for (int k = 0; k < n; ++k)
    if (isChanged[static_cast<std::size_t>(k)]) C.push_back(k);
  if (C.empty()) return;
  g.pools.reset();  // stale once the tokens differ
  // Corner patches of the changed quads (XC).
  if (g.kind == TokenKind::Quad && !image.empty()) {
    const int half = g.options.patch_size / 2;
    const cv::Mat padded = paddedGray(image, half);
    g.patches.resize(static_cast<std::size_t>(n));
    for (int v : C) g.patches[static_cast<std::size_t>(v)] = cornerPatches(padded, half, g.tokens[static_cast<std::size_t>(v)]);
  }
  // The grid cell follows the largest radius (a larger added quad searches further).
  if (g.options.neighbour_radius <= 0 && g.kind == TokenKind::Quad)
    for (int v : C) g.radius = std::max(g.radius, nodeRadius(g, v));
  if (g.radius <= 0) g.radius = 1.0;
  // Node k's candidates read the tokens within its radius r_k, and their votes the tokens
  // within r_k / 2 + r_k + the vote band (< 2 r_k) of k: a node whose 2 r_k disc holds no
  // changed node's old or new centre keeps its lists unchanged.
  std::vector<cv::Point2d> oldC, newC;
  for (int v : C) {
    newC.push_back(g.tokens[static_cast<std::size_t>(v)].center);
    if (incremental && v < static_cast<int>(base->tokens.size()))
      oldC.push_back(base->tokens[static_cast<std::size_t>(v)].center);
  }
  if (!incremental) oldC = oldCentres;
  std::vector<int> affected;
  for (int k = 0; k < n; ++k) {
    const double r2 = 2.0 * nodeRadius(g, k);
    bool near = isChanged[static_cast<std::size_t>(k)];
    const cv::Point2d& ck = g.tokens[static_cast<std::size_t>(k)].center;
    for (const auto& c : newC) near = near || cv::norm(ck - c) <= r2;
    for (const auto& c : oldC) near = near || cv::norm(ck - c) <= r2;
    if (near) affected.push_back(k);
  }
  if (!incremental) {  // no pools (a graph of fewer than 2 tokens, or edited after its build)
    computeAllCandidates(g, &affected, ctx);
    return;
  }
  // With the pools, an affected unchanged node k only updates its pool: the changed nodes'
  // entries are dropped and recomputed (pair terms of k with the changed nodes alone), the
  // cached votes are corrected for the changed nodes' old and new centres, and only entries
  // that newly enter the first 3 x max_candidates are counted in full. Exactly the lists a
  // rebuild gives (LatticeSolverTest), at a fraction of the cost (docs/benchmarks.md).
  const GridIndex index(g.tokens, std::max(1.0, g.radius / 2));
  const double tanCone = std::tan(g.options.cone_half_angle_deg * CV_PI / 180.0);
  const std::size_t prefilter = 3 * static_cast<std::size_t>(g.options.max_candidates);
  parallelNodes(static_cast<int>(affected.size()), ctx, [&](int i, std::vector<PoolEntry> (&pool)[2]) {
    const int k = affected[static_cast<std::size_t>(i)];
    if (isChanged[static_cast<std::size_t>(k)]) {
      computePool(g, k, index, pool);
      finishCandidates(g, k, pool, index);
      return;
    }
    const double r = nodeRadius(g, k);
    for (int d = 0; d < 2; ++d) {
      const auto& src = base->pool[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
      pool[d].clear();
      for (const PoolEntry& e : src)
        if (!isChanged[static_cast<std::size_t>(e.node)]) pool[d].push_back(e);
    }
    for (int v : C) {
      int d = -1;
      PoolEntry e;
      if (poolEntry(g, k, v, r, tanCone, d, e)) pool[d].push_back(e);
    }
    for (int d = 0; d < 2; ++d) {
      auto& p = pool[d];
      std::sort(p.begin(), p.end(), poolOrder);
      const std::size_t pre = std::min(p.size(), prefilter);
      for (std::size_t j = 0; j < pre; ++j) {
        if (p[j].votes < 0) continue;  // counted in full by finishCandidates
        const VoteLine line(g, k, p[j].node, d, r);
        for (const auto& c : oldC) p[j].votes -= line.votes(c) ? 1 : 0;
        for (const auto& c : newC) p[j].votes += line.votes(c) ? 1 : 0;
      }
    }
    finishCandidates(g, k, pool, index);
  });
  rebuildReverseLists(g);
}

LatticeState::LatticeState(int n)
    : right(static_cast<std::size_t>(n), -1), up(static_cast<std::size_t>(n), -1),
      left(static_cast<std::size_t>(n), -1), down(static_cast<std::size_t>(n), -1),
      rightLogB(static_cast<std::size_t>(n), 0.0), upLogB(static_cast<std::size_t>(n), 0.0) {}

int LatticeState::edgeCount() const {
  int c = 0;
  for (std::size_t i = 0; i < right.size(); ++i) c += (right[i] >= 0) + (up[i] >= 0);
  return c;
}

void LatticeState::clearEdge(int from, Dir d) {
  auto& fwd = d == Dir::Right ? right : up;
  auto& rev = d == Dir::Right ? left : down;
  const int to = fwd[static_cast<std::size_t>(from)];
  if (to < 0) return;
  rev[static_cast<std::size_t>(to)] = -1;
  fwd[static_cast<std::size_t>(from)] = -1;
}

void LatticeState::setEdge(int from, int to, Dir d, double logB) {
  auto& fwd = d == Dir::Right ? right : up;
  auto& rev = d == Dir::Right ? left : down;
  clearEdge(from, d);
  const int old = rev[static_cast<std::size_t>(to)];
  if (old >= 0) clearEdge(old, d);
  fwd[static_cast<std::size_t>(from)] = to;
  rev[static_cast<std::size_t>(to)] = from;
  (d == Dir::Right ? rightLogB : upLogB)[static_cast<std::size_t>(from)] = logB;
}

namespace {

inline cv::Point2d vec(const LatticeGraph& g, int from, int to) {
  return g.tokens[static_cast<std::size_t>(to)].center - g.tokens[static_cast<std::size_t>(from)].center;
}

// log δ between the vectors from a to its neighbour na and from b to its neighbour nb (either
// may be missing), with sign s applied to the second (-1 for the opposite-vector symmetry).
inline double logDeltaLinks(const LatticeGraph& g, int a, int na, int b, int nb, double s) {
  if (na < 0 || nb < 0) return std::log(g.options.missing_delta);
  return logDelta(vec(g, a, na), s * vec(g, b, nb), g.options.beta);
}

}  // namespace

double degreeGamma(const LatticeGraph& g) {
  return g.kind == TokenKind::Point ? g.options.gamma_points : g.options.gamma;
}

double logPhi(const LatticeGraph& g, const LatticeState& s, int i) {
  const std::size_t k = static_cast<std::size_t>(i);
  const int deg = (s.right[k] >= 0) + (s.left[k] >= 0) + (s.up[k] >= 0) + (s.down[k] >= 0);
  // The window unary per link (window_evidence.h): a quarter of it for each of the node's
  // links, so each single-edge move of the chain and of the polish sees it (as an
  // all-or-nothing "has a link" term it only acted on a node's last link, and a non-window
  // with three good links kept them).
  const double unary = k < g.unary.size() ? 0.25 * deg * g.unary[k] : 0.0;
  return unary - degreeGamma(g) * (4 - deg) + logDeltaLinks(g, i, s.right[k], i, s.left[k], -1.0) +
         logDeltaLinks(g, i, s.up[k], i, s.down[k], -1.0);
}

double logPsi(const LatticeGraph& g, const LatticeState& s, int from, Dir d) {
  const std::size_t i = static_cast<std::size_t>(from);
  const int to = s.link(from, d);
  if (to < 0) return 0.0;
  const std::size_t j = static_cast<std::size_t>(to);
  if (d == Dir::Right)
    return logDeltaLinks(g, from, s.up[i], to, s.up[j], 1.0) +
           logDeltaLinks(g, from, s.down[i], to, s.down[j], 1.0) + s.rightLogB[i];
  return logDeltaLinks(g, from, s.right[i], to, s.right[j], 1.0) +
         logDeltaLinks(g, from, s.left[i], to, s.left[j], 1.0) + s.upLogB[i];
}

double logPosterior(const LatticeGraph& g, const LatticeState& s) {
  double lp = 0.0;
  for (int i = 0; i < s.size(); ++i) {
    lp += logPhi(g, s, i);
    lp += logPsi(g, s, i, Dir::Right) + logPsi(g, s, i, Dir::Up);
  }
  return lp;
}

double localLogPosterior(const LatticeGraph& g, const LatticeState& s, const int* nodes, int count) {
  // Edges are keyed by (from, dir) = 2 * from + dir; at most 4 per node.
  int keys[64];
  int nk = 0;
  double lp = 0.0;
  for (int a = 0; a < count; ++a) {
    const int v = nodes[a];
    if (v < 0) continue;
    bool seen = false;
    for (int b = 0; b < a; ++b) seen = seen || nodes[b] == v;
    if (seen) continue;
    lp += logPhi(g, s, v);
    const std::size_t k = static_cast<std::size_t>(v);
    if (s.right[k] >= 0) keys[nk++] = 2 * v;
    if (s.left[k] >= 0) keys[nk++] = 2 * s.left[k];
    if (s.up[k] >= 0) keys[nk++] = 2 * v + 1;
    if (s.down[k] >= 0) keys[nk++] = 2 * s.down[k] + 1;
  }
  std::sort(keys, keys + nk);
  nk = static_cast<int>(std::unique(keys, keys + nk) - keys);
  for (int e = 0; e < nk; ++e) lp += logPsi(g, s, keys[e] / 2, static_cast<Dir>(keys[e] % 2));
  return lp;
}

}  // namespace fl::lattice
