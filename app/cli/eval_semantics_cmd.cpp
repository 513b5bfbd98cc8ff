// facadelab-cli eval segment / eval complete: chapter-6 semantics against annotated real facades.
//   eval segment  --dataset DIR  wall-mask IoU (§6.3) against per-pixel labels, and the extent IoU.
//   eval complete --dataset DIR  lattice completion (§6.1): annotated windows are hidden at random
//                                 (--source truth) and must be inferred again; or the windows of
//                                 lattice discovery are completed (--source lattice) and the
//                                 inferred ones scored against the annotations (precision).
//   eval scrub and train-wall are in eval_scrub_cmd.cpp; the dataset helpers both use (layouts,
//   label colours, truthOf, maskIou, LearnedModels, ...) in eval_semantics.h.
// Layouts understood:
//   CMP facade base: objects_px.csv (image,width,height,label_id,label_name,x_min,y_min,x_max,
//     y_max) + base/<image>.jpg and base/<image>.png (palette labels: 1 background, 2 facade,
//     3 window, ... ; the PNG decodes to the palette colours).
//   LabelMeFacade: images/<name>.jpg + labels/<name>.png (colour labels: building 128:0:0,
//     window 0:0:128, door 128:128:0, ...) + subset.csv (name, group, ...); windows are the
//     connected components of the window colour (weak truth: pixel regions, not boxes).
// The data stays where it is (never in the repository); nothing is written there (eval segment
// --dump writes comparison images into a folder of the user's choosing).
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/eval_datasets.h"
#include "app/cli/eval_semantics.h"
#include "app/cli/learned_models.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/lattice/evaluate.h"
#include "engine/lattice/lattice.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/wall.h"
#include "engine/semantics/wall_evidence.h"

