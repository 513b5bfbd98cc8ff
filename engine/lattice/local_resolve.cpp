#include "engine/lattice/local_resolve.h"

#include <algorithm>
#include <cmath>

#include "engine/core/error.h"

namespace fl::lattice {

void LocalResolveOptions::Check() const {
  require(hops >= 0, "hops", "must be >= 0");
  require(max_length >= 0 && std::isfinite(max_length), "max_length", "must be >= 0 (0 = no limit)");
  require(max_skip >= max_length && std::isfinite(max_skip), "max_skip", "must be >= max_length");
  require(max_skew_deg >= 0 && max_skew_deg <= 90, "max_skew_deg", "must be in [0, 90]");
}

bool wantsLocalResolve(const LatticeConstraints& edits) {
  return !edits.added_nodes.empty() || !edits.edited_quads.empty() || !edits.pinned.empty();
}

std::vector<int> editNeighbourhood(int nodeCount, const std::vector<EdgeRef>& current,
                                   const LatticeConstraints& edits, int hops) {
  std::vector<char> in(static_cast<std::size_t>(std::max(0, nodeCount)), 0);
  auto mark = [&](int v) {
    if (v >= 0 && v < nodeCount) in[static_cast<std::size_t>(v)] = 1;
  };
  // Added nodes are appended after the existing ones: the last added_nodes.size() ids.
  for (std::size_t k = 0; k < edits.added_nodes.size(); ++k)
    mark(nodeCount - static_cast<int>(edits.added_nodes.size()) + static_cast<int>(k));
  for (int v : edits.deleted_nodes) mark(v);
  for (const auto& [v, q] : edits.edited_quads) mark(v);
  for (const auto& e : edits.pinned) mark(e.from), mark(e.to);
  for (const auto& e : edits.forbidden) mark(e.from), mark(e.to);
  for (int h = 0; h < hops; ++h) {
    std::vector<char> next = in;
    for (const auto& e : current) {
      if (e.from < 0 || e.to < 0 || e.from >= nodeCount || e.to >= nodeCount) continue;
      if (in[static_cast<std::size_t>(e.from)] || in[static_cast<std::size_t>(e.to)])
        next[static_cast<std::size_t>(e.from)] = next[static_cast<std::size_t>(e.to)] = 1;
    }
    in = std::move(next);
  }
  std::vector<int> out;
  for (int v = 0; v < nodeCount; ++v)
    if (in[static_cast<std::size_t>(v)]) out.push_back(v);
  return out;
}

LatticeConstraints localResolveConstraints(int nodeCount, const std::vector<EdgeRef>& current,
                                           const LatticeConstraints& edits, const LocalResolveOptions& o) {
  o.Check();
  LatticeConstraints c = edits;
  c.initial_edges = current;
  const std::vector<int> around = editNeighbourhood(nodeCount, current, edits, o.hops);
  auto near = [&](int v) { return std::binary_search(around.begin(), around.end(), v); };
  auto contains = [](const std::vector<EdgeRef>& list, const EdgeRef& e) {
    return std::find(list.begin(), list.end(), e) != list.end();
  };
  for (const auto& e : current) {
    if (near(e.from) || near(e.to) || contains(edits.forbidden, e) || contains(c.pinned, e)) continue;
    const bool deleted = std::find_if(edits.deleted_nodes.begin(), edits.deleted_nodes.end(),
                                      [&](int v) { return v == e.from || v == e.to; }) != edits.deleted_nodes.end();
    if (!deleted) c.pinned.push_back(e);
  }
  return c;
}

std::array<double, 2> edgeSpacing(const std::vector<EdgeRef>& edges, const std::vector<cv::Point2d>& centres) {
  std::array<std::vector<double>, 2> lengths;
  const int n = static_cast<int>(centres.size());
  for (const auto& e : edges) {
    if (e.from < 0 || e.to < 0 || e.from >= n || e.to >= n) continue;
    const cv::Point2d d = centres[static_cast<std::size_t>(e.to)] - centres[static_cast<std::size_t>(e.from)];
    lengths[e.dir == Dir::Right ? 0 : 1].push_back(std::hypot(d.x, d.y));
  }
  std::array<double, 2> m{0.0, 0.0};
  for (int d = 0; d < 2; ++d) {
    auto& v = lengths[static_cast<std::size_t>(d)];
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    m[static_cast<std::size_t>(d)] = v[v.size() / 2];
  }
  return m;
}

int dropOverlongEdges(std::vector<EdgeRef>& edges, const std::vector<cv::Point2d>& centres,
                      const std::vector<int>& around, const std::array<double, 2>& spacing,
                      const std::vector<EdgeRef>& pinned, const LocalResolveOptions& o) {
  o.Check();
  if (o.max_length <= 0) return 0;
  const int n = static_cast<int>(centres.size());
  const auto before = edges.size();
  edges.erase(std::remove_if(edges.begin(), edges.end(),
                             [&](const EdgeRef& e) {
                               if (e.from < 0 || e.to < 0 || e.from >= n || e.to >= n) return false;
                               if (std::find(pinned.begin(), pinned.end(), e) != pinned.end()) return false;
                               const bool touches = std::binary_search(around.begin(), around.end(), e.from) ||
                                                    std::binary_search(around.begin(), around.end(), e.to);
                               const double l = spacing[e.dir == Dir::Right ? 0 : 1];
                               if (!touches || l <= 0) return false;
                               const cv::Point2d d = centres[static_cast<std::size_t>(e.to)] -
                                                     centres[static_cast<std::size_t>(e.from)];
                               const double len = std::hypot(d.x, d.y);
                               if (len > o.max_skip * l) return true;
                               // Off its axis: right runs along +x, up along -y (image y down).
                               const double skew = e.dir == Dir::Right ? std::atan2(std::abs(d.y), d.x)
                                                                       : std::atan2(std::abs(d.x), -d.y);
                               return len > o.max_length * l && skew * 180.0 / CV_PI > o.max_skew_deg;
                             }),
              edges.end());
  return static_cast<int>(before - edges.size());
}

}  // namespace fl::lattice
