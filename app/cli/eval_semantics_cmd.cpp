// facadelab-cli eval segment / eval complete: chapter-6 semantics against annotated real facades.
//   eval segment  --dataset DIR  wall-mask IoU (§6.3) against per-pixel labels, and the extent IoU.
//   eval complete --dataset DIR  lattice completion (§6.1): annotated windows are hidden at random
//                                 (--source truth) and must be inferred again; or the windows of
//                                 lattice discovery are completed (--source lattice) and the
//                                 inferred ones scored against the annotations (precision).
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
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/lattice/lattice.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/wall.h"

namespace fl::cli {

namespace {

namespace fs = std::filesystem;

struct Sample {
  std::string name, group;
  fs::path image, labels;
  std::vector<cv::Rect2d> windows;  // annotated window boxes
};

struct Dataset {
  enum class Kind { Cmp, LabelMe } kind = Kind::Cmp;
  std::vector<Sample> samples;
};

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> f;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) f.push_back(item);
  return f;
}

// Label colours (BGR as decoded).
const cv::Vec3b kCmpFacade(255, 0, 0), kCmpBackground(170, 0, 0);
// CMP classes of the wall's own material (cornice, sill, deco, molding, pillar): §6.3's wall
// cluster takes them, the "facade" label does not.
const std::vector<cv::Vec3b> kCmpWallMaterial = {{255, 255, 0}, {170, 255, 85}, {0, 170, 255}, {0, 85, 255}, {0, 0, 255}};
const cv::Vec3b kLmBuilding(0, 0, 128), kLmWindow(128, 0, 0), kLmDoor(0, 128, 128);

cv::Mat colourMask(const cv::Mat& labels, const cv::Vec3b& c) {
  cv::Mat m;
  cv::inRange(labels, cv::Scalar(c[0] - 2, c[1] - 2, c[2] - 2), cv::Scalar(c[0] + 2, c[1] + 2, c[2] + 2), m);
  return m;
}

Dataset loadDataset(const std::string& path, int limit) {
  const fs::path dir(path);
  if (!fs::is_directory(dir)) throw InputError(path, "the dataset folder does not exist");
  Dataset ds;
  if (isCmpFacadeBase(dir)) {
    ds.kind = Dataset::Kind::Cmp;
    for (auto& a : readCmpFacadeBase(dir)) ds.samples.push_back({a.name, "cmp", a.image, a.labels, std::move(a.windows)});
  } else if (isLabelMapSet(dir)) {
    ds.kind = Dataset::Kind::LabelMe;
    std::map<std::string, std::string> groups;
    if (fs::exists(dir / "subset.csv")) {
      std::ifstream in(dir / "subset.csv");
      std::string line;
      std::getline(in, line);
      while (std::getline(in, line)) {
        const auto f = splitCsv(line);
        if (f.size() >= 2) groups[f[0]] = f[1];
      }
    }
    for (auto& a : listLabelMapSet(dir)) {
      const auto g = groups.find(a.name);
      ds.samples.push_back({a.name, g != groups.end() ? g->second : "all", a.image, a.labels, {}});
    }
  } else {
    throw InputError(path, "not a known dataset layout: expected objects_px.csv + base/ (CMP facade base) or "
                           "images/ + labels/ (LabelMeFacade)");
  }
  if (ds.samples.empty()) throw InputError(path, "no annotated images found");
  if (limit > 0 && static_cast<int>(ds.samples.size()) > limit) ds.samples.resize(static_cast<std::size_t>(limit));
  return ds;
}

// LabelMe windows: connected components of the window colour, boxes of at least 0.05% of the
// image (single-pixel speckle of the labelling is not a window).
std::vector<cv::Rect2d> labelWindows(const cv::Mat& labels) {
  return colourComponents(labels, kLmWindow, 2, 5e-4 * static_cast<double>(labels.total()));
}

double maskIou(const cv::Mat& a, const cv::Mat& b) {
  const double i = cv::countNonZero(a & b), u = cv::countNonZero(a | b);
  return u > 0 ? i / u : 1.0;
}

double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  const double u = a.area() + b.area() - i;
  return u > 0 ? i / u : 0.0;
}

