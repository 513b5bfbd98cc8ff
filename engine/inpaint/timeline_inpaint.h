#pragma once
// Stage 1 timeline inpainting (thesis §4.3): CPT order over Ω, each target patch filled from
// the single timeline patch Ψ*_p = argmax_t B(Ψ^t_p), B = p_motion · p_app (4.1), gain-aligned
// per channel (λ_k by least squares on the known overlap), per-pixel motion gate τ_motion,
// per-pixel appearance gate τ_app (Gaussian colour models), confidence of filled pixels =
// their motion likelihood, and the stopping criterion
// (p_motion < T_motion or the classifier says "not building" for every t) leaving holes for
// Stage 2.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/inpaint/appearance.h"
#include "engine/inpaint/timeline_frames.h"

namespace fl::inpaint {

// Values of the per-pixel source map (CV_32S): >= 0 frame index (Stage 1), and:
inline constexpr int kSourceSpatial = -1;    // filled by Stage 2
inline constexpr int kSourceUnfilled = -2;   // in Ω, never filled
inline constexpr int kSourceMedian = -3;     // not in Ω: the median mosaic is kept
inline constexpr int kSourceNotImaged = -4;  // outside every frame

struct Stage1Options {
  double T_motion = 0.85;  // §4.3 stopping criterion: >= 85% of the patch with low motion
  // λ_k clamp. The mosaic job already removed each frame's global exposure, so λ is a local
  // residual correction: a narrow range keeps a wrong fit from tinting a whole region.
  double gain_min = 0.8;
  double gain_max = 1.25;
  int min_overlap = 8;       // agreeing overlap pixels needed to estimate λ (else λ = 1)
  double gain_inlier = 0.06; // overlap pixels off the median-ratio fit by more are not used
  double preview_ms = 100.0;
  // §4.3 per-pixel appearance gate: a pixel is not copied when its colour's building
  // posterior under `colour` is below tau_app ("obvious foreground elements like green
  // leaves"). The thesis gives no value; 0.1 only stops pixels ~10x likelier foreground.
  // No gate when `colour` is not valid (the SSD likelihood has no training set).
  ColourModel colour;
  double tau_app = 0.1;
  void Check() const;
};

struct Stage1Result {
  cv::Mat image;      // CV_8UC3 M_time after Stage 1
  cv::Mat image32;    // CV_32FC3 the same, unrounded
  cv::Mat source;     // CV_32S source map (see kSource*)
  cv::Mat remaining;  // CV_8U 255 = Ω pixels left for Stage 2
  cv::Mat confidence; // CV_32F
  // CV_32S, the CPT step (0, 1, 2, ...: the index of the copying patch in fill order) at which
  // each pixel was filled; -1 where Stage 1 copied nothing. The editor replays Stage 1 from it
  // (the source map says from which frame, this says when), so a replay shows the real order.
  cv::Mat fill_step;
  int target_pixels = 0;  // |Ω| (imaged)
  int filled_pixels = 0;
  int patches = 0;        // patches copied
  int rejected = 0;       // front centres that met the stopping criterion
  int likelihood_evaluations = 0;
  int app_gated = 0;      // pixels the τ_app gate kept from being copied
};

// Preview label with live pixel counts, "stage 1: 1234 filled, 567 left" (Stage 1 and Stage 2
// publish their filling mosaic under it; the editor shows the counts while the job runs).
std::string fillCounts(const std::string& stage, int filled, int left);

// tf.patch is the Stage 1 patch side. `median` CV_8UC3, `omega` CV_8U 255 = polluted.
Stage1Result timelineInpaint(const TimelineFrames& tf, const cv::Mat& median, const cv::Mat& omega,
                             const AppearanceModel& appearance, const Stage1Options& options,
                             const JobContext& ctx);

}  // namespace fl::inpaint
