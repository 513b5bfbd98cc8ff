#pragma once
// Replay of Clean's Stage 1 (§4.3 timeline inpainting) after the job: the source-frame map
// building up patch by patch over the median, as an animation the user starts and stops.
// Qt-free: the plan and the frames are plain OpenCV images the Sequence workspace shows as a
// layer.
//
// The clean job returns, beside the source-frame map (which frame each Ω pixel came from), the
// Stage 1 step map (CleanJobResult::stage1_step: the index of the CPT patch that copied each
// pixel, in fill order), so the replay shows both where and when each patch was copied.
#include <vector>

#include <opencv2/core.hpp>

namespace fl::ui {

struct Stage1ReplayPlan {
  cv::Size size;
  cv::Mat step;                   // CV_32S the Stage 1 step of each pixel, -1 not from Stage 1
  std::vector<cv::Rect> patches;  // step k's pixels' bounding box (the copied patch ∩ Ω), in fill order
  int stage1_pixels = 0;          // pixels Stage 1 filled (step >= 0)
  bool empty() const { return patches.empty(); }
};

// `stage1Step` CV_32S (CleanJobResult::stage1_step). An empty plan when it is empty, of another
// type, or Stage 1 filled nothing.
Stage1ReplayPlan makeStage1ReplayPlan(const cv::Mat& stage1Step);

// Frame `step` of the replay (0 .. plan.patches.size()): `background` (CV_8UC3, the median)
// with Ω darkened, and the pixels of the first `step` patches painted from `sourceColours`
// (CV_8UC3, the source-frame map's visualisation). The newest patches are outlined.
cv::Mat renderStage1Replay(const Stage1ReplayPlan& plan, int step, const cv::Mat& background,
                           const cv::Mat& omega, const cv::Mat& sourceColours);

}  // namespace fl::ui
