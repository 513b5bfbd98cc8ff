#pragma once
// The `clean` job (thesis ch. 4, Fig. 4.1): the mosaic job (registration, warping, exposure,
// median, MAD, Ω), then the building likelihood (§4.2: motion + appearance learned from
// automatically labelled patches), Stage 1 timeline inpainting and Stage 2 spatial inpainting
// (§4.3). Same entry point for the CLI and the editor; progress, previews, cancellation.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/inpaint/appearance.h"
#include "engine/pipeline/mosaic_job.h"

namespace fl::pipeline {

struct CleanJobOptions {
  MosaicJobOptions mosaic;                 // §4.1 (keep_warped is forced on)
  std::string appearance = "fb-svm";       // §4.2.3: ssd | pca-knn | fb-knn | fb-svm | pca-svm
  int patch = 11;                          // §4.3 Stage 1 patch side
  int stage2_patch = 21;                   // §4.3 Stage 2 patch side
  double tau_motion = 0.1;                 // §4.2.1 per-pixel motion gate
  double tau_app = 0.1;                    // §4.3 per-pixel colour gate (0 = off; see Stage1Options)
  double T_motion = 0.85;                  // §4.3 stopping criterion
  int pca_components = 30;                 // §4.2.3
  int knn_k = 10;                          // §4.2.3
  double knn_threshold = 0.85;             // §4.2.3
  double svm_gamma = 1.0;                  // §4.2.3
  std::string stage2_search = "coarse-to-fine";  // | "correlation" | "exhaustive"
  bool blend = true;                       // gradient-domain seams in Stage 2
  bool compare_classifiers = false;        // k-fold error of all four feature/classifier pairs
  cv::Mat mask_edit;                       // optional CV_8U mosaic-sized Ω replacing the MAD one
  std::uint64_t seed = 0;                  // registration and learning seeds
  void Check() const;
};

struct CleanJobResult {
  MosaicJobResult mosaic;  // median, mad, mask (MAD Ω), registration (warped frames dropped)
  cv::Mat omega;           // CV_8U Ω used (MAD mask or the edit)
  cv::Mat stage1;          // CV_8UC3
  cv::Mat clean;           // CV_8UC3
  cv::Mat source_frame;    // CV_32S: frame index, -1 Stage 2, -2 never filled, -3 median, -4 not imaged
  int omega_pixels = 0;
  int stage1_pixels = 0;
  int stage2_pixels = 0;
  int unfilled_pixels = 0;
  double mu = 0.0;  // mean motion energy
  std::string appearance;
  double classifier_error = 0.0;  // k-fold error of the used classifier (NaN for ssd)
  int training_patches = 0, training_positives = 0, training_negatives = 0;
  int training_junctions = 0;  // negatives from occlusion junctions (§4.2.3)
  int stage1_app_gated = 0;    // pixels the τ_app gate kept out of Stage 1
  std::vector<inpaint::ClassifierError> classifier_errors;  // if compare_classifiers
  // Stage timings (ms).
  double mosaic_ms = 0, motion_ms = 0, learning_ms = 0, stage1_ms = 0, stage2_ms = 0, total_ms = 0;
  double stage2_search_ms = 0;
};

// Throws fl::InputError (too few frames, unregistrable sequence, no foreground/featureless
// training set, mask_edit of the wrong size), fl::Cancelled on stop.
CleanJobResult runCleanJob(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                           const CleanJobOptions& options, const JobContext& ctx);

// Colour-coded source map for display: frames on a blue-to-yellow ramp, Stage 2 red, never
// filled magenta, median pixels grey, not imaged black.
cv::Mat sourceFrameVisualization(const cv::Mat& source_frame, int frames);

}  // namespace fl::pipeline
