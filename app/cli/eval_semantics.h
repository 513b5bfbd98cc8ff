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
// Not a public header: fl::cli::evalsem is used only by those two files; the definitions are in
// eval_semantics.cpp.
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

namespace evalsem {

struct Sample {
  std::string name, group;
  std::filesystem::path image, labels;
  std::vector<cv::Rect2d> windows;  // annotated window boxes
};

struct Dataset {
  enum class Kind { Cmp, LabelMe, Paris } kind = Kind::Cmp;
  std::vector<Sample> samples;
};

std::vector<std::string> splitCsv(const std::string& line);

// Label colours (BGR as decoded).
inline const cv::Vec3b kCmpFacade(255, 0, 0), kCmpBackground(170, 0, 0);
inline const cv::Vec3b kLmBuilding(0, 0, 128), kLmWindow(128, 0, 0), kLmDoor(0, 128, 128);
// Paris Art-Deco class ids (decoded as grey): 0 door, 1 shop, 2 balcony, 3 window, 4 wall, 5 sky,
// 6 roof, 255 boundary/void.
constexpr int kParisBalcony = 2, kParisWindow = 3, kParisWall = 4, kParisSky = 5, kParisRoof = 6, kParisVoid = 255;

cv::Mat colourMask(const cv::Mat& labels, const cv::Vec3b& c);

Dataset loadDataset(const std::string& path, int limit);

// LabelMe windows: connected components of the window colour, boxes of at least 0.05% of the
// image (single-pixel speckle of the labelling is not a window).
std::vector<cv::Rect2d> labelWindows(const cv::Mat& labels);

double maskIou(const cv::Mat& a, const cv::Mat& b);

double rectIou(const cv::Rect2d& a, const cv::Rect2d& b);

cv::Rect maskBox(const cv::Mat& m);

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
Truth truthOf(const Dataset& ds, const Sample& s, const cv::Mat& labels, bool parisOpenings = false);

// Images (scaled to the wall model's resolution) and their wall labels, for training.
semantics::WallTrainingImage trainingImage(const cv::Mat& image, const Truth& t, int longSide);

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

std::filesystem::path defaultModelDir();

LearnedModels loadLearnedModels(const std::filesystem::path& dir, int folds, bool wall, bool windows, bool cmp);

}  // namespace evalsem

}  // namespace fl::cli