cv::Rect maskBox(const cv::Mat& m) {
  std::vector<cv::Point> pts;
  cv::findNonZero(m, pts);
  return pts.empty() ? cv::Rect() : cv::boundingRect(pts);
}

struct Mean {
  double sum = 0;
  int n = 0;
  void add(double v) { sum += v, ++n; }
  double get() const { return n ? sum / n : 0.0; }
};

// ---- eval segment ----------------------------------------------------------------------------

struct SegmentEvalArgs {
  std::string dataset;
  std::string dump;  // folder for per-image comparison images (empty: none)
  int limit = 0;
  std::uint64_t seed = 1;
};

void runEvalSegment(const SegmentEvalArgs& a, const Globals& globals) {
  const Dataset ds = loadDataset(a.dataset, a.limit);
  const bool cmp = ds.kind == Dataset::Kind::Cmp;
  semantics::WallOptions o;
  o.seed = a.seed;
  nlohmann::json report{{"command", "eval segment"},
                        {"dataset", fs::absolute(a.dataset).string()},
                        {"layout", cmp ? "cmp" : "labelmefacade"},
                        {"truth", cmp ? "facade (2); material = facade + cornice, sill, deco, molding, pillar"
                                      : "building; material = building + window + door"},
                        {"images", nlohmann::json::array()}};
  std::map<std::string, Mean> iouWall, iouMaterial, iouExtent;
  std::string text = "image                                      group     windows  IoU wall  IoU mat  extent    ms\n";
  int skipped = 0;
  for (const auto& s : ds.samples) {
    const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
    if (labels.size() != image.size()) throw InputError(s.labels.string(), "is not the size of its image");
    const auto windows = cmp ? s.windows : labelWindows(labels);
    cv::Mat wall, material, facade;
    if (cmp) {
      wall = colourMask(labels, kCmpFacade);
      material = wall.clone();
      for (const auto& c : kCmpWallMaterial) material |= colourMask(labels, c);
      facade = ~colourMask(labels, kCmpBackground);
    } else {
      wall = colourMask(labels, kLmBuilding);
      material = wall | colourMask(labels, kLmWindow) | colourMask(labels, kLmDoor);
      facade = material;
    }
    const auto t0 = std::chrono::steady_clock::now();
    semantics::WallResult r;
    try {
      r = semantics::segmentWall(image, windows, o);
    } catch (const InputError& e) {
      std::fprintf(stderr, "eval segment: %s: %s %s, skipped\n", s.name.c_str(), e.where().c_str(), e.message().c_str());
      ++skipped;
      report["images"].push_back({{"image", s.name}, {"skipped", e.where() + " " + e.message()}});
      continue;
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // The mask is the wall without its windows (§6.3). Material IoU on LabelMe scores the facade
    // surface: the mask plus the window pixels of the input windows against building + window +
    // door.
    cv::Mat surface = r.mask.clone();
    if (!cmp) {
      cv::Mat boxes = cv::Mat::zeros(image.size(), CV_8U);
      for (const auto& w : windows) cv::rectangle(boxes, cv::Rect(w), cv::Scalar(255), cv::FILLED);
      surface |= boxes & colourMask(labels, kLmWindow);
    }
    const double iw = maskIou(r.mask != 0, wall != 0);
    const double im = maskIou(surface != 0, material != 0);
    const cv::Rect tb = maskBox(facade);
    const double ie = rectIou(cv::Rect2d(r.extent), cv::Rect2d(tb));
    for (const std::string& g : {std::string("all"), s.group}) {
      iouWall[g].add(iw);
      iouMaterial[g].add(im);
      iouExtent[g].add(ie);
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
    report["images"].push_back({{"image", s.name}, {"group", s.group}, {"windows", windows.size()},
                                {"iou_wall", iw}, {"iou_material", im}, {"iou_extent", ie},
                                {"components", r.gmm.size()}, {"ms", ms}});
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
    char buf[200];
    std::snprintf(buf, sizeof buf, "%-8s %d images: mean IoU wall %.3f, material %.3f, extent %.3f\n", g.c_str(), m.n,
                  m.get(), iouMaterial[g].get(), iouExtent[g].get());
    text += buf;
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
};

void runEvalComplete(const CompleteEvalArgs& a, const Globals& globals) {
  if (a.source != "truth" && a.source != "lattice") throw OptionError("--source", "truth or lattice, not '" + a.source + "'");
  const Dataset ds = loadDataset(a.dataset, a.limit);
  const bool cmp = ds.kind == Dataset::Kind::Cmp;
  const bool fromTruth = a.source == "truth";
  nlohmann::json report{{"command", "eval complete"},
                        {"dataset", fs::absolute(a.dataset).string()},
                        {"source", a.source},
                        {"drop", a.drop},
                        {"min_iou", a.min_iou},
                        {"seed", a.seed},
                        {"images", nlohmann::json::array()}};
  int hiddenAll = 0, recalled = 0, inferredAll = 0, correct = 0, outside = 0, skipped = 0, images = 0;
  std::string text = "image                                      truth  input hidden found inferred correct outside\n";
  for (const auto& s : ds.samples) {
    const cv::Mat image = io::loadImage(s.image), labels = io::loadImage(s.labels);
    const auto truth = cmp ? s.windows : labelWindows(labels);
    const cv::Rect facadeBox = maskBox(cmp ? ~colourMask(labels, kCmpBackground)
                                           : (colourMask(labels, kLmBuilding) | colourMask(labels, kLmWindow)));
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
    } else {
      lattice::LatticeOptions lo;
      lo.mcmc.seed = a.seed;
      if (cmp) lo.rectangles.tau_theta = 0.1;  // §5.3.1: CMP images are rectified
      const lattice::LatticeResult lr = lattice::discoverLattice(image, lo);
      for (const auto& w : lr.windows) input.push_back(semantics::boundingBox(w.quad));
    }
    semantics::CompletionResult r;
    std::optional<cv::Rect2d> extent;
    try {
      cv::Mat wallMask;
      if (!a.no_wall) {
        semantics::WallOptions wo;
        wo.seed = a.seed;
        const auto w = semantics::segmentWall(image, input, wo);
        extent = cv::Rect2d(w.extent);
        wallMask = w.mask;
      }
      r = semantics::completeLattice(input, image.size(), semantics::CompletionOptions(), extent, wallMask);
    } catch (const InputError& e) {
      std::fprintf(stderr, "eval complete: %s: %s %s, skipped\n", s.name.c_str(), e.where().c_str(), e.message().c_str());
      report["images"].push_back({{"image", s.name}, {"skipped", e.where() + " " + e.message()}});
      ++skipped;
      continue;
    }
    ++images;
    int found = 0, good = 0, out = 0;
    for (const auto& h : hidden) {
      double best = 0;
      for (const auto& w : r.windows)
        if (w.inferred) best = std::max(best, rectIou(w.rect, h));
      found += best >= a.min_iou;
    }
    for (const auto& w : r.windows) {
      if (!w.inferred) continue;
      double best = 0;
      for (const auto& t : truth) best = std::max(best, rectIou(w.rect, t));
      good += best >= a.min_iou;
      // Outside the annotated facade: less than 90% of the window on it.
      out += (w.rect & cv::Rect2d(facadeBox)).area() < 0.9 * w.rect.area();
    }
    hiddenAll += static_cast<int>(hidden.size());
    recalled += found;
    inferredAll += r.inferred;
    correct += good;
    outside += out;
    report["images"].push_back({{"image", s.name}, {"truth", truth.size()}, {"input", input.size()},
                                {"hidden", hidden.size()}, {"recalled", found}, {"inferred", r.inferred},
                                {"correct", good}, {"outside_facade", out},
                                {"grid", {r.grid.rows, r.grid.cols}}});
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
                       {"precision", precision}};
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
  emitReport(globals, report, text);
}

}  // namespace

void registerSemanticsEval(CLI::App& app, const Globals& globals) {
  CLI::App* eval = evalCommand(app);
  {
    auto a = std::make_shared<SegmentEvalArgs>();
    auto* e = eval->add_subcommand(
        "segment", "Wall segmentation (thesis §6.3) against per-pixel labels: mean wall IoU, wall-material IoU "
                   "and facade-extent IoU, from the annotated windows (CMP facade base or LabelMeFacade layout)");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--seed", a->seed, "EM seed")->capture_default_str();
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
    e->callback([a, &globals] { runEvalComplete(*a, globals); });
  }
}

}  // namespace fl::cli
