#pragma once
// Stage 2 spatial inpainting (thesis §4.3): CPT over the holes Stage 1 left, with the thesis
// heuristics — exemplars come from the warped sequence W (plus the Stage 1 mosaic), searched
// only in the horizontal and vertical bands through the target patch (facade grids). Beyond
// the thesis: the masked SSD of a whole band is computed at once by correlation
// (cv::matchTemplate, DFT-based: Σ M(T-I)² = ΣMT² - 2 (MT)⋆I + M⋆I²) instead of the
// exhaustive loop, and seams are blended in the gradient domain (Poisson with the patches'
// own gradients inside each patch and zero guidance across seams).
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/inpaint/timeline_frames.h"

namespace fl::inpaint {

enum class ExemplarSearch {
  // Coarse-to-fine over the same centres: the stride-4 grid scored on 4x4-cell box means
  // (1/256 of the work), the best 24 refined on 2x2 cells (±2 px), the best 6 of those and the
  // PatchMatch-style propagation candidates (filled neighbours' sources, shifted) at full
  // resolution (±1 px) with early termination. Falls back to Exhaustive if the grid finds none.
  CoarseToFine,
  Correlation,  // whole-band masked SSD by DFT correlation (cv::matchTemplate)
  // The reference: the full masked SSD (all known pixels of the template) at every usable
  // centre of the region, each centre once, no pruning or early termination.
  Exhaustive,
};

struct Stage2Options {
  int patch = 21;           // §4.3: 21x21 in Stage 2
  int band = -1;            // half-width of the band of centres; -1: patch / 2
  int max_frames = 6;       // frames of W searched (evenly spaced), besides the Stage 1 mosaic
  double T_motion = 0.85;   // exemplars from W_t need low motion too (§4.3)
  ExemplarSearch search = ExemplarSearch::CoarseToFine;
  bool blend = true;        // gradient-domain seam blending (§7.3.2)
  int blend_iterations = 400;
  double preview_ms = 100.0;
  // Optional CV_8U mask (mosaic size), 255 = pixels of W_t never used as exemplars. The clean
  // job passes Ω: inside it W_t may show a foreground object that does not move (a car
  // parked by the wall passes the motion test), whose patches would otherwise be copied into
  // the never-seen holes behind it. The Stage 1 mosaic stays a source everywhere it is known.
  cv::Mat exclude;
  void Check() const;
};

struct Stage2Result {
  cv::Mat image;       // CV_8UC3 final mosaic
  cv::Mat source;      // CV_32S: Stage 2 pixels set to kSourceSpatial
  int hole_pixels = 0;
  int filled_pixels = 0;
  int patches = 0;
  double search_ms = 0.0;      // time spent in exemplar search (wall)
  double search_cpu_ms = 0.0;  // the same, CPU time of the calling thread
};

// `image32` CV_32FC3 Stage 1 mosaic, `source` its source map, `holes` CV_8U 255 = to fill.
Stage2Result spatialInpaint(const TimelineFrames& tf, const cv::Mat& image32, const cv::Mat& source,
                            const cv::Mat& holes, const Stage2Options& options,
                            const JobContext& ctx);

// Gradient-domain blend of `region` (CV_8U) of `image` (CV_32FC3, in place): solves the Poisson
// equation with `image`'s own gradients between pixels of the same `patch_id` (CV_32S) and zero
// guidance across patch seams, Dirichlet boundary = pixels outside the region.
void blendSeams(cv::Mat& image, const cv::Mat& region, const cv::Mat& patch_id, int iterations);

}  // namespace fl::inpaint
