#pragma once
// Optional radial lens undistortion before registration, applied when the user gives the
// coefficients k1/k2. The homography model of §4.1.1 holds only for a pinhole camera; a
// wide lens bends the facade's straight lines and leaves a residual that grows with the
// distance from the image centre, which chaining turns into drift.
//
// Model (Brown's polynomial, as OpenCV's k1/k2 with no tangential terms): normalised
// undistorted coordinates x = (p - c) / f, distorted x_d = x (1 + k1 r² + k2 r⁴), r = |x|,
// with the principal point c at the image centre and focal length f in pixels.
#include <vector>

#include <opencv2/core.hpp>

namespace fl::mosaic {

struct RadialDistortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double focal_px = 0.0;  // 0: max(width, height) (about a 53° horizontal field of view)
  bool active() const { return k1 != 0.0 || k2 != 0.0; }
  void Check() const;     // OptionError: |k| too large, negative focal length
};

// Position in the distorted image of undistorted pixel p, and the inverse (fixed-point
// iteration; exact to 1e-6 px within the image for |k1|, |k2| <= 1).
cv::Point2d distortPoint(const cv::Point2d& p, cv::Size size, const RadialDistortion& d);
cv::Point2d undistortPoint(const cv::Point2d& p, cv::Size size, const RadialDistortion& d);

// The frame as the pinhole camera would have seen it: same size, bilinear. Barrel distortion
// (k1 < 0) needs no more than the frame; when the undistorted corners would fall outside the
// recorded frame (pincushion), the output is zoomed about the centre by the smallest factor
// that keeps every output pixel inside it, so no black border enters the timelines.
// Returns `frame` itself when !d.active().
cv::Mat undistortFrame(const cv::Mat& frame, const RadialDistortion& d);
// The same for a sequence of equal-size frames (one remap table).
std::vector<cv::Mat> undistortFrames(const std::vector<cv::Mat>& frames, const RadialDistortion& d);
// The inverse, for synthetic tests: a pinhole frame as the lens would have recorded it.
cv::Mat distortFrame(const cv::Mat& frame, const RadialDistortion& d);

}  // namespace fl::mosaic
