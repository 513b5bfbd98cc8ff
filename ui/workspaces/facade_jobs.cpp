#include "ui/workspaces/facade_jobs.h"

#include <algorithm>
#include <chrono>
#include <tuple>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/lattice/local_resolve.h"
#include "engine/semantics/wall_evidence.h"

namespace fl::ui::jobs {


namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Tokens drawn on the image: the job's preview between tokenizing and grouping.
cv::Mat tokenPreview(const cv::Mat& image, const std::vector<lattice::Token>& tokens) {
  cv::Mat out = image.clone();
  for (const auto& t : tokens) {
    std::vector<cv::Point> pts;
    for (const auto& p : t.quad) pts.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::polylines(out, pts, true, cv::Scalar(60, 220, 255), 1, cv::LINE_AA);
  }
  return out;
}

// The cached graph fits when it was built from the same tokens with the same model options.
bool sameModel(const lattice::ModelOptions& a, const lattice::ModelOptions& b) {
  return std::tie(a.beta, a.gamma, a.gamma_points, a.missing_delta, a.sigma_col, a.sigma_cr, a.sigma_xc, a.overlap_term,
                  a.patch_size, a.min_pair_term, a.cone_half_angle_deg, a.neighbour_radius, a.max_candidates,
                  a.vote_distance, a.score_epsilon) ==
         std::tie(b.beta, b.gamma, b.gamma_points, b.missing_delta, b.sigma_col, b.sigma_cr, b.sigma_xc, b.overlap_term,
                  b.patch_size, b.min_pair_term, b.cone_half_angle_deg, b.neighbour_radius, b.max_candidates,
                  b.vote_distance, b.score_epsilon);
}

bool sameTokens(const std::vector<lattice::Token>& a, const std::vector<lattice::Token>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i].quad != b[i].quad || a[i].center != b[i].center || a[i].score != b[i].score ||
        a[i].alignment != b[i].alignment)
      return false;
  return true;
}

}  // namespace

lattice::EditableLattice discover(const cv::Mat& image, const lattice::LatticeOptions& o, const fl::JobContext& ctx,
                       const std::optional<fl::geometry::Rectification>& rect) {
  if (rect) {
    // §5.3.1: on the rectified image (τ_θ = 0.1), coordinates mapped back to the image.
    lattice::LatticeResult r = lattice::discoverLatticeRectified(image, *rect, o, {}, ctx);
    std::vector<lattice::Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
    return lattice::EditableLattice::fromResult(r, std::move(tokens), {}, r.min_lattice_nodes);
  }
  const bool direct = o.tokenizer != lattice::TokenizerKind::Learned && !image.empty() && image.cols >= o.min_image_side && image.rows >= o.min_image_side &&
                      std::max(image.cols, image.rows) <= o.max_image_side;
  if (!direct) {
    // Bad sizes are refused with the engine's message; huge images are downscaled by it.
    lattice::LatticeResult r = lattice::discoverLattice(image, o, {}, ctx);
    std::vector<lattice::Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
    return lattice::EditableLattice::fromResult(r, std::move(tokens), {}, r.min_lattice_nodes);
  }
  const auto t0 = std::chrono::steady_clock::now();
  ctx.setProgress(0.0, "tokens");
  std::vector<lattice::Token> tokens;
  lattice::TokenKind kind = lattice::TokenKind::Point;
  const fl::JobContext tc = ctx.sub(0.0, 0.4);
  switch (o.tokenizer) {
    case lattice::TokenizerKind::Rectangles:
      tokens = lattice::rectangleTokens(image, o.rectangles, tc);
      kind = lattice::TokenKind::Quad;
      break;
    case lattice::TokenizerKind::Dots: tokens = lattice::dotTokens(image, o.dots, tc); break;
    case lattice::TokenizerKind::Mser: tokens = lattice::mserTokens(image, o.mser, tc); break;
    case lattice::TokenizerKind::Ncc: tokens = lattice::nccTokens(image, o.ncc, tc); break;
    case lattice::TokenizerKind::Learned: break;  // not direct: discoverLattice above
  }
  const double tokMs = msSince(t0);
  ctx.publishPreview(tokenPreview(image, tokens), std::to_string(tokens.size()) + " tokens");
  lattice::LatticeResult r = lattice::solveLattice(tokens, kind, image, o, {}, ctx.sub(0.4, 1.0));
  r.timings_ms.tokens = tokMs;
  return lattice::EditableLattice::fromResult(r, std::move(tokens), {}, r.min_lattice_nodes);
}

