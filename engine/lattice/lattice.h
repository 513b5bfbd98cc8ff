#pragma once
// Window lattice discovery, end to end (thesis ch. 5): tokenize the image, build the lattice
// MRF, run MCMC grouping, split the best configuration into connected components (BFS) and
// keep those with more than 4 nodes as lattices, ranked by edge alignment (§5.5). User edits
// (pinned/forbidden edges, added/deleted nodes, edited quads, the current state as a warm
// start) are honoured when re-solving.
//
// Constraints file (JSON, all keys optional). Node ids are those of a previous run on the same
// image with the same options (tokenizers are deterministic); added nodes get the ids after the
// tokens, in order:
//   {"pinned":      [{"from": i, "to": j, "dir": "right"|"up"}, ...],   // must exist
//    "forbidden":   [{"from": i, "to": j, "dir": "right"|"up"}, ...],   // must not exist
//    "added_nodes": [{"quad": [[x,y],[x,y],[x,y],[x,y]]}, ...],         // TL, BL, BR, TR
//    "edited_quads":[{"node": id, "quad": [[x,y],[x,y],[x,y],[x,y]]}, ...],
//    "deleted_nodes": [id, ...],                                        // kept isolated
//    "initial_edges": [{"from": i, "to": j, "dir": ...}, ...]}          // warm start state
// ("edges" of a lattice.json can be pasted as "initial_edges".) "dir" is the direction from
// `from` to `to`: "right" (to is right of from) or "up" (to is above from); "left"/"down" are
// accepted and flipped.
#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/rectify.h"
#include "engine/lattice/mcmc.h"
#include "engine/lattice/model.h"
#include "engine/lattice/tokenizers.h"
#include "engine/lattice/window_evidence.h"

