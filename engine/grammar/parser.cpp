#include "engine/grammar/parser.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"
#include "engine/core/rng.h"

namespace fl::grammar {

void ParseOptions::Check() const {
  require(partitions >= 2 && partitions <= 32, "partitions", "p_w must be in [2, 32]");
  require(iterations >= 1 && iterations <= 10000000, "iterations", "must be in [1, 1e7]");
  require(burn_in >= 0 && burn_in < iterations, "burn_in", "must be in [0, iterations)");
  require(search_lines >= 0 && search_lines <= 100, "search_lines", "must be in [0, 100]");
  require(offset_sigma > 0.0, "offset_sigma", "must be > 0");
  require(leaf_weight >= 0.0, "leaf_weight", "must be >= 0");
  require(boundary_margin >= 0.0 && boundary_margin < 0.5, "boundary_margin", "must be in [0, 0.5)");
  require(min_region >= 1, "min_region", "must be >= 1");
  require(min_region_fraction >= 0.0 && min_region_fraction < 0.5, "min_region_fraction", "must be in [0, 0.5)");
  require(max_thickness >= 0.0 && max_thickness < 0.5, "max_thickness", "must be in [0, 0.5)");
  require(window_side == 0 || (window_side >= 8 && window_side <= 1024), "window_side",
          "must be 0 (median) or in [8, 1024]");
}

ParseConstraints ParseConstraints::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where, "constraints must be a JSON object");
  ParseConstraints c;
  if (j.contains("fixed")) {
    if (!j["fixed"].is_array()) throw InputError(where + ": fixed", "must be an array");
    for (std::size_t i = 0; i < j["fixed"].size(); ++i)
      c.fixed.push_back(Production::fromJson(j["fixed"][i], where + ": fixed[" + std::to_string(i) + "]"));
  }
  if (j.contains("leaves")) {
    if (!j["leaves"].is_array()) throw InputError(where + ": leaves", "must be an array");
    for (std::size_t i = 0; i < j["leaves"].size(); ++i) {
      if (!j["leaves"][i].is_string())
        throw InputError(where + ": leaves[" + std::to_string(i) + "]", "must be a region path string");
      c.leaves.push_back(j["leaves"][i].get<std::string>());
    }
  }
  for (const auto& f : c.fixed)
    for (const auto& l : c.leaves)
      if (f.region == l) throw InputError(where, "region \"" + l + "\" is both fixed split and leaf");
  return c;
}

nlohmann::json ParseConstraints::toJson() const {
  nlohmann::json j{{"fixed", nlohmann::json::array()}, {"leaves", leaves}};
  for (const auto& f : fixed) j["fixed"].push_back(f.toJson());
  return j;
}