lattice::EditableLattice discoverLike(const cv::Mat& image, lattice::LatticeOptions o, const cv::Rect& box,
                           const fl::JobContext& ctx, const std::optional<fl::geometry::Rectification>& rect) {
  // The engine's NCC path, not the direct tokenize-then-solve above: whatever the engine does
  // behind discoverLattice for a patch (scale, bootstrapping) is what the editor gets.
  o.tokenizer = lattice::TokenizerKind::Ncc;
  o.ncc.patch = box;
  o.Check();
  ctx.setProgress(0.0, "tokens like the drawn window");
  lattice::LatticeResult r = rect ? lattice::discoverLatticeRectified(image, *rect, o, {}, ctx)
                              : lattice::discoverLattice(image, o, {}, ctx);
  std::vector<lattice::Token> tokens(r.graph.tokens.begin(), r.graph.tokens.begin() + r.tokens);
  ctx.publishPreview(tokenPreview(image, tokens), std::to_string(tokens.size()) + " tokens like the drawn window");
  return lattice::EditableLattice::fromResult(r, std::move(tokens), {}, r.min_lattice_nodes);
}

std::shared_ptr<const lattice::WindowModel> defaultWindowModel(std::string* problem) {
  static std::once_flag once;
  static std::shared_ptr<const lattice::WindowModel> model;
  static std::string why;
  std::call_once(once, [] {
    const auto path = lattice::findWindowModel();
    if (!path) {
      why = "no window model found (looked for";
      for (const auto& p : lattice::windowModelSearchPath()) why += " " + p.string();
      why += ")";
      return;
    }
    try {
      model = lattice::WindowModel::load(*path);
    } catch (const fl::Error& e) {
      why = "the window model " + path->string() + " cannot be read: " + e.what();
    }
  });
  if (!model && problem) *problem = why;
  return model;
}

lattice::LatticeOptions withWindowModel(lattice::LatticeOptions o, std::string* fallback) {
  if (o.tokenizer != lattice::TokenizerKind::Learned || o.window_model || o.heatmap) return o;
  std::string problem;
  o.window_model = defaultWindowModel(&problem);
  if (!o.window_model) {
    o.tokenizer = lattice::TokenizerKind::Rectangles;
    if (fallback) *fallback = problem;
  }
  return o;
}

namespace {

// The thesis's model (§5.3.2 without learned evidence): the tokens' graph is built once per
// image and token set (the slow part) and kept in `cache` for the next re-solves.
lattice::LatticeResult resolveThesis(const cv::Mat& image, const lattice::LatticeOptions& o,
                                     const lattice::EditableLattice& cur, const lattice::LatticeConstraints& c,
                                     long long imageKey, GraphCache& cache, const fl::JobContext& ctx,
                                     const lattice::McmcObserver& observer) {
  std::shared_ptr<const lattice::LatticeGraph> graph;
  {
    std::lock_guard lock(cache.mutex);
    if (cache.graph && cache.image_key == imageKey && cache.graph->kind == cur.kind &&
        sameModel(cache.graph->options, o.model) && sameTokens(cache.tokens, cur.base_tokens))
      graph = cache.graph;
  }
  const bool cached = graph != nullptr;
  if (!cached) {
    // First re-solve of these tokens: the graph is built once (the slow part) and kept.
    const lattice::LatticeSolver built(cur.base_tokens, cur.kind, image, o, ctx.sub(0.0, 0.5));
    graph = std::make_shared<const lattice::LatticeGraph>(built.graph());
    std::lock_guard lock(cache.mutex);
    cache.graph = graph;
    cache.tokens = cur.base_tokens;
    cache.image_key = imageKey;
  }
  const lattice::LatticeSolver solver(*graph, static_cast<int>(cur.base_tokens.size()), image, o);
  return solver.solve(c, cached ? ctx : ctx.sub(0.5, 1.0), observer);
}

}  // namespace

