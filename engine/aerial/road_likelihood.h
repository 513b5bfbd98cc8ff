#pragma once
// Learned road likelihood for the tracer (ours, beside the thesis's Gabor/NCC bank of §3.2.2):
// a small fully convolutional net (trained offline on the SpaceNet Vegas road centrelines,
// scripts/train_roads.py, resources/models/README.md) maps the tracer's working map (about
// 1 m/px, §3.2.5) to P(road centreline) per pixel. Run with OpenCV's dnn module; no Python at
// run time. The particle weight then uses P at the particle instead of the bank's M1/M2.
#include <filesystem>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::aerial {

// The model file used when none is given: $FACADELAB_ROAD_MODEL, roads.onnx next to the
// executable's share/facadelab/models, or the source tree's resources/models/roads.onnx.
// Empty when none exists.
std::filesystem::path defaultRoadModel();

// What the net sees: the gray image minus its mean, over its std (at least 1 grey level), so
// an 11-bit pan band stretched to 8 bits and an RGB tile look alike. CV_32F, the size of
// `image`. (A local contrast normalisation — Gaussian σ 10 px — was tried and scored worse on
// the held-out RGB tile: 0.85x raw against 0.80x.)
cv::Mat roadNetInput(const cv::Mat& image);

// P(road centreline) per pixel of `image` (CV_8UC3 BGR or CV_8U gray), CV_32F in [0, 1], the
// same size, from roadNetInput(image). Throws InputError when the model cannot be read or the
// image is larger than the budget (`max_pixels`).
cv::Mat roadProbability(const cv::Mat& image, const std::filesystem::path& model,
                        long long max_pixels = 16'000'000);

// The soft centreline raster the net is trained to predict (and an oracle for diagnosis):
// exp(−d² / 2σ²) with d the distance to the nearest polyline (pixel coordinates), CV_32F.
cv::Mat centrelineProbability(cv::Size size, const std::vector<std::vector<cv::Point2d>>& linesPx,
                              double sigmaPx);

// Bilinear sample of a CV_32F raster at pixel (x, y); `outside` beyond the border.
float sampleBilinear(const cv::Mat& raster, double x, double y, float outside);

}  // namespace fl::aerial
