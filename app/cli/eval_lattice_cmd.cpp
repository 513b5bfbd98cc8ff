// facadelab-cli eval lattice: lattice discovery scored against annotated facade datasets (CMP
// facade base, Paris Art Deco, LabelMeFacade), k-fold by image for the learned window evidence.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/eval_datasets.h"
#include "app/cli/eval_lattice.h"
#include "app/cli/learned_models.h"
#include "engine/core/error.h"
#include "engine/geometry/rectify.h"
#include "engine/io/image_io.h"
#include "engine/lattice/evaluate.h"
#include "engine/lattice/lattice.h"

namespace fl::cli {

namespace {

// facadelab-cli eval lattice --dataset DIR: window precision / recall / F1 at IoU >= 0.5 of
// the lattices' windows against annotated windows. Dataset layouts understood:
//  - CMP facade base: objects_px.csv (image,width,height,label_id,label_name,x_min,y_min,x_max,
//    y_max) + base/<image>.jpg; window rectangles; rectified images (tau_theta = 0.1).
//  - Paris Art Deco: images/<name>.png + labels/<name>.png (grey class ids, 3 = window);
//    rectified; the windows are the connected components of class 3 (their bounding boxes).
//  - LabelMeFacade: images/<name>.jpg + labels/<name>.png (colour classes, window = RGB
//    0:0:128); perspective photos; the windows are the connected components of that colour
//    (visible window pixels only: weak ground truth).
// Besides P/R/F1 it measures where windows are lost: token recall (truth windows with a
// rectangle hypothesis at IoU >= min_iou) and node recall (... with a node of some lattice).
struct EvalArgs {
  std::string dataset;
  int limit = 0;
  double min_iou = 0.5;
  bool perspective = false;
  double tau_theta = 0.0;       // 0 = by dataset (0.1 rectified, 0.3 perspective)
  int work_side = 800;          // tokens on the image downscaled to this larger side (0 = off)
  std::string detections = "all";  // all lattices' windows, or the best lattice's
  std::string rectify = "none";
  std::string out;              // overlays (truth red, detections green) when set
  int max_rectangles = 700;
  std::vector<double> extra_scales;  // multi-scale rectangle hypotheses (RectangleTokenizerOptions)
  double nms_iou = 1.0;              // RectangleTokenizerOptions::nms_iou
  double surround = 0.0;             // RectangleTokenizerOptions::surround_contrast
  double coverage = lattice::RectangleTokenizerOptions{}.coverage_threshold;  // ... ::coverage_threshold
  double coverage_power = lattice::RectangleTokenizerOptions{}.coverage_power;
  double coverage_alignment = lattice::RectangleTokenizerOptions{}.coverage_alignment;
  double gamma = lattice::ModelOptions{}.gamma;                  // ModelOptions::gamma (5.2)
  double beta = lattice::ModelOptions{}.beta;                    // ModelOptions::beta (δ)
  double missing_delta = lattice::ModelOptions{}.missing_delta;  // ModelOptions::missing_delta
  double ext_max_gap = -1.0;         // RectangleTokenizerOptions::ext_max_gap
  double ext_side_support = lattice::RectangleTokenizerOptions{}.ext_side_support;  // ditto
  std::uint64_t seed = 1;
  bool diagnose = false;  // per image: where the truth's neighbour pairs are lost (diagnosePairs)
  bool losses = false;    // where the missed windows are lost, and what the orphan tokens hold (breakDownLosses)
  std::string evidence = "none";  // learned | none (eval keeps the thesis's path unless asked)
  std::string model;              // window model ("" = windowModelSearchPath)
  int folds = 0;                  // > 0: k-fold by image with <model dir>/windows_fold<k>.onnx
  std::string tokenizer = "learned";  // with --evidence learned: learned, or rectangles + unary
  double unary_weight = lattice::WindowEvidenceOptions{}.unary_weight;
  double threshold = lattice::WindowEvidenceOptions{}.threshold;
  std::vector<double> extra_thresholds = lattice::WindowEvidenceOptions{}.extra_thresholds;
  int solve_side = lattice::LatticeOptions{}.learned_solve_side;
  int residual_rounds = lattice::LatticeOptions{}.residual_rounds;
  bool extent = false;  // the regressed boxes of a 3-channel (extent) model (WindowEvidenceOptions::use_extent)
  std::string extent_mode = "both";
  double attach_min_heat = lattice::LatticeOptions{}.attach_min_heat;
  int bootstrap_rounds = lattice::LatticeOptions{}.bootstrap_rounds;
  int min_lattice_nodes = lattice::LatticeOptions{}.min_lattice_nodes;
  int learned_min_lattice_nodes = lattice::LatticeOptions{}.learned_min_lattice_nodes;
  double shrink = lattice::WindowEvidenceOptions{}.shrink;
  double fine_scale = lattice::WindowEvidenceOptions{}.fine_scale;  // WindowEvidenceOptions::fine_*
  double fine_max_window = lattice::WindowEvidenceOptions{}.fine_max_window;
  int fine_min_tokens = lattice::WindowEvidenceOptions{}.fine_min_tokens;
  // "Like this one" as a user would: the truth window of median area is the drawn window
  // (--tokenizer ncc --patch it, LatticeOptions::like_*), every truth window is scored.
  bool like_truth = false;
  double like_size_ratio = lattice::LatticeOptions{}.like_size_ratio;
};

// --diagnose: the truth windows' neighbour pairs (the nearest annotated window to the right
// with overlapping rows, the nearest above with overlapping columns) followed through the
// grouping: both windows tokenized (a token at IoU >= min_iou), a token pair among the
// candidate edges (eq. 5.4, max_candidates per node), and linked in the MAP state; with the
// best such pair's log B and its XC share. Tells the tokens, the candidates and the posterior
// apart as the cause of a low node recall.
struct PairDiagnosis {
  int pairs = 0, tokenized = 0, candidate = 0, linked = 0;
  double sumLogB = 0, sumLogXc = 0, sumLogCol = 0, sumLogCr = 0, sumLogDh = 0;
  PairDiagnosis& operator+=(const PairDiagnosis& o) {
    pairs += o.pairs; tokenized += o.tokenized; candidate += o.candidate; linked += o.linked;
    sumLogB += o.sumLogB; sumLogXc += o.sumLogXc;
    sumLogCol += o.sumLogCol; sumLogCr += o.sumLogCr; sumLogDh += o.sumLogDh;
    return *this;
  }
};

// A quad matches an annotated box: IoU >= minIou (which needs the centre inside, for boxes
// nearly; tested first as the cheap reject).
bool onTruth(const std::array<cv::Point2d, 4>& q, const cv::Rect2d& r, double minIou) {
  if (!r.contains(0.25 * (q[0] + q[1] + q[2] + q[3]))) return false;
  const std::vector<cv::Point2d> rq{r.tl(), {r.x, r.y + r.height}, r.br(), {r.x + r.width, r.y}};
  return lattice::polygonIoU({q.begin(), q.end()}, rq) >= minIou;
}

PairDiagnosis diagnosePairs(const lattice::LatticeResult& r, const std::vector<cv::Rect2d>& truth, double minIou) {
  const auto& g = r.graph;
  std::vector<std::vector<int>> match(truth.size());
  for (std::size_t t = 0; t < truth.size(); ++t)
    for (int i = 0; i < g.size(); ++i)
      if (onTruth(g.tokens[static_cast<std::size_t>(i)].quad, truth[t], minIou)) match[t].push_back(i);
  const lattice::LatticeState& s = r.mcmc.best;
  PairDiagnosis d;
  for (std::size_t a = 0; a < truth.size(); ++a)
    for (int dir = 0; dir < 2; ++dir) {
      const cv::Rect2d& A = truth[a];
      int best = -1;
      double bestGap = 1e300;
      for (std::size_t b = 0; b < truth.size(); ++b) {
        if (b == a) continue;
        const cv::Rect2d& B = truth[b];
        double gap, overlap, extent;
        if (dir == 0) {
          gap = B.x - A.x;
          overlap = std::min(A.y + A.height, B.y + B.height) - std::max(A.y, B.y);
          extent = std::min(A.height, B.height);
        } else {
          gap = A.y - B.y;
          overlap = std::min(A.x + A.width, B.x + B.width) - std::max(A.x, B.x);
          extent = std::min(A.width, B.width);
        }
        if (gap <= 0.5 * (dir == 0 ? A.width : A.height) || overlap < 0.5 * extent) continue;
        if (gap < bestGap) { bestGap = gap; best = static_cast<int>(b); }
      }
      if (best < 0) continue;
      ++d.pairs;
      const auto& ma = match[a];
      const auto& mb = match[static_cast<std::size_t>(best)];
      if (ma.empty() || mb.empty()) continue;
      ++d.tokenized;
      const auto D = static_cast<lattice::Dir>(dir);
      double bestLogB = -1e300, xcOfBest = 0, colOfBest = 0, crOfBest = 0, dhOfBest = 0;
      bool cand = false, link = false;
      for (int i : ma)
        for (int j : mb) {
          link = link || (s.size() == g.size() && s.link(i, D) == j);
          if (const lattice::Candidate* c = g.findCandidate(i, j, D)) {
            cand = true;
            if (c->logB > bestLogB) {
              bestLogB = c->logB;
              const double noXc = lattice::pairTerm(g.tokens[static_cast<std::size_t>(i)], g.tokens[static_cast<std::size_t>(j)], D,
                                                    g.kind, g.options, nullptr, nullptr);
              xcOfBest = c->logB - std::log(std::max(noXc, 1e-300));
              // Each factor's share: B without XC over B without XC and without that factor.
              auto without = [&](auto&& edit) {
                lattice::ModelOptions o = g.options;
                o.min_pair_term = 0;
                edit(o);
                const double v = lattice::pairTerm(g.tokens[static_cast<std::size_t>(i)], g.tokens[static_cast<std::size_t>(j)],
                                                   D, g.kind, o, nullptr, nullptr);
                return std::log(std::max(noXc, 1e-300)) - std::log(std::max(v, 1e-300));
              };
              colOfBest = without([](lattice::ModelOptions& o) { o.sigma_col = 1e12; });
              crOfBest = without([](lattice::ModelOptions& o) { o.sigma_cr = 1e12; });
              dhOfBest = without([](lattice::ModelOptions& o) { o.beta = 1e-12; });
            }
          }
        }
      if (cand) {
        ++d.candidate;
        d.sumLogB += bestLogB;
        d.sumLogXc += xcOfBest;
        d.sumLogCol += colOfBest;
        d.sumLogCr += crOfBest;
        d.sumLogDh += dhOfBest;
      }
      if (link) ++d.linked;
    }
  return d;
}

// --losses: every truth window the detections miss (no detection at IoU >= min_iou) is put
// in the first stage that loses it: the net (mean heat in its shrunk box below half the
// threshold: no evidence; below the threshold: weak), the hypotheses (heat, but no token at
// min_iou: the best token's IoU >= 0.3 = a box of the wrong extent, else merged or split), the
// grouping (a token, but no lattice node at min_iou), the lattice walk (a node that is no
// window: the walk's overlap and size rules, latticeWindows). False detections are split the
// same way (best truth IoU >= 0.3 = extent).
// Orphans: tokens no lattice holds that overlap no detection, taken best heat first without
// overlapping each other, by heat bin: how many would be true (IoU >= min_iou with a missed
// truth window, one to one) if each were accepted as a window — what accepting the net's
// confident stray windows would buy and cost.
struct LossBreakdown {
  static constexpr int kBins = 6;  // heat 0.4-0.5, ..., 0.9-1.0
  int truth = 0, found = 0, noHeat = 0, weakHeat = 0, tokenExtent = 0, tokenMerged = 0, grouping = 0, walkDrop = 0;
  int falseDet = 0, falseExtent = 0;
  std::array<int, kBins> orphans{}, orphansTrue{};
  // Box error of each detection against its best truth (IoU >= 0.3): log width and height
  // ratios, centre offsets in truth sizes; [0] the true detections, [1] the wrong extents.
  std::array<std::vector<double>, 2> logW, logH, dx, dy;
  // Of this image only (not summed), for the overlays: the lattice nodes on a missed truth
  // window (the walk dropped them) and the detections of a wrong extent.
  std::vector<std::array<cv::Point2d, 4>> droppedNodes, wrongExtent;
  LossBreakdown& operator+=(const LossBreakdown& o) {
    truth += o.truth; found += o.found; noHeat += o.noHeat; weakHeat += o.weakHeat; tokenExtent += o.tokenExtent;
    tokenMerged += o.tokenMerged; grouping += o.grouping; walkDrop += o.walkDrop;
    falseDet += o.falseDet; falseExtent += o.falseExtent;
    for (int k = 0; k < 2; ++k) {
      const auto add = [k](std::array<std::vector<double>, 2>& to, const std::array<std::vector<double>, 2>& from) {
        to[static_cast<std::size_t>(k)].insert(to[static_cast<std::size_t>(k)].end(), from[static_cast<std::size_t>(k)].begin(),
                                                from[static_cast<std::size_t>(k)].end());
      };
      add(logW, o.logW); add(logH, o.logH); add(dx, o.dx); add(dy, o.dy);
    }
    for (int b = 0; b < kBins; ++b) { orphans[static_cast<std::size_t>(b)] += o.orphans[static_cast<std::size_t>(b)];
      orphansTrue[static_cast<std::size_t>(b)] += o.orphansTrue[static_cast<std::size_t>(b)]; }
    return *this;
  }
};

cv::Rect2d boxOf(const std::array<cv::Point2d, 4>& q) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : q) {
    x0 = std::min(x0, p.x); y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x); y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

// The lattice's own overlap rule for stray tokens (more than a fifth of the smaller box).
bool overlapsTaken(const cv::Rect2d& b, const std::vector<cv::Rect2d>& taken) {
  for (const auto& t : taken)
    if ((b & t).area() > 0.2 * std::min(b.area(), t.area())) return true;
  return false;
}

double quadTruthIoU(const std::array<cv::Point2d, 4>& q, const cv::Rect2d& r) {
  const cv::Rect2d qb = boxOf(q);
  if ((qb & r).area() <= 0) return 0.0;
  return lattice::polygonIoU({q.begin(), q.end()}, {r.tl(), {r.x, r.y + r.height}, r.br(), {r.x + r.width, r.y}});
}

LossBreakdown breakDownLosses(const lattice::LatticeResult& r, const std::vector<std::array<cv::Point2d, 4>>& dets,
                              const std::vector<cv::Rect2d>& truth, double minIou,
                              const lattice::WindowEvidenceOptions& eo) {
  LossBreakdown lb;
  lb.truth = static_cast<int>(truth.size());
  const auto& g = r.graph;
  std::vector<char> inLattice(static_cast<std::size_t>(g.size()), 0);
  for (const auto& l : r.lattices)
    for (int v : l.nodes) inLattice[static_cast<std::size_t>(v)] = 1;
  auto best = [&](const cv::Rect2d& t, auto&& quadOf, int n) {
    double m = 0;
    for (int i = 0; i < n; ++i) m = std::max(m, quadTruthIoU(quadOf(i), t));
    return m;
  };
  const int nd = static_cast<int>(dets.size());
  const int nt = std::min(r.tokens, g.size());
  std::vector<char> missed(truth.size(), 0);
  for (std::size_t k = 0; k < truth.size(); ++k) {
    const cv::Rect2d& t = truth[k];
    if (best(t, [&](int i) { return dets[static_cast<std::size_t>(i)]; }, nd) >= minIou) { ++lb.found; continue; }
    missed[k] = 1;
    const double tokIoU = best(t, [&](int i) { return g.tokens[static_cast<std::size_t>(i)].quad; }, nt);
    if (tokIoU < minIou) {
      const double sw = t.width * eo.shrink, sh = t.height * eo.shrink;
      const double heat = r.heatmap ? r.heatmap->meanIn({t.x + 0.5 * (t.width - sw), t.y + 0.5 * (t.height - sh), sw, sh}) : 1.0;
      if (heat < 0.5 * eo.threshold) ++lb.noHeat;
      else if (heat < eo.threshold) ++lb.weakHeat;
      else if (tokIoU >= 0.3) ++lb.tokenExtent;
      else ++lb.tokenMerged;
      continue;
    }
    double nodeIoU = 0;
    int node = -1;
    for (int i = 0; i < g.size(); ++i)
      if (inLattice[static_cast<std::size_t>(i)]) {
        const double iou = quadTruthIoU(g.tokens[static_cast<std::size_t>(i)].quad, t);
        if (iou > nodeIoU) nodeIoU = iou, node = i;
      }
    if (nodeIoU < minIou) {
      ++lb.grouping;
    } else {
      ++lb.walkDrop;
      lb.droppedNodes.push_back(g.tokens[static_cast<std::size_t>(node)].quad);
    }
  }
  for (const auto& d : dets) {
    double m = 0;
    const cv::Rect2d* bt = nullptr;
    for (const auto& t : truth) {
      const double iou = quadTruthIoU(d, t);
      if (iou > m) { m = iou; bt = &t; }
    }
    if (bt && m >= 0.3) {
      const std::size_t k = m >= minIou ? 0 : 1;
      const cv::Rect2d b = boxOf(d);
      lb.logW[k].push_back(std::log(b.width / bt->width));
      lb.logH[k].push_back(std::log(b.height / bt->height));
      lb.dx[k].push_back((b.x + 0.5 * b.width - bt->x - 0.5 * bt->width) / bt->width);
      lb.dy[k].push_back((b.y + 0.5 * b.height - bt->y - 0.5 * bt->height) / bt->height);
    }
    if (m >= minIou) continue;
    ++lb.falseDet;
    if (m >= 0.3) {
      ++lb.falseExtent;
      lb.wrongExtent.push_back(d);
    }
  }
  std::vector<cv::Rect2d> taken;
  for (const auto& d : dets) taken.push_back(boxOf(d));
  std::vector<int> order;
  for (int i = 0; i < nt; ++i)
    if (!inLattice[static_cast<std::size_t>(i)]) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](int p, int q) {
    return g.tokens[static_cast<std::size_t>(p)].score > g.tokens[static_cast<std::size_t>(q)].score;
  });
  for (int i : order) {
    const lattice::Token& tok = g.tokens[static_cast<std::size_t>(i)];
    const cv::Rect2d b = boxOf(tok.quad);
    if (overlapsTaken(b, taken)) continue;
    taken.push_back(b);
    const int bin = std::clamp(static_cast<int>(std::floor((tok.score - 0.4) * 10.0)), 0, LossBreakdown::kBins - 1);
    ++lb.orphans[static_cast<std::size_t>(bin)];
    for (std::size_t k = 0; k < truth.size(); ++k)
      if (missed[k] && quadTruthIoU(tok.quad, truth[k]) >= minIou) {
        missed[k] = 0;
        ++lb.orphansTrue[static_cast<std::size_t>(bin)];
        break;
      }
  }
  return lb;
}