std::vector<cv::Mat> rectifyWindows(const cv::Mat& image, const std::vector<std::array<cv::Point2d, 4>>& quads,
                                    cv::Size size) {
  cv::Mat grey = toGray(image);
  grey.convertTo(grey, CV_32F);
  std::vector<cv::Mat> out;
  const std::vector<cv::Point2f> dst{{0.f, 0.f}, {0.f, static_cast<float>(size.height)},
                                     {static_cast<float>(size.width), static_cast<float>(size.height)},
                                     {static_cast<float>(size.width), 0.f}};
  for (const auto& q : quads) {
    std::vector<cv::Point2f> src;
    src.reserve(q.size());
    for (const auto& c : q) src.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
    // Pixel centres: window pixel (i, j) at (i + 0.5, j + 0.5) maps into the image's (x - 0.5).
    cv::Mat H = cv::getPerspectiveTransform(dst, src);  // window -> image (edge coordinates)
    cv::Mat T1 = (cv::Mat_<double>(3, 3) << 1, 0, 0.5, 0, 1, 0.5, 0, 0, 1);
    cv::Mat T2 = (cv::Mat_<double>(3, 3) << 1, 0, -0.5, 0, 1, -0.5, 0, 0, 1);
    cv::Mat M = T2 * H * T1;
    cv::Mat w;
    cv::warpPerspective(grey, w, M, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
    out.push_back(w);
  }
  return out;
}

GradientData windowGradients(const std::vector<cv::Mat>& windows) {
  GradientData d;
  if (windows.empty()) return d;
  d.gx = cv::Mat::zeros(windows[0].size(), CV_64F);
  d.gy = d.gx.clone();
  for (const auto& w : windows) {
    cv::Mat gx, gy;
    cv::Sobel(w, gx, CV_64F, 1, 0, 3);
    cv::Sobel(w, gy, CV_64F, 0, 1, 3);
    gx = cv::abs(gx);
    gy = cv::abs(gy);
    // Normalise per window by a robust maximum (98th percentile of the larger component).
    cv::Mat m = cv::max(gx, gy);
    std::vector<double> v(m.begin<double>(), m.end<double>());
    std::nth_element(v.begin(), v.begin() + static_cast<long>(0.98 * static_cast<double>(v.size() - 1)), v.end());
    const double scale = std::max(1e-6, v[static_cast<std::size_t>(0.98 * static_cast<double>(v.size() - 1))]);
    cv::Mat nx = cv::min(gx / scale, 1.0), ny = cv::min(gy / scale, 1.0);
    d.gx += nx;
    d.gy += ny;
  }
  d.gx /= static_cast<double>(windows.size());
  d.gy /= static_cast<double>(windows.size());
  return d;
}

namespace {

struct IRect {
  int x0, y0, x1, y1;  // pixels [x0, x1) x [y0, y1)
  int w() const { return x1 - x0; }
  int h() const { return y1 - y0; }
};

IRect pixels(const cv::Rect2d& r, cv::Size size) {
  IRect p{static_cast<int>(std::lround(r.x)), static_cast<int>(std::lround(r.y)),
          static_cast<int>(std::lround(r.x + r.width)), static_cast<int>(std::lround(r.y + r.height))};
  p.x0 = std::clamp(p.x0, 0, size.width);
  p.x1 = std::clamp(p.x1, p.x0, size.width);
  p.y0 = std::clamp(p.y0, 0, size.height);
  p.y1 = std::clamp(p.y1, p.y0, size.height);
  return p;
}

// Sums of `g` along the split axis: for VSplit, row sums over the region's columns (index =
// row); for HSplit, column sums over its rows (index = column). Optionally mirrored about the
// window's vertical axis (columns only).
std::vector<double> profile(const cv::Mat& g, const IRect& r, SplitOp op) {
  std::vector<double> s;
  if (op == SplitOp::VSplit) {
    s.assign(static_cast<std::size_t>(g.rows), 0.0);
    for (int y = r.y0; y < r.y1; ++y) {
      const double* p = g.ptr<double>(y);
      double acc = 0;
      for (int x = r.x0; x < r.x1; ++x) acc += p[x];
      s[static_cast<std::size_t>(y)] = acc;
    }
  } else {
    s.assign(static_cast<std::size_t>(g.cols), 0.0);
    for (int y = r.y0; y < r.y1; ++y) {
      const double* p = g.ptr<double>(y);
      for (int x = r.x0; x < r.x1; ++x) s[static_cast<std::size_t>(x)] += p[x];
    }
  }
  return s;
}

double logSplit(const GradientData& d, const cv::Rect2d& region, SplitOp op, double ratio, double thickness,
                const ParseOptions& o) {
  const cv::Mat& g = op == SplitOp::VSplit ? d.gy : d.gx;
  const IRect r = pixels(region, g.size());
  const double extent = op == SplitOp::VSplit ? region.height : region.width;
  const double origin = op == SplitOp::VSplit ? region.y : region.x;
  const int lo = op == SplitOp::VSplit ? r.y0 : r.x0, hi = op == SplitOp::VSplit ? r.y1 : r.x1;
  const int across = op == SplitOp::VSplit ? r.w() : r.h();
  if (across <= 0 || hi - lo < 3) return -50.0;
  const std::vector<double> s = profile(g, r, op);
  const double hs = origin + ratio * extent - 0.5;  // split centre as a pixel index
  // The bar's two edges: rows a and a + sep (sep = 2 th in pixels, edge rows inclusive).
  const int sep = std::max(0, static_cast<int>(std::lround(2.0 * thickness * extent - 1.0)));
  double best = -1, bestR = hs;
  const int a0 = static_cast<int>(std::floor(hs - sep / 2.0 - o.search_lines));
  for (int a = a0; a <= a0 + 2 * o.search_lines + 1; ++a) {
    const int b = a + sep;
    const double R = a + sep / 2.0;
    if (a < lo || b >= hi || std::abs(R - hs) > o.search_lines) continue;
    const double m = s[static_cast<std::size_t>(a)] + s[static_cast<std::size_t>(b)];
    if (m > best) {
      best = m;
      bestR = R;
    }
  }
  if (best < 0) return -50.0;
  const double mean = best / (2.0 * across);
  const double off = bestR - hs;
  return std::log(std::max(mean, 1e-6)) - off * off / (2 * o.offset_sigma * o.offset_sigma);
}

double logLeaf(const GradientData& d, const cv::Rect2d& region, const ParseOptions& o) {
  const IRect r = pixels(region, d.gx.size());
  if (r.w() <= 0 || r.h() <= 0) return -50.0;
  auto ramp = [&](int i, int a, int b, int full) {  // weight of index i in [a, b): 0 at the boundary
    const double m = o.boundary_margin * full;
    if (m <= 0) return 1.0;
    const double dist = std::min(i - a, b - 1 - i);
    return std::clamp(dist / m, 0.0, 1.0);
  };
  double sr = 0, sc = 0;
  const std::vector<double> rows = profile(d.gy, r, SplitOp::VSplit);
  for (int y = r.y0; y < r.y1; ++y) sr = std::max(sr, rows[static_cast<std::size_t>(y)] * ramp(y, r.y0, r.y1, d.gy.rows));
  const std::vector<double> cols = profile(d.gx, r, SplitOp::HSplit);
  for (int x = r.x0; x < r.x1; ++x) sc = std::max(sc, cols[static_cast<std::size_t>(x)] * ramp(x, r.x0, r.x1, d.gx.cols));
  return -o.leaf_weight * std::max(sr / r.w(), sc / r.h());
}

double logLikelihoodRec(const ParseNode& n, const cv::Rect2d& region, const GradientData& d,
                        const ParseOptions& o) {
  if (n.leaf) {
    // Prior: no leaf thinner than the smallest pane (children of perturbed parents can be).
    const double minW = std::max<double>(o.min_region, o.min_region_fraction * d.gx.cols);
    const double minH = std::max<double>(o.min_region, o.min_region_fraction * d.gx.rows);
    if (region.width < minW - 1.0 || region.height < minH - 1.0) return -1e6;
    return logLeaf(d, region, o);
  }
  cv::Rect2d a, b;
  splitRegion(region, n.op, n.ratio, n.thickness, a, b);
  return logSplit(d, region, n.op, n.ratio, n.thickness, o) + logLikelihoodRec(n.children[0], a, d, o) +
         logLikelihoodRec(n.children[1], b, d, o);
}

// Data-driven proposal of the attributes of one split of `region` (§6.2): the bar's edge rows
// a and b = a + sep (centre (a + b) / 2, half-width (sep + 1) / 2 pixels) with weight
// ((S(a) + S(b)) / 2)^4 from the gradient profile S of the region.
struct AttributeProposal {
  std::vector<int> centres2;                      // a + b
  std::vector<std::vector<int>> seps;             // per centre: the separations proposed
  std::vector<std::vector<double>> sepWeights;    // ... and their weights
  std::vector<double> centreWeights;
  double total = 0;
  bool empty() const { return total <= 0; }
};

AttributeProposal attributeProposal(const GradientData& d, const cv::Rect2d& region, SplitOp op,
                                    const ParseOptions& o) {
  AttributeProposal ap;
  const cv::Mat& g = op == SplitOp::VSplit ? d.gy : d.gx;
  const IRect r = pixels(region, g.size());
  const int across = op == SplitOp::VSplit ? r.w() : r.h();
  const int lo = op == SplitOp::VSplit ? r.y0 : r.x0, hi = op == SplitOp::VSplit ? r.y1 : r.x1;
  if (across <= 0) return ap;
  std::vector<double> s = profile(g, r, op);
  if (op == SplitOp::HSplit) {  // horizontally symmetric splits: mirror about the window axis
    std::vector<double> m = s;
    const int W = g.cols;
    for (int x = lo; x < hi; ++x) {
      const int mx = W - 1 - x;
      if (mx >= lo && mx < hi) m[static_cast<std::size_t>(x)] = 0.5 * (s[static_cast<std::size_t>(x)] + s[static_cast<std::size_t>(mx)]);
    }
    s = m;
  }
  for (double& v : s) v /= across;
  const int full = op == SplitOp::VSplit ? g.rows : g.cols;
  const int minLeaf = std::max(o.min_region, static_cast<int>(std::ceil(o.min_region_fraction * full)));
  const int maxSep = std::max(0, static_cast<int>(std::floor(2.0 * o.max_thickness * full)) - 1);
  for (int c2 = 2 * (lo + minLeaf); c2 <= 2 * (hi - 1 - minLeaf); ++c2) {
    std::vector<int> sp;
    std::vector<double> sw;
    double best = 0;
    for (int sep = c2 % 2; sep <= maxSep; sep += 2) {
      const int a = (c2 - sep) / 2, b = a + sep;
      if (a < lo + minLeaf || b > hi - 1 - minLeaf) break;
      const double v = 0.5 * (s[static_cast<std::size_t>(a)] + s[static_cast<std::size_t>(b)]);
      const double w = std::pow(v, 4.0) + 1e-9;
      sp.push_back(sep);
      sw.push_back(w);
      best = std::max(best, w);
    }
    if (sp.empty()) continue;
    ap.centres2.push_back(c2);
    ap.seps.push_back(std::move(sp));
    ap.sepWeights.push_back(std::move(sw));
    ap.centreWeights.push_back(best);
    ap.total += best;
  }
  return ap;
}

// Samples (ratio, thickness) of a split; returns log q of the choice.
double sampleAttributes(const AttributeProposal& ap, const cv::Rect2d& region, SplitOp op, Rng& rng,
                        double& ratio, double& thickness) {
  const std::size_t ci = rng.categorical(ap.centreWeights);
  const auto& sw = ap.sepWeights[ci];
  const std::size_t ti = rng.categorical(sw);
  double tsum = 0;
  for (double w : sw) tsum += w;
  const double extent = op == SplitOp::VSplit ? region.height : region.width;
  const double origin = op == SplitOp::VSplit ? region.y : region.x;
  ratio = (ap.centres2[ci] / 2.0 + 0.5 - origin) / extent;
  thickness = ((ap.seps[ci][ti] + 1) / 2.0) / extent;
  return std::log(ap.centreWeights[ci] / ap.total) + std::log(sw[ti] / tsum);
}

// log q of given attributes under the proposal (for the reverse move); -inf if not proposable.
double attributeLogProb(const AttributeProposal& ap, const cv::Rect2d& region, SplitOp op, double ratio,
                        double thickness) {
  const double extent = op == SplitOp::VSplit ? region.height : region.width;
  const double origin = op == SplitOp::VSplit ? region.y : region.x;
  const int c2 = static_cast<int>(std::lround(2.0 * (origin + ratio * extent - 0.5)));
  const int sep = static_cast<int>(std::lround(2.0 * thickness * extent - 1.0));
  for (std::size_t i = 0; i < ap.centres2.size(); ++i) {
    if (ap.centres2[i] != c2) continue;
    const auto& sw = ap.sepWeights[i];
    double tsum = 0;
    for (double w : sw) tsum += w;
    for (std::size_t k = 0; k < sw.size(); ++k)
      if (ap.seps[i][k] == sep) return std::log(ap.centreWeights[i] / ap.total) + std::log(sw[k] / tsum);
    return -std::numeric_limits<double>::infinity();
  }
  return -std::numeric_limits<double>::infinity();
}

struct State {
  std::vector<Production> derivation;
  ParseNode tree;
  double logL = -std::numeric_limits<double>::infinity();
  double logQ = 0;  // log probability of generating it by the global proposal
};

class Sampler {
 public:
  Sampler(const GradientData& d, cv::Size size, const ParseOptions& o, const ParseConstraints& c)
      : d_(d), full_(0, 0, size.width, size.height), o_(o), c_(c) {}

  const AttributeProposal& proposal(const cv::Rect2d& region, SplitOp op) {
    const auto key = std::make_tuple(std::lround(region.x * 64), std::lround(region.y * 64),
                                     std::lround(region.width * 64), std::lround(region.height * 64),
                                     static_cast<int>(op));
    auto it = cache_.find(key);
    if (it == cache_.end()) it = cache_.emplace(key, attributeProposal(d_, region, op, o_)).first;
    return it->second;
  }

  bool isForbidden(const std::string& path) const {
    return std::find(c_.leaves.begin(), c_.leaves.end(), path) != c_.leaves.end();
  }
  const Production* fixedAt(const std::string& path) const {
    for (const auto& f : c_.fixed)
      if (f.region == path) return &f;
    return nullptr;
  }

  // Global move (§6.2): reset to S and derive p_w leaves. False if the derivation failed.
  bool propose(Rng& rng, State& s) {
    s = State();
    struct Leaf {
      std::string path;
      cv::Rect2d rect;
    };
    std::vector<Leaf> leaves{{"0", full_}};
    int applied = 0;
    auto apply = [&](std::size_t li, const Production& p) {
      cv::Rect2d a, b;
      splitRegion(leaves[li].rect, p.op, p.ratio, p.thickness, a, b);
      const std::string path = leaves[li].path;
      leaves.erase(leaves.begin() + static_cast<long>(li));
      leaves.push_back({path + "/0", a});
      leaves.push_back({path + "/1", b});
      s.derivation.push_back(p);
    };
    while (true) {
      bool any = true;
      while (any) {  // fixed productions are applied as soon as their region exists
        any = false;
        for (std::size_t i = 0; i < leaves.size(); ++i)
          if (const Production* f = fixedAt(leaves[i].path)) {
            apply(i, *f);
            ++applied;
            any = true;
            break;
          }
      }
      if (static_cast<int>(leaves.size()) >= o_.partitions) break;
      std::vector<std::size_t> open;
      for (std::size_t i = 0; i < leaves.size(); ++i)
        if (!isForbidden(leaves[i].path)) open.push_back(i);
      if (open.empty()) return false;
      const std::size_t li = open[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(open.size()) - 1))];
      std::vector<SplitOp> ops;
      for (SplitOp op : {SplitOp::HSplit, SplitOp::VSplit})
        if (!proposal(leaves[li].rect, op).empty()) ops.push_back(op);
      if (ops.empty()) return false;
      const SplitOp op = ops[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(ops.size()) - 1))];
      Production p;
      p.region = leaves[li].path;
      p.op = op;
      s.logQ += std::log(1.0 / static_cast<double>(open.size())) + std::log(1.0 / static_cast<double>(ops.size()));
      s.logQ += sampleAttributes(proposal(leaves[li].rect, op), leaves[li].rect, op, rng, p.ratio, p.thickness);
      apply(li, p);
    }
    if (static_cast<int>(leaves.size()) != o_.partitions || applied != static_cast<int>(c_.fixed.size())) return false;
    s.tree = treeFromDerivation(s.derivation);
    s.logL = logLikelihoodRec(s.tree, full_, d_, o_);
    return true;
  }

  // Local move: re-sample the attributes of one non-fixed split of `cur`. Returns the log of
  // q(old | new) - q(new | old) in `logRatio`. False if no split can be re-sampled.
  bool perturb(Rng& rng, const State& cur, State& next, double& logRatio) {
    std::vector<std::size_t> free;
    for (std::size_t i = 0; i < cur.derivation.size(); ++i)
      if (!fixedAt(cur.derivation[i].region)) free.push_back(i);
    if (free.empty()) return false;
    const std::size_t k = free[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(free.size()) - 1))];
    const Production& p = cur.derivation[k];
    // Region of p in the current tree.
    std::vector<cv::Rect2d> leaves, bars;
    cv::Rect2d region = full_;
    std::function<bool(const ParseNode&, const cv::Rect2d&)> find = [&](const ParseNode& n, const cv::Rect2d& r) {
      if (n.path == p.region) {
        region = r;
        return true;
      }
      if (n.leaf) return false;
      cv::Rect2d a, b;
      splitRegion(r, n.op, n.ratio, n.thickness, a, b);
      return find(n.children[0], a) || find(n.children[1], b);
    };
    if (!find(cur.tree, full_)) return false;
    const AttributeProposal& ap = proposal(region, p.op);
    if (ap.empty()) return false;
    next = cur;
    Production& q = next.derivation[k];
    const double fwd = sampleAttributes(ap, region, p.op, rng, q.ratio, q.thickness);
    const double rev = attributeLogProb(ap, region, p.op, p.ratio, p.thickness);
    if (!std::isfinite(rev)) return false;
    logRatio = rev - fwd;
    next.tree = treeFromDerivation(next.derivation);
    next.logL = logLikelihoodRec(next.tree, full_, d_, o_);
    next.logQ = cur.logQ - rev + fwd;  // approximate: keeps the global-move ratio consistent
    return true;
  }

 private:
  const GradientData& d_;
  cv::Rect2d full_;
  const ParseOptions& o_;
  const ParseConstraints& c_;
  std::map<std::tuple<long, long, long, long, int>, AttributeProposal> cache_;
};