namespace fl::cli {

using namespace evalsem;  // the shared dataset helpers of eval_semantics.h
namespace fs = std::filesystem;

namespace {

// ---- eval segment ----------------------------------------------------------------------------

struct SegmentEvalArgs {
  std::string dataset;
  std::string dump;  // folder for per-image comparison images (empty: none)
  std::string windows = "truth";  // truth | lattice (end to end from the photo) | none
  std::string wall_model;         // a trained wall model (the learned prior), or none
  std::string prior = "gate";     // gate (the prior seeds and gates §6.3's GMM) | only (prior >= 0.5)
  int folds = 0;                  // >= 2: k-fold by image (the wall nets of --models, or forests with --rtrees)
  std::string models;             // folder of wall_fold<k>.onnx + wall_folds.csv (and the window models)
  bool rtrees = false;            // --folds trains a cv::ml forest per fold here (the baseline)
  std::string evidence = "learned";  // window evidence of --windows lattice: learned | none (§5.3)
  double prior_floor = -1, prior_seed = -1, prior_accept = -1;  // overrides of WallOptions (< 0: its default)
  double prior_confidence = -1;   // WallOptions::prior_min_confidence override (< 0: its default)
  int clip_extent = -1;           // WallOptions::clip_to_extent override (< 0: its default)
  bool compare_thesis = false;    // also §6.3 without the prior, per image (the per-photo choice's data)
  int only_fold = -1;             // >= 0 with --folds: score only the images of this held-out fold
  int limit = 0;
  std::uint64_t seed = 1;
};

void runEvalSegment(const SegmentEvalArgs& a, const Globals& globals) {
  if (a.windows != "truth" && a.windows != "lattice" && a.windows != "none")
    throw OptionError("--windows", "truth, lattice or none, not '" + a.windows + "'");
  if (a.prior != "gate" && a.prior != "only") throw OptionError("--prior", "gate or only, not '" + a.prior + "'");
  if (a.folds == 1 || a.folds < 0) throw OptionError("--folds", "must be 0 (no training) or >= 2");
  if (a.folds >= 2 && !a.wall_model.empty()) throw OptionError("--folds", "uses the fold models: drop --wall-model");
  if (a.evidence != "learned" && a.evidence != "none")
    throw OptionError("--evidence", "learned or none, not '" + a.evidence + "'");
  const Dataset ds = loadDataset(a.dataset, a.limit);
  const bool cmp = ds.kind == Dataset::Kind::Cmp;
  const char* layout = cmp ? "cmp" : ds.kind == Dataset::Kind::LabelMe ? "labelmefacade" : "paris-artdeco";
  const bool learned = a.folds >= 2 || !a.wall_model.empty();
  if (a.rtrees && a.folds < 2) throw OptionError("--rtrees", "goes with --folds K");
  nlohmann::json report{{"command", "eval segment"},
                        {"dataset", fs::absolute(a.dataset).string()},
                        {"layout", layout},
                        {"windows", a.windows},
                        {"wall_prior", a.folds >= 2 ? "k-fold (" + std::to_string(a.folds) + ") trained"
                                       : learned    ? fs::absolute(a.wall_model).string()
                                                    : "none (thesis §6.3)"},
                        {"prior_use", learned ? a.prior : "none"},
                        {"truth", cmp ? "facade (2); material = facade + cornice, sill, deco, molding, pillar"
                                  : ds.kind == Dataset::Kind::LabelMe ? "building; material = building + window + door"
                                                                      : "wall (4); material = all but sky, roof"},
                        {"images", nlohmann::json::array()}};
  // Folds by image (seeded shuffle); models trained on the other folds.
  const std::size_t n = ds.samples.size();
  std::vector<int> fold(n, 0);
  std::vector<semantics::WallEvidence> models;
  semantics::WallEvidenceOptions eo;
  eo.seed = a.seed;
  const fs::path modelDir = !a.models.empty() ? fs::path(a.models) : defaultModelDir();
  const bool netFolds = a.folds >= 2 && !a.rtrees;
  const LearnedModels learnedModels =
      loadLearnedModels(modelDir, a.folds, netFolds, a.windows == "lattice" && a.evidence == "learned", cmp);
  if (netFolds) {
    report["models"] = fs::absolute(modelDir).string();
  } else if (a.folds >= 2) {
    if (static_cast<int>(n) < a.folds) throw InputError(a.dataset, "has fewer images than --folds");
    std::vector<std::size_t> order(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = i;
    Rng rng(a.seed * 7919ULL + 1);
    for (std::size_t i = n; i > 1; --i) std::swap(order[i - 1], order[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(i) - 1))]);
    for (std::size_t i = 0; i < n; ++i) fold[order[i]] = static_cast<int>(i % static_cast<std::size_t>(a.folds));
    std::vector<semantics::WallTrainingImage> train(n);
    for (std::size_t i = 0; i < n; ++i) {
      const cv::Mat image = io::loadImage(ds.samples[i].image), labels = io::loadImage(ds.samples[i].labels);
      train[i] = trainingImage(image, truthOf(ds, ds.samples[i], labels), eo.long_side);
    }
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < a.folds; ++k) {
      std::vector<semantics::WallTrainingImage> part;
      for (std::size_t i = 0; i < n; ++i)
        if (fold[i] != k) part.push_back(train[i]);
      models.push_back(semantics::WallEvidence::train(part, eo));
      if (!globals.quiet) std::fprintf(stderr, "eval segment: fold %d/%d trained on %zu images\n", k + 1, a.folds, part.size());
    }
    report["training_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  } else if (!a.wall_model.empty()) {
    models.push_back(semantics::WallEvidence::load(a.wall_model));
  }
  std::map<std::string, Mean> iouWall, iouMaterial, iouExtent, iouPrior, iouThesis;
  std::string text = "image                                      group     windows  IoU wall  IoU mat  extent    ms\n";
  int skipped = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Sample& s = ds.samples[i];
    if (a.only_fold >= 0 && netFolds) {
      int f = -1;
      learnedModels.wallFor(s.name, &f);
      if (f != a.only_fold) continue;
    }
    const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
    if (labels.size() != image.size()) throw InputError(s.labels.string(), "is not the size of its image");
    const Truth t = truthOf(ds, s, labels);
    const cv::Mat& wall = t.wall;
    const auto t0 = std::chrono::steady_clock::now();
    // The ch. 6 job's segmentation stage, as `facade` runs it: from the annotated windows, from
    // the lattice it discovers itself (end to end), or from no windows at all.
    pipeline::FacadeJobOptions jo;
    jo.seed = a.seed;
    if (a.prior_floor >= 0) jo.wall.prior_floor = a.prior_floor;
    if (a.prior_accept >= 0) jo.wall.prior_accept = a.prior_accept;
    if (a.prior_seed >= 0) jo.wall.prior_seed = a.prior_seed;
    if (a.prior_confidence >= 0) jo.wall.prior_min_confidence = a.prior_confidence;
    if (a.clip_extent >= 0) jo.wall.clip_to_extent = a.clip_extent != 0;
    if (jo.discover && a.evidence == "learned") {
      jo.lattice.window_model = learnedModels.windowFor(s.name);
      jo.lattice.tokenizer = lattice::TokenizerKind::Learned;
    }
    jo.discover = a.windows == "lattice";
    jo.rectified = ds.kind != Dataset::Kind::LabelMe;  // §5.3.1: CMP and Paris photos are rectified
    jo.complete = jo.parse = jo.scrub = false;
    pipeline::FacadeJobInput in;
    in.image = image;
    if (a.windows == "truth")
      for (const auto& w : t.windows) in.windows.push_back(semantics::quadOf(w));
    cv::Mat prior;
    if (netFolds) {
      // fold -1: scored by the net on every training image (this one was not among them)
      prior = learnedModels.wallFor(s.name, &fold[i])->predict(image);
      in.wall_prior = prior;
    } else if (!models.empty()) {
      prior = models[a.folds >= 2 ? static_cast<std::size_t>(fold[i]) : 0].predict(image);
      in.wall_prior = prior;
    }
    pipeline::FacadeJobResult jr;
    try {
      jr = pipeline::runFacadeJob(in, jo);
      if (!jr.have_wall) throw InputError("image", jr.stage("segment") ? jr.stage("segment")->skipped : "no wall");
    } catch (const InputError& e) {
      std::fprintf(stderr, "eval segment: %s: %s %s, skipped\n", s.name.c_str(), e.where().c_str(), e.message().c_str());
      ++skipped;
      report["images"].push_back({{"image", s.name}, {"skipped", e.where() + " " + e.message()}});
      continue;
    }
    semantics::WallResult r = jr.wall;
    std::vector<cv::Rect2d> windows = jr.frame.boxes;
    if (learned && a.prior == "only") {
      // The learned prior alone, thresholded (a reference for what §6.3 adds to it).
      r.mask = prior >= 0.5;
      for (const auto& w : windows) r.mask(cv::Rect(w) & cv::Rect(0, 0, image.cols, image.rows)).setTo(0);
      r.extent = semantics::facadeExtent(r.mask, windows, semantics::WallOptions().extent_threshold);
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // The mask is the wall without its windows (§6.3). Material IoU on LabelMe scores the facade
    // surface: the mask plus the window pixels of the input windows against building + window +
    // door. Unlabelled pixels (Paris void) are left out of every score.
    cv::Mat surface = r.mask.clone();
    if (ds.kind == Dataset::Kind::LabelMe) {
      cv::Mat boxes = cv::Mat::zeros(image.size(), CV_8U);
      for (const auto& w : windows) cv::rectangle(boxes, cv::Rect(w), cv::Scalar(255), cv::FILLED);
      surface |= boxes & colourMask(labels, kLmWindow);
    }
    const double iw = maskIou(r.mask & t.valid, wall & t.valid);
    const double im = maskIou(surface & t.valid, t.material & t.valid);
    const cv::Rect tb = maskBox(t.facade);
    const double ie = rectIou(cv::Rect2d(r.extent), cv::Rect2d(tb));
    const double ip = prior.empty() ? 0.0 : maskIou((prior >= 0.5) & t.valid, wall & t.valid);
    // The per-photo choice between the net and §6.3 (WallOptions::prior_min_confidence): what
    // §6.3 alone scores on this photo, and how much it agrees with the net.
    double it = -1, agree = -1;
    if (a.compare_thesis && !prior.empty()) {
      pipeline::FacadeJobOptions to = jo;
      to.discover = false;
      to.learned_wall = false;
      pipeline::FacadeJobInput tin;
      tin.image = image;
      for (const auto& w : windows) tin.windows.push_back(semantics::quadOf(w));
      try {
        const pipeline::FacadeJobResult tr = pipeline::runFacadeJob(tin, to);
        if (tr.have_wall) {
          it = maskIou(tr.wall.mask & t.valid, wall & t.valid);
          agree = maskIou(tr.wall.mask & t.valid, (prior >= 0.5) & t.valid);
        }
      } catch (const InputError&) {
      }
    }
    for (const std::string& g : {std::string("all"), s.group}) {
      iouWall[g].add(iw);
      iouMaterial[g].add(im);
      iouExtent[g].add(ie);
      iouPrior[g].add(ip);
      if (it >= 0) iouThesis[g].add(it);
      if (g == s.group) break;  // "all" once when the group is "all"
    }
    if (!a.dump.empty()) {
      // Agreement image: the photo dimmed, wall found and true green, found but not true red,
      // true but missed blue; the input windows white, the extent yellow.
      cv::Mat vis;
      image.convertTo(vis, CV_8UC3, 0.5);
      if (vis.channels() == 1) cv::cvtColor(vis, vis, cv::COLOR_GRAY2BGR);
      const cv::Mat found = r.mask != 0, truth = wall != 0;
      vis.setTo(cv::Scalar(40, 200, 40), found & truth);
      vis.setTo(cv::Scalar(40, 40, 220), found & ~truth);
      vis.setTo(cv::Scalar(220, 80, 40), ~found & truth);
      for (const auto& w : windows) cv::rectangle(vis, cv::Rect(w), cv::Scalar(255, 255, 255), 1);
      cv::rectangle(vis, r.extent, cv::Scalar(0, 230, 255), 2);
      cv::Mat side;
      cv::hconcat(image.channels() == 3 ? image : vis, vis, side);
      fs::create_directories(a.dump);
      io::writeImage((fs::path(a.dump) / (s.name + ".png")).string(), side);
    }
    nlohmann::json row{{"image", s.name}, {"group", s.group}, {"windows", windows.size()},
                       {"iou_wall", iw}, {"iou_material", im}, {"iou_extent", ie},
                       {"components", r.gmm.size()}, {"ms", ms}};
    if (!prior.empty()) {
      row["iou_prior"] = ip, row["fold"] = a.folds >= 2 ? fold[i] : 0;
      row["prior_confidence"] = jr.wall.prior_confidence, row["used_prior"] = jr.wall.used_prior;
    }
    if (it >= 0) row["iou_thesis"] = it, row["agreement"] = agree;
    report["images"].push_back(row);
    char buf[300];
    std::snprintf(buf, sizeof buf, "%-42.42s %-9s %5zu  %8.3f %8.3f %7.3f %5.0f\n", s.name.c_str(), s.group.c_str(),
                  windows.size(), iw, im, ie, ms);
    text += buf;
  }
  if (iouWall["all"].n == 0) throw InputError(a.dataset, "no image could be segmented");
  report["summary"] = nlohmann::json::object();
  for (const auto& [g, m] : iouWall) {
    report["summary"][g] = {{"images", m.n}, {"mean_iou_wall", m.get()}, {"mean_iou_material", iouMaterial[g].get()},
                            {"mean_iou_extent", iouExtent[g].get()}};
    if (learned) report["summary"][g]["mean_iou_prior"] = iouPrior[g].get();
    if (iouThesis[g].n) report["summary"][g]["mean_iou_thesis"] = iouThesis[g].get();
    char buf[240];
    std::snprintf(buf, sizeof buf, "%-8s %d images: mean IoU wall %.3f, material %.3f, extent %.3f", g.c_str(), m.n,
                  m.get(), iouMaterial[g].get(), iouExtent[g].get());
    text += buf;
    if (learned) {
      std::snprintf(buf, sizeof buf, "; prior >= 0.5 alone %.3f", iouPrior[g].get());
      text += buf;
    }
    if (iouThesis[g].n) {
      std::snprintf(buf, sizeof buf, "; §6.3 alone %.3f (%d)", iouThesis[g].get(), iouThesis[g].n);
      text += buf;
    }
    text += "\n";
  }
  report["skipped"] = skipped;
  if (skipped) text += std::to_string(skipped) + " image(s) skipped (see stderr)\n";
  emitReport(globals, report, text);
}

// ---- eval complete ---------------------------------------------------------------------------

struct CompleteEvalArgs {
  std::string dataset;
  std::string source = "truth";
  int limit = 0;
  double drop = 0.2;
  double min_iou = 0.5;
  std::uint64_t seed = 1;
  bool no_wall = false;
  // Beyond §6.1: the learned wall prior and window evidence (held out with --folds K).
  int folds = 0;
  std::string models;             // folder of the learned models (default resources/models)
  std::string evidence = "learned";  // learned | none: window evidence (discovery, confidences)
  bool thesis_wall = false;       // no learned wall prior
  int only_fold = -1;             // >= 0 with --folds: only the images of this held-out fold
  double min_confidence = -1;     // CompletionOptions::min_confidence (< 0: its default)
  double min_ring_wall = -1;      // CompletionOptions::min_ring_wall (< 0: its default)
  double min_score = -1;          // CompletionOptions::min_score (< 0: its default)
  bool no_tiers = false;          // CompletionOptions::tiers = false (one lattice)
  // Paris Art-Deco truth windows: glass (the labels as drawn) | opening (truthOf). The default is
  // the dataset's own labelling; opening is the CMP convention the window net learned, reported
  // beside it, never in its place.
  std::string paris_windows = "glass";
  // Folder for per-image overlays of the completion candidates and one candidates.csv (what each
  // candidate measured, its verdict, and whether it is an annotated / hidden window).
  std::string overlays;
};

// One image's completion candidates over the photo (left) and the wall mask / learned wall
// prior (right): annotated windows grey, input windows blue, hidden ones green; accepted inferred
// windows cyan when they are windows, red when not; rejected ones by reason (plain wall orange,
// low confidence magenta, off the wall yellow, outside the extent white), thick when they are a
// hidden window.
cv::Mat completionOverlay(const cv::Mat& image, const cv::Mat& wallMask, const cv::Mat& wallPrior,
                          const std::vector<cv::Rect2d>& truth, const std::vector<cv::Rect2d>& input,
                          const std::vector<cv::Rect2d>& hidden, const semantics::CompletionResult& r,
                          double minIou) {
  cv::Mat left;
  if (image.channels() == 1) cv::cvtColor(image, left, cv::COLOR_GRAY2BGR);
  else left = image.clone();
  cv::Mat right(image.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  if (!wallMask.empty()) right.setTo(cv::Scalar(90, 90, 90), wallMask);
  if (!wallPrior.empty() && wallPrior.size() == image.size()) {
    cv::Mat p8;
    wallPrior.convertTo(p8, CV_8U, 255.0);
    std::vector<cv::Mat> ch;
    cv::split(right, ch);
    ch[1] = cv::max(ch[1], p8);
    cv::merge(ch, right);
  }
  const int t = std::max(1, std::max(image.cols, image.rows) / 500);
  auto box = [&](const cv::Rect2d& b, const cv::Scalar& c, int th) {
    cv::rectangle(left, cv::Rect(b), c, th);
    cv::rectangle(right, cv::Rect(b), c, th);
  };
  auto bestIou = [](const cv::Rect2d& b, const std::vector<cv::Rect2d>& set) {
    double best = 0;
    for (const auto& x : set) best = std::max(best, rectIou(b, x));
    return best;
  };
  for (const auto& b : truth) box(b, cv::Scalar(160, 160, 160), t);
  for (const auto& b : input) box(b, cv::Scalar(255, 0, 0), t);
  for (const auto& b : hidden) box(b, cv::Scalar(0, 200, 0), 2 * t);
  for (const auto& c : r.candidates) {
    cv::Scalar col;
    switch (c.verdict) {
      case semantics::CandidateVerdict::Accepted:
        col = bestIou(c.rect, truth) >= minIou ? cv::Scalar(255, 255, 0) : cv::Scalar(0, 0, 255);
        break;
      case semantics::CandidateVerdict::PlainWall: col = cv::Scalar(0, 140, 255); break;
      case semantics::CandidateVerdict::LowConfidence: col = cv::Scalar(255, 0, 255); break;
      case semantics::CandidateVerdict::OffWall: col = cv::Scalar(0, 255, 255); break;
      case semantics::CandidateVerdict::OutsideExtent: col = cv::Scalar(255, 255, 255); break;
      case semantics::CandidateVerdict::Duplicate: continue;
    }
    const bool isHidden = bestIou(c.rect, hidden) >= minIou;
    const cv::Rect2d in(c.rect.x + 2 * t, c.rect.y + 2 * t, c.rect.width - 4 * t, c.rect.height - 4 * t);
    box(in.width > 0 && in.height > 0 ? in : c.rect, col, isHidden ? 2 * t : t);
    char label[64];
    std::snprintf(label, sizeof label, "w%.0f h%.0f r%.0f", 100 * c.wall_fraction, 100 * c.window_evidence,
                  100 * c.ring_wall);
    cv::putText(left, label, cv::Point(static_cast<int>(c.rect.x), static_cast<int>(c.rect.y) - 2),
                cv::FONT_HERSHEY_SIMPLEX, 0.3 * t, col, 1);
  }
  cv::Mat side;
  cv::hconcat(left, right, side);
  return side;
}

void runEvalComplete(const CompleteEvalArgs& a, const Globals& globals) {
  if (a.source != "truth" && a.source != "lattice") throw OptionError("--source", "truth or lattice, not '" + a.source + "'");
  const Dataset ds = loadDataset(a.dataset, a.limit);
  const bool cmp = ds.kind == Dataset::Kind::Cmp;
  const bool fromTruth = a.source == "truth";
  if (a.folds == 1 || a.folds < 0) throw OptionError("--folds", "must be 0 or >= 2");
  if (a.evidence != "learned" && a.evidence != "none")
    throw OptionError("--evidence", "learned or none, not '" + a.evidence + "'");
  if (a.paris_windows != "opening" && a.paris_windows != "glass")
    throw OptionError("--paris-windows", "opening or glass, not '" + a.paris_windows + "'");
  const bool learnedWall = !a.thesis_wall && !a.no_wall, learnedWindows = a.evidence == "learned";
  const LearnedModels models = loadLearnedModels(!a.models.empty() ? fs::path(a.models) : defaultModelDir(), a.folds,
                                                 learnedWall, learnedWindows, cmp);
  nlohmann::json report{{"command", "eval complete"},
                        {"folds", a.folds},
                        {"wall_prior", learnedWall ? "learned" : "none"},
                        {"window_evidence", learnedWindows ? "learned" : "none"},
                        {"dataset", fs::absolute(a.dataset).string()},
                        {"source", a.source},
                        {"drop", a.drop},
                        {"min_iou", a.min_iou},
                        {"paris_windows", a.paris_windows},
                        {"seed", a.seed},
                        {"images", nlohmann::json::array()}};
  int hiddenAll = 0, recalled = 0, inferredAll = 0, correct = 0, outside = 0, skipped = 0, images = 0;
  int rejExtent = 0, rejWall = 0, rejOffWall = 0, rejEvidence = 0;
  // --source lattice: what the user gets from a photo, every window the job returns (discovered
  // and inferred) against all annotated ones, next to discovery alone — the gain of §6.1.
  lattice::WindowScore scoreDetected, scoreAll;
  // The precision/recall table over CompletionOptions::min_confidence: raising the threshold
  // only drops inferred windows (completion.cpp), so one run at the given threshold tells what
  // every higher one keeps. Per threshold: hidden windows recalled by a window of at least that
  // confidence, inferred windows of at least it, and the correct ones among them.
  const std::vector<double> kTable = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
  std::vector<int> tRecalled(kTable.size(), 0), tInferred(kTable.size(), 0), tCorrect(kTable.size(), 0);
  std::string text = "image                                      truth  input hidden found inferred correct outside\n";
  std::ofstream candidatesCsv;
  if (!a.overlays.empty()) {
    fs::create_directories(a.overlays);
    candidatesCsv.open(fs::path(a.overlays) / "candidates.csv");
    if (!candidatesCsv) throw InputError(a.overlays, "cannot write candidates.csv there");
    candidatesCsv << "image,row,col,x,y,w,h,verdict,wall_fraction,window_evidence,ring_wall,grid_support,tiers,truth_iou,hidden_iou\n";
  }
  for (const auto& s : ds.samples) {
    if (a.only_fold >= 0 && learnedWall && a.folds >= 2) {
      int f = -1;
      models.wallFor(s.name, &f);
      if (f != a.only_fold) continue;
    }
    const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
    if (labels.size() != image.size()) throw InputError(s.labels.string(), "is not the size of its image");
    // The windows and the facade of each layout (Paris Art-Deco's class ids too).
    const Truth lt = truthOf(ds, s, labels, a.paris_windows == "opening");
    const auto& truth = lt.windows;
    const cv::Rect facadeBox = maskBox(lt.facade);
    std::vector<cv::Rect2d> input, hidden;
    if (fromTruth) {
      // Hide round(drop * n) windows (at least 1), seeded per image.
      Rng rng(a.seed * 1000003ULL + std::hash<std::string>{}(s.name) % 1000003ULL);
      std::vector<int> order(truth.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
      for (std::size_t i = order.size(); i > 1; --i)
        std::swap(order[i - 1], order[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(i) - 1))]);
      const std::size_t k = std::max<std::size_t>(1, static_cast<std::size_t>(a.drop * truth.size() + 0.5));
      std::set<int> drop(order.begin(), order.begin() + static_cast<long>(std::min(k, order.size())));
      for (std::size_t i = 0; i < truth.size(); ++i) (drop.count(static_cast<int>(i)) ? hidden : input).push_back(truth[i]);
    }
    // The ch. 6 job's discovery (--source lattice), segmentation and completion stages.
    pipeline::FacadeJobOptions jo;
    jo.seed = a.seed;
    jo.discover = !fromTruth;
    jo.rectified = ds.kind != Dataset::Kind::LabelMe;  // §5.3.1: CMP and Paris photos are rectified
    jo.segment = !a.no_wall;
    jo.parse = jo.scrub = false;
    jo.strict = fromTruth;  // the annotated windows always make a lattice: a skip is an error here
    jo.learned_wall = learnedWall;
    if (a.min_confidence >= 0) jo.completion.min_confidence = a.min_confidence;
    if (a.min_ring_wall >= 0) jo.completion.min_ring_wall = a.min_ring_wall;
    if (a.min_score >= 0) jo.completion.min_score = a.min_score;
    jo.completion.tiers = !a.no_tiers;
    pipeline::FacadeJobInput in;
    in.image = image;
    for (const auto& w : input) in.windows.push_back(semantics::quadOf(w));
    if (learnedWall) in.wall_evidence = models.wallFor(s.name);
    if (learnedWindows) {
      jo.lattice.window_model = models.windowFor(s.name);
      jo.lattice.tokenizer = lattice::TokenizerKind::Learned;
    }
    semantics::CompletionResult r;
    try {
      const pipeline::FacadeJobResult jr = pipeline::runFacadeJob(in, jo);
      if (!jr.completed) throw InputError("lattice", jr.stage("complete") ? jr.stage("complete")->skipped : "not completed");
      r = jr.completion;
      if (!fromTruth) input = jr.frame.boxes;
      if (!a.overlays.empty()) {
        // The truth windows no discovered/given window covers are the "hidden" ones here too.
        std::vector<cv::Rect2d> missing = hidden;
        if (!fromTruth)
          for (const auto& t : truth) {
            double best = 0;
            for (const auto& b : input) best = std::max(best, rectIou(b, t));
            if (best < a.min_iou) missing.push_back(t);
          }
        io::writeImage((fs::path(a.overlays) / (s.name + ".png")).string(),
                       completionOverlay(jr.frame.image, jr.have_wall ? jr.wall.mask : cv::Mat(), jr.wall_prior, truth,
                                         input, missing, r, a.min_iou));
        for (const auto& c : r.candidates) {
          double ti = 0, hi = 0;
          for (const auto& t : truth) ti = std::max(ti, rectIou(c.rect, t));
          for (const auto& h : missing) hi = std::max(hi, rectIou(c.rect, h));
          char line[400];
          std::snprintf(line, sizeof line, "%s,%d,%d,%.1f,%.1f,%.1f,%.1f,%s,%.4f,%.4f,%.4f,%.3f,%d,%.4f,%.4f\n",
                        s.name.c_str(), c.row, c.col, c.rect.x, c.rect.y, c.rect.width, c.rect.height,
                        semantics::toString(c.verdict), c.wall_fraction, c.window_evidence, c.ring_wall, c.grid_support,
                        r.tiers, ti, hi);
          candidatesCsv << line;
        }
      }
    } catch (const InputError& e) {
      std::fprintf(stderr, "eval complete: %s: %s %s, skipped\n", s.name.c_str(), e.where().c_str(), e.message().c_str());
      report["images"].push_back({{"image", s.name}, {"skipped", e.where() + " " + e.message()}});
      ++skipped;
      continue;
    }
    ++images;
    lattice::WindowScore imageDetected, imageAll;
    if (!fromTruth) {
      std::vector<std::array<cv::Point2d, 4>> detected, all;
      for (const auto& w : r.windows) {
        const auto q = semantics::quadOf(w.rect);
        all.push_back(q);
        if (!w.inferred) detected.push_back(q);
      }
      imageDetected = lattice::scoreWindows(detected, truth, a.min_iou);
      imageAll = lattice::scoreWindows(all, truth, a.min_iou);
      scoreDetected += imageDetected;
      scoreAll += imageAll;
    }
    int found = 0, good = 0, out = 0;
    for (const auto& h : hidden) {
      double best = 0, bestConf = -1;  // the most confident inferred window matching h
      for (const auto& w : r.windows)
        if (w.inferred) {
          const double iou = rectIou(w.rect, h);
          best = std::max(best, iou);
          if (iou >= a.min_iou) bestConf = std::max(bestConf, w.confidence < 0 ? 1.0 : w.confidence);
        }
      found += best >= a.min_iou;
      for (std::size_t k = 0; k < kTable.size(); ++k) tRecalled[k] += bestConf >= kTable[k];
    }
    for (const auto& w : r.windows) {
      if (!w.inferred) continue;
      double best = 0;
      for (const auto& t : truth) best = std::max(best, rectIou(w.rect, t));
      good += best >= a.min_iou;
      const double conf = w.confidence < 0 ? 1.0 : w.confidence;  // no evidence: kept at every threshold
      for (std::size_t k = 0; k < kTable.size(); ++k)
        if (conf >= kTable[k]) ++tInferred[k], tCorrect[k] += best >= a.min_iou;
      // Outside the annotated facade: less than 90% of the window on it.
      out += (w.rect & cv::Rect2d(facadeBox)).area() < 0.9 * w.rect.area();
    }
    hiddenAll += static_cast<int>(hidden.size());
    recalled += found;
    inferredAll += r.inferred;
    correct += good;
    outside += out;
    rejExtent += r.rejected_extent, rejWall += r.rejected_wall, rejOffWall += r.rejected_off_wall;
    rejEvidence += r.rejected_evidence;
    report["images"].push_back({{"image", s.name}, {"truth", truth.size()}, {"input", input.size()},
                                {"hidden", hidden.size()}, {"recalled", found}, {"inferred", r.inferred},
                                {"correct", good}, {"outside_facade", out},
                                {"grid", {r.grid.rows, r.grid.cols}}});
    if (!fromTruth)
      report["images"].back()["windows_f1"] = {{"detected", imageDetected.f1()}, {"detected_and_inferred", imageAll.f1()}};
    char buf[300];
    std::snprintf(buf, sizeof buf, "%-42.42s %5zu %6zu %6zu %5d %8d %7d %7d\n", s.name.c_str(), truth.size(),
                  input.size(), hidden.size(), found, r.inferred, good, out);
    text += buf;
  }
  if (images == 0) throw InputError(a.dataset, "no image could be completed");
  const double recall = hiddenAll ? static_cast<double>(recalled) / hiddenAll : 0.0;
  const double precision = inferredAll ? static_cast<double>(correct) / inferredAll : 0.0;
  report["summary"] = {{"images", images},   {"skipped", skipped},     {"hidden", hiddenAll},
                       {"recalled", recalled}, {"inferred", inferredAll}, {"correct", correct},
                       {"outside_facade", outside}, {"recall", fromTruth ? nlohmann::json(recall) : nlohmann::json(nullptr)},
                       {"precision", precision},
                       {"rejected", {{"extent", rejExtent}, {"plain_wall", rejWall}, {"off_wall", rejOffWall},
                                     {"low_confidence", rejEvidence}}}};
  const auto scoreJson = [](const lattice::WindowScore& sc) {
    return nlohmann::json{{"precision", sc.precision()}, {"recall", sc.recall()}, {"f1", sc.f1()},
                          {"true_positives", sc.true_positives}, {"predicted", sc.predicted}, {"truth", sc.truth}};
  };
  if (!fromTruth)
    report["summary"]["windows"] = {{"detected", scoreJson(scoreDetected)},
                                    {"detected_and_inferred", scoreJson(scoreAll)}};
  nlohmann::json table = nlohmann::json::array();
  std::string tableText = "min_confidence  recall  precision  inferred\n";
  for (std::size_t k = 0; k < kTable.size(); ++k) {
    const double rc = hiddenAll ? static_cast<double>(tRecalled[k]) / hiddenAll : 0.0;
    const double pr = tInferred[k] ? static_cast<double>(tCorrect[k]) / tInferred[k] : 0.0;
    table.push_back({{"min_confidence", kTable[k]}, {"recalled", tRecalled[k]}, {"inferred", tInferred[k]},
                     {"correct", tCorrect[k]}, {"recall", fromTruth ? nlohmann::json(rc) : nlohmann::json(nullptr)},
                     {"precision", pr}});
    char row[120];
    std::snprintf(row, sizeof row, "%14.1f  %6.3f  %9.3f  %8d\n", kTable[k], fromTruth ? rc : 0.0, pr, tInferred[k]);
    tableText += row;
  }
  report["confidence_table"] = table;
  char buf[300];
  if (fromTruth)
    std::snprintf(buf, sizeof buf,
                  "%d images (%d skipped): hidden-window recall %.3f (%d/%d), inferred precision %.3f (%d/%d), "
                  "%d inferred outside the facade (IoU >= %.2f)\n",
                  images, skipped, recall, recalled, hiddenAll, precision, correct, inferredAll, outside, a.min_iou);
  else
    std::snprintf(buf, sizeof buf,
                  "%d images (%d skipped): inferred-window precision %.3f (%d/%d), %d inferred outside the facade "
                  "(IoU >= %.2f)\n",
                  images, skipped, precision, correct, inferredAll, outside, a.min_iou);
  text += buf;
  if (!fromTruth) {
    std::snprintf(buf, sizeof buf,
                  "all windows against all annotated (micro, IoU >= %.2f): detected P %.3f R %.3f F1 %.3f; "
                  "detected + inferred P %.3f R %.3f F1 %.3f\n",
                  a.min_iou, scoreDetected.precision(), scoreDetected.recall(), scoreDetected.f1(),
                  scoreAll.precision(), scoreAll.recall(), scoreAll.f1());
    text += buf;
  }
  std::snprintf(buf, sizeof buf, "candidates rejected: %d outside the extent, %d plain wall, %d off the wall, %d low confidence\n",
                rejExtent, rejWall, rejOffWall, rejEvidence);
  text += buf;
  text += tableText;
  emitReport(globals, report, text);
}

}  // namespace

