#pragma once
// The `clean` job (thesis ch. 4, Fig. 4.1): the mosaic job (registration, warping, exposure,
// median, MAD, Ω), then the building likelihood (§4.2: motion + appearance learned from
// automatically labelled patches), Stage 1 timeline inpainting and Stage 2 spatial inpainting
// (§4.3). Same entry point for the CLI and the editor; progress, previews, cancellation.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/inpaint/appearance.h"
#include "engine/inpaint/likelihood_map.h"
#include "engine/inpaint/timeline_frames.h"
#include "engine/inpaint/timeline_inpaint.h"
#include "engine/pipeline/mosaic_job.h"

namespace fl::pipeline {

// Where a re-run starts (the editor's "re-run from"): every earlier stage comes from the
// cache of the previous run (CleanCache), a painted Ω (mask_edit) is used as it is.
//   registration  everything (features, homographies, bundle adjustment, warping, ...)
//   mask          median, MAD and the MAD Ω again from the cached warped frames, then the
//                 building likelihood (classifier trained on the Ω in use), Stage 1, Stage 2
//   stage1        Stage 1 and Stage 2 on the Ω in use, with the cached likelihood
//   stage2        Stage 2 only: the cached Stage 1 kept where the Ω in use still holds it;
//                 every other pixel of Ω is a hole for Stage 2
enum class CleanStage { Registration = 0, Mask = 1, Stage1 = 2, Stage2 = 3 };
CleanStage parseCleanStage(const std::string& name);  // registration | mask | stage1 | stage2
std::string toString(CleanStage s);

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
  // The B / p_app / p_motion maps (the editor's layers; 0.6-1 s at 18x360x240): off in the CLI
  // unless asked for. Stage 1 does not need them.
  bool likelihood_maps = true;
  int likelihood_map_centres = 20000;      // B / p_app / p_motion maps: centres evaluated
  bool keep_cache = false;                 // result.cache: what a re-run from a stage needs
  // Working resolution (engine/pipeline/full_resolution.h): frames larger than this many
  // pixels are scaled down to it for every decision and the result is composed at their own
  // resolution; 0: always at full resolution. 2 MP keeps the thesis's frame sizes (and the
  // public walks, 1.5 MP) untouched and a 14 MP phone photo at the cost of a 2 MP one. Not
  // with a lens model, an edited Ω, a kept cache or a re-run (they refer to full-size pixels).
  std::int64_t work_max_pixels = 2'000'000;
  void Check() const;
  // The §4.2.3 learning options these carry (kind, patch, PCA, KNN, SVM, seed).
  inpaint::AppearanceOptions appearanceOptions() const;
};

struct CleanJobResult;
// What a run keeps for a later re-run from a chosen stage (immutable, shared): the inputs it
// belongs to and every stage's product. Large: the stabilised frames and their timelines.
struct CleanCache {
  std::vector<std::string> names;
  std::vector<cv::Size> sizes;
  std::vector<double> checksums;            // sum of each frame's pixels (a changed frame)
  MosaicJobOptions mosaic_options;
  CleanJobOptions options;                  // as run (mask_edit released)
  MosaicJobResult mosaic;                   // with the warped frames
  inpaint::TimelineFrames tf;
  std::shared_ptr<const inpaint::AppearanceModel> appearance;
  inpaint::ColourModel colour;
  inpaint::LikelihoodMaps likelihood;
  cv::Mat omega;                            // the Ω Stage 1 ran on
  inpaint::Stage1Result stage1;
  std::shared_ptr<const CleanJobResult> summary;  // counts, training statistics, timings
  std::size_t bytes() const;
};

// A re-run: start at `from`, take the earlier stages from `cache` (required unless from is
// Registration). The job checks that the cache belongs to the same frames and options.
struct CleanRerun {
  CleanStage from = CleanStage::Registration;
  std::shared_ptr<const CleanCache> cache;
};

struct CleanJobResult {
  MosaicJobResult mosaic;  // median, mad, mask (MAD Ω), registration (warped frames dropped)
  cv::Mat omega;           // CV_8U Ω used (MAD mask or the edit)
  cv::Mat stage1;          // CV_8UC3
  cv::Mat clean;           // CV_8UC3
  // CV_32S: input frame index (dropped frames count), -1 Stage 2, -2 never filled, -3 median,
  // -4 not imaged
  cv::Mat source_frame;
  // CV_32S: the Stage 1 step (copying patch index, in CPT fill order) that filled each pixel,
  // -1 elsewhere (Stage 2, median, never filled). With source_frame it replays Stage 1.
  cv::Mat stage1_step;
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
  double stage2_search_ms = 0, stage2_search_cpu_ms = 0;
  double likelihood_map_ms = 0;
  double compose_ms = 0;  // composing at full resolution (working resolution only)
  // §4.2 building likelihood of the view Stage 1 would pick at each pixel (layers B, p_app,
  // p_motion in the editor).
  inpaint::LikelihoodMaps likelihood;
  double work_scale = 1.0;  // working resolution / frame resolution (1: decided at full size)
  CleanStage started_from = CleanStage::Registration;
  std::string reused;  // stages taken from the cache, e.g. "registration, median/MAD/Ω"
  std::shared_ptr<const CleanCache> cache;  // with options.keep_cache
};

// Frames that do not register are dropped (result.mosaic.dropped). Throws fl::InputError (too
// few registered frames, no foreground/featureless
// training set, mask_edit of the wrong size), fl::Cancelled on stop.
// A re-run whose cache does not fit (other frames, options that change an earlier stage) is an
// InputError naming what changed and the stage to re-run from instead.
CleanJobResult runCleanJob(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
                           const CleanJobOptions& options, const JobContext& ctx,
                           const CleanRerun& rerun = {});

// Label of the preview that carries the B map (likelihoodVisualization) while the job runs.
inline constexpr const char* kLikelihoodPreviewLabel = "building likelihood B";

// Colour-coded source map for display: frames on a blue-to-yellow ramp, Stage 2 red, never
// filled magenta, median pixels grey, not imaged black.
cv::Mat sourceFrameVisualization(const cv::Mat& source_frame, int frames);

}  // namespace fl::pipeline