std::array<cv::Point2d, 4> toQuad(const cv::Rect2d& r, const cv::Matx33d& H) {
  std::array<cv::Point2d, 4> q;
  const cv::Point2d c[4] = {{r.x, r.y}, {r.x, r.y + r.height}, {r.x + r.width, r.y + r.height}, {r.x + r.width, r.y}};
  for (int i = 0; i < 4; ++i) {
    const cv::Vec3d v = H * cv::Vec3d(c[i].x, c[i].y, 1.0);
    q[static_cast<std::size_t>(i)] = {v[0] / v[2], v[1] / v[2]};
  }
  return q;
}

cv::Matx33d windowToImage(const std::array<cv::Point2d, 4>& quad, cv::Size size) {
  const std::vector<cv::Point2f> dst{{0.f, 0.f}, {0.f, static_cast<float>(size.height)},
                                     {static_cast<float>(size.width), static_cast<float>(size.height)},
                                     {static_cast<float>(size.width), 0.f}};
  std::vector<cv::Point2f> src;
  src.reserve(quad.size());
  for (const auto& c : quad) src.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
  cv::Mat H = cv::getPerspectiveTransform(dst, src);
  return cv::Matx33d(H);
}

}  // namespace

double logLikelihood(const ParseNode& tree, const GradientData& data, const ParseOptions& options) {
  return logLikelihoodRec(tree, cv::Rect2d(0, 0, data.gx.cols, data.gx.rows), data, options);
}

