#pragma once
// Bundle adjustment of the frame-to-mosaic homographies (thesis §4.1.1, last step of the
// registration): chaining pairwise homographies accumulates drift, and the refinement pass
// only corrects it against near neighbours. Here every frame's homography is refined jointly
// (the reference frame fixed, which also fixes the gauge) together with the facade-plane
// position of every multi-frame feature track, minimising the reprojection error of the
// tracks in the frames' own pixels under a robust loss (Ceres, Levenberg–Marquardt with the
// Schur complement on the track points).
//
// Tracks are seeded by the inlier correspondences the registration already has (pair t, t+1:
// a point of frame t and its sub-pixel Lucas–Kanade position in t+1) and extended by
// Lucas–Kanade from the seed's frame into the frames up to `span` away on either side, at the
// position the current homographies predict, kept only when the forward–backward check and
// the prediction agree (a point on a nearer occluder plane disagrees and is dropped).
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/registration.h"

namespace fl::mosaic {

enum class RobustLoss { None, Huber, Cauchy };
RobustLoss parseRobustLoss(const std::string& name);  // "none" | "huber" | "cauchy"
std::string toString(RobustLoss loss);

struct BundleAdjustOptions {
  // Frames a track may reach on either side of its seed frame. 1 would only repeat the
  // pairwise constraints that chaining already satisfies; longer tracks tie non-adjacent
  // frames together, which is what removes drift.
  int span = 4;
  // Seed correspondences per frame pair (evenly subsampled). 100 would cut the solve to a third
  // (corner error 0.097 / 0.118 / 0.078 px vs 0.097 / 0.094 / 0.074 px with 250 on the sample
  // and seeds 3, 11) but moves the clean of seed 3 below the inpaint tests' bounds: kept 250.
  int max_seeds_per_pair = 250;
  int lk_window = 15;              // Lucas–Kanade window (px)
  double max_prediction_px = 2.0;  // LK position vs the current homographies' prediction
  double max_forward_backward_px = 0.3;
  RobustLoss loss = RobustLoss::Huber;
  double loss_scale_px = 0.2;  // Huber/Cauchy scale: residuals above it count less than squared
  int max_iterations = 30;
  // Adjust, drop tracks with an observation beyond outlier_sigma robust sigmas, re-adjust:
  // outlier_rounds times (tracks on a near occluder plane that passed the gates).
  int outlier_rounds = 2;
  double outlier_sigma = 5.0;
  // Accept the solution only if the largest per-frame corner motion stays below this: BA
  // corrects drift, it must not re-register a sequence (a sign of bad tracks).
  double max_correction_px = 10.0;
  void Check() const;
};

// A facade point seen in several frames: observations (frame, position in that frame's px).
struct Track {
  std::vector<int> frames;
  std::vector<cv::Point2d> points;
};

struct BundleAdjustResult {
  std::vector<geometry::Homography> to_reference;  // refined H_t,ref (reference = identity)
  int tracks = 0;           // tracks used (after rejection)
  int rejected_tracks = 0;  // dropped as outliers between rounds
  std::vector<int> kept;    // indices of the tracks used
  int observations = 0;     // of the tracks used (all tracks if the solution was rejected)
  int iterations = 0;       // Levenberg–Marquardt iterations over all rounds
  bool applied = false;  // false: solution rejected (to_reference = the input)
  // Reprojection error of all track observations (frame pixels, RMS, each track's point
  // re-estimated optimally for the given homographies): before and after the adjustment.
  double rms_before_px = 0.0;
  double rms_after_px = 0.0;
  double max_correction_px = 0.0;  // largest frame corner motion the adjustment applied
};

// Builds the multi-frame tracks from the registration's pair inliers (see above).
std::vector<Track> buildTracks(const std::vector<cv::Mat>& frames, const SequenceRegistration& reg,
                               const BundleAdjustOptions& options, const JobContext& ctx);

// RMS reprojection error of `tracks` under homographies `to_reference` (frame -> reference),
// with every track's reference-plane point re-estimated (Gauss–Newton) for those homographies.
double trackRms(const std::vector<Track>& tracks, const std::vector<geometry::Homography>& to_reference);

// Adjusts `to_reference` (frame -> reference, the reference frame's entry must be identity).
// Progress stage "bundle adjustment"; honours cancellation (fl::Cancelled).
BundleAdjustResult bundleAdjust(const std::vector<Track>& tracks,
                                const std::vector<geometry::Homography>& to_reference, int reference,
                                cv::Size frame_size, const BundleAdjustOptions& options,
                                const JobContext& ctx);

}  // namespace fl::mosaic
