#pragma once
// A learned per-pixel wall likelihood that seeds and gates §6.3's colour GMM (WallOptions::
// prior_*; beyond the thesis, whose wall model is trained on the band around the windows only).
// On real photos the band colour alone takes the sky, the pavement and the neighbouring houses
// of a similar colour for wall and misses the wall under shadow; a classifier trained on label
// maps (CMP class `facade`, Paris Art-Deco `wall`) knows where in a photo a wall tends to be and
// what it looks like around it.
//
// Two kinds of model, both loaded by load():
//  - wall.onnx (shipped): a small U-Net trained offline on the label maps (scripts/train_wall.py;
//    resources/models/README.md), run with OpenCV dnn at kWallNetSide px on the long side;
//  - a random forest (below), trainable in C++ (train-wall, unit tests), kept as the baseline.
// The forest: a random forest (cv::ml::RTrees, regression on wall = 1 / not wall = 0, so that the
// forest's mean is a probability) on colour / texture / position features of the photo scaled
// to `long_side` pixels. Cheap to train (about a minute for the two datasets on one core), small
// (a gzipped YAML in resources/models/), and trainable in a unit test on a synthetic facade.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::semantics {

// The long side, px, at which the wall net sees the photo (its training scale, LONG_SIDE of
// scripts/train_wall.py): at 320 px the wall strips between a CMP photo's windows are 3-6 px.
inline constexpr int kWallNetSide = 320;

struct WallEvidenceOptions {
  int long_side = 160;          // px: features and prediction at this resolution
  int samples_per_image = 600;  // labelled pixels drawn per training image (seeded)
  int trees = 32;
  int max_depth = 11;
  int min_samples = 20;         // per leaf
  std::uint64_t seed = 1;       // pixel sampling (the forest's own RNG is fixed by OpenCV)
  void Check() const;
};

struct WallTrainingImage {
  cv::Mat image;  // 8-bit colour photo
  cv::Mat wall;   // CV_8U, same size: 255 = wall
  cv::Mat valid;  // CV_8U, same size: 255 = labelled (empty = every pixel)
};

class WallEvidence {
 public:
  WallEvidence();
  bool empty() const;
  bool isNet() const;  // the ONNX wall net (else the forest)
  // Trains on labelled photos. InputError for an image without labelled pixels or of another
  // size than its labels; budget: at most 2e6 training samples.
  static WallEvidence train(const std::vector<WallTrainingImage>& images, const WallEvidenceOptions& options,
                            const JobContext& ctx = JobContext());
  // A model file written by save() (YAML, .gz allowed), or a wall net (.onnx). InputError
  // naming the file otherwise.
  static WallEvidence load(const std::filesystem::path& path);
  void save(const std::filesystem::path& path) const;
  // P(wall) per pixel, CV_32F of the image's size in [0, 1].
  cv::Mat predict(const cv::Mat& image) const;
  // The wall net's map is the mean of its pass over the photo and its pass over the mirrored
  // photo, flipped back (on by default): a facade seen in a mirror is still a facade, so the
  // mean removes the net's left/right bias without training. Measured held out (session 8):
  // CMP fold 0 0.542 -> 0.548, Paris 0.721 -> 0.734 (net alone). Off: one pass (half the time).
  void setMirrorPass(bool on) { mirror_ = on; }
  bool mirrorPass() const { return mirror_; }
  const WallEvidenceOptions& options() const { return options_; }
  int samples() const { return samples_; }

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
  WallEvidenceOptions options_;
  int samples_ = 0;
  bool mirror_ = true;
};

// The model shipped in resources/models/ (FACADELAB_MODEL_DIR overrides the folder): wall.onnx,
// else wall_rtrees.yml.gz; empty path when neither is there.
std::filesystem::path defaultWallModelPath();

// Features of every pixel of `small` (8-bit colour), one row per pixel (row-major), CV_32F.
cv::Mat wallFeatures(const cv::Mat& small);
// The photo at the model's resolution (INTER_AREA).
cv::Mat wallEvidenceScale(const cv::Mat& image, int long_side);

}  // namespace fl::semantics