ParseResult parseWindows(const cv::Mat& image, const std::vector<std::array<cv::Point2d, 4>>& quads,
                         const ParseOptions& o, const ParseConstraints& c, const JobContext& ctx) {
  o.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  if (quads.size() < 2)
    throw InputError("lattice", "needs at least 2 windows to parse (got " + std::to_string(quads.size()) + ")");
  std::vector<double> ws, hs;
  for (std::size_t i = 0; i < quads.size(); ++i) {
    const auto& q = quads[i];
    for (const auto& p : q)
      if (!(p.x >= -1 && p.y >= -1 && p.x <= image.cols + 1 && p.y <= image.rows + 1))
        throw InputError("lattice", "window " + std::to_string(i) + " lies outside the " + std::to_string(image.cols) +
                                        "x" + std::to_string(image.rows) + " image (lattice of another image?)");
    ws.push_back(0.5 * (cv::norm(q[3] - q[0]) + cv::norm(q[2] - q[1])));
    hs.push_back(0.5 * (cv::norm(q[1] - q[0]) + cv::norm(q[2] - q[3])));
  }
  std::nth_element(ws.begin(), ws.begin() + static_cast<long>(ws.size() / 2), ws.end());
  std::nth_element(hs.begin(), hs.begin() + static_cast<long>(hs.size() / 2), hs.end());
  const double mw = ws[ws.size() / 2], mh = hs[hs.size() / 2];
  const int W = o.window_side > 0 ? o.window_side : static_cast<int>(std::lround(mw));
  const int H = static_cast<int>(std::lround(mh * W / std::max(1.0, mw)));
  const int need = 2 * o.min_region + 1;
  if (W < 8 || H < 8 || W * H < o.partitions * need * need)
    throw InputError("lattice", "windows of " + std::to_string(W) + "x" + std::to_string(H) +
                                    " px are too small for " + std::to_string(o.partitions) + " partitions");
  if (static_cast<int>(c.fixed.size()) > o.partitions - 1)
    throw InputError("constraints", std::to_string(c.fixed.size()) + " fixed splits give more than " +
                                        std::to_string(o.partitions) + " partitions");

  ctx.setProgress(0.0, "rectifying windows");
  ParseResult res;
  res.window_size = {W, H};
  const std::vector<cv::Mat> wins = rectifyWindows(image, quads, res.window_size);
  const GradientData d = windowGradients(wins);
  cv::reduce(d.gy, res.row_profile, 1, cv::REDUCE_AVG);
  cv::reduce(d.gx, res.col_profile, 0, cv::REDUCE_AVG);

  Sampler sampler(d, res.window_size, o, c);
  Rng rng(o.seed);
  State cur;
  bool ok = false;
  for (int t = 0; t < 2000 && !ok; ++t) ok = sampler.propose(rng, cur);
  if (!ok)
    throw InputError("constraints", "no derivation with " + std::to_string(o.partitions) +
                                        " partitions satisfies the constraints and the window size");
  State best = cur;
  struct Sample {
    std::map<std::string, std::tuple<SplitOp, double, double>> splits;
  };
  std::vector<Sample> samples;
  ctx.setProgress(0.05, "MCMC");
  for (int it = 0; it < o.iterations; ++it) {
    if ((it & 127) == 0) {
      ctx.throwIfCancelled();
      ctx.setProgress(0.05 + 0.9 * it / o.iterations);
    }
    State next;
    double logAlpha = 0;
    bool have = false;
    if (rng.bernoulli(0.5)) {
      have = sampler.propose(rng, next);
      if (have) logAlpha = next.logL - cur.logL + cur.logQ - next.logQ;
    } else {
      double lr = 0;
      have = sampler.perturb(rng, cur, next, lr);
      if (have) logAlpha = next.logL - cur.logL + lr;
    }
    if (have && (logAlpha >= 0 || rng.uniform() < std::exp(logAlpha))) {
      cur = std::move(next);
      ++res.accepted;
      if (cur.logL > best.logL) best = cur;
    }
    if (it >= o.burn_in) {
      Sample s;
      for (const auto& p : cur.derivation) s.splits[p.region] = {p.op, p.ratio, p.thickness};
      samples.push_back(std::move(s));
    }
  }
  res.iterations = o.iterations;
  res.tree = best.tree;
  res.derivation = derivationOf(best.tree);
  res.log_likelihood = best.logL;
  for (const auto& p : res.derivation) {
    RuleSpread sp;
    sp.region = p.region;
    double n = 0, sr = 0, srr = 0, st = 0, stt = 0;
    for (const auto& s : samples) {
      auto it = s.splits.find(p.region);
      if (it == s.splits.end() || std::get<0>(it->second) != p.op) continue;
      const double r = std::get<1>(it->second), t = std::get<2>(it->second);
      n += 1;
      sr += r;
      srr += r * r;
      st += t;
      stt += t * t;
    }
    if (n > 0) {
      sp.ratio_sd = std::sqrt(std::max(0.0, srr / n - (sr / n) * (sr / n)));
      sp.thickness_sd = std::sqrt(std::max(0.0, stt / n - (st / n) * (st / n)));
      sp.support = n / static_cast<double>(samples.size());
    }
    res.spreads.push_back(sp);
  }
  ctx.setProgress(1.0, "done");
  return res;
}

