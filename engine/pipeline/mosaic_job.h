#pragma once
// The `mosaic` job (thesis §4.1): register a sequence to its middle frame with features +
// RANSAC homographies, warp every frame into a padded mosaic, per-channel temporal median,
// per-pixel MAD summed over channels. Same entry point for the CLI and the editor.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"

namespace fl::pipeline {

struct MosaicJobOptions {
  std::string features = "orb";  // feature detector (see engine/mosaic)
  int max_features = 4000;
  double ransac_reproj_px = 3.0;  // RANSAC inlier threshold (px)
  int reference = -1;             // -1: ref = ceil(N/2) (1-based) — §4.1.1
  int max_mosaic_pixels = 40'000'000;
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
};

// Runs the job. Progress stages: "matching", "warping", "median". Throws fl::InputError when
// the sequence cannot be registered (names the frame pair), fl::Cancelled on stop.
MosaicJobResult runMosaicJob(const std::vector<cv::Mat>& frames,
                             const std::vector<std::string>& names,
                             const MosaicJobOptions& options, const JobContext& ctx);

}  // namespace fl::pipeline
