#include "engine/inpaint/spatial_inpaint.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/inpaint/cpt.h"
#include "engine/inpaint/timeline_inpaint.h"

namespace fl::inpaint {

void Stage2Options::Check() const {
  require(patch >= 3 && patch % 2 == 1 && patch <= 101, "patch", "must be odd in [3, 101]");
  require(band >= -1, "band", "must be -1 (patch/2) or >= 0");
  require(max_frames >= 0, "max_frames", "must be >= 0");
  require(T_motion > 0.0 && T_motion <= 1.0, "T_motion", "must be in (0, 1]");
  require(blend_iterations >= 0, "blend_iterations", "must be >= 0");
  require(preview_ms > 0.0, "preview_ms", "must be > 0");
}

namespace {

struct Candidate {
  const cv::Mat* image;  // CV_32FC3
  cv::Mat centres;       // CV_8U: 255 where the whole patch is a usable exemplar
};

// Best masked SSD over the centres of `cand` inside `band` (a rect of centres).
void searchBand(const Candidate& cand, const cv::Rect& band, const cv::Mat& tpl, const cv::Mat& mask3,
                int P, ExemplarSearch method, double& best, cv::Point& bestQ, int& bestI, int index) {
  const int R = P / 2;
  const cv::Rect img(0, 0, cand.image->cols, cand.image->rows);
  const cv::Rect centres = band & cv::Rect(R, R, img.width - 2 * R, img.height - 2 * R);
  if (centres.width <= 0 || centres.height <= 0) return;
  if (cv::countNonZero(cand.centres(centres)) == 0) return;
  const cv::Rect pix(centres.x - R, centres.y - R, centres.width + 2 * R, centres.height + 2 * R);
  if (method == ExemplarSearch::Correlation) {
    cv::Mat res;
    cv::matchTemplate((*cand.image)(pix), tpl, res, cv::TM_SQDIFF, mask3);
    for (int y = 0; y < res.rows; ++y) {
      const float* rr = res.ptr<float>(y);
      const uchar* ok = cand.centres.ptr<uchar>(centres.y + y) + centres.x;
      for (int x = 0; x < res.cols; ++x)
        if (ok[x] && rr[x] < best) { best = rr[x]; bestQ = {centres.x + x, centres.y + y}; bestI = index; }
    }
  } else if (method == ExemplarSearch::CoarseToFine) {
    // Coarse pass: centres and template pixels on a stride-2 grid; keep the best K.
    constexpr int K = 6;
    std::array<std::pair<double, cv::Point>, K> top;
    top.fill({std::numeric_limits<double>::infinity(), cv::Point(-1, -1)});
    for (int cy = centres.y; cy < centres.y + centres.height; cy += 2)
      for (int cx = centres.x; cx < centres.x + centres.width; cx += 2) {
        if (!cand.centres.at<uchar>(cy, cx)) continue;
        const double bound = top[K - 1].first;
        double d = 0.0;
        for (int y = 0; y < P && d < bound; y += 2) {
          const float* a = tpl.ptr<float>(y);
          const float* m = mask3.ptr<float>(y);
          const float* b = cand.image->ptr<float>(cy - R + y) + 3 * (cx - R);
          for (int i = 0; i < 3 * P; i += 6)
            for (int k = 0; k < 3; ++k) {
              const float e = a[i + k] - b[i + k];
              d += m[i + k] * e * e;
            }
        }
        if (d < bound) {
          int j = K - 1;
          while (j > 0 && top[j - 1].first > d) { top[j] = top[j - 1]; --j; }
          top[j] = {d, cv::Point(cx, cy)};
        }
      }
    for (const auto& [score, pt] : top) {
      if (pt.x < 0) continue;
      for (int cy = std::max(centres.y, pt.y - 1); cy <= std::min(centres.y + centres.height - 1, pt.y + 1); ++cy)
        for (int cx = std::max(centres.x, pt.x - 1); cx <= std::min(centres.x + centres.width - 1, pt.x + 1); ++cx) {
          if (!cand.centres.at<uchar>(cy, cx)) continue;
          double d = 0.0;
          for (int y = 0; y < P && d < best; ++y) {
            const float* a = tpl.ptr<float>(y);
            const float* m = mask3.ptr<float>(y);
            const float* b = cand.image->ptr<float>(cy - R + y) + 3 * (cx - R);
            for (int i = 0; i < 3 * P; ++i) {
              const float e = a[i] - b[i];
              d += m[i] * e * e;
            }
          }
          if (d < best) { best = d; bestQ = {cx, cy}; bestI = index; }
        }
    }
  } else {
    for (int cy = centres.y; cy < centres.y + centres.height; ++cy)
      for (int cx = centres.x; cx < centres.x + centres.width; ++cx) {
        if (!cand.centres.at<uchar>(cy, cx)) continue;
        double d = 0.0;
        for (int y = 0; y < P && d < best; ++y) {
          const float* a = tpl.ptr<float>(y);
          const float* m = mask3.ptr<float>(y);
          const float* b = cand.image->ptr<float>(cy - R + y) + 3 * (cx - R);
          for (int i = 0; i < 3 * P; ++i) {
            const float e = a[i] - b[i];
            d += m[i] * e * e;
          }
        }
        if (d < best) { best = d; bestQ = {cx, cy}; bestI = index; }
      }
  }
}

}  // namespace

void blendSeams(cv::Mat& image, const cv::Mat& region, const cv::Mat& patch_id, int iterations) {
  std::vector<cv::Point> pts;
  cv::findNonZero(region, pts);
  if (pts.empty() || iterations <= 0) return;
  const cv::Mat guide = image.clone();  // the pasted values define the guidance gradients
  const int W = image.cols, H = image.rows;
  const double omega = 1.9;  // SOR
  for (int it = 0; it < iterations; ++it) {
    for (const cv::Point& p : pts) {
      cv::Vec3d acc(0, 0, 0);
      int n = 0;
      const int pid = patch_id.at<int>(p);
      const cv::Point nb[4] = {{p.x - 1, p.y}, {p.x + 1, p.y}, {p.x, p.y - 1}, {p.x, p.y + 1}};
      for (const cv::Point& q : nb) {
        if (q.x < 0 || q.y < 0 || q.x >= W || q.y >= H) continue;
        cv::Vec3d v = cv::Vec3d(image.at<cv::Vec3f>(q));
        const bool inR = region.at<uchar>(q) != 0;
        if (inR && patch_id.at<int>(q) == pid)
          v += cv::Vec3d(guide.at<cv::Vec3f>(p)) - cv::Vec3d(guide.at<cv::Vec3f>(q));
        acc += v;
        ++n;
      }
      if (n == 0) continue;
      const cv::Vec3d old(image.at<cv::Vec3f>(p));
      const cv::Vec3d gs = acc * (1.0 / n);
      const cv::Vec3d nv = old + omega * (gs - old);
      image.at<cv::Vec3f>(p) = cv::Vec3f(float(std::clamp(nv[0], 0.0, 1.0)),
                                         float(std::clamp(nv[1], 0.0, 1.0)),
                                         float(std::clamp(nv[2], 0.0, 1.0)));
    }
  }
}

Stage2Result spatialInpaint(const TimelineFrames& tf, const cv::Mat& image32, const cv::Mat& source,
                            const cv::Mat& holes, const Stage2Options& o, const JobContext& ctx) {
  o.Check();
  const cv::Size S = tf.size;
  const int P = o.patch, R = P / 2, band = o.band < 0 ? R : o.band;
  const int N = tf.frames();
  Stage2Result res;
  cv::Mat img = image32.clone();
  res.source = source.clone();
  cv::Mat imaged = cv::Mat::zeros(S, CV_8U);
  for (int t = 0; t < N; ++t) imaged |= tf.valid[t];
  cv::Mat target = (holes != 0) & imaged;
  res.hole_pixels = cv::countNonZero(target);
  if (res.hole_pixels == 0) {
    img.convertTo(res.image, CV_8UC3, 255.0);
    return res;
  }
  cv::Mat known = imaged & ~target;
  cv::Mat conf;
  known.convertTo(conf, CV_32F, 1.0 / 255.0);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {P, P});
  auto erodeFull = [&](const cv::Mat& m) {
    cv::Mat e;
    cv::erode(m, e, kernel, {-1, -1}, 1, cv::BORDER_CONSTANT, 0);
    return e;
  };
  // Exemplars: the Stage 1 mosaic where the whole patch is known, and W_t (a few frames) where
  // the whole patch is valid, outside the original holes and with low motion.
  std::vector<Candidate> cands;
  cands.push_back({&img, erodeFull(known)});
  if (!o.exclude.empty() && (o.exclude.size() != S || o.exclude.type() != CV_8U))
    throw InputError("exclude", "Stage 2 exclusion mask must be 8-bit and the mosaic size");
  const cv::Mat notHole =
      erodeFull(o.exclude.empty() ? cv::Mat(imaged & ~target) : cv::Mat(imaged & ~target & (o.exclude == 0)));
  const int F = std::min(o.max_frames, N);
  for (int i = 0; i < F; ++i) {
    const int t = F == 1 ? N / 2 : static_cast<int>(std::lround(double(i) * (N - 1) / (F - 1)));
    cv::Mat frac, pv;
    patchMotion(tf.pmotion[t], tf.valid[t], P, tf.tau_motion, frac, pv);
    cands.push_back({&tf.image[t], pv & notHole & (frac >= o.T_motion)});
  }
  cv::Mat patchId(S, CV_32S, cv::Scalar(-1));
  CptFront front(target, known, conf, img, P);
  cv::Mat tpl(P, P, CV_32FC3), mask3(P, P, CV_32FC3);
  auto last = std::chrono::steady_clock::now();
  cv::Point p;
  while (front.pop(p)) {
    ctx.throwIfCancelled();
    const cv::Point c = clampCenter(p, P, S);
    const cv::Rect box(c.x - R, c.y - R, P, P);
    img(box).copyTo(tpl);
    mask3.setTo(0);
    for (int y = 0; y < P; ++y)
      for (int x = 0; x < P; ++x)
        if (!front.target().at<uchar>(c.y - R + y, c.x - R + x) &&
            imaged.at<uchar>(c.y - R + y, c.x - R + x))
          mask3.at<cv::Vec3f>(y, x) = cv::Vec3f(1, 1, 1);
    double best = std::numeric_limits<double>::infinity();
    cv::Point q;
    int bi = -1;
    const auto t0 = std::chrono::steady_clock::now();
    const cv::Rect hband(0, c.y - band, S.width, 2 * band + 1), vband(c.x - band, 0, 2 * band + 1, S.height);
    for (std::size_t i = 0; i < cands.size(); ++i) {
      searchBand(cands[i], hband, tpl, mask3, P, o.search, best, q, bi, static_cast<int>(i));
      searchBand(cands[i], vband, tpl, mask3, P, o.search, best, q, bi, static_cast<int>(i));
    }
    if (bi < 0)  // nothing in the bands: the whole Stage 1 mosaic
      searchBand(cands[0], cv::Rect(0, 0, S.width, S.height), tpl, mask3, P, o.search, best, q, bi, 0);
    res.search_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (bi < 0) {
      front.reject(p);
      continue;
    }
    const double cp = front.confidenceTerm(p);
    const cv::Mat& src = *cands[bi].image;
    for (int y = -R; y <= R; ++y)
      for (int x = -R; x <= R; ++x) {
        const cv::Point d(c.x + x, c.y + y);
        if (!front.target().at<uchar>(d)) continue;
        img.at<cv::Vec3f>(d) = src.at<cv::Vec3f>(q.y + y, q.x + x);
        res.source.at<int>(d) = kSourceSpatial;
        patchId.at<int>(d) = res.patches;
        front.markFilled(d, float(cp));
        ++res.filled_pixels;
      }
    ++res.patches;
    front.refresh(box);
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double, std::milli>(now - last).count() >= o.preview_ms) {
      last = now;
      ctx.setProgress(double(res.filled_pixels) / res.hole_pixels, "stage 2");
      cv::Mat prev;
      img.convertTo(prev, CV_8UC3, 255.0);
      ctx.publishPreview(prev, fillCounts("stage 2", res.filled_pixels,
                                          res.hole_pixels - res.filled_pixels));
    }
  }
  if (o.blend) {
    ctx.setStage("blending");
    blendSeams(img, res.source == kSourceSpatial, patchId, o.blend_iterations);
  }
  img.convertTo(res.image, CV_8UC3, 255.0);
  ctx.setProgress(1.0, "stage 2");
  return res;
}

}  // namespace fl::inpaint
