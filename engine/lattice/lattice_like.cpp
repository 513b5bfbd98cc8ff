// "Find windows like this one": §5.4's NCC tokens of a user-drawn window, fused with the
// learned window evidence (window_evidence.h), and the engine's own bootstrap from its best
// window. See LatticeOptions::like_default_model and bootstrap_rounds.
#include <algorithm>
#include <cmath>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/lattice/lattice_internal.h"

namespace fl::lattice::detail {

namespace {

double iou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double in = (a & b).area();
  const double un = a.area() + b.area() - in;
  return un > 0 ? in / un : 0.0;
}

}  // namespace

std::shared_ptr<const WindowModel> installedWindowModel() {
  static std::once_flag once;
  static std::shared_ptr<const WindowModel> model;
  std::call_once(once, [] {
    const auto path = findWindowModel();
    if (!path) return;
    try {
      model = WindowModel::load(*path);
    } catch (const Error&) {
      // An unreadable installed model: the thesis's §5.4 tokens (the caller says so).
    }
  });
  return model;
}

double patchHeat(const WindowHeatmap& heat, const cv::Rect2d& patch, double shrink) {
  return heat.windowness(tokenFromRect(patch, 1.0), shrink);
}

std::vector<Token> likeTokens(const cv::Mat& image, const NccTokenizerOptions& ncc, const WindowHeatmap& heat,
                              const LatticeOptions& options, const JobContext& ctx) {
  const cv::Rect2d patch(ncc.patch);
  const WindowEvidenceOptions& ev = options.evidence;
  const double r = options.like_size_ratio;
  auto similar = [&](const Token& t) {
    const double rw = tokenWidth(t) / patch.width, rh = tokenHeight(t) / patch.height;
    return rw >= 1 / r && rw <= r && rh >= 1 / r && rh <= r;
  };
  std::vector<Token> out;
  std::vector<cv::Rect2d> boxes;
  auto add = [&](const Token& t, double maxIou) {
    const cv::Rect2d b = quadBox(t.quad);
    for (const auto& o : boxes)
      if (iou(b, o) > maxIou) return false;
    out.push_back(t);
    boxes.push_back(b);
    return true;
  };
  // The drawn window first: the user says it is one (it wins every overlap, alignment 1).
  Token user = tokenFromRect(patch, 1.0);
  user.alignment = 1.0;
  add(user, 1.0);
  // The model's hypotheses of the patch's size, at the usual thresholds and at a lower one:
  // the user has confirmed what a window looks like here, so weaker heat of that size counts.
  WindowEvidenceOptions low = ev;
  low.threshold = std::min(ev.threshold, 0.25);
  low.extra_thresholds.clear();
  std::vector<Token> learned = windowTokens(heat, ev);
  for (const Token& t : windowTokens(heat, low)) learned.push_back(t);
  std::stable_sort(learned.begin(), learned.end(), [](const Token& a, const Token& b) { return a.score > b.score; });
  for (const Token& t : learned)
    if (similar(t)) add(t, 0.5);
  // §5.4: the NCC peaks of the patch (regions of dominance), the patch's box at each; a peak
  // where the model already has a window of that size adds nothing. Scored by the model's
  // heat in it, so the unary and the lattice ranking treat every token alike.
  ctx.throwIfCancelled();
  for (Token t : nccTokens(image, ncc, ctx)) {
    t.score = t.alignment = std::max(0.02, heat.windowness(t, ev.shrink));
    add(t, 0.5);
    if (static_cast<int>(out.size()) >= ev.max_tokens) break;
  }
  return out;
}

bool bootstrapLike(LatticeResult& res, const cv::Mat& image, const LatticeOptions& options,
                   const JobContext& ctx) {
  if (!options.heatmap || res.windows.size() < 3) return false;
  // The template: the best lattice's window of highest heat among those of about its median
  // size (a window the lattice and the model agree on, not an outlier of the grid).
  std::vector<double> areas;
  for (const auto& w : res.windows) areas.push_back(quadBox(w.quad).area());
  std::nth_element(areas.begin(), areas.begin() + static_cast<long>(areas.size() / 2), areas.end());
  const double med = areas[areas.size() / 2];
  const Window* best = nullptr;
  double bestHeat = -1;
  for (const auto& w : res.windows) {
    const double a = quadBox(w.quad).area();
    if (w.node < 0 || a < 0.7 * med || a > 1.4 * med) continue;
    const double h = res.graph.tokens[static_cast<std::size_t>(w.node)].score;
    if (h > bestHeat) {
      bestHeat = h;
      best = &w;
    }
  }
  if (!best) return false;
  const cv::Rect2d b = quadBox(best->quad) & cv::Rect2d(0, 0, image.cols, image.rows);
  NccTokenizerOptions ncc = options.ncc;
  ncc.patch = cv::Rect(cvRound(b.x), cvRound(b.y), cvRound(b.width), cvRound(b.height)) & cv::Rect(0, 0, image.cols, image.rows);
  if (ncc.patch.width < 3 || ncc.patch.height < 3 || ncc.patch.width >= image.cols || ncc.patch.height >= image.rows)
    return false;
  // The NCC peaks of the template that no token of the first solve covers join its tokens;
  // everything is solved again (the ids of the first solve's tokens are kept).
  std::vector<Token> tokens(res.graph.tokens.begin(), res.graph.tokens.begin() + res.tokens);
  std::vector<cv::Rect2d> boxes;
  for (const auto& t : tokens) boxes.push_back(quadBox(t.quad));
  const std::size_t first = tokens.size();
  for (Token t : nccTokens(image, ncc, ctx)) {
    const cv::Rect2d tb = quadBox(t.quad);
    bool dup = false;
    for (const auto& o : boxes) dup = dup || iou(tb, o) > 0.5;
    if (dup) continue;
    t.score = t.alignment = std::max(0.02, options.heatmap->windowness(t, options.evidence.shrink));
    tokens.push_back(t);
    boxes.push_back(tb);
  }
  if (tokens.size() == first) return false;
  LatticeResult again = solveLattice(std::move(tokens), res.graph.kind, image, options, {}, ctx);
  solveResiduals(again, res.graph.kind, image, options, ctx);
  if (again.detections.size() <= res.detections.size()) return false;
  again.timings_ms.graph += res.timings_ms.graph;
  again.timings_ms.mcmc += res.timings_ms.mcmc;
  res = std::move(again);
  return true;
}

}  // namespace fl::lattice::detail