namespace fl::lattice {

// Learned: the window model's heatmap components (window_evidence.h) as quad tokens, and the
// heatmap as the MRF's per-node unary term.
enum class TokenizerKind { Rectangles, Dots, Mser, Ncc, Learned };
TokenizerKind tokenizerFromString(const std::string& name);  // throws OptionError
std::string toString(TokenizerKind kind);

struct LatticeOptions {
  TokenizerKind tokenizer = TokenizerKind::Rectangles;
  RectangleTokenizerOptions rectangles;
  DotTokenizerOptions dots;
  MserTokenizerOptions mser;
  NccTokenizerOptions ncc;  // ncc.patch must be set for TokenizerKind::Ncc
  ModelOptions model;
  McmcOptions mcmc;
  int min_lattice_nodes = 5;  // §5.5: a component with more than 4 nodes is a lattice
  // The same with the learned evidence (a heatmap as the MRF's unary): its tokens are windows
  // the model saw, not the thesis's edge rectangles, so a short piece of 3 linked nodes (a
  // narrow bay, a gable's windows, a ground floor of three openings) is a lattice of its own
  // rather than noise the 5-node rule of §5.5 was made to reject. 2-fold CMP: 3 -> F1 +0.0016.
  int learned_min_lattice_nodes = 3;
  // The rule a solve applies: learned_min_lattice_nodes when a heatmap is the unary (the
  // learned tokenizer, "like this one", a re-solve of either), else min_lattice_nodes.
  int latticeMinNodes() const { return heatmap ? learned_min_lattice_nodes : min_lattice_nodes; }
  int min_image_side = 16;    // px: smaller images are refused
  int max_image_side = 4096;  // px: larger images are tokenized downscaled (coords mapped back)
  // B_ovl over whole lattices (§5.1, §5.3.2): of two overlapping nodes of one component the
  // weaker is cut out of the best state, its links handed to the stronger (lattice.cpp).
  bool enforce_no_overlap = true;
  double rectified_tau_theta = 0.1;  // §5.3.1: τ_θ on rectified images (discoverLatticeRectified)
  // Learned window evidence (window_evidence.h). TokenizerKind::Learned needs window_model.
  std::shared_ptr<const WindowModel> window_model;
  WindowEvidenceOptions evidence;
  // The unary source of the MRF (graph.unary), in the coordinates of the tokens solved on:
  // discoverLattice sets it for the learned tokenizer; a re-solve (solveLattice, LatticeSolver)
  // passes the previous result's `heatmap` to keep the same model. Null = the thesis's model.
  std::shared_ptr<const WindowHeatmap> heatmap;
  // With the learned tokenizer the whole solve runs on the image scaled so its long side is
  // this many px (up or down; coordinates mapped back): the model's tokens follow the image,
  // and so must the pixel constants of the pair terms (11x11 XC patches, min sides), or a 4x
  // copy of a facade would group differently from the original.
  int learned_solve_side = 1024;  // px, in [64, 4096]
  // Grouping that keeps real grids (§5.5: a facade holds several lattices). One MAP state
  // keeps one spacing per place: the second window of each bay pair, a shop floor of another
  // height, stay isolated nodes beside the best lattice. After the solve, the tokens that no
  // lattice holds and that overlap none of its windows are solved again on their own, up to
  // this many times; their lattices (more than 4 nodes) are appended, ranked after the first
  // solve's. Learned tokenizer only (the thesis's §5.3 path is left as it was); 0 = off.
  int residual_rounds = 2;
  // Then a token still outside every lattice whose mean heat is at least this, that overlaps no
  // accepted window and sits on a row or a column of a lattice (its centre within a quarter of
  // a window's size of that window's row or column line, sizes within a factor 1.5), joins that
  // lattice as one of its windows: the grid explains it even where the MAP found no link (a bay
  // pair's second window, a window beside a pilaster). Learned tokenizer only; 1 = off.
  double attach_min_heat = 0.6;
  // "Find windows like this one" (§5.4 with the learned evidence; TokenizerKind::Ncc with a
  // patch): when a window model is at hand (window_model or heatmap, else — with
  // like_default_model — the installed one, findWindowModel, loaded once per process) and
  // the model sees the drawn box as a window (mean heat in its shrunk box at least
  // like_min_patch_heat), the tokens are the drawn window, the NCC peaks of the patch and the
  // model's window hypotheses of the patch's size (within x like_size_ratio in width and
  // height), one quad token per place; they are solved like the learned tokenizer's (the
  // heat as unary, residual rounds, row attachment, learned_solve_side). Otherwise the
  // thesis's §5.4 point tokens alone.
  bool like_default_model = true;
  double like_min_patch_heat = 0.3;
  double like_size_ratio = 1.6;
  // Bootstrap (§5.4 by the engine itself): after the learned tokenizer's lattice, its best
  // window is taken as the drawn window of a "like" solve; the windows that solve finds and the
  // first did not (overlapping none of them) are appended as further lattices. 0 = off.
  int bootstrap_rounds = 0;
  void Check() const;
};

struct LatticeConstraints {
  std::vector<EdgeRef> pinned, forbidden, initial_edges;
  std::vector<std::array<cv::Point2d, 4>> added_nodes;
  std::vector<std::pair<int, std::array<cv::Point2d, 4>>> edited_quads;
  std::vector<int> deleted_nodes;
  bool empty() const;
  // Parses the format above; `where` names the file in errors ("c.json: pinned[2].dir: ...").
  static LatticeConstraints fromJson(const nlohmann::json& j, const std::string& where);
  static LatticeConstraints load(const std::filesystem::path& path);
  nlohmann::json toJson() const;
};

struct Lattice {
  std::vector<int> nodes;  // ids, ascending
  double score = 0.0;      // edge alignment: sum of the nodes' Token::alignment (quads:
                           // each x sqrt(quad area), extractLattices)
};

struct Window {
  std::array<cv::Point2d, 4> quad;
  int node = -1;          // -1 for inferred windows (next issue)
  bool inferred = false;
  int row = 0;            // 0 = top row of the lattice
  int col = 0;            // 0 = leftmost column
  int lattice = 0;        // index into LatticeResult::lattices (0 = the best)
};

struct LatticeTimings {
  double rectify = 0, tokens = 0, graph = 0, mcmc = 0;  // milliseconds
  double evidence = 0;  // of `tokens`: the window model's forward pass
};

struct LatticeResult {
  cv::Size image_size;
  int tokens = 0;                  // tokens from the tokenizer (before added nodes)
  LatticeGraph graph;              // nodes = graph.tokens; candidates and E_score (editor)
  std::vector<EdgeRef> edges;      // best MAP configuration
  std::vector<Lattice> lattices;   // best first
  std::vector<Window> windows;     // of the best lattice, row-major
  // §5.5: every component with more than 4 nodes is a lattice, and a facade often holds several
  // (the shop floor, the upper floors, a narrow column of stair windows). The windows of every
  // lattice, best lattice first; a window that overlaps one of a better-ranked lattice is dropped
  // (texels do not overlap, B_ovl). lattice.json "detections".
  std::vector<Window> detections;
  McmcResult mcmc;
  LatticeTimings timings_ms;
  std::string message;             // why the result is empty, if it is
  // The component size its lattices were extracted with (LatticeOptions::latticeMinNodes): the
  // editor's EditableLattice keeps it, so its own rebuilds after an edit follow the same rule.
  int min_lattice_nodes = 5;
  // Set by discoverLatticeRectified: the homography image -> rectified the lattice was found
  // under. Every coordinate above is in image coordinates all the same.
  std::optional<geometry::Rectification> rectification;
  // The learned evidence's heatmap in image coordinates (for re-solves: LatticeOptions::heatmap);
  // null for the other tokenizers and after rectification (it is in rectified coordinates).
  std::shared_ptr<const WindowHeatmap> heatmap;
};

// Tokenizes `image` with options.tokenizer and solves. Throws InputError for unusable images
// (empty, smaller than min_image_side) and constraints naming unknown nodes.
LatticeResult discoverLattice(const cv::Mat& image, const LatticeOptions& options,
                              const LatticeConstraints& constraints = {},
                              const JobContext& ctx = JobContext());

// Discovery on the rectified image (warped by rect.H, τ_θ = options.rectified_tau_theta), all
// coordinates mapped back to `image`; constraints' quads are given in image coordinates too.
LatticeResult discoverLatticeRectified(const cv::Mat& image, const geometry::Rectification& rect,
                                       const LatticeOptions& options,
                                       const LatticeConstraints& constraints = {},
                                       const JobContext& ctx = JobContext());

// Solves on given tokens (the editor's re-solve: tokens kept from the previous run, edits in
// `constraints`, warm start from constraints.initial_edges). `image` is used for XC on quads.
// `observer` sees the MCMC chain while it runs (runMcmc); node ids are those of the result.
LatticeResult solveLattice(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                           const LatticeOptions& options, const LatticeConstraints& constraints,
                           const JobContext& ctx = JobContext(), const McmcObserver& observer = {});

// The editor's re-solve with the graph cached (interactive: re-solve <= 0.3 s): the pair terms and
// E_scores of the tokens are computed once; each solve copies them and updates only what its
// edits touch (updateGraph: edited quads, added nodes; forbidden edges and deleted nodes drop
// candidates), then runs MCMC from the warm start. solve() gives the same result as
// solveLattice on the same tokens and constraints.
class LatticeSolver {
 public:
  LatticeSolver(std::vector<Token> tokens, TokenKind kind, const cv::Mat& image,
                const LatticeOptions& options, const JobContext& ctx = JobContext());
  // From a previous result's graph (its first `tokens` nodes are the tokenizer's; a graph with
  // added nodes, or without its candidate pools, is rebuilt for the tokens alone).
  LatticeSolver(LatticeGraph graph, int tokens, const cv::Mat& image, const LatticeOptions& options);
  LatticeResult solve(const LatticeConstraints& constraints, const JobContext& ctx = JobContext(),
                      const McmcObserver& observer = {}) const;
  const LatticeGraph& graph() const { return base_; }
  double buildMs() const { return build_ms_; }