lattice::EditableLattice resolve(const cv::Mat& image, const lattice::LatticeOptions& o, const lattice::EditableLattice& cur,
                      long long imageKey, GraphCache& cache, LiveFeed& feed, const fl::JobContext& ctx) {
  // After the user added something (a node, a moved quad, a pinned edge) the chain
  // re-decides only the links near the edits: the rest of the corrected lattice is
  // pinned, and no edge near them fans out (engine/lattice/local_resolve.h: a correction
  // must never make the lattice worse). Otherwise §5.3's MCMC on the whole graph.
  const lattice::LocalResolveOptions local;
  const bool edited = lattice::wantsLocalResolve(cur.constraints);
  lattice::LatticeConstraints c = cur.constraints;
  c.initial_edges = cur.edges;  // warm start from the state the user sees
  if (edited) c = lattice::localResolveConstraints(cur.nodeCount(), cur.edges, cur.constraints, local);
  // The chain's MAP so far and its trace go to the GUI (~30 Hz, the last one always).
  auto last = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  const int total = o.mcmc.iterations;
  const lattice::McmcObserver observer = [&feed, &last, total](const lattice::McmcSnapshot& snap) {
    const auto now = std::chrono::steady_clock::now();
    if (snap.iteration < total && now - last < std::chrono::milliseconds(30)) return;
    last = now;
    // The current state while running (the chain moving), the MAP at the end (what lands).
    std::vector<lattice::EdgeRef> edges = lattice::stateEdges(snap.iteration >= total ? snap.best : snap.state);
    std::lock_guard lock(feed.mutex);
    feed.edges = std::move(edges);
    feed.trace = snap.trace;
    feed.iteration = snap.iteration;
    feed.iterations = total;
    feed.accepted = snap.accepted;
    feed.log_posterior = snap.log_posterior;
    feed.best_log_posterior = snap.best_log_posterior;
    feed.fresh = true;
  };
  lattice::LatticeResult r;
  if (cur.learned_evidence || cur.heatmap) {
    // Found with the learned window evidence: re-solved as it was found (the work scale, the
    // heatmap as unary, the evidence's γ and β), not under the thesis's model on the full image.
    lattice::LatticeOptions lo = o;
    if (!cur.heatmap && !lo.window_model) lo.window_model = defaultWindowModel(nullptr);
    r = lattice::resolveLattice(image, cur, lo, c, ctx, observer);
  } else {
    r = resolveThesis(image, o, cur, c, imageKey, cache, ctx, observer);
  }
  if (edited) {
    std::vector<cv::Point2d> before, after;
    for (const auto& n : cur.nodes) before.push_back(n.center);
    for (const auto& t : r.graph.tokens) after.push_back(t.center);
    const int dropped = lattice::dropOverlongEdges(
        r.edges, after, lattice::editNeighbourhood(cur.nodeCount(), cur.edges, cur.constraints, local.hops),
        lattice::edgeSpacing(cur.edges, before), cur.constraints.pinned, local);
    if (dropped > 0)
      ctx.info("re-solve: " + std::to_string(dropped) +
               " edge(s) near the edits longer than the lattice's spacing left out");
  }
  return lattice::EditableLattice::fromResult(r, cur.base_tokens, cur.constraints, r.min_lattice_nodes);
}

// --- Chapter 6 ---------------------------------------------------------------------------

bool wallFits(const FacadeSemantics& s, const cv::Size& size) {
  return s.hasWall() && s.wall_mask.cols == size.width && s.wall_mask.rows == size.height;
}

