#pragma once
// Polluted region Ω (thesis §4.1.2): MAD outliers — MAD above a threshold (the mean MAD, since
// MADs are roughly exponential; or the X-84 rule) — smoothed by a morphological majority
// operation. 255 = polluted (to be inpainted), 0 = source region Φ or not imaged.
#include <string>

#include <opencv2/core.hpp>

namespace fl::mosaic {

enum class MadThreshold {
  Mean,  // §4.1.2: mean MAD over imaged pixels
  X84,   // X-84 rejection rule: median(MAD) + k * MAD-of-MADs, k = 5.2 (~3.5 sigma)
};

MadThreshold parseMadThreshold(const std::string& name);  // "mean" | "x84"
std::string toString(MadThreshold t);

struct PollutionOptions {
  MadThreshold threshold = MadThreshold::Mean;  // §4.1.2
  double x84_k = 5.2;                           // X-84 [51]
  double threshold_scale = 1.0;                 // multiplies the threshold (user tuning)
  int majority_size = 5;                        // odd window of the majority filter
  void Check() const;
};

// The MAD threshold over pixels with a non-empty timeline (coverage > 0).
double madThreshold(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options);

// Majority filter of a binary (0 / non-zero) CV_8U mask: a pixel is set iff more than half of
// its size x size window is set (outside the image counts as unset). Returns 0/255.
cv::Mat majorityFilter(const cv::Mat& binary, int size);

struct Pollution {
  cv::Mat mask;           // CV_8U 0/255
  double threshold = 0;   // MAD threshold used
  double polluted_fraction = 0;  // of imaged pixels
};

Pollution pollutionMask(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options);

// An absolute part of the threshold: what a registered, unpolluted timeline shows. With the
// mean rule alone (§4.1.2) about e^-1 of the pixels of any roughly exponential MAD are flagged,
// whatever the registration; light changes and sub-pixel misregistration raise every MAD, most
// at edges (a shift of d px changes a value by about d x its gradient). The floor per pixel is
//   noise_k * m0 + shift_px * G(p),
// m0 the median MAD of the flattest quarter of the imaged pixels (noise and light only), G the
// median mosaic's gradient (grey levels per px, summed over channels, its 3x3 maximum).
struct PollutionFloor {
  cv::Mat floor;        // CV_32F
  double noise = 0.0;   // m0
};
PollutionFloor pollutionFloor(const cv::Mat& median, const cv::Mat& mad, const cv::Mat& coverage,
                              double noise_k, double shift_px);

// The mask with the threshold max(rule, floor(p)) per pixel (the floor as pollutionFloor).
Pollution pollutionMask(const cv::Mat& mad, const cv::Mat& coverage, const PollutionOptions& options,
                        const cv::Mat& floor);

// 8-bit display of MAD: linear, 0 -> 0 and 2 x threshold (or the largest MAD, if smaller
// than that but positive) -> 255, so the threshold sits at mid-gray.
cv::Mat madVisualization(const cv::Mat& mad, double threshold);

}  // namespace fl::mosaic
