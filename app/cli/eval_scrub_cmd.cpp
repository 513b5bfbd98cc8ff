// facadelab-cli eval scrub / train-wall: split out of eval_semantics_cmd.cpp (the shared dataset
// helpers are in eval_semantics.h).
//   eval scrub --dataset DIR  foreground scrub (§6.4) on real occluders: LabelMeFacade's outlier
//                             mask against its occluder labels, Paris Art-Deco's wall IoU before
//                             and after the scrub.
//   train-wall --dataset DIR --out FILE  the learned wall prior (a random forest) from label maps.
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

// ---- eval scrub ------------------------------------------------------------------------------

struct ScrubEvalArgs {
  std::string dataset;
  std::string windows = "truth";  // truth (annotated windows) | lattice (discovered: end to end)
  int folds = 0;                  // >= 2: the wall / window models of each image's held-out fold
  std::string models;
  bool thesis_wall = false;
  std::string dump;
  int limit = 0;
  std::uint64_t seed = 1;
};

// §6.4 on real occluders. LabelMeFacade labels what is visible, so its occluders (vegetation,
// car, various) are the truth of the foreground the tile statistics should flag: the scrub's
// outlier mask is scored against them inside the tiled area (IoU, precision, recall) and
// `coverage` says how much of the occluders inside the building's box the tiling reaches. Paris
// Art-Deco labels the wall and windows behind its trees: the wall is segmented again on the
// scrubbed image (the same windows) and its IoU before and after is the scrub's effect.
void runEvalScrub(const ScrubEvalArgs& a, const Globals& globals) {
  if (a.windows != "truth" && a.windows != "lattice")
    throw OptionError("--windows", "truth or lattice, not '" + a.windows + "'");
  if (a.folds == 1 || a.folds < 0) throw OptionError("--folds", "must be 0 or >= 2");
  const Dataset ds = loadDataset(a.dataset, a.limit);
  const bool lm = ds.kind == Dataset::Kind::LabelMe, paris = ds.kind == Dataset::Kind::Paris;
  if (!lm && !paris)
    throw InputError(a.dataset, "eval scrub needs occluders in the labels: LabelMeFacade or Paris Art-Deco");
  const bool learnedWall = !a.thesis_wall, learnedWindows = a.windows == "lattice";
  const LearnedModels models = loadLearnedModels(!a.models.empty() ? fs::path(a.models) : defaultModelDir(), a.folds,
                                                 learnedWall, learnedWindows, false);
  nlohmann::json report{{"command", "eval scrub"},
                        {"dataset", fs::absolute(a.dataset).string()},
                        {"layout", lm ? "labelmefacade" : "paris-artdeco"},
                        {"windows", a.windows},
                        {"wall_prior", learnedWall ? "learned" : "none"},
                        {"seed", a.seed},
                        {"images", nlohmann::json::array()}};
  std::map<std::string, Mean> mIou, mPrec, mRec, mCov, mBefore, mAfter;
  long occAll = 0, outAll = 0, hitAll = 0;
  int skipped = 0;
  std::string text = lm ? "image                                      group     tiles  occl%  IoU   prec   rec    cover\n"
                        : "image                                      tiles  outl%  wall before  after\n";
  for (const auto& s : ds.samples) {
    const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
    if (labels.size() != image.size()) throw InputError(s.labels.string(), "is not the size of its image");
    const Truth t = truthOf(ds, s, labels);
    pipeline::FacadeJobOptions jo;
    jo.seed = a.seed;
    jo.discover = a.windows == "lattice";
    jo.rectified = !lm;  // §5.3.1: the Paris photos are rectified
    jo.complete = true;  // §6.4 tiles the completed lattice (the `facade` flow)
    jo.parse = false;
    jo.learned_wall = learnedWall;
    pipeline::FacadeJobInput in;
    in.image = image;
    if (!jo.discover)
      for (const auto& w : t.windows) in.windows.push_back(semantics::quadOf(w));
    if (learnedWall) in.wall_evidence = models.wallFor(s.name);
    if (learnedWindows) {
      jo.lattice.window_model = models.windowFor(s.name);
      jo.lattice.tokenizer = lattice::TokenizerKind::Learned;
    }
    pipeline::FacadeJobResult jr;
    try {
      jr = pipeline::runFacadeJob(in, jo);
      if (!jr.scrubbed) throw InputError("scrub", jr.stage("scrub") ? jr.stage("scrub")->skipped : "did not run");
    } catch (const InputError& e) {
      std::fprintf(stderr, "eval scrub: %s: %s %s, skipped\n", s.name.c_str(), e.where().c_str(), e.message().c_str());
      report["images"].push_back({{"image", s.name}, {"skipped", e.where() + " " + e.message()}});
      ++skipped;
      continue;
    }
    // The job ran in the image frame (no rectification given): its masks are image pixels.
    const cv::Mat tiled = jr.scrub.tiled != 0, out = (jr.scrub.outliers != 0) | (jr.scrub.replaced != 0);
    nlohmann::json row{{"image", s.name}, {"group", s.group}, {"tiles", jr.scrub.grid.rects.size()},
                       {"wall_tiles", jr.scrub_wall_tiles}, {"outlier_fraction", jr.scrub.outlier_fraction}};
    char buf[300];
    if (lm) {
      const cv::Mat occ = colourMask(labels, cv::Vec3b(128, 0, 128)) | colourMask(labels, cv::Vec3b(0, 128, 0)) |
                          colourMask(labels, cv::Vec3b(0, 0, 0));  // car, vegetation, various (BGR)
      cv::Mat box = cv::Mat::zeros(image.size(), CV_8U);
      box(maskBox(t.material)).setTo(255);
      const double occBox = cv::countNonZero(occ & box), occTiled = cv::countNonZero(occ & tiled);
      const double occBoxTiled = cv::countNonZero(occ & box & tiled);
      const double o = cv::countNonZero(out & tiled), hit = cv::countNonZero(out & occ & tiled);
      const double iou = maskIou(out & tiled, occ & tiled);
      const double prec = o > 0 ? hit / o : 0.0, rec = occTiled > 0 ? hit / occTiled : 0.0;
      const double cov = occBox > 0 ? occBoxTiled / occBox : 0.0;
      row["occluder_fraction_tiled"] = occTiled / std::max(1, cv::countNonZero(tiled));
      row["iou"] = iou, row["precision"] = prec, row["recall"] = rec, row["coverage"] = cov;
      for (const std::string& g : {std::string("all"), s.group}) {
        if (occTiled > 0) mIou[g].add(iou), mRec[g].add(rec);
        if (o > 0) mPrec[g].add(prec);
        mCov[g].add(cov);
      }
      occAll += static_cast<long>(occTiled), outAll += static_cast<long>(o), hitAll += static_cast<long>(hit);
      std::snprintf(buf, sizeof buf, "%-42.42s %-9s %5zu %6.1f %5.3f %6.3f %6.3f %6.3f\n", s.name.c_str(), s.group.c_str(),
                    jr.scrub.grid.rects.size(), 100.0 * occTiled / std::max(1, cv::countNonZero(tiled)), iou, prec, rec, cov);
    } else {
      // The wall again on the scrubbed image, from the same windows (and its own wall prior).
      pipeline::FacadeJobOptions ao = jo;
      ao.discover = false;
      ao.complete = ao.scrub = false;
      pipeline::FacadeJobInput ain;
      ain.image = jr.scrub.clean;
      ain.windows = jr.windows;
      ain.wall_evidence = in.wall_evidence;
      double after = -1;
      try {
        const pipeline::FacadeJobResult ar = pipeline::runFacadeJob(ain, ao);
        if (ar.have_wall) after = maskIou(ar.wall_mask & t.valid, t.wall & t.valid);
      } catch (const InputError&) {
      }
      const double before = jr.have_wall ? maskIou(jr.wall_mask & t.valid, t.wall & t.valid) : 0.0;
      row["iou_wall_before"] = before, row["iou_wall_after"] = after;
      if (after >= 0) mBefore["all"].add(before), mAfter["all"].add(after);
      std::snprintf(buf, sizeof buf, "%-42.42s %5zu %6.1f %11.3f %6.3f\n", s.name.c_str(), jr.scrub.grid.rects.size(),
                    100.0 * jr.scrub.outlier_fraction, before, after);
    }
    text += buf;
    report["images"].push_back(row);
    if (!a.dump.empty()) {
      // The photo, and the scrubbed image with the outliers red (LabelMe: the true occluders blue).
      cv::Mat vis = jr.scrub.clean.clone();
      if (vis.channels() == 1) cv::cvtColor(vis, vis, cv::COLOR_GRAY2BGR);
      cv::Mat tint = vis.clone();
      tint.setTo(cv::Scalar(0, 0, 255), out);
      cv::addWeighted(vis, 0.6, tint, 0.4, 0, tint);
      cv::Mat photo = image.channels() == 3 ? image.clone() : cv::Mat();
      if (photo.empty()) cv::cvtColor(image, photo, cv::COLOR_GRAY2BGR);
      cv::Mat side;
      cv::hconcat(std::vector<cv::Mat>{photo, jr.scrub.clean.channels() == 3 ? jr.scrub.clean : vis, tint}, side);
      fs::create_directories(a.dump);
      io::writeImage((fs::path(a.dump) / (s.name + ".png")).string(), side);
    }
  }
  report["skipped"] = skipped;
  report["summary"] = nlohmann::json::object();
  if (lm) {
    for (const auto& [g, m] : mCov) {
      report["summary"][g] = {{"images", m.n}, {"mean_iou", mIou[g].get()}, {"mean_precision", mPrec[g].get()},
                              {"mean_recall", mRec[g].get()}, {"mean_coverage", m.get()}};
      char buf[240];
      std::snprintf(buf, sizeof buf, "%-8s %d images: occluder IoU %.3f, precision %.3f, recall %.3f, coverage %.3f\n",
                    g.c_str(), m.n, mIou[g].get(), mPrec[g].get(), mRec[g].get(), m.get());
      text += buf;
    }
    const double p = outAll ? static_cast<double>(hitAll) / outAll : 0.0, r = occAll ? static_cast<double>(hitAll) / occAll : 0.0;
    report["summary"]["pixels"] = {{"precision", p}, {"recall", r}};
    char buf[160];
    std::snprintf(buf, sizeof buf, "pooled pixels: precision %.3f, recall %.3f\n", p, r);
    text += buf;
  } else {
    report["summary"]["all"] = {{"images", mBefore["all"].n}, {"mean_iou_wall_before", mBefore["all"].get()},
                                {"mean_iou_wall_after", mAfter["all"].get()}};
    char buf[200];
    std::snprintf(buf, sizeof buf, "all      %d images: wall IoU before scrub %.3f, after %.3f\n", mBefore["all"].n,
                  mBefore["all"].get(), mAfter["all"].get());
    text += buf;
  }
  if (skipped) text += std::to_string(skipped) + " image(s) skipped (see stderr)\n";
  emitReport(globals, report, text);
}

