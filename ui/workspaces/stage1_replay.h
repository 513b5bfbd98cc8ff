#pragma once
// Replay of Clean's Stage 1 (§4.3 timeline inpainting) after the job: the source-frame map
// building up patch by patch over the median, as an animation the user starts and stops.
// Qt-free: the plan and the frames are plain OpenCV images the Sequence workspace shows as a
// layer.
//
// The clean job returns the source-frame map (which frame each Ω pixel came from) but not the
// order its patches were copied in. The replay therefore orders the filled patches as the fill
// front moves: from Ω's edge inward (distance of a patch's pixels to the known region, the
// onion-peel order a priority-driven front follows on average). It shows *where* each patch
// came from exactly, and *when* only approximately; the UI says so.
#include <vector>

#include <opencv2/core.hpp>

namespace fl::ui {

struct Stage1ReplayPlan {
  cv::Size size;
  std::vector<cv::Rect> patches;  // filled cells, in replay order (clipped to the image)
  int stage1_pixels = 0;          // pixels Stage 1 filled (source >= 0)
  bool empty() const { return patches.empty(); }
};

// `source` CV_32S (CleanJobResult::source_frame: frame index >= 0 for Stage 1), `omega` CV_8U
// (255 = target), `patch` the Stage 1 patch side (§4.3, CleanJobOptions::patch). An empty plan
// when the sizes disagree or Stage 1 filled nothing.
Stage1ReplayPlan makeStage1ReplayPlan(const cv::Mat& source, const cv::Mat& omega, int patch);

// Frame `step` of the replay (0 .. plan.patches.size()): `background` (CV_8UC3, the median)
// with Ω darkened, and the first `step` patches painted from `sourceColours` (CV_8UC3, the
// source-frame map's visualisation) where Stage 1 filled them. The newest patches are outlined.
cv::Mat renderStage1Replay(const Stage1ReplayPlan& plan, int step, const cv::Mat& background,
                           const cv::Mat& omega, const cv::Mat& source, const cv::Mat& sourceColours);

}  // namespace fl::ui
