#include "engine/lattice/mcmc.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <set>
#include <tuple>

#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::lattice {

void McmcOptions::Check() const {
  require(iterations >= 0, "iterations", "must be >= 0");
  require(burn_in >= 0 && (burn_in < iterations || iterations == 0), "burn_in",
          "must be >= 0 and smaller than the number of iterations");
  require(p_off >= 0 && p_off <= 1, "p_off", "must be in [0, 1]");
  require(p_q2 >= 0 && p_q2 < 1, "p_q2", "must be in [0, 1)");
  require(pool_capacity >= 1, "pool_capacity", "must be >= 1");
  require(trace_stride >= 1, "trace_stride", "must be >= 1");
  require(observe_stride >= 1, "observe_stride", "must be >= 1");
  require(polish_sweeps >= 0, "polish_sweeps", "must be >= 0");
}

std::vector<EdgeRef> stateEdges(const LatticeState& s) {
  std::vector<EdgeRef> e;
  for (int i = 0; i < s.size(); ++i) {
    if (s.right[static_cast<std::size_t>(i)] >= 0) e.push_back({i, s.right[static_cast<std::size_t>(i)], Dir::Right});
    if (s.up[static_cast<std::size_t>(i)] >= 0) e.push_back({i, s.up[static_cast<std::size_t>(i)], Dir::Up});
  }
  return e;
}

LatticeState mlInitialState(const LatticeGraph& g) {
  const int n = g.size();
  LatticeState s(n);
  // Each node's best candidate in each of the 4 directions (right/up from `out`, left/down
  // from `in`), as canonical edges; strongest first.
  std::vector<std::tuple<double, int, int, int>> picks;  // (-escore, from, to, dir)
  for (int d = 0; d < 2; ++d)
    for (int k = 0; k < n; ++k) {
      const auto& o = g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
      if (!o.empty()) picks.emplace_back(-o.front().escore, k, o.front().node, d);
      const auto& in = g.in[static_cast<std::size_t>(d)][static_cast<std::size_t>(k)];
      const Candidate* best = nullptr;
      for (const auto& c : in)
        if (!best || c.escore > best->escore || (c.escore == best->escore && c.node < best->node)) best = &c;
      if (best) picks.emplace_back(-best->escore, best->node, k, d);
    }
  std::sort(picks.begin(), picks.end());
  for (const auto& [neg, from, to, d] : picks) {
    const Dir dir = static_cast<Dir>(d);
    if (s.link(from, dir) >= 0 || s.reverseLink(to, dir) >= 0) continue;
    s.setEdge(from, to, dir, g.findCandidate(from, to, dir)->logB);
  }
  return s;
}

namespace {

struct PoolEdge {
  double w;
  int from, to, dir;
  bool operator<(const PoolEdge& o) const {
    return std::tie(w, o.from, o.to, o.dir) < std::tie(o.w, from, to, dir);
  }
};

double logDeltaVec(const cv::Point2d& a, const cv::Point2d& b, double beta) {
  const double s = 0.5 * (std::hypot(a.x, a.y) + std::hypot(b.x, b.y));
  if (s < 1e-9) return 0.0;
  return -beta * std::hypot(a.x - b.x, a.y - b.y) / s;
}

// Probability that Q1 samples `to` among from's candidates in direction d (E_score
// normalised); a small floor for edges that are not candidates (pinned, warm start).
double sampleProb(const LatticeGraph& g, int from, int to, Dir d) {
  const auto& o = g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(from)];
  double sum = 0.0, p = 0.0;
  for (const auto& c : o) {
    sum += c.escore;
    if (c.node == to) p = c.escore;
  }
  if (sum <= 0) return 1e-3;
  return std::max(p / sum, 1e-3);
}

