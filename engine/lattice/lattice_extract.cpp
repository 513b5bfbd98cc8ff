#include "engine/lattice/lattice.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>

#include "engine/geometry/polygon.h"

// The lattices of a MAP state and their windows (§5.5): connected components, their ranking,
// the row/column walk of a lattice's links, overlaps between lattices.

namespace fl::lattice {
// --- lattices ---------------------------------------------------------------------------------

namespace {

// The lattice's column and row steps: the median right link (dx, dy) and the median up link of
// the links among `nodes` (0 when the nodes have no link of that direction).
struct GridSteps {
  cv::Point2d col, row;  // right step, down step (image y down)
  bool hasCol = false, hasRow = false;
};

GridSteps gridSteps(const LatticeGraph& g, const LatticeState& s, const std::vector<int>& nodes) {
  std::vector<double> rx, ry, ux, uy;
  for (int v : nodes) {
    const std::size_t k = static_cast<std::size_t>(v);
    const cv::Point2d c = g.tokens[k].center;
    if (s.right[k] >= 0) {
      const cv::Point2d d = g.tokens[static_cast<std::size_t>(s.right[k])].center - c;
      rx.push_back(d.x);
      ry.push_back(d.y);
    }
    if (s.up[k] >= 0) {  // up: towards smaller y; the row step points down
      const cv::Point2d d = c - g.tokens[static_cast<std::size_t>(s.up[k])].center;
      ux.push_back(d.x);
      uy.push_back(d.y);
    }
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  GridSteps st;
  if (!rx.empty()) {
    st.col = cv::Point2d(median(rx), median(ry));
    st.hasCol = st.col.x > 1e-6;
  }
  if (!ux.empty()) {
    st.row = cv::Point2d(median(ux), median(uy));
    st.hasRow = st.row.y > 1e-6;
  }
  return st;
}

// Grid offset (columns, rows) of `v` from `a` under `st`: the nearest lattice position and
// whether `v` sits on it (within a quarter of a's size in x and y). A direction without a step
// only allows offset 0 in it.
bool gridOffset(const LatticeGraph& g, const GridSteps& st, int v, int a, int* dc, int* dr) {
  const Token& tv = g.tokens[static_cast<std::size_t>(v)];
  const Token& ta = g.tokens[static_cast<std::size_t>(a)];
  const cv::Point2d d = tv.center - ta.center;
  // Solve d = i * col + j * row for (i, j) (2x2; steps nearly axis-aligned on a facade).
  const cv::Point2d col = st.hasCol ? st.col : cv::Point2d(1e9, 0);
  const cv::Point2d row = st.hasRow ? st.row : cv::Point2d(0, 1e9);
  const double det = col.x * row.y - col.y * row.x;
  if (std::abs(det) < 1e-9) return false;
  const int i = static_cast<int>(std::lround((d.x * row.y - d.y * row.x) / det));
  const int j = static_cast<int>(std::lround((col.x * d.y - col.y * d.x) / det));
  const cv::Point2d r = d - static_cast<double>(i) * col - static_cast<double>(j) * row;
  *dc = i;
  *dr = j;
  return std::abs(r.x) <= 0.25 * tokenWidth(ta) && std::abs(r.y) <= 0.25 * tokenHeight(ta);
}

// A linked piece of the state (two or more nodes) that lies on the grid of a lattice — every
// node at a free lattice position within two steps of the nearest lattice node, of that node's
// size within x1.5, overlapping none of the lattice's nodes — is part of that lattice: the MAP
// (or the user: a removed edge, a window redrawn by hand with one pinned edge) cut the links
// between them, not the grid. Without this a local edit in the editor split the best lattice
// of CMP b0001 from 12 windows to 9, the cut-off piece under the lattice's 5 nodes (§5.5).
bool onGridOf(const LatticeGraph& g, const GridSteps& st, const std::vector<int>& lattice,
              const std::vector<int>& piece) {
  if (!st.hasCol && !st.hasRow) return false;
  for (int v : piece) {
    const Token& tv = g.tokens[static_cast<std::size_t>(v)];
    int nearest = -1;
    double best = 1e300;
    for (int a : lattice) {
      const Token& ta = g.tokens[static_cast<std::size_t>(a)];
      if (quadsOverlap(tv, ta)) return false;
      const double d = cv::norm(tv.center - ta.center);
      if (d < best) {
        best = d;
        nearest = a;
      }
    }
    if (nearest < 0) return false;
    const Token& ta = g.tokens[static_cast<std::size_t>(nearest)];
    const double rw = tokenWidth(tv) / std::max(1e-9, tokenWidth(ta));
    const double rh = tokenHeight(tv) / std::max(1e-9, tokenHeight(ta));
    if (rw < 1 / 1.5 || rw > 1.5 || rh < 1 / 1.5 || rh > 1.5) return false;
    int dc = 0, dr = 0;
    if (!gridOffset(g, st, v, nearest, &dc, &dr)) return false;
    if ((dc == 0 && dr == 0) || std::abs(dc) > 2 || std::abs(dr) > 2) return false;
  }
  return true;
}

}  // namespace

std::vector<Lattice> extractLattices(const LatticeGraph& g, const LatticeState& s, int minNodes) {
  const int n = s.size();
  std::vector<int> comp(static_cast<std::size_t>(n), -1);
  std::vector<Lattice> out;
  std::vector<Lattice> pieces;  // components of 2 .. minNodes - 1 nodes (quads only)
  std::deque<int> queue;
  for (int start = 0; start < n; ++start) {
    if (comp[static_cast<std::size_t>(start)] >= 0) continue;
    Lattice l;
    queue.push_back(start);
    comp[static_cast<std::size_t>(start)] = start;
    while (!queue.empty()) {
      const int v = queue.front();
      queue.pop_front();
      l.nodes.push_back(v);
      const std::size_t k = static_cast<std::size_t>(v);
      for (int w : {s.right[k], s.left[k], s.up[k], s.down[k]})
        if (w >= 0 && comp[static_cast<std::size_t>(w)] < 0) {
          comp[static_cast<std::size_t>(w)] = start;
          queue.push_back(w);
        }
    }
    std::sort(l.nodes.begin(), l.nodes.end());
    if (static_cast<int>(l.nodes.size()) < minNodes) {
      if (g.kind == TokenKind::Quad && l.nodes.size() >= 2) pieces.push_back(std::move(l));
      continue;
    }
    // §5.5: building lattices are ranked by their alignment with image edges (each node's
    // weakest side, Token::alignment; 1 for point tokens, so dot lattices rank by size). For
    // quads each node's alignment is weighted by sqrt(area), the window key of latticeWindows:
    // the texel is the outermost repeated unit (§5.1), and by alignment alone the lattice of a
    // facade's sashes (two per window, as well aligned) outranked the window lattice whenever
    // the nesting test below missed it (synthetic facade seed 2, MCMC seed 502: best-lattice
    // F1 0.00 -> 1.00; seeds 1-10 x 6 MCMC seeds: 2 such F1 0 cases -> 1).
    for (int v : l.nodes) {
      const Token& t = g.tokens[static_cast<std::size_t>(v)];
      l.score += t.alignment * (g.kind == TokenKind::Quad ? std::sqrt(tokenWidth(t) * tokenHeight(t)) : 1.0);
    }
    out.push_back(std::move(l));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Lattice& a, const Lattice& b) { return a.score > b.score; });
  if (g.kind != TokenKind::Quad) return out;
  // Pieces cut off a lattice's grid join it (onGridOf), best lattice first; a joined piece's
  // score is added to the lattice's.
  if (!pieces.empty()) {
    std::vector<GridSteps> steps;
    for (const auto& l : out) steps.push_back(gridSteps(g, s, l.nodes));
    for (auto& p : pieces)
      for (std::size_t li = 0; li < out.size(); ++li) {
        if (!onGridOf(g, steps[li], out[li].nodes, p.nodes)) continue;
        for (int v : p.nodes) {
          const Token& t = g.tokens[static_cast<std::size_t>(v)];
          out[li].score += t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t));
        }
        out[li].nodes.insert(out[li].nodes.end(), p.nodes.begin(), p.nodes.end());
        std::sort(out[li].nodes.begin(), out[li].nodes.end());
        break;
      }
    std::stable_sort(out.begin(), out.end(),
                     [](const Lattice& a, const Lattice& b) { return a.score > b.score; });
  }
  // The texel is the outermost repeated unit (§5.1): the panes of every window form a lattice
  // of their own, often with stronger edges than the frames. A lattice most of whose nodes lie
  // inside the (larger) nodes of another is a sub-structure of it; the enclosing lattice ranks
  // first. "Inside": the node's centre is in a node quad of the other lattice whose area is
  // larger by at least 20%.
  auto nestedIn = [&](const Lattice& inner, const Lattice& outer) {
    int inside = 0;
    std::set<int> containers;  // the outer nodes holding an inner node's centre
    for (int v : inner.nodes) {
      const Token& tv = g.tokens[static_cast<std::size_t>(v)];
      const double av = tokenWidth(tv) * tokenHeight(tv);
      for (int w : outer.nodes) {
        const Token& tw = g.tokens[static_cast<std::size_t>(w)];
        if (tokenWidth(tw) * tokenHeight(tw) < 1.2 * av) continue;
        geometry::Polygon pw;
        pw.points.assign(tw.quad.begin(), tw.quad.end());
        if (geometry::contains(pw, tv.center)) {
          ++inside;
          containers.insert(w);
          break;
        }
      }
    }
    // Enclosing: at least half of the nested nodes have an enclosing node of their own (not
    // merely lie inside one: 8 quads of three windows' area held 9 of 18 windows, synthetic
    // brick seed 1, MCMC seed 201).
    if (2 * static_cast<int>(containers.size()) < static_cast<int>(inner.nodes.size())) return false;
    // One texel per texel: each enclosing node holds about one nested node, at most 1.5 on
    // average (a lattice of quads spanning two floors also encloses the windows, but two per
    // quad; a window can hold its upper and lower sash, both nodes of the sash lattice: 18 in
    // 14 windows on synthetic brick seed 1, MCMC seed 101). Counted per enclosing
    // node rather than per lattice, so that a window lattice the MCMC left in two components
    // still encloses the sash lattice (synthetic brick facade seed 1: 19 upper sashes, the
    // windows in components of 12 and 8; by whole-lattice counts neither enclosed it).
    if (2 * inside > 3 * static_cast<int>(containers.size())) return false;
    // ... and it is a lattice of windows, not of wall: its nodes are aligned with image edges
    // at least 0.7 times as well as the nested ones (a lattice of quads from a window's top to
    // the wall below the window holds one window each, but its lower side crosses bare wall:
    // synthetic facade seed 5, mean alignment 0.05 against the windows' 0.22; at 0.5 a chain of
    // such lattices nested into each other, frames 0.13 over windows 0.23, seed 7).
    auto meanAlignment = [&](const Lattice& l) {
      double a = 0.0;
      for (int v : l.nodes) a += g.tokens[static_cast<std::size_t>(v)].alignment;
      return a / static_cast<double>(l.nodes.size());
    };
    return meanAlignment(outer) >= 0.7 * meanAlignment(inner);
  };
  // Mixed lattices could nest both ways: the number of moves is bounded.
  std::size_t moves = 0;
  const std::size_t maxMoves = out.size() * out.size();
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t j = i + 1; j < out.size(); ++j)
      if (moves < maxMoves && nestedIn(out[i], out[j])) {
        ++moves;
        std::rotate(out.begin() + static_cast<long>(i), out.begin() + static_cast<long>(j),
                    out.begin() + static_cast<long>(j + 1));
        j = i;  // re-check the new lattice at i against those below it
      }
  return out;
}

