// Private to app/cli/eval_semantics_cmd.cpp (eval segment, eval complete) and
// app/cli/eval_scrub_cmd.cpp (eval scrub, train-wall): what both need of the annotated facade
// datasets -- the Dataset of one layout (loadDataset), the label colours and class ids, what a
// label map says (truthOf: wall, material, facade, valid pixels, windows), mask / box IoU, the
// training images of the wall prior, a running Mean, and the learned models of an evaluation
// held out by fold (LearnedModels, loadLearnedModels, defaultModelDir).
// Layouts understood:
//   CMP facade base: objects_px.csv (image,width,height,label_id,label_name,x_min,y_min,x_max,
//     y_max) + base/<image>.jpg and base/<image>.png (palette labels: 1 background, 2 facade,
//     3 window, ... ; the PNG decodes to the palette colours).
//   LabelMeFacade: images/<name>.jpg + labels/<name>.png (colour labels: building 128:0:0,
//     window 0:0:128, door 128:128:0, ...) + subset.csv (name, group, ...); windows are the
//     connected components of the window colour (weak truth: pixel regions, not boxes).
// Not a public header: its helpers live in an unnamed namespace (one copy per including file).
#pragma once

#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/eval_datasets.h"
#include "app/cli/learned_models.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/lattice/lattice.h"
#include "engine/semantics/wall.h"
#include "engine/semantics/wall_evidence.h"
#include "engine/semantics/window_openings.h"

