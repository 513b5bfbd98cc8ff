#include "ui/documents/facade_lattice_ops.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "engine/lattice/model.h"
#include "engine/lattice/token.h"

namespace fl::ui {


namespace {

// The same window: centres closer than a third of the smaller node's smaller side (NCC peaks sit
// on the window centre; a pane of the same window is at least that far off its frame's centre,
// so it is not merged into it).
bool sameWindow(const lattice::Token& a, const lattice::Token& b) {
  const double side = std::min({lattice::tokenWidth(a), lattice::tokenHeight(a), lattice::tokenWidth(b), lattice::tokenHeight(b)});
  return cv::norm(a.center - b.center) < side / 3.0;
}

int remapId(int id, int oldTokens, int inserted) { return id >= oldTokens ? id + inserted : id; }

void remapEdges(std::vector<lattice::EdgeRef>& edges, int oldTokens, int inserted) {
  for (auto& e : edges) {
    e.from = remapId(e.from, oldTokens, inserted);
    e.to = remapId(e.to, oldTokens, inserted);
  }
}

// The lattice of `l` holding the node nearest `p` (-1: none).
int latticeNear(const FacadeLattice& l, const cv::Point2d& p) {
  int best = -1;
  double bestD = std::numeric_limits<double>::max();
  for (std::size_t k = 0; k < l.lattices.size(); ++k)
    for (int v : l.lattices[k].nodes) {
      const double d = cv::norm(l.nodes[static_cast<std::size_t>(v)].center - p);
      if (d < bestD) {
        bestD = d;
        best = static_cast<int>(k);
      }
    }
  return best;
}

// The nodes that are windows of some lattice of `l`.
std::set<int> windowNodes(const FacadeLattice& l) {
  std::set<int> out;
  if (l.lattices.empty()) return out;
  const auto [g, s] = l.structure();
  for (const auto& lattice : l.lattices)
    for (const auto& w : lattice::latticeWindows(g, s, lattice))
      if (w.node >= 0) out.insert(w.node);
  return out;
}

}  // namespace

FacadeLattice withLatticeAdded(FacadeLattice cur, const FacadeLattice& found, const cv::Rect2d& drawn,
                               LatticeAddReport* report) {
  LatticeAddReport rep;
  const cv::Point2d centre(drawn.x + drawn.width / 2, drawn.y + drawn.height / 2);
  // The found lattices' windows only: their other nodes (a pane reached another way, a quad of
  // an odd size) are no windows of their own (latticeWindows), and added they would be noise.
  const std::set<int> foundNodes = windowNodes(found);
  rep.found_nodes = static_cast<int>(foundNodes.size());
  if (cur.empty()) {
    FacadeLattice out = found;
    const int sel = latticeNear(out, centre);
    if (sel >= 0) {
      out.selected = sel;
      out.refresh();
    }
    rep.new_nodes = rep.found_nodes;
    rep.new_edges = static_cast<int>(out.edges.size());
    rep.selected = out.lattices.empty() ? -1 : out.selected;
    rep.windows = static_cast<int>(out.windows.size());
    if (report) *report = rep;
    return out;
  }

  // Each found node: a current node (same window), deleted (-2), or a new token (its index).
  const int oldTokens = static_cast<int>(cur.base_tokens.size());
  std::vector<int> target(found.nodes.size(), -1);
  std::vector<lattice::Token> appended;
  const std::vector<int> inLattice = cur.componentOf();
  for (int v : foundNodes) {
    const lattice::Token& t = found.nodes[static_cast<std::size_t>(v)];
    int match = -1;
    double bestD = std::numeric_limits<double>::max();
    for (int k = 0; k < cur.nodeCount(); ++k) {
      const lattice::Token& c = cur.nodes[static_cast<std::size_t>(k)];
      if (!sameWindow(t, c)) continue;
      const double d = cv::norm(t.center - c.center);
      if (d < bestD) {
        bestD = d;
        match = k;
      }
    }
    if (match < 0) {
      // Overlapping a window of a current lattice without sitting on its centre: the same
      // window seen another way (texels do not overlap, §5.1). The current node stays.
      bestD = std::numeric_limits<double>::max();
      for (int k = 0; k < cur.nodeCount(); ++k) {
        const lattice::Token& c = cur.nodes[static_cast<std::size_t>(k)];
        if (inLattice[static_cast<std::size_t>(k)] < 0 || !lattice::quadsOverlap(t, c)) continue;
        const double d = cv::norm(t.center - c.center);
        if (d < bestD) {
          bestD = d;
          match = k;
        }
      }
    }
    if (match >= 0 && cur.isDeleted(match)) {
      target[static_cast<std::size_t>(v)] = -2;
      ++rep.skipped_deleted;
    } else if (match >= 0) {
      target[static_cast<std::size_t>(v)] = match;  // an id in the current numbering (remapped below)
      ++rep.matched_nodes;
    } else {
      target[static_cast<std::size_t>(v)] = -3 - static_cast<int>(appended.size());  // new token
      appended.push_back(t);
    }
  }
  rep.new_nodes = static_cast<int>(appended.size());
  const int inserted = rep.new_nodes;

  // Renumber: the new tokens go after the current ones, the added nodes after them.
  auto& c = cur.constraints;
  remapEdges(cur.edges, oldTokens, inserted);
  remapEdges(c.pinned, oldTokens, inserted);
  remapEdges(c.forbidden, oldTokens, inserted);
  for (auto& [id, q] : c.edited_quads) id = remapId(id, oldTokens, inserted);
  for (int& id : c.deleted_nodes) id = remapId(id, oldTokens, inserted);
  for (int& t : target) {
    if (t >= 0)
      t = remapId(t, oldTokens, inserted);
    else if (t <= -3)
      t = oldTokens + (-3 - t);
  }
  cur.base_tokens.insert(cur.base_tokens.end(), appended.begin(), appended.end());

  // Links of the current configuration (renumbered), then the found edges where both ends are
  // free in that direction.
  const int n = static_cast<int>(cur.base_tokens.size() + c.added_nodes.size());
  std::vector<int> right(static_cast<std::size_t>(n), -1), up(right), left(right), down(right);
  for (const auto& e : cur.edges) {
    if (e.from < 0 || e.from >= n || e.to < 0 || e.to >= n) continue;
    (e.dir == lattice::Dir::Right ? right : up)[static_cast<std::size_t>(e.from)] = e.to;
    (e.dir == lattice::Dir::Right ? left : down)[static_cast<std::size_t>(e.to)] = e.from;
  }
  for (const auto& fe : found.edges) {
    if (fe.from < 0 || fe.to < 0 || fe.from >= static_cast<int>(target.size()) ||
        fe.to >= static_cast<int>(target.size()))
      continue;
    const int a = target[static_cast<std::size_t>(fe.from)], b = target[static_cast<std::size_t>(fe.to)];
    if (a < 0 || b < 0 || a == b) continue;  // not in a found lattice, or on a deleted node
    const lattice::EdgeRef e{a, b, fe.dir};
    auto& fwd = fe.dir == lattice::Dir::Right ? right : up;
    auto& rev = fe.dir == lattice::Dir::Right ? left : down;
    const bool exists = fwd[static_cast<std::size_t>(a)] == b;
    if (exists) continue;
    if (fwd[static_cast<std::size_t>(a)] >= 0 || rev[static_cast<std::size_t>(b)] >= 0 ||
        std::find(c.forbidden.begin(), c.forbidden.end(), e) != c.forbidden.end()) {
      ++rep.kept_edges;
      continue;
    }
    fwd[static_cast<std::size_t>(a)] = b;
    rev[static_cast<std::size_t>(b)] = a;
    cur.edges.push_back(e);
    ++rep.new_edges;
  }
  // The solver's graph was of the old tokens (its heat map would name the wrong nodes): the next
  // Re-solve builds the graph of all of them.
  cur.graph.reset();
  cur.refresh();
  const int sel = latticeNear(cur, centre);
  if (sel >= 0 && sel != cur.selected) {
    cur.selected = sel;
    cur.refresh();
  }
  rep.selected = cur.lattices.empty() ? -1 : cur.selected;
  rep.windows = static_cast<int>(cur.windows.size());
  if (report) *report = rep;
  return cur;
}

std::vector<int> windowsPerLattice(const FacadeLattice& l) {
  std::vector<int> out;
  if (l.lattices.empty()) return out;
  const auto [g, s] = l.structure();
  for (const auto& lattice : l.lattices) out.push_back(static_cast<int>(lattice::latticeWindows(g, s, lattice).size()));
  return out;
}

}  // namespace fl::ui
