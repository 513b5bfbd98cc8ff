#pragma once
// Parallax-aware Ω (thesis §4.1.2 with §4.1.1's plane model made explicit). The stabilised
// frames W_t are registered on one plane, the facade; whatever is off that plane moves across
// the timeline by residual parallax and so gets a high MAD without being pollution: a recessed
// portal, a body set back behind the wings, a roof sloping away, the ground. What §4.1.2 means
// by pollution is what hides the facade: things in front of it (trees, parked cars) and things
// that move (people, a passing car).
//
// For every pair of successive frames a dense flow (DIS) from W_t to W_t+1, at a working
// resolution (both frames sharp, a short baseline: the median of a point that moves is a
// blur a flow cannot be matched to). At a static point off the plane the flow is parallax,
// for a camera translating between the two frames k(p) β_t (+ g_t, what the registration left
// of the pair's plane motion): β_t the pair's baseline in plane pixels, k(p) the point's
// inverse-depth offset from the plane. k, β_t, g_t are fitted to the flows by alternating
// least squares (real walks stop, turn and step sideways: the footprints' displacement is only
// the start), on the textured pixels whose pairs the flow explains (the next frame's colour at
// p + f is this frame's at p), pixels whose timeline the model does not fit left out of β.
// The fit is up to k β = (-k)(-β): the sign is the one that puts the ground below the facade
// in front of it (the camera stands on it), or without ground the one that makes the
// baselines run with the footprints. k > 0: after stabilisation the point moves with the
// camera, it lies behind the plane; k < 0: against it, in front. A pixel is static structure
// when a majority of its pairs are explained and fit; a moving object is not. Flat pixels
// take the class of most of their decided neighbourhood. The MAD outliers of pollutionMask
// are then revised:
//   - static and behind or on the plane (k σ_c ≥ -front_px): not Ω (parallax, not pollution);
//   - static, in front and on the ground below the facade (below the registration's ground
//     row, at the parallax of the ground at that row): not Ω when ground_is_structure (the
//     ground plane is not an occluder of the facade; copying it across frames registered on
//     the facade is what turned Sceaux's lawn into gravel fragments);
//   - static and in front elsewhere (a tree, a parked car): Ω, also where the MAD missed it
//     (a crown seen in every frame), when add_front and the median is textured there;
//   - not explained (moving objects, light): as the MAD said.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/warp.h"

namespace fl::mosaic {

struct ParallaxOptions {
  // The working mosaic has at most this many pixels (the flow and the decisions are made
  // there; the mask is scaled back). Parallax of interest is several px, well above its error.
  double work_pixels = 1.5e6;
  // A pair explains p when the flow-compensated colour difference is within this factor of
  // the MAD threshold (summed over channels, the MAD's units).
  double colour_factor = 1.5;
  // The flow fits the parallax model within fit_px + fit_rel x |flow| (working px).
  double fit_px = 1.5;
  double fit_rel = 0.25;
  // Share of a pixel's timeline that must be explained and fit for it to be static.
  double static_share = 0.6;
  // In front of the plane when the parallax over the pixel's spread of camera positions,
  // k σ_c, is below -front_px (working px); behind or on it otherwise.
  double front_px = 1.0;
  // The camera positions that see p must spread at least this much (σ_c, working px) for k
  // to be told.
  double min_spread_px = 3.0;
  bool ground_is_structure = true;
  double ground_tol_px = 2.0;  // |k - k_ground(row)| σ_c within this: the ground itself
  double min_texture = 2.0;  // the median's local gradient (grey levels / px) a decided pixel needs
  int iterations = 4;        // rounds of the alternating fit of k, β_t, g_t
  // Off by default: where the MAD is low the median is already right (a minority of the
  // timeline hides it), and Stage 1 rewriting those pixels costs PSNR on the synthetic walks.
  bool add_front = false;
  double add_front_px = 2.0;      // parallax that adds a static front pixel to Ω (k σ_c < -this)
  double add_min_gradient = 8.0;  // the median's local gradient (grey levels / px) it needs
  void Check() const;
  bool operator==(const ParallaxOptions&) const = default;
};

struct ParallaxOmega {
  cv::Mat mask;                  // CV_8U 0/255, the revised Ω (majority-filtered)
  double polluted_fraction = 0;  // of imaged pixels
  double removed_behind = 0;     // shares of imaged pixels: Ω pixels released as behind / on the plane,
  double removed_ground = 0;     //   as the ground,
  double added_front = 0;        //   pixels added as static in front
  double kept_front = 0;         // Ω pixels kept as static in front
  double scale = 1.0;            // working scale used
  bool sign_from_ground = false;  // the in-front sign was set by the ground (else by the footprints)
  bool sign_agrees_with_footprints = true;
  double seconds = 0.0;
};

// mask: pollutionMask's Ω; threshold its MAD threshold; to_mosaic the frames' homographies
// (frame -> mosaic), reference the reference frame's index, frame_size the frames' size;
// ground_row the mosaic row from which the ground starts (-1: none). Per-frame flow fields are
// checked against `budget` (bytes) before allocation.
ParallaxOmega parallaxOmega(const std::vector<WarpedFrame>& warped, const cv::Mat& median,
                            const cv::Mat& coverage, const cv::Mat& mask, double threshold,
                            const std::vector<geometry::Homography>& to_mosaic, int reference,
                            cv::Size frame_size, int ground_row, int majority_size,
                            const ParallaxOptions& options, std::int64_t budget, const JobContext& ctx);

}  // namespace fl::mosaic
