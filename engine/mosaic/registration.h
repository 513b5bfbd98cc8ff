#pragma once
// Motion stabilisation (thesis §4.1.1): frame-to-frame homographies from feature matches and
// RANSAC (minimal 4-point sets), chained to the mosaic reference frame ref = ceil(N/2)
// (1-based), then refined by re-matching warped neighbours outward from the reference.
//
// The per-pair inlier correspondences are kept in the result so that a later bundle
// adjustment (§4.1.1) can start from exactly what registration used.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/plausibility.h"

namespace fl::mosaic {

enum class FeatureType {
  // ORB (FAST + rotated BRIEF, binary): ~10x faster to detect and match than AKAZE, and
  // facade sequences are a lateral scan with little scale/rotation change, where ORB's
  // weaker invariance costs nothing. The default, so that 30 HD frames stay well under 15 s.
  Orb,
  // AKAZE (nonlinear scale space, binary M-LDB): more repeatable under blur and perspective;
  // use it when ORB finds too few inliers (strong perspective, soft textures).
  Akaze,
};

enum class HomographyEstimator {
  Ransac,  // classic RANSAC + Levenberg–Marquardt on the inliers (as §4.1.1); seeded
  Magsac,  // OpenCV USAC MAGSAC++ (threshold-free scoring, often more accurate); seeded
};

FeatureType parseFeatureType(const std::string& name);  // "orb" | "akaze" (OptionError)
std::string toString(FeatureType type);

struct RegistrationOptions {
  FeatureType features = FeatureType::Orb;
  int max_features = 4000;           // keypoints per frame
  double ratio = 0.8;                // Lowe ratio test on the 2 nearest descriptors
  bool cross_check = true;           // keep only mutual nearest neighbours
  bool subpixel = true;              // refine matches to sub-pixel with Lucas–Kanade
  int max_matches = 1500;            // putative matches kept per pair (evenly) for LK + RANSAC
  HomographyEstimator estimator = HomographyEstimator::Ransac;
  // Inlier threshold (px). Matches are refined to sub-pixel (LK), so 1 px is enough and keeps
  // out points of nearby non-facade planes (the ground, a car parked by the wall).
  double ransac_reproj_px = 1.0;
  int ransac_max_iters = 4000;
  double ransac_confidence = 0.999;
  int min_inliers = 25;              // below this a pair "cannot be registered"
  // Planes looked for per pair (the first RANSAC winner can be a big occluder); the one with
  // the smallest image motion — the farthest, the facade — is kept if it has at least
  // min_plane_support x the first plane's inliers.
  int max_planes = 3;
  double min_plane_support = 0.15;
  int reference = -1;                // 0-based; -1: ceil(N/2) - 1 (§4.1.1 uses 1-based ceil(N/2))
  // §4.1.1 refinement: re-detect and re-match on adjacent warped frames, outward from the
  // reference, and compose the (near-identity) correction. Each frame is matched against up
  // to `refine_neighbours` already-refined frames nearer the reference that it overlaps.
  bool refine = true;
  int refine_neighbours = 2;
  double refine_max_shift_px = 3.0;  // larger corrections are rejected (§4.1.1: 2-3 px)
  // Direct registration to the reference frame's plane, after the chain and its refinement:
  // each frame, warped into the reference frame by its chained homography, is matched against
  // the reference frame itself where they overlap, and the correction composed. A chain of
  // pair homographies drifts by tens of px over an arc walk (each pair's plane is a little
  // different: ground, projecting wings, roofs); matching every frame to one frame pins all of
  // them to that frame's dominant plane (§4.1.1 registers to the reference).
  bool direct_to_reference = true;
  double direct_max_shift = 0.06;     // largest accepted correction (median at its inliers), frame diagonals
  double direct_radius = 0.06;        // matching radius around the chained position, frame diagonals
  double direct_reproj_px = 2.0;      // RANSAC threshold of the direct match (warped frames resample)
  double direct_min_overlap = 0.15;   // share of the reference frame a frame must cover
  // The ground in front of the facade is masked in the reference frame before the direct
  // RANSAC: rows below the facade's base, where the base is the lowest of the reference
  // pairs' inliers (those are the dominant plane's points), plus a margin.
  bool mask_ground = true;
  // A frame that does not register directly and whose chained view is this oblique (the
  // projective w of its corners differs by this factor) is dropped: its chained homography
  // is what ghosts the median (off-axis views of an arc walk). 0: never dropped for that.
  double max_unanchored_perspective = 1.5;
  // Wide-baseline fallback: when ORB cannot register an adjacent pair, or a frame directly to
  // the reference frame (oblique end frames of an arc walk: the warp into the reference frame
  // stretches them, blurs their far side and ORB's descriptors no longer match), the same is
  // tried with AKAZE (nonlinear scale space, more repeatable under blur and foreshortening),
  // and, for the direct pass, with the reference frame's corners tracked into the warped frame
  // by pyramidal Lucas-Kanade (no descriptors: the chained warp is the affine adaptation).
  bool wide_baseline_fallback = true;
  // Frames the reference frame cannot anchor are matched against their anchored neighbour
  // toward the reference (both warped into the reference frame), outward: the oblique ends
  // of an arc walk that see the reference frame's facade only at a grazing angle.
  bool anchor_to_neighbours = true;
  // A pair across a frame that does not register (t-1, t+1), when the pairs beside the gap agree
  // (a steady camera), must land each corner within max(the guided search radius, this share of
  // the motion) of their motion repeated: on a window lattice it can lock onto a wrong plane a
  // window off. 0: not checked.
  double max_skip_deviation = 0.35;
  std::uint64_t seed = 0;            // RANSAC sampling seed: same seed, same homographies
  // A frame that does not register to its kept neighbour is tried against this many other
  // kept frames (nearest in the sequence first) before it is dropped: a walk that comes back.
  // On Herz-Jesu P25 (a walk that passes the portals twice) 10 keeps 21 of 25 frames instead
  // of 13; the four left are grazing views (49-74 degrees off the reference view) whose
  // homographies fail the plausibility gates, not frames a farther candidate would save.
  int reconnect_attempts = 10;
  // What a frame's homography may look like before the frame is dropped (see plausibility.h).
  PlausibilityOptions plausibility;
  // Bytes the registration may allocate for buffers sized by the data (per-frame grey images,
  // the refinement's warps); 0: defaultMemoryBudget() (half the machine's RAM).
  std::int64_t memory_budget = 0;
  void Check() const;
};

// A frame left out of the sequence, and why (in words a user can act on).
struct DroppedFrame {
  int index = 0;  // in the input sequence
  std::string name;
  std::string reason;
};

// One registered frame pair: homography frame a -> frame b and its inlier correspondences
// (in a's and b's own pixel coordinates).
struct PairRegistration {
  int a = 0, b = 0;
  geometry::Homography H;  // maps frame a to frame b
  int matches = 0;     // putative matches after ratio test / cross check
  int inliers = 0;
  double rms_px = 0.0;  // RMS reprojection error of the inliers (in b's pixels)
  std::vector<cv::Point2f> pts_a, pts_b;  // inliers
};

// Every vector below is over the kept frames (input indices in `kept`), in input order; the
// dropped ones are listed with their reasons.
struct SequenceRegistration {
  std::vector<int> kept;                      // input index of each registered frame
  std::vector<DroppedFrame> dropped;          // frames that did not register, by input index
  int reference = 0;                          // 0-based, among the kept frames
  std::vector<geometry::Homography> to_reference;  // H_t,ref: frame t -> reference frame
  std::vector<geometry::Homography> chained;       // H_t,ref as chained, before the refinement
  std::vector<PairRegistration> pairs;         // kept (t, t+1), t = 0..K-2, before refinement
  // Adjacent-pair residual in reference coordinates, RMS over all inliers of all pairs:
  // |H_t,ref x_t - H_t+1,ref x_t+1|, before and after the refinement pass.
  double rms_chained_px = 0.0;
  double rms_refined_px = 0.0;
  std::vector<double> frame_rms_px;  // per frame: that residual with its neighbour toward ref
  bool refined = false;
  // Direct registration to the reference frame (options.direct_to_reference), per kept frame:
  // the correction's median shift at its inliers (px; -1 when the frame was not registered directly) and its
  // inliers; the frames registered so; the reference rows masked as ground (from this row on).
  std::vector<double> direct_shift_px;
  std::vector<int> direct_inliers;
  int direct_registered = 0;
  int direct_wide = 0;   // of those, registered only by the wide-baseline fallback
  int pairs_wide = 0;    // frame pairs registered only by the wide-baseline fallback
  int direct_via_neighbour = 0;  // of direct_registered, anchored through an anchored neighbour
  int ground_row = -1;
};

// Detects + matches features of a and b (8-bit gray or BGR) and estimates H: a -> b.
// Throws fl::InputError naming `what` (e.g. "frames 6→7 (a.png, b.png)") when there are too
// few features or inliers. `mask_a/mask_b` (optional, CV_8U) restrict detection.
PairRegistration registerPair(const cv::Mat& a, const cv::Mat& b, const RegistrationOptions& options,
                              const std::string& what, const cv::Mat& mask_a = {},
                              const cv::Mat& mask_b = {});

// Registers a whole sequence (all frames the same size) to its reference frame, outward from
// it: a frame that does not register to its kept neighbour, or whose homography is
// implausible, is dropped (a warning naming it and the reason) and the rest go on. Throws
// fl::InputError when no frame registers to the reference, fl::BudgetError when a buffer would
// exceed options.memory_budget. Progress covers "matching" (and "refining"); honours
// cancellation.
SequenceRegistration registerSequence(const std::vector<cv::Mat>& frames,
                                      const std::vector<std::string>& names,
                                      const RegistrationOptions& options, const JobContext& ctx);

// RMS adjacent-pair inlier residual in reference coordinates of `reg.pairs` under
// `to_reference` (as rms_chained_px / rms_refined_px); per frame (the pair toward the
// reference) into `per_frame` if given.
double pairResidual(const SequenceRegistration& reg, const std::vector<geometry::Homography>& to_reference,
                    std::vector<double>* per_frame = nullptr);

// Reference frame index for N frames: ceil(N/2) - 1 (0-based), §4.1.1.
int defaultReference(int n);

}  // namespace fl::mosaic