// The links of the (up to 4) nodes a move touches, so that a rejected or merely evaluated move
// can be undone exactly (runMcmc, polishMap).
class LinkSnapshot {
 public:
  LinkSnapshot(const LatticeState& s, const int (&nodes)[4]) {
    for (int a = 0; a < 4; ++a) {
      nodes_[a] = nodes[a];
      if (nodes[a] < 0) continue;
      const std::size_t k = static_cast<std::size_t>(nodes[a]);
      saved_[a] = {s.right[k], s.up[k], s.left[k], s.down[k], s.rightLogB[k], s.upLogB[k]};
    }
  }
  void restore(LatticeState& s) const {
    for (int a = 0; a < 4; ++a) {
      if (nodes_[a] < 0) continue;
      const std::size_t k = static_cast<std::size_t>(nodes_[a]);
      s.right[k] = saved_[a].r;
      s.up[k] = saved_[a].u;
      s.left[k] = saved_[a].l;
      s.down[k] = saved_[a].dn;
      s.rightLogB[k] = saved_[a].rb;
      s.upLogB[k] = saved_[a].ub;
    }
  }

 private:
  struct Links {
    int r = -1, u = -1, l = -1, dn = -1;
    double rb = 0, ub = 0;
  };
  int nodes_[4] = {-1, -1, -1, -1};
  Links saved_[4];
};

// The move itself: from's d-link set to `to`, or turned off (to < 0).
void applyMove(const LatticeGraph& g, LatticeState& s, int from, int to, Dir d) {
  if (to >= 0)
    s.setEdge(from, to, d, g.logPairTerm(from, to, d));
  else
    s.clearEdge(from, d);
}

}  // namespace

int polishMap(const LatticeGraph& g, LatticeState& s, const std::vector<EdgeRef>& pinned, int maxSweeps) {
  const int n = g.size();
  std::set<int> pinnedKeys;
  for (const auto& e : pinned) pinnedKeys.insert(2 * e.from + static_cast<int>(e.dir));
  auto isPinned = [&](int from, Dir d) {
    return from >= 0 && pinnedKeys.count(2 * from + static_cast<int>(d)) > 0;
  };
  // A sweep visits the nodes whose moves a change of the sweep before can have touched
  // (markAround): the first one all of them. Their local posteriors read the links of the moved
  // nodes, of their neighbours, and of the candidates' neighbours.
  std::vector<char> visit(static_cast<std::size_t>(n), 1), next(static_cast<std::size_t>(n), 0);
  auto markLinks = [&](int x) {
    const std::size_t q = static_cast<std::size_t>(x);
    next[q] = 1;
    for (int y : {s.right[q], s.left[q], s.up[q], s.down[q]})
      if (y >= 0) next[static_cast<std::size_t>(y)] = 1;
  };
  auto markAround = [&](int x) {
    if (x < 0) return;
    const std::size_t q = static_cast<std::size_t>(x);
    for (int y : {x, s.right[q], s.left[q], s.up[q], s.down[q]}) {
      if (y < 0) continue;
      markLinks(y);
      for (int di = 0; di < 2; ++di)
        for (const auto& c : g.in[static_cast<std::size_t>(di)][static_cast<std::size_t>(y)]) next[static_cast<std::size_t>(c.node)] = 1;
    }
  };
  int changes = 0;
  for (int sweep = 0; sweep < maxSweeps; ++sweep) {
    int changed = 0;
    std::fill(next.begin(), next.end(), 0);
    for (int k = 0; k < n; ++k)
      for (int di = 0; di < 2; ++di) {
        if (!visit[static_cast<std::size_t>(k)]) break;
        const Dir d = static_cast<Dir>(di);
        if (isPinned(k, d)) continue;
        const int cur = s.link(k, d);
        const auto& cands = g.out[static_cast<std::size_t>(di)][static_cast<std::size_t>(k)];
        // The options: -1 (off) and every candidate other than the current link.
        int bestTo = cur;
        double bestGain = 1e-9;
        auto tryMove = [&](int to) {
          const int oldSource = to >= 0 ? s.reverseLink(to, d) : -1;
          if (isPinned(oldSource, d)) return;
          const int nodes[4] = {k, cur, to, oldSource};
          const LinkSnapshot saved(s, nodes);
          const double before = localLogPosterior(g, s, nodes, 4);
          applyMove(g, s, k, to, d);
          const double gain = localLogPosterior(g, s, nodes, 4) - before;
          saved.restore(s);
          if (gain > bestGain) {
            bestGain = gain;
            bestTo = to;
          }
        };
        if (cur >= 0) tryMove(-1);
        for (const auto& c : cands)
          if (c.node != cur) tryMove(c.node);
        if (bestTo == cur) continue;
        const int oldSource = bestTo >= 0 ? s.reverseLink(bestTo, d) : -1;
        for (int x : {k, cur, bestTo, oldSource}) markAround(x);  // the links before the move
        applyMove(g, s, k, bestTo, d);
        for (int x : {k, cur, bestTo, oldSource}) markAround(x);  // and after it
        ++changed;
      }
    changes += changed;
    if (changed == 0) break;
    visit.swap(next);
  }
  return changes;
}

