#include "ui/workspaces/stage1_replay.h"

#include <algorithm>
#include <numeric>

#include <opencv2/imgproc.hpp>

namespace fl::ui {

Stage1ReplayPlan makeStage1ReplayPlan(const cv::Mat& source, const cv::Mat& omega, int patch) {
  Stage1ReplayPlan plan;
  if (source.empty() || omega.empty() || source.size() != omega.size() || source.type() != CV_32S ||
      omega.type() != CV_8U || patch < 1)
    return plan;
  plan.size = source.size();
  // Distance of every Ω pixel to the nearest known (non-Ω) pixel: the front starts at 1.
  cv::Mat dist;
  cv::distanceTransform(omega, dist, cv::DIST_L2, 3);
  struct Cell {
    cv::Rect rect;
    double depth;
  };
  std::vector<Cell> cells;
  for (int y0 = 0; y0 < source.rows; y0 += patch)
    for (int x0 = 0; x0 < source.cols; x0 += patch) {
      const cv::Rect r = cv::Rect(x0, y0, patch, patch) & cv::Rect(0, 0, source.cols, source.rows);
      double sum = 0;
      int n = 0;
      for (int y = r.y; y < r.br().y; ++y) {
        const int* s = source.ptr<int>(y);
        const float* d = dist.ptr<float>(y);
        for (int x = r.x; x < r.br().x; ++x)
          if (s[x] >= 0) {
            sum += d[x];
            ++n;
          }
      }
      if (n == 0) continue;
      plan.stage1_pixels += n;
      cells.push_back({r, sum / n});
    }
  // Shallow cells first; ties in reading order (stable), so the replay is deterministic.
  std::stable_sort(cells.begin(), cells.end(), [](const Cell& a, const Cell& b) { return a.depth < b.depth; });
  plan.patches.reserve(cells.size());
  for (const auto& c : cells) plan.patches.push_back(c.rect);
  return plan;
}

cv::Mat renderStage1Replay(const Stage1ReplayPlan& plan, int step, const cv::Mat& background, const cv::Mat& omega,
                           const cv::Mat& source, const cv::Mat& sourceColours) {
  if (plan.empty() || background.size() != plan.size || omega.size() != plan.size || source.size() != plan.size ||
      sourceColours.size() != plan.size || background.type() != CV_8UC3 || sourceColours.type() != CV_8UC3)
    return {};
  cv::Mat out = background.clone();
  // Ω still to fill: darkened, so the growing map stands out.
  for (int y = 0; y < out.rows; ++y) {
    const uchar* m = omega.ptr<uchar>(y);
    auto* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x)
      if (m[x]) o[x] = cv::Vec3b(o[x][0] / 4, o[x][1] / 4, o[x][2] / 4);
  }
  const int n = std::clamp(step, 0, static_cast<int>(plan.patches.size()));
  for (int k = 0; k < n; ++k) {
    const cv::Rect& r = plan.patches[static_cast<std::size_t>(k)];
    for (int y = r.y; y < r.br().y; ++y) {
      const int* s = source.ptr<int>(y);
      const auto* c = sourceColours.ptr<cv::Vec3b>(y);
      auto* o = out.ptr<cv::Vec3b>(y);
      for (int x = r.x; x < r.br().x; ++x)
        if (s[x] >= 0) o[x] = c[x];
    }
  }
  // The front: the last few patches outlined in white.
  const int recent = std::max(1, static_cast<int>(plan.patches.size()) / 40);
  for (int k = std::max(0, n - recent); k < n; ++k)
    cv::rectangle(out, plan.patches[static_cast<std::size_t>(k)], cv::Scalar(255, 255, 255), 1);
  return out;
}

}  // namespace fl::ui
