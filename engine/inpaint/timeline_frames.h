#pragma once
// The stabilised sequence as Stage 1/2 read it (thesis §4.2–4.3): every W_t as a full-mosaic
// 8-bit image (read as floats in [0,1] through unitPixel / rawPatch) with its validity mask, the per-pixel motion likelihood p^t_motion
// (§4.2.1) and the patch motion likelihood p_motion(Ψ^t_p) = fraction of valid patch pixels
// with p^t_motion > τ_motion.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/mosaic/warp.h"

namespace fl::inpaint {

struct MotionOptions {
  double tau_motion = 0.1;  // §4.2.1 per-pixel gate on p^t_motion (empirically 0.1)
  int patch = 11;           // §4.3 Stage 1 patch side for p_motion(Ψ^t_p)
  // Bytes the timelines may take (timelineBytes); 0: defaultMemoryBudget().
  std::int64_t memory_budget = 0;
  void Check() const;
};

struct TimelineFrames {
  cv::Size size;                         // mosaic size
  // CV_8UC3 BGR, 0 outside the footprint: the warped frames' own bytes. Kept as 8 bits (not
  // the floats in [0,1] the stages compute with) because these N full-mosaic images are most of
  // the clean job's memory: 3 instead of 12 bytes a pixel and frame. unitPixel / rawPatch give
  // exactly the floats convertTo(CV_32F, 1/255) would.
  std::vector<cv::Mat> image;
  std::vector<cv::Mat> valid;            // CV_8U 255 where W_t(p) is valid
  std::vector<cv::Mat> pmotion;          // CV_32F p^t_motion(p) = exp(-F_t(p)/mu), 0 if invalid
  std::vector<cv::Mat> patch_motion;     // CV_32F p_motion(Ψ^t_p) for `patch`-sized patches
  std::vector<cv::Mat> patch_valid;      // CV_8U 255 where the whole patch is valid in W_t
  double mu = 0.0;                       // mean foreground energy over all t (§4.2.1)
  int patch = 11;
  double tau_motion = 0.1;
  int frames() const { return static_cast<int>(image.size()); }
};

// Peak bytes prepareTimeline allocates for `frames` frames on a mosaic of `mosaic_size`:
// per frame and mosaic pixel the 8-bit image (3), validity (1), p_motion (4), patch motion (4)
// and validity (1), and the scratch of each of the (at most 2) workers while it runs: three
// grey frames, a float frame, F_t and the patch-motion sums (about 48 bytes a mosaic pixel).
// F_t is kept from the pass that sums mu, in the room p_motion takes afterwards; only the grey
// frames are made again per pass, never held for all frames (8 bytes a pixel and frame more).
double timelineBytes(int frames, cv::Size mosaic_size);

// The float in [0,1] that convertTo(CV_32F, 1/255) gives for an 8-bit value (a table, so the
// stages see bit for bit the values they saw when the timelines were float images).
const float* unitTable();
inline cv::Vec3f unitPixel(const cv::Mat& image8, int y, int x) {
  const float* u = unitTable();
  const uchar* p = image8.ptr<uchar>(y) + 3 * x;
  return {u[p[0]], u[p[1]], u[p[2]]};
}
inline cv::Vec3f unitPixel(const cv::Mat& image8, cv::Point p) { return unitPixel(image8, p.y, p.x); }
// A timeline image (CV_8UC3) as CV_32FC3 in [0,1] (what Stage 2 searches).
cv::Mat unitImage(const cv::Mat& image8);

// Motion energy F_t = |W'_t - W'_{t-1}| ⊗ |W'_{t+1} - W'_t| on grey W' in [0,1] (§4.2.1);
// at the ends of the sequence (or where a neighbour is not valid) the one available difference
// is squared. Throws fl::BudgetError, before allocating, when timelineBytes exceeds the
// options' memory budget. Honours cancellation.
TimelineFrames prepareTimeline(const std::vector<mosaic::WarpedFrame>& warped, cv::Size mosaic_size,
                               const MotionOptions& options, const JobContext& ctx);

// Patch motion likelihood map of one frame for a given patch side (box filter of the gate).
void patchMotion(const cv::Mat& pmotion, const cv::Mat& valid, int patch, double tau,
                 cv::Mat& fraction, cv::Mat& patch_valid);

// Centre of the patch of side `patch` that contains p and lies inside an image of `size`.
cv::Point clampCenter(cv::Point p, int patch, cv::Size size);

// Raw patch (patch x patch x 3 floats in [0,1], row-major BGR) of a CV_32FC3 image or of a
// CV_8UC3 timeline image (through unitTable) centred at c (the patch must lie inside the image).
void rawPatch(const cv::Mat& image32, cv::Point c, int patch, float* out);

}  // namespace fl::inpaint