McmcResult runMcmc(const LatticeGraph& g, const LatticeState& initial, const McmcOptions& options,
                   const std::vector<EdgeRef>& pinned, const JobContext& ctx, const McmcObserver& observer) {
  options.Check();
  const int n = g.size();
  require(initial.size() == n, "initial", "start state does not match the graph's node count");
  LatticeState s = initial;
  std::set<int> pinnedKeys;  // 2 * from + dir
  for (const auto& e : pinned) {
    if (e.from < 0 || e.from >= n || e.to < 0 || e.to >= n || e.from == e.to)
      throw InputError("pinned", "edge " + std::to_string(e.from) + "->" + std::to_string(e.to) +
                                     " names a node that does not exist");
    const int key = 2 * e.from + static_cast<int>(e.dir);
    if (pinnedKeys.count(key) && s.link(e.from, e.dir) != e.to)
      throw InputError("pinned", "node " + std::to_string(e.from) + " has two pinned " +
                                     (e.dir == Dir::Right ? "right" : "up") + " neighbours");
    const int rev = s.reverseLink(e.to, e.dir);
    if (rev >= 0 && rev != e.from && pinnedKeys.count(2 * rev + static_cast<int>(e.dir)))
      throw InputError("pinned", "node " + std::to_string(e.to) + " has two pinned " +
                                     (e.dir == Dir::Right ? "left" : "down") + " neighbours");
    s.setEdge(e.from, e.to, e.dir, g.logPairTerm(e.from, e.to, e.dir));
    pinnedKeys.insert(key);
  }
  auto isPinned = [&](int from, Dir d) {
    return from >= 0 && pinnedKeys.count(2 * from + static_cast<int>(d)) > 0;
  };

  McmcResult r;
  double lp = logPosterior(g, s);
  r.initial_log_posterior = lp;
  r.best = s;
  r.best_log_posterior = lp;
  r.iterations = options.iterations;
  if (n < 2 || options.iterations == 0) return r;

  Rng rng(options.seed);
  std::priority_queue<PoolEdge> pool;
  std::vector<double> weights;

  // Q1 side effect: edges that would complete k's unbalanced directions go into P_q.
  auto fillPool = [&](int k) {
    const std::size_t kk = static_cast<std::size_t>(k);
    const cv::Point2d ck = g.tokens[kk].center;
    for (int m = 0; m < 4; ++m) {  // 0 right, 1 left, 2 up, 3 down
      const Dir d = m < 2 ? Dir::Right : Dir::Up;
      const bool forward = m % 2 == 0;
      const int have = forward ? s.link(k, d) : s.reverseLink(k, d);
      const int opp = forward ? s.reverseLink(k, d) : s.link(k, d);
      if (have >= 0 || opp < 0) continue;
      if (static_cast<int>(pool.size()) >= options.pool_capacity) return;
      const cv::Point2d tOpp = g.tokens[static_cast<std::size_t>(opp)].center - ck;
      const auto& cands = forward ? g.out[static_cast<std::size_t>(d)][kk] : g.in[static_cast<std::size_t>(d)][kk];
      if (cands.empty()) continue;
      weights.assign(cands.size(), 0.0);
      double sum = 0.0;
      for (std::size_t c = 0; c < cands.size(); ++c) {
        const cv::Point2d v = g.tokens[static_cast<std::size_t>(cands[c].node)].center - ck;
        weights[c] = std::exp(logDeltaVec(-tOpp, v, g.options.beta) + cands[c].logB);
        sum += weights[c];
      }
      if (!(sum > 0)) continue;
      const std::size_t pick = rng.categorical(weights);
      const int l = cands[pick].node;
      pool.push({weights[pick], forward ? k : l, forward ? l : k, static_cast<int>(d)});
    }
  };

  r.trace.reserve(static_cast<std::size_t>(options.iterations / options.trace_stride) + 1);
  for (int it = 0; it < options.iterations; ++it) {
    if ((it & 255) == 0) {
      ctx.throwIfCancelled();
      ctx.setProgress(static_cast<double>(it) / options.iterations);
    }
    if (observer && it > 0 && it % options.observe_stride == 0)
      observer(McmcSnapshot{it, r.accepted, lp, r.best_log_posterior, s, r.best, r.trace});
    if (it == options.burn_in) {
      r.best = s;
      r.best_log_posterior = lp;
    }
    // Choose the move: (from, to, d), to = -1 means "turn off".
    int from = -1, to = -1;
    Dir d = Dir::Right;
    double logQRatio = 0.0;  // log q(G|G') - log q(G'|G)
    const bool useQ2 = !pool.empty() && rng.uniform() < options.p_q2;
    if (useQ2) {
      ++r.q2_proposals;
      const PoolEdge e = pool.top();
      pool.pop();
      from = e.from;
      to = e.to;
      d = static_cast<Dir>(e.dir);
      if (s.link(from, d) == to) from = -1;  // already there: nothing to propose
    } else {
      ++r.q1_proposals;
      from = rng.uniformInt(0, n - 1);
      d = rng.bernoulli(0.5) ? Dir::Up : Dir::Right;
      fillPool(from);
      const int cur = s.link(from, d);
      const auto& cands = g.out[static_cast<std::size_t>(d)][static_cast<std::size_t>(from)];
      if (rng.uniform() < options.p_off) {
        if (cur < 0) {
          from = -1;
        } else {
          to = -1;
          logQRatio = std::log((1.0 - options.p_off) * sampleProb(g, from, cur, d)) -
                      std::log(options.p_off);
        }
      } else if (cands.empty()) {
        from = -1;
      } else {
        weights.resize(cands.size());
        for (std::size_t c = 0; c < cands.size(); ++c) weights[c] = cands[c].escore;
        to = cands[rng.categorical(weights)].node;
        if (to == cur) {
          from = -1;
        } else {
          const double fwd = (1.0 - options.p_off) * sampleProb(g, from, to, d);
          const double rev =
              cur >= 0 ? (1.0 - options.p_off) * sampleProb(g, from, cur, d) : options.p_off;
          logQRatio = std::log(rev) - std::log(fwd);
        }
      }
    }
    bool accepted = false;
    if (from >= 0) {
      // Pinned edges are never removed (neither from's own d-link nor to's reverse link).
      const int oldTarget = s.link(from, d);
      const int oldSource = to >= 0 ? s.reverseLink(to, d) : -1;
      const bool legal = !isPinned(from, d) && !isPinned(oldSource, d);
      if (legal) {
        const int nodes[4] = {from, oldTarget, to, oldSource};
        const LinkSnapshot saved(s, nodes);
        const double before = localLogPosterior(g, s, nodes, 4);
        applyMove(g, s, from, to, d);
        const double after = localLogPosterior(g, s, nodes, 4);
        const double logU = after - before + (useQ2 ? 0.0 : logQRatio);
        if (logU >= 0 || rng.uniform() < std::exp(logU)) {
          accepted = true;
          lp += after - before;
        } else {
          saved.restore(s);
        }
      }
    }
    if (accepted) {
      ++r.accepted;
      if (it >= options.burn_in && lp > r.best_log_posterior) {
        r.best = s;
        r.best_log_posterior = lp;
      }
    }
    if (it % options.trace_stride == 0) r.trace.push_back(lp);
  }
  // The best sample, then greedy ascent from it (polishMap): 10 000 proposals over hundreds of
  // nodes visit each node and direction only a few times, so the best sample still holds links
  // whose removal (or swap) raises the posterior, e.g. an edge from a window down to the door
  // two floors below across an occluded window, kept from the ML start (facade_cli_test seed 5).
  if (options.polish_sweeps > 0) polishMap(g, r.best, pinned, options.polish_sweeps);
  // Re-evaluate the best state exactly (the running sum accumulates rounding).
  r.best_log_posterior = logPosterior(g, r.best);
  if (observer)
    observer(McmcSnapshot{options.iterations, r.accepted, lp, r.best_log_posterior, s, r.best, r.trace});
  return r;
}

}  // namespace fl::lattice
