#pragma once
// The `mosaic` job (thesis §4.1): register a sequence to its middle frame with features +
// RANSAC homographies, warp every frame into a padded mosaic, per-channel temporal median,
// per-pixel MAD summed over channels. Same entry point for the CLI and the editor.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/mosaic/warp.h"

namespace fl::pipeline {

struct MosaicJobOptions {
  std::string features = "orb";  // feature detector: "orb" | "akaze" (see engine/mosaic)
  int max_features = 4000;
  double ransac_reproj_px = 1.0;  // RANSAC inlier threshold (px); matches are sub-pixel
  int reference = -1;             // -1: ref = ceil(N/2) (1-based) — §4.1.1
  int max_mosaic_pixels = 40'000'000;
  std::uint64_t seed = 0;          // RANSAC seed: same input + seed -> same output
  bool refine = true;              // §4.1.1 refinement on warped neighbours
  std::string estimator = "ransac";  // "ransac" (§4.1.1) | "magsac" (OpenCV USAC MAGSAC++)
  std::string threshold = "mean";  // MAD threshold: "mean" (§4.1.2) | "x84"
  int majority_size = 5;           // majority filter window for Omega (§4.1.2)
  bool exposure_compensation = true;  // per-frame per-channel gains before the median (§4.3)
  bool keep_warped = true;         // return the stabilised frames W_t (later stages need them)
  void Check() const;
};

struct FrameRegistration {
  std::string name;
  geom::Homography to_mosaic;  // frame -> mosaic (padded)
  int matches = 0;             // putative matches with the previous frame
  int inliers = 0;             // RANSAC inliers with the previous frame
  double rms_px = 0.0;         // RMS inlier reprojection error
};

struct MosaicJobResult {
  cv::Mat median;        // CV_8UC3 median mosaic
  cv::Mat mad;           // CV_32F MAD summed over channels (0 where no timeline)
  cv::Mat mad_vis;       // CV_8U MAD for display (scaled)
  cv::Mat mask;          // CV_8U, 255 = polluted (target region Omega): MAD > mean MAD,
                         // then morphological majority smoothing (§4.1.2)
  cv::Mat coverage;      // CV_8U/16U: number of frames that imaged each mosaic pixel
  int reference = 0;     // 0-based index of the reference frame: ceil(N/2) - 1 (§4.1.1, 1-based)
  // Mosaic coordinates = reference-frame coordinates + offset (the padding), i.e.
  // to_mosaic(reference) == translation(offset.x, offset.y).
  cv::Point2d offset;
  std::vector<FrameRegistration> frames;
  cv::Size mosaic_size;
  double mad_threshold = 0.0;      // threshold that defined `mask`
  double polluted_fraction = 0.0;  // of imaged pixels
  // Adjacent-pair inlier residual in mosaic px, RMS: chained (before) and after refinement.
  double rms_chained_px = 0.0;
  double rms_refined_px = 0.0;
  std::vector<cv::Vec3d> exposure;          // per frame, BGR gain removed before the median
  std::vector<mosaic::WarpedFrame> warped;  // W_t cropped to their ROIs (if keep_warped)
  // Inlier correspondences of each successive pair (t, t+1), for a later bundle adjustment.
  std::vector<std::vector<cv::Point2f>> pair_points_a, pair_points_b;
};

// Runs the job. Progress stages: "matching", "warping", "median". Throws fl::InputError when
// the sequence cannot be registered (names the frame pair), fl::Cancelled on stop.
MosaicJobResult runMosaicJob(const std::vector<cv::Mat>& frames,
                             const std::vector<std::string>& names,
                             const MosaicJobOptions& options, const JobContext& ctx);

}  // namespace fl::pipeline
