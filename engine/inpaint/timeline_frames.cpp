#include "engine/inpaint/timeline_frames.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"

namespace fl::inpaint {

void MotionOptions::Check() const {
  require(tau_motion > 0.0 && tau_motion < 1.0, "tau_motion", "must be in (0, 1)");
  require(patch >= 3 && patch % 2 == 1 && patch <= 101, "patch", "must be odd in [3, 101]");
  require(memory_budget >= 0, "memory_budget", "must be >= 0 bytes (0: half the machine's RAM)");
}

// F_t of every frame is held from the pass that sums mu to the pass that turns it into p_motion,
// in p_motion's own buffer: its 4 bytes a pixel and frame are p_motion's 4 of the 13 (8 of the
// 13 are taken when the first pass ends), and the workers' scratch no longer holds it. Only the
// grey frames are still made per pass (never held for all frames: 8 bytes a pixel and frame more).
double timelineBytes(int frames, cv::Size mosaic_size) {
  return (13.0 * double(frames) + 48.0 * double(std::min(frames, 2))) * double(mosaic_size.area());
}

const float* unitTable() {
  static const std::vector<float> table = [] {
    cv::Mat v(1, 256, CV_8U), f;
    for (int i = 0; i < 256; ++i) v.at<uchar>(0, i) = static_cast<uchar>(i);
    v.convertTo(f, CV_32F, 1.0 / 255.0);
    return std::vector<float>(f.ptr<float>(0), f.ptr<float>(0) + 256);
  }();
  return table.data();
}

cv::Mat unitImage(const cv::Mat& image8) {
  cv::Mat f;
  image8.convertTo(f, CV_32FC3, 1.0 / 255.0);
  return f;
}

cv::Point clampCenter(cv::Point p, int patch, cv::Size size) {
  const int r = patch / 2;
  return {std::clamp(p.x, r, std::max(r, size.width - 1 - r)),
          std::clamp(p.y, r, std::max(r, size.height - 1 - r))};
}

void rawPatch(const cv::Mat& image32, cv::Point c, int patch, float* out) {
  const int r = patch / 2;
  if (image32.depth() == CV_8U) {
    const float* u = unitTable();
    for (int y = -r; y <= r; ++y) {
      const uchar* row = image32.ptr<uchar>(c.y + y) + 3 * (c.x - r);
      for (int i = 0; i < 3 * patch; ++i) out[i] = u[row[i]];
      out += 3 * patch;
    }
    return;
  }
  for (int y = -r; y <= r; ++y) {
    const float* row = image32.ptr<float>(c.y + y) + 3 * (c.x - r);
    std::copy(row, row + 3 * patch, out);
    out += 3 * patch;
  }
}

void patchMotion(const cv::Mat& pmotion, const cv::Mat& valid, int patch, double tau,
                 cv::Mat& fraction, cv::Mat& patch_valid) {
  cv::Mat gate = (pmotion > tau) & valid;  // 0/255
  cv::Mat g, v;
  gate.convertTo(g, CV_32F, 1.0 / 255.0);
  valid.convertTo(v, CV_32F, 1.0 / 255.0);
  cv::Mat sg, sv;
  cv::boxFilter(g, sg, CV_32F, {patch, patch}, {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::boxFilter(v, sv, CV_32F, {patch, patch}, {-1, -1}, false, cv::BORDER_CONSTANT);
  fraction = sg / cv::max(sv, 1.0f);
  const double full = double(patch) * patch - 0.5;
  patch_valid = sv > full;
}

TimelineFrames prepareTimeline(const std::vector<mosaic::WarpedFrame>& warped, cv::Size mosaic_size,
                               const MotionOptions& options, const JobContext& ctx) {
  options.Check();
  const int N = static_cast<int>(warped.size());
  if (N < 3) throw InputError("sequence", "timeline inpainting needs at least 3 frames, got " +
                                              std::to_string(N));
  checkBudget(timelineBytes(N, mosaic_size), resolveMemoryBudget(options.memory_budget), "sequence",
              "the timelines of " + std::to_string(N) + " frames on the " +
                  std::to_string(mosaic_size.width) + "x" + std::to_string(mosaic_size.height) + " mosaic");
  TimelineFrames tf;
  tf.size = mosaic_size;
  tf.patch = options.patch;
  tf.tau_motion = options.tau_motion;
  tf.image.resize(N);
  tf.valid.resize(N);
  // The frames are independent in each of the three passes: both cores, frame by frame (the
  // same result in any order; the sums of mu are added in frame order afterwards).
  ctx.setProgress(0.0, "motion");
  cv::parallel_for_(cv::Range(0, N), [&](const cv::Range& range) {
    for (int t = range.start; t < range.end; ++t) {
      if (ctx.stopRequested()) return;
      cv::Mat full = warped[t].fullImage(mosaic_size);
      if (full.channels() == 1) cv::cvtColor(full, full, cv::COLOR_GRAY2BGR);
      tf.image[t] = full;
      tf.valid[t] = warped[t].fullMask(mosaic_size);
    }
  });
  ctx.throwIfCancelled();
  // Grey W'_t in [0,1]: from the float frame, as the stages see it.
  auto greyOf = [&](int t) {
    cv::Mat g;
    cv::cvtColor(unitImage(tf.image[t]), g, cv::COLOR_BGR2GRAY);
    return g;
  };
  // F_t of each frame of `range` in turn, from a sliding window of three grey frames (never
  // the grey frames of the whole sequence at once); `use(t, F_t, sum, count)`.
  auto forEachEnergy = [&](const cv::Range& range, auto&& use) {
    cv::Mat gp, g, gn;
    for (int t = range.start; t < range.end; ++t) {
      if (ctx.stopRequested()) return;
      if (t == range.start) {
        gp = t > 0 ? greyOf(t - 1) : cv::Mat();
        g = greyOf(t);
      } else {
        gp = g;
        g = gn;
      }
      gn = t + 1 < N ? greyOf(t + 1) : cv::Mat();
      double sum = 0.0, count = 0.0;
      cv::Mat dprev, dnext, mprev, mnext;
      if (t > 0) {
        cv::absdiff(g, gp, dprev);
        mprev = tf.valid[t] & tf.valid[t - 1];
      }
      if (t + 1 < N) {
        cv::absdiff(gn, g, dnext);
        mnext = tf.valid[t] & tf.valid[t + 1];
      }
      cv::Mat F = cv::Mat::zeros(mosaic_size, CV_32F);
      for (int y = 0; y < mosaic_size.height; ++y) {
        float* f = F.ptr<float>(y);
        const uchar* v = tf.valid[t].ptr<uchar>(y);
        const float* dp = t > 0 ? dprev.ptr<float>(y) : nullptr;
        const float* dn = t + 1 < N ? dnext.ptr<float>(y) : nullptr;
        const uchar* mp = t > 0 ? mprev.ptr<uchar>(y) : nullptr;
        const uchar* mn = t + 1 < N ? mnext.ptr<uchar>(y) : nullptr;
        for (int x = 0; x < mosaic_size.width; ++x) {
          if (!v[x]) continue;
          const bool hp = mp && mp[x], hn = mn && mn[x];
          float e = 0.0f;
          if (hp && hn) e = dp[x] * dn[x];
          else if (hp) e = dp[x] * dp[x];
          else if (hn) e = dn[x] * dn[x];
          f[x] = e;
          sum += e;
          count += 1.0;
        }
      }
      use(t, F, sum, count);
    }
  };
  ctx.setProgress(0.4, "motion");
  // mu = the mean of F_t over all valid pixels of all t. F_t itself is kept for the pass below
  // (4 bytes a mosaic pixel and frame, in the room p_motion takes there, so timelineBytes does
  // not grow) instead of making the grey frames and F_t a second time.
  std::vector<double> sums(N, 0.0), counts(N, 0.0);
  std::vector<cv::Mat> energy(N);
  // Two contiguous stripes (one per worker; timelineBytes counts two): each slides its window
  // of grey frames along its half, so a grey frame is made about once, not three times.
  cv::parallel_for_(cv::Range(0, N), [&](const cv::Range& range) {
    forEachEnergy(range, [&](int t, const cv::Mat& F, double sum, double count) {
      energy[t] = F;  // a new matrix per frame: nothing else holds it
      sums[t] = sum;
      counts[t] = count;
    });
  }, 2.0);
  ctx.throwIfCancelled();
  double sum = 0.0, count = 0.0;
  for (int t = 0; t < N; ++t) { sum += sums[t]; count += counts[t]; }
  tf.mu = count > 0 ? sum / count : 0.0;
  const double mu = std::max(tf.mu, 1e-9);
  tf.pmotion.resize(N);
  tf.patch_motion.resize(N);
  tf.patch_valid.resize(N);
  ctx.setProgress(0.7, "motion");
  // p^t_motion = exp(-F_t/mu) on the footprint, 0 elsewhere, written into F_t's own buffer
  // (F_t is not needed after it): the held energies turn into p_motion frame by frame.
  cv::parallel_for_(cv::Range(0, N), [&](const cv::Range& range) {
    for (int t = range.start; t < range.end; ++t) {
      if (ctx.stopRequested()) return;
      cv::Mat F = energy[t];
      energy[t].release();
      cv::Mat e;
      cv::exp(F * (-1.0 / mu), e);
      F.setTo(0);
      e.copyTo(F, tf.valid[t]);
      tf.pmotion[t] = F;
      patchMotion(tf.pmotion[t], tf.valid[t], options.patch, options.tau_motion, tf.patch_motion[t],
                  tf.patch_valid[t]);
    }
  });
  ctx.throwIfCancelled();
  ctx.setProgress(1.0, "motion");
  return tf;
}

}  // namespace fl::inpaint