// ---- train-wall ------------------------------------------------------------------------------

struct TrainWallArgs {
  std::vector<std::string> datasets;
  std::string out;
  semantics::WallEvidenceOptions options;
};

// The learned wall prior (wall_evidence.h) from label maps: CMP `facade`, Paris Art-Deco `wall`
// (LabelMeFacade is for evaluation only: refused here). One seeded command, written atomically.
void runTrainWall(const TrainWallArgs& a, const Globals& globals) {
  a.options.Check();
  std::vector<semantics::WallTrainingImage> train;
  nlohmann::json sets = nlohmann::json::array();
  for (const auto& d : a.datasets) {
    const Dataset ds = loadDataset(d, 0);
    if (ds.kind == Dataset::Kind::LabelMe)
      throw InputError(d, "is a LabelMeFacade layout: it is kept for evaluation, the wall model is not trained on it");
    for (const auto& s : ds.samples) {
      const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
      train.push_back(trainingImage(image, truthOf(ds, s, labels), a.options.long_side));
    }
    sets.push_back({{"dataset", fs::absolute(d).string()}, {"images", ds.samples.size()}});
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  semantics::WallEvidence model;
  {
    CliJob job(globals, "train-wall");
    model = semantics::WallEvidence::train(train, a.options, job.context());
    job.finish();
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = 1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  // Written beside the target, then renamed: a failed run leaves the old model in place.
  const fs::path out(a.out);
  std::string ext = out.filename().string();
  ext = ext.size() > 7 && ext.substr(ext.size() - 7) == ".yml.gz" ? ".yml.gz" : out.extension().string();
  const fs::path tmp = out.parent_path() / (".tmp_" + out.stem().string() + ext);
  model.save(tmp);
  fs::rename(tmp, out);
  nlohmann::json report{{"command", "train-wall"}, {"datasets", sets}, {"out", fs::absolute(out).string()},
                        {"samples", model.samples()}, {"trees", a.options.trees}, {"max_depth", a.options.max_depth},
                        {"long_side", a.options.long_side}, {"seed", a.options.seed}, {"wall_ms", ms},
                        {"cpu_ms", cpu}, {"bytes", fs::file_size(out)}};
  emitReport(globals, report,
             "train-wall: " + std::to_string(train.size()) + " images, " + std::to_string(model.samples()) +
                 " samples, " + std::to_string(a.options.trees) + " trees -> " + a.out + " (" +
                 std::to_string(static_cast<int>(ms / 1000)) + " s)");
}

}  // namespace

void registerTrainWall(CLI::App& app, const Globals& globals) {
  auto a = std::make_shared<TrainWallArgs>();
  auto* t = app.add_subcommand(
      "train-wall", "Train the learned wall prior (a random forest on colour, texture and position at low "
                    "resolution) on label maps: CMP facade base (class facade) and Paris Art-Deco (class wall)");
  t->add_option("--dataset", a->datasets, "Dataset folder (repeatable)")->required();
  t->add_option("--out", a->out, "Model file (.yml.gz)")->required();
  t->add_option("--samples", a->options.samples_per_image, "Labelled pixels per image")->capture_default_str();
  t->add_option("--trees", a->options.trees, "Trees of the forest")->capture_default_str();
  t->add_option("--depth", a->options.max_depth, "Largest tree depth")->capture_default_str();
  t->add_option("--long-side", a->options.long_side, "Resolution of the features (px, long side)")
      ->capture_default_str();
  t->add_option("--seed", a->options.seed, "Pixel-sampling and forest seed")->capture_default_str();
  t->callback([a, &globals] { runTrainWall(*a, globals); });
}

void registerScrubEval(CLI::App& eval, const Globals& globals) {
  auto a = std::make_shared<ScrubEvalArgs>();
  auto* e = eval.add_subcommand(
      "scrub", "Foreground scrub (thesis §6.4) on real occluders: LabelMeFacade's outlier mask against its "
               "vegetation/car/various labels; Paris Art-Deco's wall IoU before and after the scrub");
  e->add_option("--dataset", a->dataset, "Dataset folder (LabelMeFacade or Paris Art-Deco)")->required();
  e->add_option("--windows", a->windows, "truth (annotated windows) or lattice (discovered, end to end)")
      ->capture_default_str();
  e->add_option("--folds", a->folds, "K >= 2: the models of each image's held-out fold (--models)")
      ->capture_default_str();
  e->add_option("--models", a->models, "Folder of the learned models (default resources/models)");
  e->add_flag("--thesis-wall", a->thesis_wall, "No learned wall prior: §6.3's band-trained wall model alone");
  e->add_option("--dump", a->dump, "Write IMAGE.png per image: photo | scrubbed | outliers in red");
  e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
  e->add_option("--seed", a->seed, "Seed (EM, PPCA)")->capture_default_str();
  e->callback([a, &globals] { runEvalScrub(*a, globals); });
}

}  // namespace fl::cli