void runEvalLattice(const EvalArgs& a, const Globals& globals) {
  const std::filesystem::path dir(a.dataset);
  if (!std::filesystem::is_directory(dir))
    throw InputError(a.dataset, "the dataset folder does not exist");
  std::vector<AnnotatedImage> set;
  std::string layout;
  bool rectified = true;
  if (isCmpFacadeBase(dir)) {
    layout = "cmp";
    set = readCmpFacadeBase(dir);
  } else if (isLabelMapSet(dir)) {
    // Paris Art Deco labels are grey class ids (3 = window); LabelMeFacade's are colours.
    bool grey = false;
    for (const auto& e : std::filesystem::directory_iterator(dir / "labels")) {
      if (e.path().extension() != ".png") continue;
      const cv::Mat raw = io::loadImageRaw(e.path());
      grey = raw.channels() == 1;
      break;
    }
    layout = grey ? "paris_artdeco" : "labelmefacade";
    rectified = grey;
    set = listLabelMapSet(dir);
    const cv::Vec3b windowColour = grey ? cv::Vec3b(3, 3, 3) : cv::Vec3b(128, 0, 0);
    for (auto& s : set) {
      const cv::Mat lab = io::loadImage(s.labels);
      // Components below 0.01% of the image (a few stray pixels) are not windows.
      s.windows = colourComponents(lab, windowColour, 0, std::max(20.0, static_cast<double>(lab.total() / 10000)));
    }
  } else {
    throw InputError(a.dataset, "not a known dataset layout: expected objects_px.csv (CMP facade base) or "
                                "images/ + labels/ (Paris Art Deco, LabelMeFacade)");
  }
  if (a.limit > 0 && static_cast<int>(set.size()) > a.limit) set.resize(static_cast<std::size_t>(a.limit));
  if (a.perspective) rectified = false;
  if (a.detections != "all" && a.detections != "best")
    throw OptionError("--detections", "must be all or best");
  if (a.rectify != "none" && a.rectify != "auto") throw OptionError("--rectify", "must be none or auto");
  lattice::LatticeOptions o;
  o.mcmc.seed = a.seed;
  // §5.3.1: tau_theta = 0.1 on rectified images, 0.3 under perspective.
  o.rectangles.tau_theta = a.tau_theta > 0 ? a.tau_theta : (rectified ? 0.1 : 0.3);
  if (a.work_side > 0) o.max_image_side = std::max(o.min_image_side, a.work_side);
  o.rectangles.max_rectangles = a.max_rectangles;
  o.rectangles.extra_scales = a.extra_scales;
  o.rectangles.nms_iou = a.nms_iou;
  o.rectangles.surround_contrast = a.surround;
  o.rectangles.coverage_threshold = a.coverage;
  o.rectangles.coverage_power = a.coverage_power;
  o.rectangles.coverage_alignment = a.coverage_alignment;
  o.model.gamma = a.gamma;
  o.model.beta = a.beta;
  o.model.missing_delta = a.missing_delta;
  o.rectangles.ext_max_gap = a.ext_max_gap;
  o.rectangles.ext_side_support = a.ext_side_support;
  o.evidence.unary_weight = a.unary_weight;
  o.evidence.threshold = a.threshold;
  o.evidence.extra_thresholds = a.extra_thresholds;
  o.learned_solve_side = a.solve_side;
  o.residual_rounds = a.residual_rounds;
  o.attach_min_heat = a.attach_min_heat;
  o.bootstrap_rounds = a.bootstrap_rounds;
  o.min_lattice_nodes = a.min_lattice_nodes;
  o.learned_min_lattice_nodes = a.learned_min_lattice_nodes;
  o.evidence.shrink = a.shrink;
  o.like_size_ratio = a.like_size_ratio;
  o.evidence.use_extent = a.extent;
  o.evidence.fine_scale = a.fine_scale;
  o.evidence.fine_max_window = a.fine_max_window;
  o.evidence.fine_min_tokens = a.fine_min_tokens;
  o.evidence.extent_mode = a.extent_mode == "extent" ? lattice::WindowEvidenceOptions::ExtentMode::Extent
                                                     : lattice::WindowEvidenceOptions::ExtentMode::Both;
  // Learned evidence: one model, or with --folds K the model of each image's held-out fold
  // (scripts/train_windows.py wrote the split; an image is only scored by a model that never
  // saw it).
  std::vector<std::shared_ptr<const lattice::WindowModel>> models;
  std::map<std::string, int> foldOf;
  double loadMs = 0;
  if (a.evidence == "learned") {
    std::filesystem::path path = a.model;
    if (path.empty()) {
      const auto found = lattice::findWindowModel();
      if (!found) throw InputError("--model", "no window model found; give one with --model FILE.onnx");
      path = *found;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (a.folds > 0) {
      const std::filesystem::path mdir = std::filesystem::is_directory(path) ? path : path.parent_path();
      foldOf = readFolds(mdir / "windows_folds.csv");
      for (int k = 0; k < a.folds; ++k)
        models.push_back(lattice::WindowModel::load(mdir / ("windows_fold" + std::to_string(k) + ".onnx")));
    } else {
      models.push_back(lattice::WindowModel::load(path));
      if (layout == "cmp")
        std::fprintf(stderr, "warning: scoring CMP images with one model; use --folds K for numbers on images "
                             "the model was not trained on\n");
    }
    loadMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
             static_cast<double>(models.size());
    o.tokenizer = lattice::tokenizerFromString(a.tokenizer);
  }
  o.window_model = models.empty() ? nullptr : models.front();
  o.Check();
  if (!a.out.empty()) std::filesystem::create_directories(a.out);
  lattice::WindowScore total;
  double sumF1 = 0, sumTokR = 0, sumNodeR = 0, sumMs = 0;
  int images = 0, truthAll = 0, tokHit = 0, nodeHit = 0, rectifyFailed = 0, finePass = 0;
  PairDiagnosis pairsAll;
  LossBreakdown lossAll;
  nlohmann::json report;
  report["command"] = "eval lattice";
  report["dataset"] = std::filesystem::absolute(dir).string();
  report["layout"] = layout;
  report["min_iou"] = a.min_iou;
  report["tau_theta"] = o.rectangles.tau_theta;
  report["work_side"] = a.work_side;
  report["detections"] = a.detections;
  report["rectify"] = a.rectify;
  report["evidence"] = a.evidence;
  report["folds"] = a.folds;
  if (!models.empty()) {
    report["model"] = models.front()->path().string();
    report["model_load_ms"] = loadMs;
    report["tokenizer"] = lattice::toString(o.tokenizer);
    report["unary_weight"] = o.evidence.unary_weight;
  }
  lattice::WindowScore detector;  // the learned tokens at the threshold alone, no lattice
  int detectorImages = 0;         // images it was measured on (not the rectified ones)
  report["images"] = nlohmann::json::array();
  std::string text = "image            truth  tokR  nodeR  found   tp      P      R     F1    ms\n";
  auto hits = [&](const std::vector<std::array<cv::Point2d, 4>>& quads, const std::vector<cv::Rect2d>& truth) {
    int h = 0;
    for (const auto& r : truth)
      for (const auto& q : quads)
        if (onTruth(q, r, a.min_iou)) {
          ++h;
          break;
        }
    return h;
  };
  for (const auto& item : set) {
    if (a.folds > 0) {
      const auto f = foldOf.find(item.name);
      if (f == foldOf.end() || f->second < 0 || f->second >= a.folds)
        throw InputError(item.name, "not in the fold split of --folds " + std::to_string(a.folds) +
                                        " (windows_folds.csv): the model may have been trained on it");
      o.window_model = models[static_cast<std::size_t>(f->second)];
    }
    const cv::Mat image = io::loadImage(item.image.string());
    if (a.like_truth) {
      if (item.windows.empty()) continue;
      std::vector<cv::Rect2d> byArea = item.windows;
      std::stable_sort(byArea.begin(), byArea.end(), [](const cv::Rect2d& p, const cv::Rect2d& q) { return p.area() < q.area(); });
      const cv::Rect2d& m = byArea[byArea.size() / 2];
      o.tokenizer = lattice::TokenizerKind::Ncc;
      o.ncc.patch = cv::Rect(cvRound(m.x), cvRound(m.y), cvRound(m.width), cvRound(m.height)) &
                    cv::Rect(0, 0, image.cols - 1, image.rows - 1);
      o.like_default_model = false;  // the fold's model (or none: the thesis's §5.4 tokens)
    }
    const auto t0 = std::chrono::steady_clock::now();
    lattice::LatticeResult r;
    bool warped = false;
    if (a.rectify == "auto") {
      // An image without a usable rectification (the vanishing line crosses it, one family of
      // lines) is evaluated unrectified and counted.
      try {
        const geometry::Rectification rect = geometry::estimateRectification(image, geometry::RectifyOptions{});
        r = lattice::discoverLatticeRectified(image, rect, o);
        warped = true;
      } catch (const InputError& e) {
        std::fprintf(stderr, "eval: %s: no rectification (%s): evaluated unrectified\n", item.name.c_str(),
                     e.message().c_str());
        ++rectifyFailed;
      }
    }
    if (!warped) r = lattice::discoverLattice(image, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::array<cv::Point2d, 4>> quads, tokens, nodes;
    for (const auto& w : a.detections == "all" ? r.detections : r.windows) quads.push_back(w.quad);
    for (int i = 0; i < r.tokens; ++i) tokens.push_back(r.graph.tokens[static_cast<std::size_t>(i)].quad);
    for (const auto& l : r.lattices)
      for (int v : l.nodes) nodes.push_back(r.graph.tokens[static_cast<std::size_t>(v)].quad);
    const lattice::WindowScore s = lattice::scoreWindows(quads, item.windows, a.min_iou);
    if (r.heatmap) {
      lattice::WindowEvidenceOptions eo = o.evidence;
      eo.extra_thresholds.clear();
      std::vector<std::array<cv::Point2d, 4>> dq;
      for (const auto& t : lattice::windowTokens(*r.heatmap, eo)) dq.push_back(t.quad);
      detector += lattice::scoreWindows(dq, item.windows, a.min_iou);
      ++detectorImages;
    }
    const int th = hits(tokens, item.windows), nh = hits(nodes, item.windows);
    const int nt = static_cast<int>(item.windows.size());
    total += s;
    sumF1 += s.f1();
    sumMs += ms;
    truthAll += nt;
    tokHit += th;
    nodeHit += nh;
    const double tokR = nt ? double(th) / nt : 0.0, nodeR = nt ? double(nh) / nt : 0.0;
    sumTokR += tokR;
    sumNodeR += nodeR;
    ++images;
    report["images"].push_back({{"image", item.name}, {"width", image.cols}, {"height", image.rows},
                                {"truth", s.truth}, {"token_recall", tokR}, {"node_recall", nodeR},
                                {"tokens", r.tokens}, {"lattices", r.lattices.size()}, {"found", s.predicted},
                                {"true_positives", s.true_positives}, {"precision", s.precision()},
                                {"recall", s.recall()}, {"f1", s.f1()}, {"ms", ms},
                                {"fine_pass", r.heatmap && r.heatmap->work_factor > 1.0}});
    if (r.heatmap && r.heatmap->work_factor > 1.0) ++finePass;
    char buf[220];
    std::snprintf(buf, sizeof buf, "%-15s %6d  %4.2f   %4.2f %6d %4d  %5.2f  %5.2f  %5.2f  %5.0f\n", item.name.c_str(),
                  s.truth, tokR, nodeR, s.predicted, s.true_positives, s.precision(), s.recall(), s.f1(), ms);
    text += buf;
    LossBreakdown lossHere;
    if (a.losses) {
      lossHere = breakDownLosses(r, quads, item.windows, a.min_iou, o.evidence);
      lossAll += lossHere;
      report["images"].back()["losses"] = {{"no_heat", lossHere.noHeat}, {"weak_heat", lossHere.weakHeat},
                                           {"token_extent", lossHere.tokenExtent}, {"token_merged", lossHere.tokenMerged},
                                           {"grouping", lossHere.grouping}, {"node_no_window", lossHere.walkDrop},
                                           {"false_detections", lossHere.falseDet}, {"false_extent", lossHere.falseExtent}};
    }
    if (a.diagnose) {
      const PairDiagnosis pd = diagnosePairs(r, item.windows, a.min_iou);
      pairsAll += pd;
      std::snprintf(buf, sizeof buf, "  pairs %d: tokenized %d, candidate %d, linked %d; mean log B %.2f (XC %.2f)\n",
                    pd.pairs, pd.tokenized, pd.candidate, pd.linked, pd.candidate ? pd.sumLogB / pd.candidate : 0.0,
                    pd.candidate ? pd.sumLogXc / pd.candidate : 0.0);
      text += buf;
    }
    if (!a.out.empty()) {
      cv::Mat ov = image.clone();
      for (const auto& t : item.windows) cv::rectangle(ov, t, cv::Scalar(0, 0, 255), 2);
      for (const auto& q : quads) {
        std::vector<cv::Point> p;
        for (const auto& c : q) p.emplace_back(cvRound(c.x), cvRound(c.y));
        cv::polylines(ov, p, true, cv::Scalar(0, 255, 0), 2);
      }
      // With --losses: lattice nodes the walk dropped (blue), detections of a wrong extent (yellow).
      for (const auto* qs : {&lossHere.droppedNodes, &lossHere.wrongExtent}) {
        const cv::Scalar colour = qs == &lossHere.droppedNodes ? cv::Scalar(255, 64, 0) : cv::Scalar(0, 220, 255);
        for (const auto& q : *qs) {
          std::vector<cv::Point> p;
          for (const auto& c : q) p.emplace_back(cvRound(c.x), cvRound(c.y));
          cv::polylines(ov, p, true, colour, 1);
        }
      }
      io::writeImage(std::filesystem::path(a.out) / (item.name + ".png"), ov);
    }
  }
  if (images == 0) throw InputError(a.dataset, "no annotated images found");
  report["micro"] = {{"true_positives", total.true_positives}, {"found", total.predicted}, {"truth", total.truth},
                     {"precision", total.precision()}, {"recall", total.recall()}, {"f1", total.f1()},
                     {"token_recall", truthAll ? double(tokHit) / truthAll : 0.0},
                     {"node_recall", truthAll ? double(nodeHit) / truthAll : 0.0}};
  report["mean_image_f1"] = sumF1 / images;
  report["mean_ms"] = sumMs / images;
  report["rectification_failed"] = rectifyFailed;
  report["fine_pass_images"] = finePass;  // the window net's second, finer pass ran (WindowEvidenceOptions::fine_*)
  if (detector.truth > 0)
    report["detector"] = {{"images", detectorImages}, {"true_positives", detector.true_positives}, {"found", detector.predicted},
                          {"precision", detector.precision()}, {"recall", detector.recall()}, {"f1", detector.f1()}};
  char buf[300];
  std::snprintf(buf, sizeof buf,
                "all %d images (%s, tau %.2f, work side %d, %s lattices, rectify %s): P %.3f R %.3f F1 %.3f "
                "(micro), mean per-image F1 %.3f; token recall %.3f, node recall %.3f; %.0f ms/image\n",
                images, layout.c_str(), o.rectangles.tau_theta, a.work_side, a.detections.c_str(), a.rectify.c_str(),
                total.precision(), total.recall(), total.f1(), sumF1 / images,
                truthAll ? double(tokHit) / truthAll : 0.0, truthAll ? double(nodeHit) / truthAll : 0.0,
                sumMs / images);
  text += buf;
  if (!models.empty()) {
    std::snprintf(buf, sizeof buf,
                  "learned evidence (%s, %d fold%s, model load %.0f ms, fine pass on %d images): detector alone "
                  "(heat > %.2f, no lattice, %d unrectified images) P %.3f R %.3f F1 %.3f\n",
                  lattice::toString(o.tokenizer).c_str(), std::max(1, a.folds), a.folds > 1 ? "s" : "", loadMs, finePass,
                  o.evidence.threshold, detectorImages, detector.precision(), detector.recall(), detector.f1());
    text += buf;
  }
  if (a.diagnose) {
    std::snprintf(buf, sizeof buf,
                  "truth neighbour pairs %d: both tokenized %d, a candidate edge %d, linked in the MAP %d; "
                  "mean log B of the candidates %.2f (of it XC %.2f, COL %.2f, CR %.2f, DH %.2f)\n",
                  pairsAll.pairs, pairsAll.tokenized, pairsAll.candidate, pairsAll.linked,
                  pairsAll.candidate ? pairsAll.sumLogB / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogXc / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogCol / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogCr / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogDh / pairsAll.candidate : 0.0);
    text += buf;
    report["pairs"] = {{"pairs", pairsAll.pairs}, {"tokenized", pairsAll.tokenized},
                       {"candidate", pairsAll.candidate}, {"linked", pairsAll.linked}};
  }
  if (a.losses) {
    const LossBreakdown& L = lossAll;
    std::snprintf(buf, sizeof buf,
                  "losses of %d truth windows (%d found): net %d no heat + %d weak; hypotheses %d extent + %d "
                  "merged/split; grouping %d; lattice node but no window %d. False detections %d (%d of the wrong extent)\n",
                  L.truth, L.found, L.noHeat, L.weakHeat, L.tokenExtent, L.tokenMerged, L.grouping, L.walkDrop,
                  L.falseDet, L.falseExtent);
    text += buf;
    auto quartiles = [](std::vector<double> v) {
      if (v.empty()) return std::array<double, 3>{0, 0, 0};
      std::sort(v.begin(), v.end());
      return std::array<double, 3>{v[v.size() / 4], v[v.size() / 2], v[3 * v.size() / 4]};
    };
    nlohmann::json boxJson;
    for (int k = 0; k < 2; ++k) {
      const auto w = quartiles(L.logW[static_cast<std::size_t>(k)]), h = quartiles(L.logH[static_cast<std::size_t>(k)]);
      const auto x = quartiles(L.dx[static_cast<std::size_t>(k)]), y = quartiles(L.dy[static_cast<std::size_t>(k)]);
      std::snprintf(buf, sizeof buf,
                    "  %s detections (%zu): log w ratio %.3f/%.3f/%.3f, log h ratio %.3f/%.3f/%.3f, dx %.3f/%.3f/%.3f, "
                    "dy %.3f/%.3f/%.3f (quartiles)\n",
                    k == 0 ? "true" : "wrong-extent", L.logW[static_cast<std::size_t>(k)].size(), w[0], w[1], w[2], h[0], h[1],
                    h[2], x[0], x[1], x[2], y[0], y[1], y[2]);
      text += buf;
      boxJson[k == 0 ? "true" : "wrong_extent"] = {{"n", L.logW[static_cast<std::size_t>(k)].size()}, {"log_w", w}, {"log_h", h},
                                                   {"dx", x}, {"dy", y}};
    }
    nlohmann::json bins = nlohmann::json::array();
    for (int b = 0; b < LossBreakdown::kBins; ++b) {
      std::snprintf(buf, sizeof buf, "  orphan tokens heat %.1f-%.1f: %d, %d of them true\n", 0.4 + 0.1 * b,
                    0.5 + 0.1 * b, L.orphans[static_cast<std::size_t>(b)], L.orphansTrue[static_cast<std::size_t>(b)]);
      text += buf;
      bins.push_back({{"heat_from", 0.4 + 0.1 * b}, {"tokens", L.orphans[static_cast<std::size_t>(b)]},
                      {"true", L.orphansTrue[static_cast<std::size_t>(b)]}});
    }
    report["losses"] = {{"truth", L.truth}, {"found", L.found}, {"no_heat", L.noHeat}, {"weak_heat", L.weakHeat},
                        {"token_extent", L.tokenExtent}, {"token_merged", L.tokenMerged}, {"grouping", L.grouping},
                        {"node_no_window", L.walkDrop}, {"false_detections", L.falseDet},
                        {"false_extent", L.falseExtent}, {"orphans", bins}, {"box", boxJson}};
  }
  emitReport(globals, report, text);
}

}  // namespace

void registerEvalLattice(CLI::App& app, const Globals& globals) {
  {
    CLI::App* eval = evalCommand(app);
    auto a = std::make_shared<EvalArgs>();
    auto* e = eval->add_subcommand(
        "lattice", "Window precision/recall/F1 (IoU >= 0.5) of lattice discovery against an annotated "
                   "facade dataset (CMP facade base, Paris Art Deco or LabelMeFacade layout), with "
                   "token and lattice-node recall");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--min-iou", a->min_iou, "IoU for a match")->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_flag("--perspective", a->perspective, "Images are not rectified: tau_theta 0.3 instead of 0.1");
    e->add_option("--tau-theta", a->tau_theta, "Interior-angle threshold (0 = 0.1 rectified, 0.3 perspective)")
        ->check(CLI::Range(0.0, 0.99))->capture_default_str();
    e->add_option("--work-side", a->work_side, "Tokenize at this larger image side, px (0 = full size)")
        ->check(CLI::Range(0, 8192))->capture_default_str();
    e->add_option("--detections", a->detections, "all: the windows of every lattice; best: the best lattice's")
        ->check(CLI::IsMember({"all", "best"}))->capture_default_str();
    e->add_option("--rectify", a->rectify, "none or auto (vanishing-point rectification first)")
        ->check(CLI::IsMember({"none", "auto"}))->capture_default_str();
    e->add_option("--out", a->out, "Write overlays here (truth red, detections green; with --losses the lattice nodes the walk dropped blue, detections of a wrong extent yellow)");
    e->add_option("--extra-scales", a->extra_scales,
                  "Also make rectangle hypotheses on the image downscaled by these factors (e.g. 0.5)");
    e->add_option("--nms-iou", a->nms_iou, "Drop rectangle hypotheses overlapping a better one above this IoU (1 = off)")
        ->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_option("--surround", a->surround,
                  "Exponent of the boundary-vs-surround contrast in the rectangle ranking (0 = mean boundary gradient)")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--coverage", a->coverage,
                  "Edge-coverage threshold of the rectangle ranking, grey levels/px (0 = mean boundary gradient only)")
        ->check(CLI::Range(0.0, 254.0))->capture_default_str();
    e->add_option("--coverage-power", a->coverage_power, "Exponent of the edge coverage in the rectangle ranking")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--coverage-alignment", a->coverage_alignment, "Exponent of the edge coverage in Token::alignment")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--gamma", a->gamma, "MRF degree term gamma (thesis eq. 5.2)")->capture_default_str();
    e->add_option("--beta", a->beta, "MRF beta of delta(t1, t2) (thesis 5.3.2; ours is per unit vector length)")
        ->capture_default_str();
    e->add_option("--missing-delta", a->missing_delta, "MRF delta of a missing neighbour vector (thesis 5.3.2)")
        ->capture_default_str();
    e->add_option("--ext-max-gap", a->ext_max_gap,
                  "Extended-side hypotheses only for segments within this many lengths of each other (< 0 = all)")
        ->capture_default_str();
    e->add_option("--ext-side-support", a->ext_side_support,
                  "Extended-side hypotheses only where perpendicular segments cover this fraction of a side (0 = all)")
        ->check(CLI::Range(0.0, 1.0))->capture_default_str();
    e->add_option("--max-rectangles", a->max_rectangles, "Rectangle hypotheses kept (best mean boundary gradient)")
        ->check(CLI::Range(1, 100000))->capture_default_str();
    e->add_option("--seed", a->seed, "MCMC seed")->capture_default_str();
    e->add_option("--evidence", a->evidence, "Window evidence: none (the thesis's §5.3) or learned (window model)")
        ->check(CLI::IsMember({"none", "learned"}))->capture_default_str();
    e->add_option("--model", a->model, "Window model (ONNX); with --folds, the folder of windows_fold<k>.onnx and "
                                       "windows_folds.csv (or any file in it)");
    e->add_option("--folds", a->folds, "k-fold by image: image i is scored by windows_fold<f(i)>.onnx, the model "
                                       "trained without its fold (windows_folds.csv); implies --evidence learned")
        ->check(CLI::Range(0, 100))->capture_default_str();
    e->add_option("--tokenizer", a->tokenizer, "With learned evidence: learned tokens, or rectangles (+ the unary)")
        ->check(CLI::IsMember({"learned", "rectangles"}))->capture_default_str();
    e->add_option("--unary-weight", a->unary_weight, "Weight of the learned per-node MRF unary (0 = off)")
        ->check(CLI::Range(0.0, 100.0))->capture_default_str();
    e->add_option("--heat-threshold", a->threshold, "Heat threshold of the learned window hypotheses")
        ->check(CLI::Range(0.01, 0.99))->capture_default_str();
    e->add_option("--extra-thresholds", a->extra_thresholds, "Further heat thresholds for hypotheses (split merges)")
        ->delimiter(',');
    e->add_option("--solve-side", a->solve_side, "Long side of the learned evidence's working image, px")
        ->check(CLI::Range(64, 4096))->capture_default_str();
    e->add_option("--residual-rounds", a->residual_rounds,
                  "Re-solve the tokens no lattice explains this many times for further lattices (learned)")
        ->check(CLI::Range(0, 8))->capture_default_str();
    e->add_option("--attach-min-heat", a->attach_min_heat,
                  "Unlinked tokens this hot on a lattice's row or column join it (learned; 1 = off)")
        ->check(CLI::Range(0.01, 1.0))->capture_default_str();
    e->add_option("--fine-scale", a->fine_scale,
                  "Learned: the net's second pass on facades of small windows sees the image this much larger (1 = off)")
        ->check(CLI::Range(1.0, 4.0))->capture_default_str();
    e->add_option("--fine-max-window", a->fine_max_window,
                  "Learned: the second pass runs when the first pass's median window side is below this (work px)")
        ->check(CLI::Range(0.0, 512.0))->capture_default_str();
    e->add_option("--fine-min-tokens", a->fine_min_tokens,
                  "Learned: the second pass also runs when the first pass has fewer hypotheses than this")
        ->check(CLI::Range(0, 100000))->capture_default_str();
    e->add_flag("--extent", a->extent, "Use a model's extent channels (regressed boxes) instead of grown heat components");
    e->add_option("--extent-mode", a->extent_mode, "With an extent model: the regressed box only, or both boxes")
        ->check(CLI::IsMember({"extent", "both"}))->capture_default_str();
    e->add_option("--bootstrap", a->bootstrap_rounds,
                  "Learned tokens: NCC peaks of the best lattice's best window join the tokens, solved again (rounds)")
        ->check(CLI::Range(0, 4))->capture_default_str();
    e->add_flag("--like-truth", a->like_truth,
                "Find windows like one: each image's truth window of median area is the drawn window (ncc patch)");
    e->add_option("--like-size-ratio", a->like_size_ratio,
                  "With --like-truth: the model's hypotheses within this factor of the drawn window's size join")
        ->check(CLI::Range(1.0, 4.0))->capture_default_str();
    e->add_option("--min-lattice-nodes", a->min_lattice_nodes,
                  "A connected component with at least this many nodes is a lattice (§5.5: 5)")
        ->check(CLI::Range(2, 100))->capture_default_str();
    e->add_option("--learned-min-lattice-nodes", a->learned_min_lattice_nodes,
                  "The same with the learned evidence (the model's heatmap as unary)")
        ->check(CLI::Range(2, 100))->capture_default_str();
    e->add_option("--shrink", a->shrink,
                  "Learned: the net's heat fills this share of a window box (components grown by 1/shrink)")
        ->check(CLI::Range(0.2, 1.0))->capture_default_str();
    e->add_flag("--losses", a->losses,
                "Where the missed windows are lost (net, hypotheses, grouping, overlap cut) and what the stray "
                "tokens outside every lattice would add, by heat");
    e->add_flag("--diagnose", a->diagnose,
                "Follow the truth's neighbour pairs through tokens, candidate edges and the MAP state");
    e->callback([a, &globals] {
      if (a->folds > 0) a->evidence = "learned";
      runEvalLattice(*a, globals);
    });
  }
}

}  // namespace fl::cli
