#include "ui/workspaces/stage1_replay.h"

#include <algorithm>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace fl::ui {

Stage1ReplayPlan makeStage1ReplayPlan(const cv::Mat& stage1Step) {
  Stage1ReplayPlan plan;
  if (stage1Step.empty() || stage1Step.type() != CV_32S) return plan;
  double lo = 0, hi = -1;
  cv::minMaxLoc(stage1Step, &lo, &hi);
  if (hi < 0) return plan;
  plan.size = stage1Step.size();
  plan.step = stage1Step;
  // One pass: each step's bounding box. Steps are dense 0..hi (a step is counted only when its
  // patch copied something), so the vector is sized by the job's own patch count.
  std::vector<cv::Rect> boxes(static_cast<std::size_t>(hi) + 1);
  for (int y = 0; y < stage1Step.rows; ++y) {
    const int* s = stage1Step.ptr<int>(y);
    for (int x = 0; x < stage1Step.cols; ++x) {
      if (s[x] < 0) continue;
      ++plan.stage1_pixels;
      cv::Rect& r = boxes[static_cast<std::size_t>(s[x])];
      r = r.empty() ? cv::Rect(x, y, 1, 1) : (r | cv::Rect(x, y, 1, 1));
    }
  }
  // Index k stays step k; a step whose pixels a later re-run took back (an edited Ω) is empty.
  plan.patches = std::move(boxes);
  return plan;
}

cv::Mat renderStage1Replay(const Stage1ReplayPlan& plan, int step, const cv::Mat& background, const cv::Mat& omega,
                           const cv::Mat& sourceColours) {
  if (plan.empty() || background.size() != plan.size || omega.size() != plan.size ||
      sourceColours.size() != plan.size || background.type() != CV_8UC3 || sourceColours.type() != CV_8UC3)
    return {};
  const int n = std::clamp(step, 0, static_cast<int>(plan.patches.size()));
  cv::Mat out = background.clone();
  for (int y = 0; y < out.rows; ++y) {
    const uchar* m = omega.ptr<uchar>(y);
    const int* s = plan.step.ptr<int>(y);
    const auto* c = sourceColours.ptr<cv::Vec3b>(y);
    auto* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (s[x] >= 0 && s[x] < n)
        o[x] = c[x];  // copied by one of the first n patches
      else if (m[x])
        o[x] = cv::Vec3b(o[x][0] / 4, o[x][1] / 4, o[x][2] / 4);  // Ω still to fill: darkened
    }
  }
  // The front: the last few patches outlined in white.
  const int recent = std::max(1, static_cast<int>(plan.patches.size()) / 40);
  for (int k = std::max(0, n - recent); k < n; ++k)
    if (!plan.patches[static_cast<std::size_t>(k)].empty())
      cv::rectangle(out, plan.patches[static_cast<std::size_t>(k)], cv::Scalar(255, 255, 255), 1);
  return out;
}

}  // namespace fl::ui
