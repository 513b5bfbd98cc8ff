#pragma once
// Dense alignment of the stabilised frames to the dominant plane (thesis §4.1.1 assumes one
// facade plane; §4.1.2 notes that slight misregistrations of high-frequency features end up in
// Ω). Feature chains and the bundle adjustment align the frames on sparse points, part of which
// lie on the ground, side walls or ornaments standing out of the wall; what is left shows as
// MAD at every window edge. Here each W_t is aligned to the per-pixel median of all frames (the
// consensus), on the *plane region* only: pixels seen by several frames whose timelines agree
// (a gray MAD, tolerant of one pixel, below a quantile). The ground, side walls and anything
// with parallax disagree across frames and are left out; occluders are a minority of each
// timeline and do not move the median. Per frame, corners of the consensus in the region are
// tracked into the frame (Lucas-Kanade, forward-backward checked) and an affine correction is
// fitted by RANSAC, so the frame's own occluders are outliers. Repeated: each round's
// consensus is sharper. (ECC on the same region was tried first: on repeated facades with
// flat wall between the windows it drifted by pixels even from the true alignment.)
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/warp.h"

namespace fl::mosaic {

struct PlaneAlignOptions {
  double scale = 0.5;          // the alignment runs on the mosaic scaled by this (cost vs accuracy)
  int rounds = 3;              // consensus -> align all frames, repeated (each sharpens the consensus)
  int max_points = 1500;       // consensus corners tracked into each frame
  int min_inliers = 40;        // of the frame's homography to the consensus
  double ransac_px = 1.0;      // its inlier threshold (mosaic px)
  // A correction moving a frame corner by more than this (mosaic px) is not a refinement but a
  // different registration: rejected (the feature registration stays).
  double max_shift_px = 8.0;
  int min_coverage = 3;        // plane region: seen by at least this many frames ...
  // ... whose frames agree with the consensus (a tolerant gray MAD at most this quantile of all
  // of them, or 3 grey levels)
  double region_mad_quantile = 0.6;
  double min_region_fraction = 0.05;  // of a frame's footprint; below it the frame is kept as is
  void Check() const;
};

struct PlaneAlignResult {
  std::vector<geometry::Homography> to_mosaic;  // the corrected frame -> mosaic homographies
  std::vector<double> shift_px;             // how far the corrections moved each frame (total)
  std::vector<double> inlier_share;         // last round: share of the tracks the correction fits
  int corrected = 0;                        // frames moved in the last round
  double region_fraction = 0.0;             // plane region / imaged mosaic (last round)
};

// Aligns `warped` (stabilised frames of `frames` by `to_mosaic`, exposure already divided by
// `exposure`) to their consensus on the plane region; re-warps (and re-compensates) the
// frames it moves, in place. Checks its buffers against `memory_budget` (bytes, resolved)
// before allocating (fl::BudgetError). Never throws for a frame it cannot align (too few
// tracks on the plane region, or a correction over max_shift_px): that frame keeps its homography.
PlaneAlignResult alignToDominantPlane(std::vector<WarpedFrame>& warped, const std::vector<cv::Mat>& frames,
                                      const std::vector<geometry::Homography>& to_mosaic,
                                      const std::vector<cv::Vec3d>& exposure, cv::Size mosaic_size,
                                      const PlaneAlignOptions& options,
                                      std::int64_t memory_budget, const JobContext& ctx);

}  // namespace fl::mosaic
