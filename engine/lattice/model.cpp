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
      if (geom::segmentsIntersect(a.quad[i], a.quad[(i + 1) % 4], b.quad[j], b.quad[(j + 1) % 4]))
        return true;
  geom::Polygon pa, pb;
  pa.points.assign(a.quad.begin(), a.quad.end());
  pb.points.assign(b.quad.begin(), b.quad.end());
  return geom::contains(pa, b.center) || geom::contains(pb, a.center);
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
  return o.size() != before;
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

// Candidate right/up neighbours of node k with their E_score (5.4), into g.out[d][k]. Reads
// only tokens, patches, radius and spacing, so nodes can be computed in parallel.
void computeCandidates(LatticeGraph& g, int k, const GridIndex& index, std::vector<Candidate> (&pool)[2]) {
  const ModelOptions& options = g.options;
  const TokenKind kind = g.kind;
  const double tanCone = std::tan(options.cone_half_angle_deg * CV_PI / 180.0);
  const std::size_t prefilter = static_cast<std::size_t>(3 * options.max_candidates);
  const Token& tk = g.tokens[static_cast<std::size_t>(k)];
  const double r = nodeRadius(g, k);
  pool[0].clear();
  pool[1].clear();
  index.query(tk.center, r, [&](int l) {
    if (l == k) return;
    const Token& tl = g.tokens[static_cast<std::size_t>(l)];
    const cv::Point2d v = tl.center - tk.center;
    const double dist = std::hypot(v.x, v.y);
    if (dist > r || dist < 1e-9) return;
    int d = -1;
    if (v.x > 0 && std::abs(v.y) <= tanCone * v.x) d = 0;        // right
    else if (v.y < 0 && std::abs(v.x) <= tanCone * -v.y) d = 1;  // up (image y down)
    if (d < 0) return;
    const auto* pa = g.patches.empty() ? nullptr : &g.patches[static_cast<std::size_t>(k)];
    const auto* pb = g.patches.empty() ? nullptr : &g.patches[static_cast<std::size_t>(l)];
    const double b = pairTerm(tk, tl, static_cast<Dir>(d), kind, options, pa, pb);
    if (b < options.min_pair_term || b <= 0) return;
    Candidate c;
    c.node = l;
    c.logB = std::log(b);
    c.escore = b / std::sqrt(dist + options.score_epsilon);  // votes added below
    pool[d].push_back(c);
  });
  for (int d = 0; d < 2; ++d) {
    auto& p = pool[d];
    std::sort(p.begin(), p.end(), [](const Candidate& a, const Candidate& b) {
      return a.escore > b.escore || (a.escore == b.escore && a.node < b.node);
    });
    if (p.size() > prefilter) p.resize(prefilter);
    // votes(k, l) (eq. 5.4): other nodes within a threshold distance of the line through v_k
    // and v_l. The threshold is absolute (vote_distance x the token spacing for points, x
    // the token's height/width for quads) and the line is taken within the search radius of
    // its midpoint, so that short and long candidate vectors are judged on the same nodes.
    for (auto& c : p) {
      const Token& tl = g.tokens[static_cast<std::size_t>(c.node)];
      const cv::Point2d v = tl.center - tk.center;
      const double len = std::hypot(v.x, v.y);
      const double scale = kind == TokenKind::Point
                               ? g.spacing
                               : (d == 0 ? std::min(tokenHeight(tk), tokenHeight(tl))
                                         : std::min(tokenWidth(tk), tokenWidth(tl)));
      const double thr = options.vote_distance * scale;
      const cv::Point2d u = v / len;
      const cv::Point2d mid = 0.5 * (tk.center + tl.center);
      int votes = 0;
      index.query(mid, r, [&](int m) {
        if (m == k || m == c.node) return;
        const cv::Point2d w = g.tokens[static_cast<std::size_t>(m)].center - mid;
        if (std::abs(w.x * u.y - w.y * u.x) < thr && std::abs(w.dot(u)) <= r) ++votes;
      });
      c.escore *= (votes + 1);
    }
    std::sort(p.begin(), p.end(), [](const Candidate& a, const Candidate& b) {
      return a.escore > b.escore || (a.escore == b.escore && a.node < b.node);
    });
    if (p.size() > static_cast<std::size_t>(options.max_candidates))
      p.resize(static_cast<std::size_t>(options.max_candidates));
    g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)] = p;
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

// Candidates of the given nodes (all when `nodes` is null), in parallel (deterministic: each
// node writes only its own lists), then the reverse lists.
void computeAllCandidates(LatticeGraph& g, const std::vector<int>* nodes, const JobContext& ctx) {
  const GridIndex index(g.tokens, std::max(1.0, g.radius / 2));
  const int count = nodes ? static_cast<int>(nodes->size()) : g.size();
  std::atomic<bool> cancelled{false};
  cv::parallel_for_(cv::Range(0, count), [&](const cv::Range& range) {
    std::vector<Candidate> pool[2];
    for (int i = range.start; i < range.end; ++i) {
      if (i % 32 == 0 && ctx.stopRequested()) {
        cancelled = true;
        return;
      }
      computeCandidates(g, nodes ? (*nodes)[static_cast<std::size_t>(i)] : i, index, pool);
    }
  });
  if (cancelled) ctx.throwIfCancelled();
  rebuildReverseLists(g);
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
  if (changed.empty()) return;
  for (int v : changed) require(v >= 0 && v < n, "changed", "node out of range");
  // Corner patches of the changed quads (XC).
  if (g.kind == TokenKind::Quad && !image.empty()) {
    const int half = g.options.patch_size / 2;
    const cv::Mat padded = paddedGray(image, half);
    g.patches.resize(static_cast<std::size_t>(n));
    for (int v : changed) g.patches[static_cast<std::size_t>(v)] = cornerPatches(padded, half, g.tokens[static_cast<std::size_t>(v)]);
  }
  // The grid cell follows the largest radius (a larger added quad searches further).
  if (g.options.neighbour_radius <= 0 && g.kind == TokenKind::Quad)
    for (int v : changed) g.radius = std::max(g.radius, nodeRadius(g, v));
  if (g.radius <= 0) g.radius = 1.0;
  // Node k's candidates read the tokens within its radius r_k, and their votes the tokens within
  // 1.5 r_k (+ the vote band) of k: a node whose 2 r_k disc holds a changed node's old or new
  // centre is recomputed, the others keep their lists unchanged.
  std::vector<cv::Point2d> moved;
  for (int v : changed) moved.push_back(g.tokens[static_cast<std::size_t>(v)].center);
  for (const auto& c : oldCentres) moved.push_back(c);
  std::vector<int> affected;
  for (int k = 0; k < n; ++k) {
    const bool self = std::find(changed.begin(), changed.end(), k) != changed.end();
    const double r2 = 2.0 * nodeRadius(g, k);
    bool near = self;
    for (const auto& c : moved)
      near = near || cv::norm(g.tokens[static_cast<std::size_t>(k)].center - c) <= r2;
    if (near) affected.push_back(k);
  }
  computeAllCandidates(g, &affected, ctx);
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

double logPhi(const LatticeGraph& g, const LatticeState& s, int i) {
  const std::size_t k = static_cast<std::size_t>(i);
  const int deg = (s.right[k] >= 0) + (s.left[k] >= 0) + (s.up[k] >= 0) + (s.down[k] >= 0);
  return -g.options.gamma * (4 - deg) + logDeltaLinks(g, i, s.right[k], i, s.left[k], -1.0) +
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
