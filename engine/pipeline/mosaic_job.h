#pragma once
// The `mosaic` job (thesis §4.1): register a sequence to its middle frame with features +
// RANSAC homographies, warp every frame into a padded mosaic, per-channel temporal median,
// per-pixel MAD summed over channels. Same entry point for the CLI and the editor.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/parallax.h"
#include "engine/mosaic/registration.h"
#include "engine/mosaic/warp.h"

namespace fl::pipeline {

struct MosaicJobOptions {
  std::string features = "orb";  // feature detector: "orb" | "akaze" (see engine/mosaic)
  int max_features = 4000;
  double ransac_reproj_px = 1.0;  // RANSAC inlier threshold (px); matches are sub-pixel
  int reference = -1;             // -1: ref = ceil(N/2) (1-based) — §4.1.1
  // A mosaic larger than this drops the frames whose footprints blow it up (largest first).
  int max_mosaic_pixels = 40'000'000;
  // Bytes the job may allocate for buffers sized by the data (features, warps, the canvas,
  // the stabilised frames); 0: half the machine's RAM (engine/core/memory.h).
  std::int64_t memory_budget = 0;
  std::uint64_t seed = 0;          // RANSAC seed: same input + seed -> same output
  bool refine = true;              // §4.1.1 refinement on warped neighbours
  // Each frame registered directly to the reference frame's plane where they overlap, ground
  // masked, after the chain (mosaic::RegistrationOptions::direct_to_reference); a frame it
  // cannot anchor and whose view is more oblique than max_unanchored_perspective (0: keep) is
  // dropped at the ends of the walk.
  bool direct_to_reference = true;
  bool mask_ground = true;
  double max_unanchored_perspective = 1.5;
  // ORB failures (a pair, or a frame's direct match to the reference frame) are retried with
  // AKAZE and, for the direct match, by tracking (mosaic::RegistrationOptions::wide_baseline_fallback).
  bool wide_baseline_fallback = true;
  // Frames the reference frame cannot anchor, matched to their anchored neighbour instead
  // (mosaic::RegistrationOptions::anchor_to_neighbours).
  bool anchor_to_neighbours = true;
  // Kept frames a frame that does not register to its neighbour is tried against (a walk
  // that comes back: mosaic::RegistrationOptions::reconnect_attempts); 0: none. On since the
  // clean job's timelines keep W_t as 8 bits: P25's 21 frames clean in 2.7 GiB (4.0 before).
  int reconnect_attempts = 10;
  // §4.1.1 bundle adjustment (Ceres) of all frame->mosaic homographies over multi-frame
  // feature tracks, after the refinement. On by default: on the synthetic sequences it
  // lowers the track reprojection error and the corner error against the true homographies
  // (tests/engine/mosaic: BundleAdjustment.*).
  bool bundle_adjust = true;
  std::string ba_loss = "huber";   // robust loss: "huber" | "cauchy" | "none"
  double ba_loss_scale_px = 0.2;   // where the robust regime of the loss starts (px)
  int ba_span = 4;                 // frames a track reaches on either side of its seed pair
  // Radial lens undistortion before registration (the pinhole model of §4.1.1), when the user gives k1/k2:
  // Brown's model about the image centre, focal length focal_px (0: max(w, h)).
  double k1 = 0.0, k2 = 0.0, focal_px = 0.0;
  std::string estimator = "ransac";  // "ransac" (§4.1.1) | "magsac" (OpenCV USAC MAGSAC++)
  std::string threshold = "mean";  // MAD threshold: "mean" (§4.1.2) | "x84"
  int majority_size = 5;           // majority filter window for Omega (§4.1.2)
  // MAD tolerant to this much misregistration / parallax (px; mosaic::tolerantMad): a value's
  // deviation is its distance to the median's range within the radius. 0: the MAD of §4.1.2.
  int mad_tolerance_px = 0;
  // Absolute part of the Ω threshold (mosaic::pollutionFloor): max(mean rule, noise_k x the
  // MAD of flat timelines + shift_px x the median's gradient). 0: the mean rule alone (§4.1.2).
  double omega_noise_k = 0.0;
  double omega_shift_px = 1.0;
  // Ω revised by parallax (engine/mosaic/parallax.h): the MAD outliers that are static
  // structure behind or on the facade plane, or the ground, are released; static structure in
  // front (trees, parked cars) is Ω. The MAD's Ω of §4.1.2 alone when off. Off by default:
  // on the synthetic walk of the inpaint tests the revised Ω let clean.png fall below the
  // median's PSNR inside Ω (25.4 vs 25.5 dB); on real walks it lowers Ω by 6-13 points
  // (docs/benchmarks.md, session 8), less than the half the targets ask for.
  bool parallax_omega = false;
  mosaic::ParallaxOptions parallax;
  bool exposure_compensation = true;  // per-frame per-channel gains before the median (§4.3)
  // The gains against the consensus of all frames (estimateExposureToMedian) rather than
  // chained from neighbour to neighbour (estimateExposure): on real walks the chain drifts and
  // the drift is flagged as pollution.
  bool exposure_to_median = true;
  bool keep_warped = true;         // return the stabilised frames W_t (later stages need them)
  // Dense alignment of every W_t to the consensus on the dominant plane (tracks on the pixels
  // whose timelines agree: the facade, not the ground or side walls; engine/mosaic/plane_align)
  // after the exposure gains, before the median; the mosaic is scaled by plane_align_scale for
  // it. Off by default: it brings synthetic frames a few px off back within tenths of a pixel,
  // but on the real walks (Sceaux, Herz-Jesu P8/P25) it moved Ω by < 1 point for 2-9 s
  // (docs/benchmarks.md): what is left there is parallax, not a plane a few pixels off.
  bool plane_align = false;
  double plane_align_scale = 0.5;
  // §4.1.1 footnote: the frames "affinely rectified". Off by default: the vanishing points of
  // the reference frame (engine/geometry/rectify: LSD segments, RANSAC) give a homography R
  // that maps the facade's horizontal and vertical edges to the mosaic axes; every frame's
  // frame->mosaic homography becomes T R H_t,ref. Metric when both vanishing points are
  // finite, affine otherwise (see geometry::rectificationFromVanishingPoints).
  bool rectify = false;
  void Check() const;
  bool operator==(const MosaicJobOptions&) const = default;
};

struct FrameRegistration {
  std::string name;
  geometry::Homography to_mosaic;  // frame -> mosaic (padded)
  geometry::Homography to_mosaic_refined;  // the same before bundle adjustment (= to_mosaic if off)
  int matches = 0;             // putative matches with the previous frame
  int inliers = 0;             // RANSAC inliers with the previous frame
  double rms_px = 0.0;         // RMS inlier reprojection error
};

struct MosaicJobResult {
  cv::Mat median;        // CV_8UC3 median mosaic
  cv::Mat mad;           // CV_32F MAD summed over channels (0 where no timeline)
  cv::Mat mad_vis;       // CV_8U MAD for display (scaled)
  cv::Mat mask;          // CV_8U, 255 = polluted (target region Omega): MAD > mean MAD,
                         // then morphological majority smoothing (§4.1.2)
  cv::Mat coverage;      // CV_8U/16U: number of frames that imaged each mosaic pixel
  int reference = 0;     // 0-based index of the reference frame: ceil(N/2) - 1 (§4.1.1, 1-based)
  // Mosaic coordinates = reference-frame coordinates + offset (the padding), i.e.
  // to_mosaic(reference) == translation(offset.x, offset.y) (times `rectification` below).
  cv::Point2d offset;
  // With options.rectify: to_mosaic(reference) == translation(offset) * rectification.
  bool rectified = false;
  geometry::Homography rectification = geometry::Homography::eye();  // reference frame -> rectified
  bool rectification_metric = false;
  // The registered frames (every per-frame vector of the result is over these), and the input
  // index of each; frames left out (no registration, implausible homography, a footprint that
  // blows the mosaic up), with the reason.
  std::vector<FrameRegistration> frames;
  std::vector<int> kept;
  std::vector<mosaic::DroppedFrame> dropped;
  cv::Size mosaic_size;
  double mad_threshold = 0.0;      // threshold that defined `mask`
  double omega_noise = 0.0;        // the floor's m0 (MAD of flat timelines), when omega_noise_k > 0
  double polluted_fraction = 0.0;  // of imaged pixels
  // With parallax_omega: the MAD's Ω share before the revision, the revision's shares of the
  // imaged pixels (released as behind / on the plane, as the ground; added and kept as in front).
  double mad_polluted_fraction = 0.0;
  bool parallax_applied = false;
  double parallax_removed_behind = 0.0;
  double parallax_removed_ground = 0.0;
  double parallax_added_front = 0.0;
  double parallax_kept_front = 0.0;
  double parallax_seconds = 0.0;
  cv::Size frame_size;  // the (undistorted) frames' size
  int direct_registered = 0;  // frames registered directly to the reference frame
  int direct_wide = 0;        // of those, by the wide-baseline fallback
  int pairs_wide = 0;         // frame pairs registered by the wide-baseline fallback
  int direct_via_neighbour = 0;  // of direct_registered, anchored through an anchored neighbour
  int ground_row = -1;         // reference-frame row from which the ground was masked (-1: none)
  // Adjacent-pair inlier residual in mosaic px, RMS: chained (before) and after refinement.
  double rms_chained_px = 0.0;
  double rms_refined_px = 0.0;
  double rms_bundle_adjusted_px = 0.0;  // the same pair metric after bundle adjustment
  // Bundle adjustment (§4.1.1): multi-frame track reprojection RMS in frame px, each track's
  // point re-estimated optimally, under the chained, the refined and the adjusted
  // homographies (NaN when bundle adjustment is off).
  bool bundle_adjusted = false;  // the adjustment ran and its solution was accepted
  double track_rms_initial_px = std::numeric_limits<double>::quiet_NaN();
  double track_rms_refined_px = std::numeric_limits<double>::quiet_NaN();
  double track_rms_bundle_adjusted_px = std::numeric_limits<double>::quiet_NaN();
  int ba_tracks = 0;  // tracks used (after outlier rejection)
  int ba_rejected_tracks = 0;
  int ba_observations = 0;
  int ba_iterations = 0;
  double ba_seconds = 0.0;
  std::vector<cv::Vec3d> exposure;          // per frame, BGR gain removed before the median
  // Dense plane alignment (options.plane_align): frames it moved, each frame's total corner
  // shift (mosaic px) and the share of its tracks the last correction fits, the plane region's share.
  int plane_aligned_frames = 0;
  std::vector<double> plane_shift_px;
  std::vector<double> plane_inlier_share;
  double plane_region_fraction = 0.0;
  double plane_align_seconds = 0.0;
  std::vector<mosaic::WarpedFrame> warped;  // W_t cropped to their ROIs (if keep_warped)
  // The undistorted frames the homographies refer to (empty when k1 = k2 = 0: the input).
  std::vector<cv::Mat> undistorted;
  // Inlier correspondences of each successive pair (t, t+1), for a later bundle adjustment.
  std::vector<std::vector<cv::Point2f>> pair_points_a, pair_points_b;
};

// Runs the job. Progress stages: "matching", "refining", "bundle adjustment", "warping",
// "median". Frames that cannot be registered are dropped (result.dropped, a warning each).
// Throws fl::InputError when fewer than 2 frames register (names the frame pair),
// fl::BudgetError when a buffer would exceed the memory budget, fl::Cancelled on stop.
MosaicJobResult runMosaicJob(const std::vector<cv::Mat>& frames,
                             const std::vector<std::string>& names,
                             const MosaicJobOptions& options, const JobContext& ctx);

// Steps 3-4 alone: the median, MAD and Ω of r.warped (mosaic_size set) with the options' MAD
// threshold and majority filter — a re-run from the mask stage on a cached registration.
void remaskMosaic(MosaicJobResult& r, const MosaicJobOptions& options, const JobContext& ctx);

}  // namespace fl::pipeline