void registerSemanticsEval(CLI::App& app, const Globals& globals) {
  registerTrainWall(app, globals);
  CLI::App* eval = evalCommand(app);
  {
    auto a = std::make_shared<SegmentEvalArgs>();
    auto* e = eval->add_subcommand(
        "segment", "Wall segmentation (thesis §6.3) against per-pixel labels: mean wall IoU, wall-material IoU "
                   "and facade-extent IoU (CMP facade base, LabelMeFacade or Paris Art-Deco layout), from the annotated "
                   "windows, the discovered lattice or none; optionally with a learned wall prior (k-fold)");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--seed", a->seed, "EM, MCMC and fold seed")->capture_default_str();
    e->add_option("--windows", a->windows,
                  "truth (the annotated windows), lattice (discovered: end to end from the photo) or none")
        ->capture_default_str();
    e->add_option("--folds", a->folds,
                  "K >= 2: k-fold by image: each image's wall prior from the net of its held-out fold "
                  "(--models), or a forest trained here on the other folds (--rtrees)")
        ->capture_default_str();
    e->add_option("--wall-model", a->wall_model, "A wall model as the prior: wall.onnx (scripts/train_wall.py) "
                                                 "or a forest (train-wall)")
        ->check(CLI::ExistingFile);
    e->add_option("--models", a->models,
                  "Folder of the learned models for --folds and --windows lattice (wall_fold<k>.onnx, "
                  "wall_folds.csv, windows_fold<k>.onnx, windows_folds.csv; default resources/models)");
    e->add_flag("--rtrees", a->rtrees, "--folds trains a random forest per fold here (the hand-feature baseline)");
    e->add_option("--evidence", a->evidence,
                  "Window evidence of --windows lattice: learned (the window net, held-out fold with --folds) or "
                  "none (thesis §5.3)")
        ->capture_default_str();
    e->add_option("--prior-floor", a->prior_floor, "WallOptions::prior_floor (default: its own)");
    e->add_option("--prior-accept", a->prior_accept, "WallOptions::prior_accept (default: its own)");
    e->add_option("--prior-seed", a->prior_seed, "WallOptions::prior_seed (default: its own)");
    e->add_option("--prior-confidence", a->prior_confidence,
                  "WallOptions::prior_min_confidence: the prior is used on a photo only when its mean |2p-1| "
                  "is at least this (default: its own)");
    e->add_option("--clip-extent", a->clip_extent,
                  "WallOptions::clip_to_extent: 1 = wall outside the facade extent is dropped, 0 = kept (default: its own)")
        ->check(CLI::Range(0, 1));
    e->add_option("--only-fold", a->only_fold, "With --folds: score only the images of this held-out fold (-1: all)")
        ->capture_default_str();
    e->add_flag("--compare-thesis", a->compare_thesis,
                "Also segment each photo with §6.3 alone (on the same windows): iou_thesis and the agreement "
                "with the net (IoU of the two masks) per image in the JSON report");
    e->add_option("--prior", a->prior, "gate (the prior seeds and gates the §6.3 GMM) or only (prior >= 0.5)")
        ->capture_default_str();
    e->add_option("--dump", a->dump,
                  "Write IMAGE.png per image into this folder: the photo beside the agreement (green wall found "
                  "and true, red found not true, blue missed; windows white, extent yellow)");
    e->callback([a, &globals] { runEvalSegment(*a, globals); });
  }
  {
    auto a = std::make_shared<CompleteEvalArgs>();
    auto* e = eval->add_subcommand(
        "complete", "Lattice completion (thesis §6.1) against annotated windows: hide a share of them and "
                    "count how many are inferred again (--source truth), or complete the discovered lattice "
                    "and score the inferred windows (--source lattice)");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--source", a->source, "truth (hide --drop of the annotated windows) or lattice (discovery)")
        ->capture_default_str();
    e->add_option("--drop", a->drop, "Share of annotated windows hidden (--source truth)")
        ->check(CLI::Range(0.0, 0.9))
        ->capture_default_str();
    e->add_option("--min-iou", a->min_iou, "IoU for a match")->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--seed", a->seed, "Seed (hidden windows, EM, MCMC)")->capture_default_str();
    e->add_flag("--no-wall", a->no_wall, "No wall segmentation: the extent is the image, no plain-wall test");
    e->add_option("--folds", a->folds,
                  "K >= 2: each image with the wall and window models of its held-out fold (--models)")
        ->capture_default_str();
    e->add_option("--models", a->models, "Folder of the learned models (default resources/models)");
    e->add_option("--evidence", a->evidence,
                  "learned (window net: discovery and each inferred window's confidence) or none (thesis)")
        ->capture_default_str();
    e->add_flag("--thesis-wall", a->thesis_wall, "No learned wall prior: §6.3's band-trained wall model alone");
    e->add_option("--min-confidence", a->min_confidence, "CompletionOptions::min_confidence (default: its own)");
    e->add_option("--min-ring-wall", a->min_ring_wall, "CompletionOptions::min_ring_wall (default: its own)");
    e->add_option("--min-score", a->min_score, "CompletionOptions::min_score (default: its own)");
    e->add_flag("--no-tiers", a->no_tiers, "Complete one lattice over all floors (no tiers)");
    e->add_option("--only-fold", a->only_fold, "With --folds: score only the images of this held-out fold (-1: all)")
        ->capture_default_str();
    e->add_option("--paris-windows", a->paris_windows,
                  "Paris Art-Deco truth windows: glass (the window class's components as labelled) or opening (the "
                  "window class grown down through the balcony labelled in front of it, as CMP boxes a window)")
        ->capture_default_str();
    e->add_option("--overlays", a->overlays,
                  "Folder for per-image overlays of the completion candidates (why each was kept or rejected) "
                  "and candidates.csv");
    e->callback([a, &globals] { runEvalComplete(*a, globals); });
  }
  registerScrubEval(*eval, globals);
}

}  // namespace fl::cli
