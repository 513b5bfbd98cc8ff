#pragma once
// Facade rectification (thesis §5.3.1, §5.5.1: rectified images allow τ_θ = 0.1 instead of 0.3):
// line segments -> the two dominant vanishing points of the facade plane (horizontal and
// vertical building edges) -> a homography that maps both to infinity along the image axes.
// With both vanishing points finite, the focal length follows from their orthogonality (square
// pixels, principal point at the centre) and the homography is metric (R^T K^-1: true aspect
// ratio); otherwise it is affine-rectifying (parallel lines stay parallel, axes orthogonal,
// aspect ratio of the image kept). A manual 4-point rectification is the fallback.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"

namespace fl::geometry {

struct RectifyOptions {
  double min_segment_fraction = 0.02;  // segments shorter than this x the image's larger side
                                       // are ignored (§5.3.1 keeps lines of ~2% of the image)
  double min_segment_px = 12.0;        // ... and never shorter than this
  double inlier_angle_deg = 1.5;       // a segment supports a vanishing point when the line
                                       // from its midpoint to the point is this close
  double inlier_distance_px = 1.0;     // ... and its end points this close to that line
  int ransac_iterations = 1000;        // sampled segment pairs per vanishing point
  double min_separation_deg = 30.0;    // the second vanishing direction differs from the first
  int min_inliers = 4;                 // segments needed per vanishing point
  double max_size_factor = 2.0;        // rectified image side <= this x the input's larger side
  int max_side = 4096;                 // ... and <= this
  std::uint64_t seed = 1;
  void Check() const;
};

struct Segment {
  cv::Point2d a, b;
  double length() const { return cv::norm(b - a); }
};

struct Rectification {
  Homography H = Homography::eye();  // image -> rectified image
  cv::Size size;                     // rectified image size
  std::string method;                // "auto" | "manual"
  bool metric = false;               // true: focal length estimated, aspect ratio is the true one
  double focal_px = 0.0;             // estimated focal length (metric only)
  // Vanishing points (homogeneous, image pixels; w = 0 at infinity) and their support.
  cv::Vec3d vp_horizontal{1, 0, 0}, vp_vertical{0, 1, 0};
  int segments = 0, inliers_horizontal = 0, inliers_vertical = 0;
  // F statistic of the free vanishing point against the one at infinity (estimateVanishingPoints:
  // below the 99% critical value the point is put at infinity, w = 0, as in a frontal view).
  double convergence_F_horizontal = 0, convergence_F_vertical = 0;
};

// Line segments (OpenCV LSD) of at least the options' minimum length.
std::vector<Segment> detectSegments(const cv::Mat& image, const RectifyOptions& options);

// Two dominant vanishing points by sequential RANSAC over segment pairs (the second at least
// min_separation_deg from the first, seen from the image centre), each refined by weighted
// least squares on its inliers, and put at infinity (w = 0) when the segments' convergence
// towards it is not significant (an F-test of the two nested fits on the angular residuals).
// Returned in the Rectification (H not set).
Rectification estimateVanishingPoints(const std::vector<Segment>& segments, cv::Size imageSize,
                                      const RectifyOptions& options);

// Automatic rectification. Throws InputError with an actionable message when the image has too
// few line segments or no second vanishing direction (a blank wall, a single family of lines).
Rectification estimateRectification(const cv::Mat& image, const RectifyOptions& options = {},
                                    const JobContext& ctx = JobContext());

// The homography for given vanishing points (rectification fields other than H/size kept).
// Throws InputError when the vanishing line crosses the image (no valid rectified view).
Rectification rectificationFromVanishingPoints(Rectification vps, cv::Size imageSize,
                                               const RectifyOptions& options = {});

// Manual fallback: four image points of a rectangle on the facade, TL, BL, BR, TR (the quad
// order of lattice.json), mapped to an axis-aligned rectangle of their mean side lengths.
// Throws InputError for degenerate or non-convex quads.
Rectification rectificationFromCorners(cv::Size imageSize, const std::array<cv::Point2d, 4>& corners,
                                       const RectifyOptions& options = {});

// The rectified image (bilinear, border replicated).
cv::Mat warpRectified(const cv::Mat& image, const Rectification& r);

// Largest deviation from the nearest image axis, in degrees, of the edges of `quad` mapped by H.
double maxAxisDeviationDeg(const Homography& H, const std::array<cv::Point2d, 4>& quad);

}  // namespace fl::geometry
