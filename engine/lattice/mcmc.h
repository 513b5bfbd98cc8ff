#pragma once
// MCMC grouping of thesis §5.3.2: Metropolis–Hastings over edge configurations of the lattice
// MRF (model.h). Proposals add or remove one canonical (right/up) edge at a node, keeping the
// reverse links consistent: Q1 picks a node uniformly and a direction uniformly from {up,
// right}, turns the edge off with probability p_off or samples a new neighbour from E_score;
// Q2 pops the best edge of a priority pool P_q, which Q1 fills with edges that complete
// unbalanced nodes (a node with a left but no right neighbour, ...), sampled by
// W_kl = δ(-t_k^OPP(m), v_l - v_k) · B(v_k, v_l). The best posterior state after burn-in is kept.
#include <cstdint>
#include <functional>
#include <vector>

#include "engine/core/job.h"
#include "engine/lattice/model.h"

namespace fl::lattice {

struct McmcOptions {
  int iterations = 10000;  // §5.5: 10,000 MCMC iterations
  int burn_in = 1000;      // §5.5: the first b = 1000 are burn-in
  double p_off = 0.2;      // §5.3.2 Q1: probability of turning the chosen edge off
  double p_q2 = 0.3;       // §5.3.2: share of Q2 proposals (when P_q is not empty)
  int pool_capacity = 4096;  // P_q size limit
  int trace_stride = 10;   // log posterior recorded every n iterations
  int observe_stride = 256;  // McmcObserver called every n iterations
  std::uint64_t seed = 1;
  // Greedy ascent on the best sample (polishMap) before it is returned; max sweeps, 0 = off.
  int polish_sweeps = 20;
  void Check() const;
};

struct EdgeRef {
  int from = -1;
  int to = -1;
  Dir dir = Dir::Right;
  bool operator==(const EdgeRef&) const = default;
};

struct McmcResult {
  LatticeState best;
  double best_log_posterior = 0.0;
  double initial_log_posterior = 0.0;
  int iterations = 0;
  int accepted = 0;
  int q1_proposals = 0;
  int q2_proposals = 0;
  std::vector<double> trace;  // current log posterior every trace_stride iterations
  double acceptanceRate() const { return iterations > 0 ? double(accepted) / iterations : 0.0; }
};

// A live view of a running chain (the editor's Re-solve draws the lattice and the log-posterior
// plot while it runs). Called on the job's thread every `McmcOptions::observe_stride` iterations
// and once at the end; the references are valid during the call only, so an observer copies what
// it keeps (and throttles itself: it must be cheap).
struct McmcSnapshot {
  int iteration = 0;                  // iterations done
  int accepted = 0;
  double log_posterior = 0.0;         // of `state`
  double best_log_posterior = 0.0;    // of `best` (the MAP so far; the start state before burn-in)
  const LatticeState& state;          // the chain's current state
  const LatticeState& best;
  const std::vector<double>& trace;   // the trace so far
};
using McmcObserver = std::function<void(const McmcSnapshot&)>;

// §5.3.2 lattice initialisation: each node links to its most likely neighbour in each of the
// four directions (by E_score), greedily in decreasing E_score so links stay consistent.
LatticeState mlInitialState(const LatticeGraph& graph);

// All edges of a state (canonical right/up orientation), in node order.
std::vector<EdgeRef> stateEdges(const LatticeState& state);

// Greedy coordinate ascent of log p(G) from `state` (beyond §5.3.2, which keeps the best
// sample): sweeps over every node and direction, each time taking the single change of that
// node's link (off, or another of its candidates) that raises the posterior most, until a sweep
// changes nothing or `maxSweeps` were made. `pinned` edges are never removed or displaced.
// Returns the number of changes made. Deterministic (nodes in id order).
int polishMap(const LatticeGraph& graph, LatticeState& state, const std::vector<EdgeRef>& pinned,
              int maxSweeps);

// Runs the chain from `initial`. `pinned` edges are present in the result: they are set in the
// start state and moves that would remove them are never made. Forbidden edges must already be
// removed from the graph's candidates (and from `initial`).
McmcResult runMcmc(const LatticeGraph& graph, const LatticeState& initial,
                   const McmcOptions& options, const std::vector<EdgeRef>& pinned = {},
                   const JobContext& ctx = JobContext(), const McmcObserver& observer = {});

}  // namespace fl::lattice
