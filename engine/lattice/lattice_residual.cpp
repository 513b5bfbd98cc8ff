#include <algorithm>
#include <cmath>

#include "engine/lattice/lattice_internal.h"

namespace fl::lattice::detail {

cv::Rect2d quadBox(const std::array<cv::Point2d, 4>& q) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : q) {
    x0 = std::min(x0, p.x); y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x); y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

bool overlapsAny(const cv::Rect2d& b, const std::vector<cv::Rect2d>& taken) {
  for (const auto& t : taken)
    if ((b & t).area() > 0.2 * std::min(b.area(), t.area())) return true;
  return false;
}

namespace {

void attachToRows(LatticeResult& res, const LatticeOptions& options) {
  if (options.attach_min_heat >= 1.0 || res.detections.empty()) return;
  std::vector<char> used(static_cast<std::size_t>(res.graph.size()), 0);
  for (const auto& l : res.lattices)
    for (int v : l.nodes) used[static_cast<std::size_t>(v)] = 1;
  std::vector<cv::Rect2d> taken;
  for (const auto& w : res.detections) taken.push_back(quadBox(w.quad));
  const std::size_t accepted = res.detections.size();  // attach to the lattices' own windows only
  std::vector<std::pair<int, Window>> joined;             // (lattice, window)
  for (int i = 0; i < res.tokens && i < res.graph.size(); ++i) {
    const Token& t = res.graph.tokens[static_cast<std::size_t>(i)];
    if (used[static_cast<std::size_t>(i)] || t.score < options.attach_min_heat) continue;
    const cv::Rect2d b = quadBox(t.quad);
    if (overlapsAny(b, taken)) continue;
    const cv::Point2d c(b.x + 0.5 * b.width, b.y + 0.5 * b.height);
    int best = -1;
    double bestDist = 1e300;
    bool rowMatch = false;
    for (std::size_t k = 0; k < accepted; ++k) {
      const cv::Rect2d& o = taken[k];
      const double rw = b.width / o.width, rh = b.height / o.height;
      if (rw < 1 / 1.5 || rw > 1.5 || rh < 1 / 1.5 || rh > 1.5) continue;
      const cv::Point2d oc(o.x + 0.5 * o.width, o.y + 0.5 * o.height);
      const bool onRow = std::abs(oc.y - c.y) <= 0.25 * o.height;
      const bool onCol = std::abs(oc.x - c.x) <= 0.25 * o.width;
      if (!onRow && !onCol) continue;
      const double d = std::hypot(oc.x - c.x, oc.y - c.y);
      if (d < bestDist) {
        bestDist = d;
        best = static_cast<int>(k);
        rowMatch = onRow;
      }
    }
    if (best < 0) continue;
    const Window& o = res.detections[static_cast<std::size_t>(best)];
    Window w;
    w.quad = t.quad;
    w.node = i;
    w.lattice = o.lattice;
    w.row = o.row;
    w.col = o.col;
    if (rowMatch)
      w.col = o.col + (c.x > 0.5 * (o.quad[0].x + o.quad[2].x) ? 1 : 0);  // beside it on its row
    else
      w.row = o.row + (c.y > 0.5 * (o.quad[0].y + o.quad[2].y) ? 1 : 0);
    joined.emplace_back(o.lattice, w);
    taken.push_back(b);
  }
  for (auto& [li, w] : joined) {
    auto& nodes = res.lattices[static_cast<std::size_t>(li)].nodes;
    nodes.insert(std::upper_bound(nodes.begin(), nodes.end(), w.node), w.node);
    if (li == 0) res.windows.push_back(w);
    res.detections.push_back(w);
  }
}

// LatticeOptions::residual_rounds: the tokenizer's tokens that no lattice holds and that
// overlap none of the accepted windows are solved again on their own graph; the lattices found
// there are appended (node ids mapped back), their windows kept where they overlap no window
// of a better-ranked lattice (B_ovl). The first solve's state and ids are untouched, so the
// editor's edits and re-solves still refer to them.
void solveResidualLattices(LatticeResult& res, TokenKind kind, const cv::Mat& image,
                           const LatticeOptions& options, const JobContext& ctx) {
  for (int round = 0; round < options.residual_rounds; ++round) {
    std::vector<char> used(static_cast<std::size_t>(res.graph.size()), 0);
    for (const auto& l : res.lattices)
      for (int v : l.nodes) used[static_cast<std::size_t>(v)] = 1;
    std::vector<cv::Rect2d> taken;
    for (const auto& w : res.detections) taken.push_back(quadBox(w.quad));
    std::vector<Token> rest;
    std::vector<int> ids;
    for (int i = 0; i < res.tokens && i < res.graph.size(); ++i) {
      if (used[static_cast<std::size_t>(i)]) continue;
      const cv::Rect2d b = quadBox(res.graph.tokens[static_cast<std::size_t>(i)].quad);
      if (overlapsAny(b, taken)) continue;
      rest.push_back(res.graph.tokens[static_cast<std::size_t>(i)]);
      ids.push_back(i);
    }
    if (static_cast<int>(rest.size()) < options.min_lattice_nodes) return;
    ctx.throwIfCancelled();
    const LatticeResult sub = solveLattice(std::move(rest), kind, image, options, {}, ctx.sub(0.0, 1.0));
    res.timings_ms.graph += sub.timings_ms.graph;
    res.timings_ms.mcmc += sub.timings_ms.mcmc;
    if (sub.lattices.empty()) return;
    const int offset = static_cast<int>(res.lattices.size());
    for (const auto& l : sub.lattices) {
      Lattice m;
      m.score = l.score;
      for (int v : l.nodes) m.nodes.push_back(ids[static_cast<std::size_t>(v)]);
      std::sort(m.nodes.begin(), m.nodes.end());
      res.lattices.push_back(std::move(m));
    }
    std::vector<char> inLattice(static_cast<std::size_t>(sub.graph.size()), 0);
    for (const auto& l : sub.lattices)
      for (int v : l.nodes) inLattice[static_cast<std::size_t>(v)] = 1;
    for (const auto& e : sub.edges)
      if (inLattice[static_cast<std::size_t>(e.from)] && inLattice[static_cast<std::size_t>(e.to)])
        res.edges.push_back({ids[static_cast<std::size_t>(e.from)], ids[static_cast<std::size_t>(e.to)], e.dir});
    for (Window w : sub.detections) {
      const cv::Rect2d b = quadBox(w.quad);
      if (overlapsAny(b, taken)) continue;
      if (w.node >= 0) w.node = ids[static_cast<std::size_t>(w.node)];
      w.lattice += offset;
      res.detections.push_back(w);
      taken.push_back(b);
    }
    if (res.windows.empty() && !res.detections.empty()) {
      // The first solve found no lattice: the best lattice is the first residual one.
      for (const auto& w : res.detections)
        if (w.lattice == 0) res.windows.push_back(w);
      res.message.clear();
    }
  }
}

}  // namespace

void solveResiduals(LatticeResult& res, TokenKind kind, const cv::Mat& image, const LatticeOptions& options,
                    const JobContext& ctx) {
  solveResidualLattices(res, kind, image, options, ctx);
  attachToRows(res, options);
}

}  // namespace fl::lattice::detail
