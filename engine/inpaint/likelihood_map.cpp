#include "engine/inpaint/likelihood_map.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "engine/core/error.h"

namespace fl::inpaint {

void LikelihoodMapOptions::Check() const {
  require(max_centres >= 1, "max_centres", "must be >= 1");
}

LikelihoodMaps likelihoodMaps(const TimelineFrames& tf, const AppearanceModel& appearance,
                              const LikelihoodMapOptions& options, const JobContext& ctx) {
  options.Check();
  const cv::Size S = tf.size;
  const int N = tf.frames(), P = tf.patch;
  LikelihoodMaps m;
  m.building.create(S, CV_32F);
  m.building.setTo(-1.0f);
  m.app = m.building.clone();
  m.motion = m.building.clone();
  m.frame.create(S, CV_32S);
  m.frame.setTo(-1);
  if (N == 0 || S.area() == 0) return m;
  cv::Mat imaged = cv::Mat::zeros(S, CV_8U);
  for (int t = 0; t < N; ++t) imaged |= tf.valid[t];
  const int imagedPixels = cv::countNonZero(imaged);
  m.stride = std::max(1, static_cast<int>(std::ceil(std::sqrt(double(imagedPixels) / options.max_centres))));
  const int s = m.stride;

  // One grid centre per s x s cell holding an imaged pixel, with its views sorted by p_motion.
  struct Centre {
    cv::Rect cell;
    cv::Point c;                              // patch centre (clamped into the mosaic)
    std::vector<std::pair<float, int>> views;  // (p_motion, t), decreasing
    std::size_t next = 0;
    double bestB = -1.0, bestApp = -1.0, bestMotion = -1.0;
    int best = -1;
  };
  std::vector<Centre> centres;
  for (int y0 = 0; y0 < S.height; y0 += s)
    for (int x0 = 0; x0 < S.width; x0 += s) {
      const cv::Rect cell = cv::Rect(x0, y0, s, s) & cv::Rect(0, 0, S.width, S.height);
      if (cv::countNonZero(imaged(cell)) == 0) continue;
      Centre ce;
      ce.cell = cell;
      ce.c = clampCenter({cell.x + cell.width / 2, cell.y + cell.height / 2}, P, S);
      for (int t = 0; t < N; ++t)
        if (tf.patch_valid[t].at<uchar>(ce.c)) ce.views.push_back({tf.patch_motion[t].at<float>(ce.c), t});
      std::stable_sort(ce.views.begin(), ce.views.end(),
                       [](const auto& a, const auto& b) { return a.first > b.first; });
      centres.push_back(std::move(ce));
    }
  m.centres = static_cast<int>(centres.size());

  // Branch and bound over t, exact because p_app <= 1: a centre's next view (by decreasing
  // p_motion) is evaluated only while its p_motion can still beat the best B. The views of all
  // centres that need one more are evaluated together (one batch per round, the classifier
  // runs its batch in parallel), so there are at most N rounds.
  const int dims = P * P * 3;
  std::vector<int> todo;
  cv::Mat raws;
  std::vector<cv::Point> at;
  std::vector<double> pa;
  for (int round = 0; round < N; ++round) {
    ctx.throwIfCancelled();
    todo.clear();
    for (int i = 0; i < m.centres; ++i) {
      const Centre& ce = centres[i];
      if (ce.next < ce.views.size() && ce.views[ce.next].first > ce.bestB) todo.push_back(i);
    }
    if (todo.empty()) break;
    raws.create(static_cast<int>(todo.size()), dims, CV_32F);
    at.resize(todo.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(todo.size())), [&](const cv::Range& r) {
      for (int k = r.start; k < r.end; ++k) {
        const Centre& ce = centres[todo[k]];
        rawPatch(tf.image[ce.views[ce.next].second], ce.c, P, raws.ptr<float>(k));
        at[k] = ce.c;
      }
    });
    appearance.likelihoods(raws, at, pa);
    m.evaluations += static_cast<int>(todo.size());
    for (std::size_t k = 0; k < todo.size(); ++k) {
      Centre& ce = centres[todo[k]];
      const auto [pm, t] = ce.views[ce.next++];
      const double B = double(pm) * pa[k];
      if (B > ce.bestB) {
        ce.bestB = B;
        ce.bestApp = pa[k];
        ce.bestMotion = pm;
        ce.best = t;
      }
    }
    ctx.setProgress(double(round + 1) / N, "building likelihood");
  }
  for (const Centre& ce : centres) {
    if (ce.best < 0) continue;
    const cv::Mat cellMask = imaged(ce.cell);
    m.building(ce.cell).setTo(float(ce.bestB), cellMask);
    m.app(ce.cell).setTo(float(ce.bestApp), cellMask);
    m.motion(ce.cell).setTo(float(ce.bestMotion), cellMask);
    m.frame(ce.cell).setTo(ce.best, cellMask);
  }
  ctx.setProgress(1.0, "building likelihood");
  return m;
}

cv::Mat likelihoodVisualization(const cv::Mat& p) {
  CV_Assert(p.type() == CV_32F);
  cv::Mat out(p.size(), CV_8UC3);
  for (int y = 0; y < p.rows; ++y) {
    const float* v = p.ptr<float>(y);
    cv::Vec3b* o = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < p.cols; ++x) {
      if (v[x] < 0.0f) {
        o[x] = {0, 0, 0};
        continue;
      }
      // Red -> yellow -> green (BGR).
      const float a = std::min(1.0f, v[x]);
      o[x] = cv::Vec3b(0, cv::saturate_cast<uchar>(510.0f * a), cv::saturate_cast<uchar>(510.0f * (1.0f - a)));
    }
  }
  return out;
}

}  // namespace fl::inpaint