std::vector<Window> latticeWindows(const LatticeGraph& g, const LatticeState& s, const Lattice& l) {
  if (l.nodes.empty()) return {};
  std::map<int, std::pair<int, int>> rc;  // node -> (row, col)
  auto walk = [&](int start, std::pair<int, int> at) {
    std::deque<int> queue{start};
    rc[start] = at;
    while (!queue.empty()) {
      const int v = queue.front();
      queue.pop_front();
      const auto [r, c] = rc[v];
      const std::size_t k = static_cast<std::size_t>(v);
      const std::pair<int, std::pair<int, int>> next[4] = {
          {s.right[k], {r, c + 1}}, {s.left[k], {r, c - 1}}, {s.up[k], {r - 1, c}}, {s.down[k], {r + 1, c}}};
      for (const auto& [w, pos] : next)
        if (w >= 0 && !rc.count(w)) {
          rc[w] = pos;
          queue.push_back(w);
        }
    }
  };
  walk(l.nodes.front(), {0, 0});
  // A lattice whose links do not connect all its nodes (a piece joined on the grid,
  // extractLattices; the links of a hand-edited lattice): each piece the walk did not reach is
  // placed by its offset on the grid of the part already placed, then walked from there.
  if (rc.size() < l.nodes.size()) {
    std::vector<int> placed;
    for (const auto& [v, p] : rc) placed.push_back(v);
    const GridSteps st = gridSteps(g, s, placed);
    while (rc.size() < l.nodes.size()) {
      int bestV = -1, bestA = -1;
      double best = 1e300;
      for (int v : l.nodes) {
        if (rc.count(v)) continue;
        for (const auto& [a, p] : rc) {
          const double d = cv::norm(g.tokens[static_cast<std::size_t>(v)].center - g.tokens[static_cast<std::size_t>(a)].center);
          if (d < best) {
            best = d;
            bestV = v;
            bestA = a;
          }
        }
      }
      if (bestV < 0) break;
      int dc = 0, dr = 0;
      gridOffset(g, st, bestV, bestA, &dc, &dr);  // off the grid: the nearest position all the same
      const auto [ar, ac] = rc[bestA];
      walk(bestV, {ar + dr, ac + dc});
    }
  }
  // Texels do not overlap (§5.1 packing, B_ovl): where two nodes of the lattice overlap (a
  // window and one of its panes reached through different paths), the larger quad (the outer
  // frame), then the better connected one, is the window.
  std::vector<int> order;
  order.reserve(rc.size());
  for (const auto& [v, p] : rc) order.push_back(v);
  auto degree = [&](int v) {
    const std::size_t k = static_cast<std::size_t>(v);
    return (s.right[k] >= 0) + (s.left[k] >= 0) + (s.up[k] >= 0) + (s.down[k] >= 0);
  };
  auto area = [&](int v) {
    const Token& t = g.tokens[static_cast<std::size_t>(v)];
    return tokenWidth(t) * tokenHeight(t);
  };
  // Larger alone is not enough: a quad spanning two floors (between the tops of two windows)
  // is larger still, but its sides cross the bare wall, so its weakest side is weak. The key
  // alignment x sqrt(area) prefers the outer frame to a pane (similar alignment, larger) and a
  // window to a spanning quad (half the alignment, at most twice the area). Measured on synth
  // facades seeds 1-10: mean F1 0.74 with area alone, 0.90 with this key.
  auto key = [&](int v) { return g.tokens[static_cast<std::size_t>(v)].alignment * std::sqrt(area(v)); };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const double ka = key(a), kb = key(b);
    if (ka != kb) return ka > kb;
    const double aa = area(a), ab = area(b);
    if (std::abs(aa - ab) > 0.05 * std::max(aa, ab)) return aa > ab;
    const int da = degree(a), db = degree(b);
    if (da != db) return da > db;
    return g.tokens[static_cast<std::size_t>(a)].score > g.tokens[static_cast<std::size_t>(b)].score;
  });
  std::vector<int> kept;
  for (int v : order) {
    bool clash = false;
    for (int k : kept)
      clash = clash || quadsOverlap(g.tokens[static_cast<std::size_t>(v)], g.tokens[static_cast<std::size_t>(k)]);
    if (clash)
      rc.erase(v);
    else
      kept.push_back(v);
  }
  // Near-regular texels vary smoothly in size (§5.1): a kept quad less than half or more than
  // twice the lattice's median area is a part of a texel (one pane of a window whose frame was
  // not tokenized) or a merger of several, not a window. With the learned evidence (the graph
  // has the heatmap's unary) the bound is a factor 3: its tokens are the model's windows, not
  // edge rectangles, and a lattice the MAP links over two window types (a row of tall windows
  // under a row of ox-eyes, dormers over the floors) holds real windows outside [0.5, 2] x the
  // median (CMP, 60 photos of each fold: F1 0.831 -> 0.841 and 0.728 -> 0.739).
  if (g.kind == TokenKind::Quad && kept.size() >= 3) {
    std::vector<double> areas;
    areas.reserve(kept.size());
    for (int v : kept) areas.push_back(area(v));
    std::nth_element(areas.begin(), areas.begin() + static_cast<long>(areas.size() / 2), areas.end());
    const double med = areas[areas.size() / 2];
    const double factor = g.unary.empty() ? 2.0 : 3.0;
    for (int v : kept)
      if (area(v) < med / factor || area(v) > factor * med) rc.erase(v);
  }
  int minR = 0, minC = 0;
  for (const auto& [v, p] : rc) {
    minR = std::min(minR, p.first);
    minC = std::min(minC, p.second);
  }
  std::vector<Window> out;
  for (const auto& [v, p] : rc) {
    Window w;
    w.quad = g.tokens[static_cast<std::size_t>(v)].quad;
    w.node = v;
    w.row = p.first - minR;
    w.col = p.second - minC;
    out.push_back(w);
  }
  std::sort(out.begin(), out.end(), [](const Window& a, const Window& b) {
    return std::tie(a.row, a.col, a.node) < std::tie(b.row, b.col, b.node);
  });
  return out;
}

