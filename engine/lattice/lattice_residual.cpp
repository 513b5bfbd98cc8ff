#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <tuple>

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

// The row attachment links what it attaches: the editor (and every reader of lattice.json's
// "edges") rebuilds the lattices from the links alone (extractLattices, latticeWindows), so a
// window placed on a lattice without a link was in the job's windows and not in the editor's
// (one window fewer on a synthetic 4x5 facade). Each attached token gets the link to the
// nearest window of its row (right/left) or column (up/down) whose slot on that side is free,
// or, where a link of that lattice spans over it (a missing window between two linked ones,
// the §5.1 grid with a gap), is put into that link (taken first: it mends the grid's walk of
// rows and columns); with no such slot it is not attached.
void attachToRows(LatticeResult& res, const LatticeOptions& options) {
  if (options.attach_min_heat >= 1.0 || res.detections.empty()) return;
  const LatticeGraph& g = res.graph;
  const int n = g.size();
  LatticeState state(n);
  for (const auto& e : res.edges)
    if (e.from >= 0 && e.from < n && e.to >= 0 && e.to < n) state.setEdge(e.from, e.to, e.dir, 0.0);
  std::vector<char> used(static_cast<std::size_t>(n), 0);
  for (const auto& l : res.lattices)
    for (int v : l.nodes) used[static_cast<std::size_t>(v)] = 1;
  std::vector<cv::Rect2d> taken;
  for (const auto& w : res.detections) taken.push_back(quadBox(w.quad));
  // The windows a token can join: the lattices' own (not the tokens attached before it).
  struct Anchor {
    int node, lattice;
    cv::Rect2d box;
  };
  std::vector<Anchor> anchors;
  for (const auto& w : res.detections)
    if (w.node >= 0 && w.node < n && w.lattice >= 0 && w.lattice < static_cast<int>(res.lattices.size()))
      anchors.push_back({w.node, w.lattice, quadBox(w.quad)});
  // log B of a new link (a graph without candidate lists, as a hand-made result's, gets 0).
  auto logB = [&g](int from, int to, Dir d) {
    return static_cast<std::size_t>(from) < g.out[static_cast<std::size_t>(d)].size() ? g.logPairTerm(from, to, d) : 0.0;
  };
  auto centreOf = [](const cv::Rect2d& r) { return cv::Point2d(r.x + 0.5 * r.width, r.y + 0.5 * r.height); };
  auto along = [](const cv::Point2d& p, Dir d) { return d == Dir::Right ? p.x : -p.y; };  // "up" = -y
  // A free slot is one grid step away: the lattice's median link length in that direction
  // (§5.1's regular grid). Without it a tall ground-floor door one and a half floors below the
  // last row joined a column as a window, and the wall model trained around it (§6.3) lost
  // half the wall on a synthetic perspective facade.
  std::vector<std::array<double, 2>> period(res.lattices.size(), {0.0, 0.0});
  for (std::size_t li = 0; li < res.lattices.size(); ++li)
    for (int d = 0; d < 2; ++d) {
      std::vector<double> steps;
      for (int v : res.lattices[li].nodes) {
        const int to = state.link(v, static_cast<Dir>(d));
        if (to < 0) continue;
        const cv::Point2d a = g.tokens[static_cast<std::size_t>(v)].center, b = g.tokens[static_cast<std::size_t>(to)].center;
        steps.push_back(d == static_cast<int>(Dir::Right) ? std::abs(b.x - a.x) : std::abs(b.y - a.y));
      }
      if (steps.empty()) continue;
      std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
      period[li][static_cast<std::size_t>(d)] = steps[steps.size() / 2];
    }
  std::vector<char> touched(res.lattices.size(), 0);
  std::vector<int> attached;
  for (int i = 0; i < res.tokens && i < n; ++i) {
    const Token& t = g.tokens[static_cast<std::size_t>(i)];
    if (used[static_cast<std::size_t>(i)] || t.score < options.attach_min_heat) continue;
    const cv::Rect2d b = quadBox(t.quad);
    if (overlapsAny(b, taken)) continue;
    const cv::Point2d c = centreOf(b);
    // The nearest window on its row or column with a free slot towards it (or a link over it).
    int best = -1;
    double bestDist = 1e300;
    EdgeRef link;
    int spanned = -1;  // the far end of a link that the token goes into, -1 = a free slot
    for (std::size_t k = 0; k < anchors.size(); ++k) {
      const Anchor& o = anchors[k];
      const cv::Rect2d& ob = o.box;
      const double rw = b.width / ob.width, rh = b.height / ob.height;
      if (rw < 1 / 1.5 || rw > 1.5 || rh < 1 / 1.5 || rh > 1.5) continue;
      const cv::Point2d oc = centreOf(ob);
      const bool onRow = std::abs(oc.y - c.y) <= 0.25 * ob.height;
      const bool onCol = std::abs(oc.x - c.x) <= 0.25 * ob.width;
      if (!onRow && !onCol) continue;
      const double d = std::hypot(oc.x - c.x, oc.y - c.y);
      const Dir dir = onRow ? Dir::Right : Dir::Up;
      const bool after = along(c, dir) > along(oc, dir);  // the token is right of / above o
      // The link o -> token (token after o) or token -> o; o's slot on the token's side:
      const int far = after ? state.link(o.node, dir) : state.reverseLink(o.node, dir);
      int through = -1;
      if (far >= 0) {
        // Taken: usable only when that link passes over the token (o .. token .. far).
        const double f = along(g.tokens[static_cast<std::size_t>(far)].center, dir);
        const bool over = after ? f > along(c, dir) : f < along(c, dir);
        if (!over) continue;
        through = far;
      }
      if (through < 0) {
        const double p = period[static_cast<std::size_t>(o.lattice)][static_cast<std::size_t>(dir)];
        const double step = std::abs(along(c, dir) - along(oc, dir));
        if (p > 0 && (step < 0.8 * p || step > 1.2 * p)) continue;
      }
      // A link over the token is taken first (it mends the grid), then the nearest free slot.
      const bool spans = through >= 0;
      if (best >= 0 && !(spans && spanned < 0) && !(spans == (spanned >= 0) && d < bestDist)) continue;
      best = static_cast<int>(k);
      bestDist = d;
      link = after ? EdgeRef{o.node, i, dir} : EdgeRef{i, o.node, dir};
      spanned = through;
    }
    if (best < 0) continue;
    // An unlatticed token can sit in a small linked piece (under min_lattice_nodes): it leaves
    // that piece, or the piece would come into the lattice with it.
    for (int d = 0; d < 2; ++d) {
      const Dir dir = static_cast<Dir>(d);
      if (state.link(i, dir) >= 0) state.clearEdge(i, dir);
      const int from = state.reverseLink(i, dir);
      if (from >= 0) state.clearEdge(from, dir);
    }
    const Dir dir = link.dir;
    if (spanned >= 0) {
      // o -> far becomes o -> token -> far (or far -> token -> o).
      const int o = link.from == i ? link.to : link.from;
      const bool after = link.from == o;
      if (after) {
        state.clearEdge(o, dir);
        state.setEdge(i, spanned, dir, logB(i, spanned, dir));
      } else {
        state.clearEdge(spanned, dir);
        state.setEdge(spanned, i, dir, logB(spanned, i, dir));
      }
    }
    state.setEdge(link.from, link.to, dir, logB(link.from, link.to, dir));
    const int li = anchors[static_cast<std::size_t>(best)].lattice;
    auto& l = res.lattices[static_cast<std::size_t>(li)];
    l.nodes.insert(std::upper_bound(l.nodes.begin(), l.nodes.end(), i), i);
    l.score += t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t));  // as extractLattices ranks
    touched[static_cast<std::size_t>(li)] = 1;
    used[static_cast<std::size_t>(i)] = 1;
    attached.push_back(i);
    taken.push_back(b);
  }
  if (attached.empty()) return;
  res.edges = stateEdges(state);
  // The windows of the lattices that grew, walked from their links (latticeWindows, as the
  // editor does): rows and columns follow the links; a window the walk's overlap and size
  // rules leave out is left out here too.
  std::vector<std::map<int, Window>> walked(res.lattices.size());
  for (std::size_t li = 0; li < res.lattices.size(); ++li) {
    if (!touched[li]) continue;
    for (Window w : latticeWindows(g, state, res.lattices[li])) {
      w.lattice = static_cast<int>(li);
      walked[li][w.node] = w;
    }
  }
  std::vector<Window> detections;
  for (const Window& w : res.detections) {
    if (!touched[static_cast<std::size_t>(w.lattice)]) {
      detections.push_back(w);
      continue;
    }
    auto& m = walked[static_cast<std::size_t>(w.lattice)];
    if (auto it = m.find(w.node); it != m.end()) detections.push_back(it->second);
  }
  for (int v : attached)
    for (auto& m : walked)
      if (auto it = m.find(v); it != m.end()) detections.push_back(it->second);
  res.detections = std::move(detections);
  if (touched[0]) {
    res.windows.clear();
    for (const auto& [v, w] : walked[0]) res.windows.push_back(w);
    std::sort(res.windows.begin(), res.windows.end(), [](const Window& a, const Window& b) {
      return std::tie(a.row, a.col, a.node) < std::tie(b.row, b.col, b.node);
    });
  }
}

namespace {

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
    if (static_cast<int>(rest.size()) < options.latticeMinNodes()) return;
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
