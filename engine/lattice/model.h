#pragma once
// The lattice MRF of thesis §5.3.2: tokens are nodes; each node links to at most one neighbour
// in each of the directions right, left, up, down (edges are stored in their canonical
// right/up orientation; left/down are the reverse links, kept consistent). The posterior
//   log p(G) = sum_i log Φ(v_i) + sum_{(i,j) in E} log Ψ(v_i, v_j)                    (5.1-5.3)
//   Φ(v_i)   = exp(-γ (4 - n_i)) · δ(t_i^r, -t_i^l) · δ(t_i^u, -t_i^d)                 (5.2)
//   Ψ(v_i,v_j) = δ(t_i^u, t_j^u) · δ(t_i^d, t_j^d) · B(v_i, v_j)   (horizontal edge)   (5.3)
//              = δ(t_i^r, t_j^r) · δ(t_i^l, t_j^l) · B(v_i, v_j)   (vertical edge)
// with δ = missing_delta (0.2) when either vector is missing, and candidate neighbours ranked
// by E_score (5.4), precomputed once with a uniform-grid spatial index.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/lattice/token.h"

namespace fl::lattice {

enum class Dir { Right = 0, Up = 1 };  // canonical edge directions (from -> to)

struct ModelOptions {
  // §5.3.2: δ(t1, t2) = exp(-β ||t1 - t2|| / s). The thesis uses one fixed β for images of one
  // size; we divide by s = the mean length of t1 and t2 so that one β fits every scale.
  double beta = 4.0;
  double gamma = 1.75;          // §5.3.2 eq. 5.2: degree term exp(-γ (4 - n_i)); the thesis
                                // gives no value. With the polished MAP (mcmc.h, polishMap) the
                                // model's own optimum decides, and at 0.6 it dissolves the
                                // lattices of real facades, whose pair terms are weak (a true
                                // neighbour pair on CMP has log B -1.9 on average: XC -0.65,
                                // DH -0.58, COL -0.52). Synthetic facades seeds 1-10 x 5 MCMC
                                // seeds, best-lattice F1 >= 0.9 / mean; CMP F1 for seeds 1-3:
                                //   γ 0.6: 45 / 0.983, 0.26-0.28   γ 1.0: 48 / 0.989, 0.32-0.34
                                //   γ 1.5: 48 / 0.982, 0.35-0.38   γ 1.75: 49 / 0.985, 0.37-0.39
                                //   γ 2.0: 47 / 0.981, 0.37-0.39   γ 2.5: 46 / 0.939, 0.34-0.36
  double gamma_points = 0.6;    // γ for point tokens (dots, MSER, NCC peaks), whose B is 1
                                // (§5.4): no pair term holds a link back, and at 1.0 distractor
                                // dots get linked (lattice_test RecoversSyntheticNrtEdges: 3 of
                                // 145 edges false; 0 at 0.6)
  double missing_delta = 0.2;   // §5.3.2: δ for a missing edge
  double sigma_col = 4.0;       // §5.3.2: B_col = g(COL, 4); COL = sum of the 4 point-line
                                // distances in units of 10% of the window size across the lines
  double sigma_cr = 0.1;        // §5.3.2: B_CR = g(CR, 0.1)
  double sigma_xc = 0.4;        // §5.3.2: B_XC = g(1 - XC, 0.4)
  double overlap_term = 1e-20;  // §5.3.2: B_ovl when the two quads overlap
  int patch_size = 11;          // §5.3.2: 11x11 corner patches for XC
  double min_pair_term = 1e-12;   // pairs with B below this are not candidate edges
  double cone_half_angle_deg = 45.0;  // a right (up) neighbour lies within this angle of +x (-y)
  double neighbour_radius = 0.0;  // px; 0 = auto (3 x median token spacing for points,
                                  // 4 x the token's larger side for quads)
  int max_candidates = 12;        // candidate neighbours kept per node and direction (by E_score)
  double vote_distance = 0.3;     // eq. 5.4 votes: nodes within this fraction of the token
                                  // spacing (points) or size (quads) of the line v_k v_l
  double score_epsilon = 1.0;     // eq. 5.4: ε in sqrt(dist + ε)
  void Check() const;
};

struct Candidate {
  int node = -1;        // the other end
  double escore = 0.0;  // E_score (5.4)
  double logB = 0.0;    // log B(v_from, v_to)
};

// One entry of a node's candidate pool (model.cpp, computePool): a token within the node's
// search radius in the right (up) cone whose pair term passes min_pair_term.
struct PoolEntry {
  int node = -1;
  int votes = -1;     // eq. 5.4 votes; counted for the first 3 x max_candidates entries only
  double base = 0.0;  // B / sqrt(dist + ε); E_score = base x (votes + 1)
  double logB = 0.0;
};

// Every node's pools (best base first) on the tokens they were computed on: what updateGraph
// needs to update the candidates of an edited graph without recomputing them (interactive:
// re-solve <= 0.3 s). Shared (immutable) between copies of a graph.
struct CandidatePools {
  std::vector<Token> tokens;
  std::array<std::vector<std::vector<PoolEntry>>, 2> pool;  // pool[d][k]
};

// The precomputed model: tokens, corner patches, candidate edges and their scores.
struct LatticeGraph {
  std::vector<Token> tokens;
  TokenKind kind = TokenKind::Point;
  ModelOptions options;
  // out[d][k]: candidate `d`-neighbours of k (k -> node), best E_score first.
  // in[d][k]: nodes m that have k among their candidate `d`-neighbours (m -> k).
  std::array<std::vector<std::vector<Candidate>>, 2> out, in;
  std::vector<std::vector<float>> patches;  // 4 normalised corner patches per token (quads)
  double radius = 0.0;                      // neighbour search radius used (auto or given)
  double spacing = 0.0;                     // median nearest-neighbour spacing (point votes)
  // Set by buildGraph: the pools `out` was derived from; null once the graph was edited
  // (updateGraph, removeCandidate), then updateGraph recomputes affected nodes in full.
  std::shared_ptr<const CandidatePools> pools;
  // Per-node window evidence (window_evidence.h, attachEvidence): log Φ(v_i) gains
  // n_i / 4 x unary[i] (n_i = its links), so linking a node that looks like a window raises the
  // posterior and linking one that does not lowers it. Empty = the thesis's model (5.2).
  std::vector<double> unary;
  int size() const { return static_cast<int>(tokens.size()); }
  // log B for the edge from -> to in direction d (candidate list, else computed now).
  double logPairTerm(int from, int to, Dir d) const;
  const Candidate* findCandidate(int from, int to, Dir d) const;
  // Removes a candidate (a forbidden edge). Returns true if it was present.
  bool removeCandidate(int from, int to, Dir d);
};

// B(v_i, v_j) for an edge i -> j in direction d (§5.3.2): 1 for point tokens; for quads
// B_col·B_CR·B_DH·B_ovl·B_XC. `patches` are the two tokens' corner patches (may be empty: XC = 1).
// Once the product falls below o.min_pair_term the remaining factors are skipped (the value
// returned is then an upper bound below min_pair_term).
// True if the two quads' boundaries cross or one contains the other's centre.
bool quadsOverlap(const Token& a, const Token& b);

double pairTerm(const Token& a, const Token& b, Dir d, TokenKind kind, const ModelOptions& o,
                const std::vector<float>* patchA, const std::vector<float>* patchB);

// Builds the graph: corner patches, candidates per node and direction (grid spatial index),
// E_score (5.4) with votes. `image` (any type) is needed for XC on quads; may be empty.
LatticeGraph buildGraph(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                        const ModelOptions& options, const JobContext& ctx = JobContext());

// Incremental update for edits (the editor's re-solve): `changed` nodes have new quads or were
// appended to graph.tokens (the caller edits tokens; `oldCentres` are the edited nodes' previous
// centres). Recomputes their corner patches and candidate lists; a node whose neighbourhood or
// votes they can touch updates its pool (graph.pools: only its pairs with the changed nodes are
// recomputed and its cached votes corrected); the rest is kept; then the reverse lists. With
// graph.pools the changed nodes are found by comparing the tokens with the pools' (`changed`
// and `oldCentres` are then only used without pools). Gives the same graph as buildGraph on the
// edited tokens (for quads; for points the token spacing of the original tokens is kept).
void updateGraph(LatticeGraph& graph, const std::vector<int>& changed,
                 const std::vector<cv::Point2d>& oldCentres, const cv::Mat& image,
                 const JobContext& ctx = JobContext());

// A configuration G: right/up links (canonical) and their reverse links left/down; -1 = none.
struct LatticeState {
  std::vector<int> right, up, left, down;
  std::vector<double> rightLogB, upLogB;  // log B of the current right/up edges
  explicit LatticeState(int n = 0);
  int size() const { return static_cast<int>(right.size()); }
  int link(int k, Dir d) const { return d == Dir::Right ? right[static_cast<std::size_t>(k)] : up[static_cast<std::size_t>(k)]; }
  int reverseLink(int k, Dir d) const { return d == Dir::Right ? left[static_cast<std::size_t>(k)] : down[static_cast<std::size_t>(k)]; }
  int edgeCount() const;
  // Sets from -> to in direction d, dropping from's old d-link and to's old reverse link.
  void setEdge(int from, int to, Dir d, double logB);
  // Removes from's d-link (if any).
  void clearEdge(int from, Dir d);
};

// γ of eq. 5.2 for the graph's token kind (ModelOptions::gamma or gamma_points).
double degreeGamma(const LatticeGraph& g);
// log Φ(v_i) (5.2, plus n_i / 4 x graph.unary[i]) and log Ψ for the edge from -> link(from, d) (5.3).
double logPhi(const LatticeGraph& g, const LatticeState& s, int i);
double logPsi(const LatticeGraph& g, const LatticeState& s, int from, Dir d);
// log p(G) up to a constant: sum of log Φ and log Ψ.
double logPosterior(const LatticeGraph& g, const LatticeState& s);
// The part of log p(G) that depends on the links of `nodes`: their log Φ and the log Ψ of every
// edge touching them. Differences of it give exact posterior ratios for local moves.
double localLogPosterior(const LatticeGraph& g, const LatticeState& s, const int* nodes, int count);

}  // namespace fl::lattice
