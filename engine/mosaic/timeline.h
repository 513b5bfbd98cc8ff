#pragma once
// Timelines, temporal median and MAD (thesis §4.1.2). The timeline T(p) of a mosaic pixel is
// the set of valid stabilised values {W_t(p)}; M_med(p) is its per-channel median and
// MAD(p) = sum over channels of median_t |W_t(p) - M_med(p)|.
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/mosaic/warp.h"

namespace fl::mosaic {

// Statistics of one timeline (values 8-bit, 1..4 channels).
struct TimelineStats {
  int count = 0;                 // |T(p)|
  cv::Vec4f median{0, 0, 0, 0};  // per channel; mean of the two middle values for even counts
  cv::Vec4f mad{0, 0, 0, 0};     // per channel median absolute deviation
  float mad_sum = 0.0f;          // MAD summed over channels (the scalar of §4.1.2)
};

// Median (mean of the two middle values for even n) of v[0..n); reorders v. n >= 1.
float medianInPlace(float* v, int n);

// Stats of a timeline given as `n` pixels of `channels` interleaved 8-bit values. `scratch`
// must hold >= n floats. No allocation: this is the per-pixel kernel of medianMadMosaic.
TimelineStats timelineStats(const unsigned char* values, int n, int channels, float* scratch);
// Convenience overload for tests and tools.
TimelineStats timelineStats(const std::vector<cv::Vec3b>& timeline);

struct MedianMad {
  cv::Mat median;    // CV_8UC(channels): rounded per-channel median; 0 where |T(p)| = 0
  cv::Mat mad;       // CV_32F MAD summed over channels; 0 where |T(p)| = 0
  cv::Mat coverage;  // |T(p)|: CV_8U for up to 255 frames, else CV_16U
};

// Median and MAD mosaics over all pixels, processed in parallel row bands (cv::parallel_for_).
// Reports progress in `ctx` (stage "median"), publishes the partial median as a preview about
// twice a second, and stops within a band when cancelled (throws fl::Cancelled).
MedianMad medianMadMosaic(const std::vector<WarpedFrame>& frames, cv::Size mosaic_size,
                          const JobContext& ctx);

// The MAD with a tolerance for misregistration and parallax of `radius` px: each value's
// deviation is its distance to the range the median takes within radius px, per channel
// (0 inside [min, max] of the median's (2r+1)^2 neighbourhood), then the median over the
// timeline, summed over channels. A window edge shifted by a pixel or two between frames (a
// slight misregistration or an ornament standing out of the wall, §4.1.2) then has a small
// MAD; an occluder, whose colour is nowhere near, keeps its MAD. radius 0: the plain MAD.
// Same layout as MedianMad::mad; `median` and `coverage` from medianMadMosaic.
cv::Mat tolerantMad(const std::vector<WarpedFrame>& frames, const cv::Mat& median, const cv::Mat& coverage,
                    int radius, const JobContext& ctx);

}  // namespace fl::mosaic