 private:
  LatticeGraph base_;
  cv::Mat image_;
  LatticeOptions options_;
  int tokens_ = 0;
  double build_ms_ = 0;
};

// Connected components (BFS) of a state with at least `minNodes` nodes, ranked by edge alignment.
std::vector<Lattice> extractLattices(const LatticeGraph& graph, const LatticeState& state,
                                     int minNodes);
// Row/column indices of a lattice's nodes by walking its right/up links.
std::vector<Window> latticeWindows(const LatticeGraph& graph, const LatticeState& state,
                                   const Lattice& lattice);

// The windows of all `lattices` (ranked best first), each tagged with its lattice index; a
// window overlapping a window of a better-ranked lattice is dropped.
std::vector<Window> allLatticeWindows(const LatticeGraph& graph, const LatticeState& state,
                                      const std::vector<Lattice>& lattices);

// lattice.json (the schema the editor and the CLI write; readers ignore unknown members).
nlohmann::json toJson(const LatticeResult& result);
// The "rectification" object of lattice.json: {"H": [9, image -> rectified], "size", "method",
// "metric", "focal_px", "vanishing_points", "segments", "inliers"}.
nlohmann::json rectificationJson(const geometry::Rectification& rect);
// Tokens thin grey, other components' edges yellow, the best lattice's edges green/red
// (right/up) and its windows as thick green quads, on a copy of the image (CV_8UC3).
cv::Mat drawOverlay(const cv::Mat& image, const LatticeResult& result);

}  // namespace fl::lattice
