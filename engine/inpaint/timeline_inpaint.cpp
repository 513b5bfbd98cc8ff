#include "engine/inpaint/timeline_inpaint.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/inpaint/cpt.h"

namespace fl::inpaint {

void Stage1Options::Check() const {
  require(T_motion > 0.0 && T_motion <= 1.0, "T_motion", "must be in (0, 1]");
  require(gain_min > 0.0 && gain_min <= 1.0 && gain_max >= 1.0, "gain_min",
          "gain range must contain 1 and be positive");
  require(min_overlap >= 1, "min_overlap", "must be >= 1");
  require(gain_inlier > 0.0, "gain_inlier", "must be > 0");
  require(preview_ms > 0.0, "preview_ms", "must be > 0");
  require(tau_app >= 0.0 && tau_app < 1.0, "tau_app", "must be in [0, 1)");
}

std::string fillCounts(const std::string& stage, int filled, int left) {
  return stage + ": " + std::to_string(filled) + " filled, " + std::to_string(std::max(0, left)) +
         " left";
}

Stage1Result timelineInpaint(const TimelineFrames& tf, const cv::Mat& median, const cv::Mat& omega,
                             const AppearanceModel& appearance, const Stage1Options& o,
                             const JobContext& ctx) {
  o.Check();
  const cv::Size S = tf.size;
  if (median.size() != S || omega.size() != S)
    throw InputError("omega", "mask and median must be the mosaic size");
  const int N = tf.frames(), P = tf.patch, R = P / 2;
  Stage1Result res;
  cv::Mat imaged = cv::Mat::zeros(S, CV_8U);
  for (int t = 0; t < N; ++t) imaged |= tf.valid[t];
  cv::Mat target = (omega != 0) & imaged;
  cv::Mat known = imaged & ~target;
  cv::Mat conf;
  known.convertTo(conf, CV_32F, 1.0 / 255.0);
  median.convertTo(res.image32, CV_32FC3, 1.0 / 255.0);
  res.source.create(S, CV_32S);
  res.source.setTo(kSourceNotImaged);
  res.source.setTo(kSourceMedian, known);
  res.source.setTo(kSourceUnfilled, target);
  res.fill_step.create(S, CV_32S);
  res.fill_step.setTo(-1);
  res.target_pixels = cv::countNonZero(target);

  CptFront front(target, known, conf, res.image32, P);
  const bool gate = o.colour.valid && o.tau_app > 0.0;
  std::unordered_map<long long, double> cache;  // p_app(Ψ^t_p) by (t, centre)
  std::vector<float> raw(static_cast<std::size_t>(P * P * 3));
  auto cacheKey = [&](int t, cv::Point c) {
    return (static_cast<long long>(t) * S.height + c.y) * S.width + c.x;
  };
  // p_app of frame t's patch at c, from the cache or evaluated once (and counted).
  auto cachedPApp = [&](int t, cv::Point c) {
    const long long key = cacheKey(t, c);
    auto it = cache.find(key);
    if (it == cache.end()) {
      rawPatch(tf.image[t], c, P, raw.data());
      it = cache.emplace(key, appearance.likelihood(raw.data(), c)).first;
      ++res.likelihood_evaluations;
    }
    return it->second;
  };
  std::vector<std::pair<double, int>> order;  // (p_motion, t) of the admissible views
  std::vector<std::pair<cv::Vec3f, cv::Vec3f>> ov;  // (M, W) on the overlap, for λ
  std::vector<float> ratio;
  std::vector<int> batchT;
  std::vector<cv::Point> batchC;
  std::vector<double> batchP;
  cv::Mat batchRaw;
  // Whether frame t could give pixel (x, y) to a copy, target aside: valid, p_motion > τ_motion
  // and past the colour gate — the copy loop's own tests, which do not change during Stage 1.
  // Filled lazily (0 unknown, 1 no, 2 yes): one byte per mosaic pixel of each frame touched.
  std::vector<cv::Mat> copyGate(static_cast<std::size_t>(N));
  auto givesPixel = [&](int t, int x, int y) {
    cv::Mat& g = copyGate[static_cast<std::size_t>(t)];
    if (g.empty()) g = cv::Mat::zeros(S, CV_8U);
    uchar& v = g.at<uchar>(y, x);
    if (!v) {
      const bool ok = tf.valid[t].at<uchar>(y, x) && tf.pmotion[t].at<float>(y, x) > tf.tau_motion &&
                      !(gate && o.colour.building(unitPixel(tf.image[t], y, x)) < o.tau_app);
      v = ok ? 2 : 1;
    }
    return v == 2;
  };
  // Could view t copy anything into the patch at c (some target pixel it gives)?
  auto canCopy = [&](int t, cv::Point c) {
    for (int y = c.y - R; y <= c.y + R; ++y)
      for (int x = c.x - R; x <= c.x + R; ++x)
        if (front.target().at<uchar>(y, x) && givesPixel(t, x, y)) return true;
    return false;
  };
  auto last = std::chrono::steady_clock::now();
  cv::Point p;
  while (front.pop(p)) {
    ctx.throwIfCancelled();
    // Ψ*_p = argmax_t B over timeline patches passing T_motion and the classifier (T_app).
    // Beyond the thesis: when no timeline patch centred on p passes, patches shifted by half
    // a radius (still containing p) are tried before p is left to Stage 2 — a moving edge
    // next to p then no longer vetoes every view of p.
    // Then (this session) patches with p on their border, shifted by a whole radius: a pixel
    // seen in only one or two frames next to an occluder's moving edge (the parked car of the
    // synthetic sequences) has a view whose patch lies on the facade side of the edge; the
    // per-pixel τ_motion gate still keeps the occluder's own pixels out of the copy.
    int best = -1;
    bool nothing_to_copy = false;
    cv::Point c;
    const int h = std::max(1, R / 2);
    const cv::Point shifts[13] = {{0, 0},  {-h, -h}, {h, -h}, {-h, h}, {h, h},  {-R, 0}, {R, 0},
                                  {0, -R}, {0, R},   {-R, -R}, {R, -R}, {-R, R}, {R, R}};
    for (const cv::Point& sh : shifts) {
      c = clampCenter(p + sh, P, S);
      // Branch and bound, exact because p_app <= 1: visit views by decreasing p_motion and
      // stop once p_motion cannot beat the best B (saves most classifier evaluations).
      order.clear();
      for (int t = 0; t < N; ++t) {
        if (!tf.patch_valid[t].at<uchar>(c)) continue;
        const double pm = tf.patch_motion[t].at<float>(c);
        if (pm >= o.T_motion) order.push_back({pm, t});
      }
      std::stable_sort(order.begin(), order.end(),
                       [](const auto& a, const auto& b) { return a.first > b.first; });
      // Exact shortcut (this session): when no admissible view could copy a single pixel of
      // this patch, which passing view wins does not matter — any of them ends the shift
      // search with nothing copied and p rejected — so stop at the first view that passes
      // instead of scoring them all. Half the pops at 1280x720 are such patches (next to the
      // colour-gated occluders); the image, the fill order and every copy are unchanged.
      bool any_copy = false;
      for (const auto& [pm, t] : order)
        if (canCopy(t, c)) { any_copy = true; break; }
      if (!any_copy) {
        for (const auto& [pm, t] : order)
          if (appearance.decision(cachedPApp(t, c))) { best = t; break; }
        if (best >= 0) { nothing_to_copy = true; break; }
        continue;
      }
      // The admissible views' p_app in one classifier batch (both cores, one call) rather than
      // one by one: p_motion(Ψ) is 1 for most views of facade, so the bound below rarely
      // prunes one anyway (same values as likelihood(): the result is unchanged).
      batchT.clear();
      for (const auto& [pm, t] : order)
        if (!cache.count(cacheKey(t, c))) batchT.push_back(t);
      if (batchT.size() > 1) {
        batchRaw.create(int(batchT.size()), P * P * 3, CV_32F);
        batchC.assign(batchT.size(), c);
        for (std::size_t i = 0; i < batchT.size(); ++i) rawPatch(tf.image[batchT[i]], c, P, batchRaw.ptr<float>(int(i)));
        appearance.likelihoods(batchRaw, batchC, batchP);
        for (std::size_t i = 0; i < batchT.size(); ++i)
          cache.emplace(cacheKey(batchT[i], c), batchP[i]);
        res.likelihood_evaluations += int(batchT.size());
      }
      double bestB = -1.0;
      for (const auto& [pm, t] : order) {
        if (pm <= bestB) break;
        const double pa = cachedPApp(t, c);
        if (!appearance.decision(pa)) continue;
        if (pm * pa > bestB) { bestB = pm * pa; best = t; }
      }
      if (best >= 0) break;
    }
    if (best < 0) {
      front.reject(p);
      continue;
    }
    const cv::Mat& W = tf.image[best];
    const cv::Mat& V = tf.valid[best];
    const cv::Mat& PM = tf.pmotion[best];
    // λ_k: least squares M ≈ λ W over known, valid, low-motion overlap pixels (§4.3), made
    // robust (beyond the thesis): the overlap of a distant tree's patch often shows the tree in
    // W and the facade in M, and a plain fit then tints the copy (grey / green = magenta), a
    // tint the next patches inherit through their own overlap — the bluish smears in the
    // sample's tree region. So: start from the per-channel median ratio, fit only the pixels
    // it explains, and keep λ = 1 (the frames are already exposure-compensated globally by
    // the mosaic job) when too few agree.
    double lambda[3] = {1, 1, 1};
    ov.clear();
    for (int y = c.y - R; y <= c.y + R && !nothing_to_copy; ++y)
      for (int x = c.x - R; x <= c.x + R; ++x) {
        if (front.target().at<uchar>(y, x) || !imaged.at<uchar>(y, x)) continue;
        if (!V.at<uchar>(y, x) || PM.at<float>(y, x) <= tf.tau_motion) continue;
        const cv::Vec3f w = unitPixel(W, y, x);
        if (gate && o.colour.building(w) < o.tau_app) continue;
        ov.push_back({res.image32.at<cv::Vec3f>(y, x), w});
      }
    if (static_cast<int>(ov.size()) >= o.min_overlap) {
      double l0[3];
      for (int k = 0; k < 3; ++k) {
        ratio.clear();
        for (const auto& [m, w] : ov)
          if (w[k] > 0.02f) ratio.push_back(m[k] / w[k]);
        if (ratio.size() < std::size_t(o.min_overlap)) { l0[k] = 1.0; continue; }
        auto mid = ratio.begin() + std::ptrdiff_t(ratio.size() / 2);
        std::nth_element(ratio.begin(), mid, ratio.end());
        l0[k] = std::clamp(double(*mid), o.gain_min, o.gain_max);
      }
      double num[3] = {0, 0, 0}, den[3] = {0, 0, 0};
      int inliers = 0;
      for (const auto& [m, w] : ov) {
        double e = 0.0;
        for (int k = 0; k < 3; ++k) e = std::max(e, std::abs(m[k] - l0[k] * w[k]));
        if (e > o.gain_inlier) continue;
        for (int k = 0; k < 3; ++k) { num[k] += double(m[k]) * w[k]; den[k] += double(w[k]) * w[k]; }
        ++inliers;
      }
      if (inliers >= o.min_overlap)
        for (int k = 0; k < 3; ++k)
          if (den[k] > 1e-9) lambda[k] = std::clamp(num[k] / den[k], o.gain_min, o.gain_max);
    }
    // Copy Ψ*_p ∩ Ω, pixel by pixel gated by τ_motion (thin foreground stays out).
    int copied = 0;
    for (int y = c.y - R; y <= c.y + R; ++y)
      for (int x = c.x - R; x <= c.x + R; ++x) {
        if (!front.target().at<uchar>(y, x) || !V.at<uchar>(y, x)) continue;
        const float pmx = PM.at<float>(y, x);
        if (pmx <= tf.tau_motion) continue;
        const cv::Vec3f w = unitPixel(W, y, x);
        if (gate && o.colour.building(w) < o.tau_app) {
          ++res.app_gated;
          continue;
        }
        res.image32.at<cv::Vec3f>(y, x) =
            cv::Vec3f(float(std::min(1.0, lambda[0] * w[0])), float(std::min(1.0, lambda[1] * w[1])),
                      float(std::min(1.0, lambda[2] * w[2])));
        res.source.at<int>(y, x) = best;
        res.fill_step.at<int>(y, x) = res.patches;
        front.markFilled({x, y}, pmx);
        ++copied;
      }
    res.filled_pixels += copied;
    if (copied > 0) ++res.patches;
    if (front.target().at<uchar>(p)) front.reject(p);  // p itself failed the pixel gate
    // Nothing copied: no priority changed (a rejected p is skipped at pop), so no refresh.
    // At 30x1280x720 most patches near the colour-gated occluders copy nothing, and their
    // refreshes (every front pixel of the area pushed again) were a third of Stage 1.
    if (copied > 0) front.refresh(cv::Rect(c.x - R, c.y - R, P, P));
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double, std::milli>(now - last).count() >= o.preview_ms) {
      last = now;
      ctx.setProgress(res.target_pixels ? double(res.filled_pixels) / res.target_pixels : 1.0,
                      "stage 1");
      cv::Mat prev;
      res.image32.convertTo(prev, CV_8UC3, 255.0);
      // Live counts for the editor: pixels filled so far and Ω pixels still open.
      ctx.publishPreview(prev, fillCounts("stage 1", res.filled_pixels,
                                          res.target_pixels - res.filled_pixels));
    }
  }
  res.rejected = front.rejected();
  res.remaining = front.target().clone();
  res.confidence = front.confidence().clone();
  res.image32.convertTo(res.image, CV_8UC3, 255.0);
  ctx.setProgress(1.0, "stage 1");
  return res;
}

}  // namespace fl::inpaint