namespace fl::cli {

// eval_scrub_cmd.cpp; registerSemanticsEval calls them (train-wall first, eval scrub last).
void registerTrainWall(CLI::App& app, const Globals& globals);
void registerScrubEval(CLI::App& eval, const Globals& globals);

namespace {

namespace fs = std::filesystem;

struct Sample {
  std::string name, group;
  fs::path image, labels;
  std::vector<cv::Rect2d> windows;  // annotated window boxes
};

struct Dataset {
  enum class Kind { Cmp, LabelMe, Paris } kind = Kind::Cmp;
  std::vector<Sample> samples;
};

inline std::vector<std::string> splitCsv(const std::string& line) {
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
// Paris Art-Deco class ids (decoded as grey): 0 door, 1 shop, 2 balcony, 3 window, 4 wall, 5 sky,
// 6 roof, 255 boundary/void.
constexpr int kParisBalcony = 2, kParisWindow = 3, kParisWall = 4, kParisSky = 5, kParisRoof = 6, kParisVoid = 255;

inline cv::Mat colourMask(const cv::Mat& labels, const cv::Vec3b& c) {
  cv::Mat m;
  cv::inRange(labels, cv::Scalar(c[0] - 2, c[1] - 2, c[2] - 2), cv::Scalar(c[0] + 2, c[1] + 2, c[2] + 2), m);
  return m;
}

inline Dataset loadDataset(const std::string& path, int limit) {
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
    // Paris Art-Deco: the same layout, class ids in a one-channel map (LabelMeFacade: colours).
    if (!ds.samples.empty() && io::loadImageRaw(ds.samples.front().labels).channels() == 1) ds.kind = Dataset::Kind::Paris;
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
inline std::vector<cv::Rect2d> labelWindows(const cv::Mat& labels) {
  return colourComponents(labels, kLmWindow, 2, 5e-4 * static_cast<double>(labels.total()));
}

inline double maskIou(const cv::Mat& a, const cv::Mat& b) {
  const double i = cv::countNonZero(a & b), u = cv::countNonZero(a | b);
  return u > 0 ? i / u : 1.0;
}

inline double rectIou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double i = (a & b).area();
  const double u = a.area() + b.area() - i;
  return u > 0 ? i / u : 0.0;
}

inline cv::Rect maskBox(const cv::Mat& m) {
  std::vector<cv::Point> pts;
  cv::findNonZero(m, pts);
  return pts.empty() ? cv::Rect() : cv::boundingRect(pts);
}

// What a label map says, per layout: the wall (CMP `facade`, LabelMe `building`, Paris `wall`),
// the wall material (CMP: + cornice, sill, deco, molding, pillar; LabelMe: + window, door;
// Paris: every facade class), the facade (not background / sky / roof), the labelled pixels,
// and the window boxes.
struct Truth {
  cv::Mat wall, material, facade, valid;
  std::vector<cv::Rect2d> windows;
};

// parisOpenings: Paris Art-Deco's windows as openings (semantics::windowOpenings: the glass
// component grown down through the balcony labelled in front of it), the window the CMP-trained
// detector and CMP's boxes mean; false: the window class's components as labelled (the glass).
inline Truth truthOf(const Dataset& ds, const Sample& s, const cv::Mat& labels, bool parisOpenings = false) {
  Truth t;
  if (ds.kind == Dataset::Kind::Cmp) {
    t.wall = colourMask(labels, kCmpFacade);
    t.material = t.wall.clone();
    for (const auto& c : kCmpWallMaterial) t.material |= colourMask(labels, c);
    t.facade = ~colourMask(labels, kCmpBackground);
    t.valid = cv::Mat(labels.size(), CV_8U, cv::Scalar(255));
    t.windows = s.windows;
  } else if (ds.kind == Dataset::Kind::LabelMe) {
    t.wall = colourMask(labels, kLmBuilding);
    t.material = t.wall | colourMask(labels, kLmWindow) | colourMask(labels, kLmDoor);
    t.facade = t.material;
    t.valid = cv::Mat(labels.size(), CV_8U, cv::Scalar(255));
    t.windows = labelWindows(labels);
  } else {
    cv::Mat id;
    cv::extractChannel(labels, id, 0);
    t.wall = id == kParisWall;
    t.facade = (id != kParisSky) & (id != kParisRoof) & (id != kParisVoid);
    t.material = t.facade.clone();
    t.valid = id != kParisVoid;
    t.windows = colourComponents(labels, cv::Vec3b(kParisWindow, kParisWindow, kParisWindow), 0,
                                 5e-4 * static_cast<double>(labels.total()));
    if (parisOpenings) t.windows = semantics::windowOpenings(id == kParisBalcony, id == kParisVoid, std::move(t.windows));
  }
  return t;
}

// Images (scaled to the wall model's resolution) and their wall labels, for training.
inline semantics::WallTrainingImage trainingImage(const cv::Mat& image, const Truth& t, int longSide) {
  semantics::WallTrainingImage w;
  w.image = semantics::wallEvidenceScale(image, longSide);
  cv::resize(t.wall, w.wall, w.image.size(), 0, 0, cv::INTER_NEAREST);
  cv::resize(t.valid, w.valid, w.image.size(), 0, 0, cv::INTER_NEAREST);
  return w;
}

struct Mean {
  double sum = 0;
  int n = 0;
  void add(double v) { sum += v, ++n; }
  double get() const { return n ? sum / n : 0.0; }
};

// The learned models of an evaluation (scripts/train_wall.py, scripts/train_windows.py), held
// out by image: with folds >= 2 an image of fold k is scored with the fold-k models (trained on
// the other folds), an image outside a split (LabelMe, or Paris for the window models: never
// trained on) with the model on every training image (wall.onnx, windows.onnx).
struct LearnedModels {
  int folds = 0;
  std::vector<std::shared_ptr<const semantics::WallEvidence>> wall;
  std::shared_ptr<const semantics::WallEvidence> wall_all;
  std::map<std::string, int> wall_fold;
  std::vector<std::shared_ptr<const lattice::WindowModel>> windows;
  std::shared_ptr<const lattice::WindowModel> windows_all;
  std::map<std::string, int> window_fold;

  template <class T>
  static T pick(const std::vector<T>& perFold, const T& all, const std::map<std::string, int>& split,
                const std::string& name, int* fold) {
    const auto f = split.find(name);
    if (f != split.end() && f->second >= 0 && f->second < static_cast<int>(perFold.size())) {
      if (fold) *fold = f->second;
      return perFold[static_cast<std::size_t>(f->second)];
    }
    if (!perFold.empty() && !all) throw InputError(name, "is not in the fold split and there is no model on all images");
    if (fold) *fold = -1;
    return all;
  }
  std::shared_ptr<const semantics::WallEvidence> wallFor(const std::string& name, int* fold = nullptr) const {
    return pick(wall, wall_all, wall_fold, name, fold);
  }
  std::shared_ptr<const lattice::WindowModel> windowFor(const std::string& name) const {
    return pick(windows, windows_all, window_fold, name, nullptr);
  }
};

inline fs::path defaultModelDir() {
  const fs::path p = semantics::defaultWallModelPath();
  if (!p.empty()) return p.parent_path();
  const auto w = lattice::findWindowModel();
  return w ? w->parent_path() : fs::path("resources/models");
}

inline LearnedModels loadLearnedModels(const fs::path& dir, int folds, bool wall, bool windows, bool cmp) {
  LearnedModels m;
  m.folds = folds;
  auto loadWall = [](const fs::path& p) { return std::make_shared<const semantics::WallEvidence>(semantics::WallEvidence::load(p)); };
  if (wall) {
    if (fs::exists(dir / "wall.onnx")) m.wall_all = loadWall(dir / "wall.onnx");
    if (folds >= 2) {
      m.wall_fold = readFolds(dir / "wall_folds.csv");
      for (int k = 0; k < folds; ++k) m.wall.push_back(loadWall(dir / ("wall_fold" + std::to_string(k) + ".onnx")));
    } else if (!m.wall_all) {
      throw InputError((dir / "wall.onnx").string(), "no wall model there (scripts/train_wall.py)");
    }
  }
  if (windows) {
    if (fs::exists(dir / "windows.onnx")) m.windows_all = lattice::WindowModel::load(dir / "windows.onnx");
    if (folds >= 2 && fs::exists(dir / "windows_folds.csv")) {
      m.window_fold = readFolds(dir / "windows_folds.csv");
      for (int k = 0; k < folds; ++k)
        m.windows.push_back(lattice::WindowModel::load(dir / ("windows_fold" + std::to_string(k) + ".onnx")));
    } else if (!m.windows_all) {
      throw InputError((dir / "windows.onnx").string(), "no window model there (scripts/train_windows.py)");
    } else if (cmp) {
      std::fprintf(stderr, "warning: CMP scored with one window model (trained on CMP); use --folds K\n");
    }
  }
  return m;
}

}  // namespace

}  // namespace fl::cli
