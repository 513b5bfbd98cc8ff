#pragma once
// Rendering helpers shared by the synthetic scenes: a pinhole camera looking at fronto-parallel
// planes (the facade and the occluder sprites, each at its own depth), plane -> image
// homographies, and back-to-front alpha compositing with bilinear sampling.
//
// World frame: X right, Y down, Z forward (away from the street, towards the facade), metres.
// Planes are Z = depth. A texture on a plane has its pixel (0,0) at plane point `origin`
// (metres) and `pixels_per_metre` texels per metre, axes aligned with X and Y.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/geometry/homography.h"

namespace fl::synth {

struct PinholeCamera {
  cv::Matx33d K = cv::Matx33d::eye();  // intrinsics (pixels)
  cv::Matx33d R = cv::Matx33d::eye();  // world -> camera rotation
  cv::Vec3d C{0, 0, 0};                // centre in world coordinates (metres)
};

// Rotation world -> camera from yaw (about the vertical Y axis), pitch (about X) and roll
// (about Z), in radians: R = Rz(roll) * Rx(pitch) * Ry(yaw).
cv::Matx33d rotationYawPitchRoll(double yaw, double pitch, double roll);

// Homography from texture pixels of a plane (Z = depth, texel (0,0) at `origin`) to camera
// image pixels: H = K R [e1 | e2 | (0,0,depth) - C] * A, A = texture -> plane metres.
geometry::Homography planeToImage(const PinholeCamera& cam, double depth, cv::Point2d origin,
                              double pixels_per_metre);

// An RGBA sprite: premultiplied colour (CV_32FC3, 0..255) and alpha (CV_32F, 0..1).
struct Sprite {
  cv::Mat premultiplied;
  cv::Mat alpha;
};

// Renders `texture` (CV_32FC3) into `size` through H (texture -> image), bilinear.
cv::Mat renderPlane(const cv::Mat& texture, const geometry::Homography& H, cv::Size size);
// Composites `sprite` seen through H (sprite texture -> image) over `canvas` (CV_32FC3) and
// accumulates its coverage into `coverage` (CV_32F, 1 - prod(1 - alpha)).
void compositeSprite(cv::Mat& canvas, cv::Mat& coverage, const Sprite& sprite,
                     const geometry::Homography& H);

// Smooth value noise in [-1, 1]: `octaves` octaves starting at cells of `cell` pixels.
cv::Mat valueNoise(cv::Size size, double cell, int octaves, std::uint64_t seed);
// Converts a float BGR image (0..255) to CV_8UC3 with rounding and clamping.
cv::Mat toBgr8(const cv::Mat& image);

}  // namespace fl::synth