nlohmann::json toJson(const ParseResult& r, const std::vector<std::array<cv::Point2d, 4>>& quads) {
  nlohmann::json j;
  j["partitions"] = r.tree.leafCount();
  j["window_size"] = {r.window_size.width, r.window_size.height};
  j["rules"] = nlohmann::json::array();
  for (std::size_t i = 0; i < r.derivation.size(); ++i) {
    nlohmann::json rule = r.derivation[i].toJson();
    if (i < r.spreads.size()) {
      rule["spread"] = r.spreads[i].ratio_sd;
      rule["thickness_spread"] = r.spreads[i].thickness_sd;
      rule["support"] = r.spreads[i].support;
    }
    j["rules"].push_back(rule);
  }
  j["derivation"] = nlohmann::json::array();
  for (const auto& p : r.derivation)
    j["derivation"].push_back(p.region + " : " + toString(p.op) + "[" + std::to_string(p.ratio) + ", " +
                              std::to_string(p.thickness) + "] -> " + p.region + "/0, " + p.region + "/1");
  j["tree"] = r.tree.toJson();
  j["log_likelihood"] = r.log_likelihood;
  j["mcmc"] = {{"iterations", r.iterations}, {"accepted", r.accepted}};
  j["windows"] = nlohmann::json::array();
  std::vector<cv::Rect2d> leaves, bars;
  applyTree(r.tree, cv::Rect2d(0, 0, r.window_size.width, r.window_size.height), leaves, bars);
  for (std::size_t k = 0; k < quads.size(); ++k) {
    const cv::Matx33d H = windowToImage(quads[k], r.window_size);
    nlohmann::json regions = nlohmann::json::array();
    for (const auto& l : leaves) {
      const auto q = toQuad(l, H);
      double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
      for (const auto& p : q) {
        x0 = std::min(x0, p.x);
        y0 = std::min(y0, p.y);
        x1 = std::max(x1, p.x);
        y1 = std::max(y1, p.y);
      }
      regions.push_back({x0, y0, x1 - x0, y1 - y0});
    }
    j["windows"].push_back({{"window", k}, {"regions", regions}});
  }
  return j;
}

cv::Mat drawParseOverlay(const cv::Mat& image, const ParseResult& r,
                         const std::vector<std::array<cv::Point2d, 4>>& quads) {
  cv::Mat out = toBgr8Copy(image);
  std::vector<cv::Rect2d> leaves, bars;
  applyTree(r.tree, cv::Rect2d(0, 0, r.window_size.width, r.window_size.height), leaves, bars);
  for (const auto& quad : quads) {
    const cv::Matx33d H = windowToImage(quad, r.window_size);
    auto poly = [&](const cv::Rect2d& rect) {
      std::vector<cv::Point> p;
      for (const auto& c : toQuad(rect, H)) p.emplace_back(cvRound(c.x), cvRound(c.y));
      return p;
    };
    for (const auto& l : leaves) cv::polylines(out, poly(l), true, cv::Scalar(0, 200, 0), 1, cv::LINE_AA);
    for (const auto& b : bars) cv::fillConvexPoly(out, poly(b), cv::Scalar(0, 0, 255), cv::LINE_AA);
  }
  return out;
}

}  // namespace fl::grammar