WallOut wallOut(const fl::pipeline::FacadeJobResult& r) {
  WallOut o;
  o.mask = r.wall_mask;
  o.extent = r.extent;
  if (r.frame.rectified()) o.extent_rectified = r.wall.extent;
  o.components = static_cast<int>(r.wall.gmm.size());
  o.prior = r.wall_prior;
  return o;
}

namespace {

// The learned wall prior shipped in resources/models/, loaded once (none: the thesis's wall
// model alone, as `facade --thesis-wall`).
std::shared_ptr<const fl::semantics::WallEvidence> shippedWallModel() {
  static const std::shared_ptr<const fl::semantics::WallEvidence> model =
      []() -> std::shared_ptr<const fl::semantics::WallEvidence> {
    const auto path = fl::semantics::defaultWallModelPath();
    if (path.empty()) return nullptr;
    try {
      return std::make_shared<const fl::semantics::WallEvidence>(fl::semantics::WallEvidence::load(path));
    } catch (const fl::Error&) {
      return nullptr;  // a damaged model file: the thesis's wall model
    }
  }();
  return model;
}

}  // namespace

fl::pipeline::FacadeJobResult runStages(const cv::Mat& image, const Quads& quads,
                                        const std::optional<fl::geometry::Rectification>& rect,
                                        fl::pipeline::FacadeJobOptions o, const fl::JobContext& ctx,
                                        const cv::Mat& wallMask, const cv::Rect& extentFrame,
                                        const cv::Mat& wallPrior) {
  o.discover = false;
  o.parse = false;
  o.strict = true;
  fl::pipeline::FacadeJobInput in;
  in.image = image;
  in.windows = quads;
  in.rectification = rect;
  in.wall_mask = wallMask;
  in.extent_frame = extentFrame;
  in.wall_prior = wallPrior;
  in.wall_evidence = shippedWallModel();
  // The learned window evidence checks each window completion infers (§6.1 plus a confidence),
  // as the CLI's `facade` does with the shipped model: without it the editor kept inferred
  // windows the CLI rejects on the same lattice and wall.
  if (!o.lattice.window_model) o.lattice.window_model = defaultWindowModel(nullptr);
  return fl::pipeline::runFacadeJob(in, o, ctx);
}

cv::Mat brickWallMask(const FacadeSemantics& s, bool onWall, const Quads& windows, const cv::Size& size) {
  if (onWall) return s.wall_mask.clone();
  if (windows.empty()) return {};
  cv::Mat holes(size, CV_8UC1, cv::Scalar(0));
  for (const auto& q : windows) {
    std::array<cv::Point, 4> p;
    for (std::size_t c = 0; c < 4; ++c) p[c] = cv::Point(cvRound(q[c].x), cvRound(q[c].y));
    cv::fillConvexPoly(holes, p.data(), 4, cv::Scalar(255));
  }
  cv::dilate(holes, holes, cv::getStructuringElement(cv::MORPH_RECT, {7, 7}));
  return holes == 0;
}

cv::Mat wallPriorFits(const FacadeSemantics& s, const cv::Size& imageSize) {
  if (s.wall_prior.empty() || s.wall_prior.type() != CV_32F) return {};
  // Segmented in the rectified frame <=> extent_rectified set; the frame must be this one.
  const bool rectified = !s.extent_rectified.empty();
  if (rectified != s.rectification.has_value()) return {};
  const cv::Size frame = rectified ? s.rectification->size : imageSize;
  return s.wall_prior.size() == frame ? s.wall_prior : cv::Mat();
}

void applyWall(FacadeSemantics& s, const WallOut& w) {
  s.wall_mask = w.mask;
  s.wall_prior = w.prior;
  s.extent = w.extent;
  s.extent_rectified = w.extent_rectified;
  s.wall_components = w.components;
  s.wall_edits = 0;
}

}  // namespace fl::ui::jobs
