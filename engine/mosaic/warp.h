#pragma once
// Mosaic geometry and stabilised frames W_t (thesis §4.1.1): the mosaic is the union of the
// warped frame footprints in reference-frame coordinates, shifted by an integer offset so that
// every coordinate is positive. Each W_t is stored cropped to its footprint (its ROI in the
// mosaic) with a validity mask, so N frames cost N frame-sized buffers, not N mosaics.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/geometry/homography.h"

namespace fl::mosaic {

struct MosaicGeometry {
  cv::Size size;                              // mosaic size (px)
  cv::Point2d offset;                         // mosaic = reference + offset (integers)
  std::vector<geometry::Homography> to_mosaic;    // frame t -> mosaic = T(offset) H_t,ref
};

// Bounds = union of the frames' footprints (frames are frame_size). Throws fl::InputError when
// a frame maps behind the camera or the mosaic would exceed max_pixels (names the frame whose
// footprint is largest — usually the one whose registration went wrong).
MosaicGeometry mosaicGeometry(const std::vector<geometry::Homography>& to_reference, cv::Size frame_size,
                              const std::vector<std::string>& names, std::int64_t max_pixels);

// A stabilised frame: W_t restricted to `roi` (mosaic coordinates).
struct WarpedFrame {
  cv::Rect roi;   // where image/mask sit in the mosaic
  cv::Mat image;  // roi-sized, same type as the frame (bilinear interpolation)
  cv::Mat mask;   // roi-sized CV_8U, 255 where W_t(p) is valid (eroded 1 px off the border)
  // Full-mosaic copies (zero / 0 outside the footprint), for display and later stages.
  cv::Mat fullImage(cv::Size mosaic_size) const;
  cv::Mat fullMask(cv::Size mosaic_size) const;
};

// Warps `frame` by H (frame -> mosaic) with bilinear interpolation. The validity mask is the
// warped all-255 image where fully inside (no blend with the black border), eroded by 1 px.
WarpedFrame warpFrame(const cv::Mat& frame, const geometry::Homography& to_mosaic, cv::Size mosaic_size);

// Exposure of each stabilised frame, per channel (the photometric model of §4.3: one
// multiplicative gain per channel). Adjacent frames' relative gain is the median ratio over
// their common valid pixels (robust to occluders in the overlap), chained to the reference and
// normalised to a geometric mean of 1, so the median mosaic keeps the sequence's average
// exposure. Implausible ratios (outside [0.5, 2]) are treated as 1.
std::vector<cv::Vec3d> estimateExposure(const std::vector<WarpedFrame>& frames, int reference);

// The same gains estimated against the consensus instead of the neighbour (§4.3's model, made
// robust for real walks): start from the chained estimate, then `iterations` times take the
// per-channel median over the frames at a grid of mosaic pixels (every `stride` px, values
// divided by the current gains) and set each frame's gain to its median ratio to that
// consensus over its valid grid pixels (dark / saturated values skipped). A frame's gain then
// does not inherit its neighbours' errors along a long chain (drift over 25 frames), and an
// occluder, a minority of the timeline, does not pull the consensus. Normalised to a geometric
// mean of 1; implausible gains (outside [0.5, 2]) stay at the chained value.
std::vector<cv::Vec3d> estimateExposureToMedian(const std::vector<WarpedFrame>& frames, int reference,
                                                cv::Size mosaic_size, int stride = 4,
                                                int iterations = 2);

// Divides W_t by its exposure (8-bit, saturating), compensating the gains before the median.
void compensateExposure(WarpedFrame& frame, const cv::Vec3d& exposure);

}  // namespace fl::mosaic
