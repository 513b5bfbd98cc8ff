#pragma once
// Planar homographies (3x3, CV_64F, row-major) and the small operations every module needs.
#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::geometry {

using Homography = cv::Matx33d;

// Applies H to a point (homogeneous divide). Points at infinity map to NaN.
cv::Point2d mapPoint(const Homography& H, const cv::Point2d& p);
std::vector<cv::Point2d> mapPoints(const Homography& H, const std::vector<cv::Point2d>& pts);
// Bounding box of the image rectangle [0,w]x[0,h] mapped by H.
cv::Rect2d mappedBounds(const Homography& H, cv::Size size);
// Scales H so that H(2,2) == 1 (when possible).
Homography normalized(const Homography& H);
// Translation homography.
Homography translation(double tx, double ty);
// 9 numbers row-major <-> Homography.
std::array<double, 9> toArray(const Homography& H);
Homography fromArray(const std::array<double, 9>& a);
// Max distance, over the image rectangle's corners and centre, between H1(p) and H2(p).
double cornerDistance(const Homography& H1, const Homography& H2, cv::Size size);

}  // namespace fl::geometry