std::vector<Window> allLatticeWindows(const LatticeGraph& g, const LatticeState& s,
                                      const std::vector<Lattice>& lattices) {
  // Overlaps between lattices are resolved like those inside one (latticeWindows): the texel
  // is the outermost repeated unit (§5.1), so of two overlapping windows the one with the
  // larger alignment x sqrt(area) stays, whichever lattice it comes from. Keeping the windows of
  // the better-ranked lattice instead let the lattice of a facade's window panes (two per
  // window, so twice the summed alignment) hide the window lattice enclosing it (CMP: the
  // frames were tokenized and in a lattice, the panes were reported).
  std::vector<Window> all;
  for (std::size_t li = 0; li < lattices.size(); ++li)
    for (Window w : latticeWindows(g, s, lattices[li])) {
      w.lattice = static_cast<int>(li);
      all.push_back(w);
    }
  auto key = [&](const Window& w) {
    const Token& t = g.tokens[static_cast<std::size_t>(w.node)];
    return t.alignment * std::sqrt(tokenWidth(t) * tokenHeight(t));
  };
  std::vector<std::size_t> order(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const double ka = key(all[a]), kb = key(all[b]);
    if (ka != kb) return ka > kb;
    return all[a].lattice < all[b].lattice;
  });
  std::vector<char> keep(all.size(), 0);
  std::vector<std::size_t> kept;
  for (std::size_t i : order) {
    const Token& tw = g.tokens[static_cast<std::size_t>(all[i].node)];
    bool clash = false;
    for (std::size_t k : kept)
      if (quadsOverlap(tw, g.tokens[static_cast<std::size_t>(all[k].node)])) {
        clash = true;
        break;
      }
    if (clash) continue;
    keep[i] = 1;
    kept.push_back(i);
  }
  std::vector<Window> out;  // best lattice first, each lattice's windows row-major
  for (std::size_t i = 0; i < all.size(); ++i)
    if (keep[i]) out.push_back(all[i]);
  return out;
}

}  // namespace fl::lattice
