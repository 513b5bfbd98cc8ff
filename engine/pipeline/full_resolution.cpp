#include "engine/pipeline/full_resolution.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/inpaint/timeline_inpaint.h"
#include "engine/mosaic/pollution.h"
#include "engine/mosaic/timeline.h"
#include "engine/mosaic/warp.h"

namespace fl::pipeline {

double workingScale(cv::Size frame, std::int64_t max_pixels) {
  if (max_pixels <= 0 || frame.area() <= max_pixels) return 1.0;
  return std::sqrt(double(max_pixels) / double(frame.area()));
}

namespace {
// Full-resolution pixel coordinates -> working ones.
geometry::Homography down(double s) { return geometry::Homography(s, 0, 0.5 * s - 0.5, 0, s, 0.5 * s - 0.5, 0, 0, 1); }
}  // namespace

geometry::Homography toFullResolution(const geometry::Homography& working, double scale) {
  return geometry::normalized(down(scale).inv() * working * down(scale));
}

void composeAtFullResolution(CleanJobResult& r, const std::vector<cv::Mat>& frames, double scale,
                             std::int64_t budget, const JobContext& ctx) {
  if (scale >= 1.0) return;
  MosaicJobResult& m = r.mosaic;
  const cv::Size Sw = m.mosaic_size;
  const cv::Size S(static_cast<int>(std::ceil(Sw.width / scale)), static_cast<int>(std::ceil(Sw.height / scale)));
  const int K = static_cast<int>(m.frames.size());
  const cv::Size F = frames.front().size();
  std::vector<geometry::Homography> H(static_cast<std::size_t>(K));
  for (int i = 0; i < K; ++i) H[i] = toFullResolution(m.frames[i].to_mosaic, scale);
  // Canvas: median 3, MAD 4, coverage 2, Ω 1, source 4, Stage 1 step 4, upsampled clean 3,
  // result 3, stage 1 3, MAD display 1, threshold temporaries ~8; and the stabilised frames
  // (image + mask).
  double bytes = 36.0 * double(S.area());
  for (int i = 0; i < K; ++i) bytes += 4.0 * geometry::mappedBounds(H[i], F).area();
  checkBudget(bytes, budget, "sequence",
              "composing the " + std::to_string(S.width) + "x" + std::to_string(S.height) +
                  " mosaic at full resolution");

  // The full-resolution stabilised frames, with the working resolution's exposure gains.
  ctx.setProgress(0.0, "full resolution");
  std::vector<mosaic::WarpedFrame> warped(static_cast<std::size_t>(K));
  for (int i = 0; i < K; ++i) {
    ctx.throwIfCancelled();
    warped[i] = mosaic::warpFrame(frames[static_cast<std::size_t>(m.kept[i])], H[i], S);
    if (i < static_cast<int>(m.exposure.size())) mosaic::compensateExposure(warped[i], m.exposure[i]);
    ctx.setProgress(0.4 * (i + 1) / K, "full resolution");
  }
  mosaic::MedianMad mm = mosaic::medianMadMosaic(warped, S, ctx.sub(0.4, 0.75));

  cv::Mat omega, source, up;
  cv::resize(r.omega, omega, S, 0, 0, cv::INTER_NEAREST);
  omega = omega & (mm.coverage > 0);
  cv::resize(r.source_frame, source, S, 0, 0, cv::INTER_NEAREST);
  cv::resize(r.clean, up, S, 0, 0, cv::INTER_LINEAR);
  cv::Mat clean = mm.median.clone();
  up.copyTo(clean, omega);
  // Stage 1 pixels: the upsampled clean (its colour, with Stage 1's local gain) plus the
  // copied frame's own detail: W_t - lowpass(W_t), lowpass = down to the working scale and up.
  for (int i = 0; i < K; ++i) {
    ctx.throwIfCancelled();
    const mosaic::WarpedFrame& w = warped[i];
    if (w.roi.empty()) continue;
    const cv::Mat take = (source(w.roi) == m.kept[i]) & omega(w.roi) & w.mask;
    if (cv::countNonZero(take) == 0) continue;
    cv::Mat lo, low, img, detail;
    cv::resize(w.image, lo, {}, scale, scale, cv::INTER_AREA);
    cv::resize(lo, low, w.roi.size(), 0, 0, cv::INTER_LINEAR);
    w.image.convertTo(img, CV_16SC3);
    low.convertTo(low, CV_16SC3);
    cv::subtract(img, low, detail);
    cv::Mat base;
    up(w.roi).convertTo(base, CV_16SC3);
    cv::add(base, detail, base);
    cv::Mat out;
    base.convertTo(out, CV_8UC3);
    out.copyTo(clean(w.roi), take);
    ctx.setProgress(0.75 + 0.25 * (i + 1) / K, "full resolution");
  }
  cv::Mat stage1;
  cv::resize(r.stage1, stage1, S, 0, 0, cv::INTER_LINEAR);
  mm.median.copyTo(stage1, ~omega & (mm.coverage > 0));
  cv::resize(m.mask, m.mask, S, 0, 0, cv::INTER_NEAREST);
  m.median = mm.median;
  m.mad = mm.mad;
  m.coverage = mm.coverage;
  m.mad_vis = mosaic::madVisualization(mm.mad, m.mad_threshold);
  m.mosaic_size = S;
  m.offset = m.offset * (1.0 / scale);
  for (int i = 0; i < K; ++i) {
    m.frames[i].to_mosaic = H[i];
    m.frames[i].to_mosaic_refined = toFullResolution(m.frames[i].to_mosaic_refined, scale);
  }
  if (m.rectified) m.rectification = toFullResolution(m.rectification, scale);
  m.warped.clear();
  r.omega = omega;
  r.source_frame = source;
  r.source_frame.setTo(inpaint::kSourceNotImaged, mm.coverage == 0);
  if (!r.stage1_step.empty()) {
    cv::Mat step;
    cv::resize(r.stage1_step, step, S, 0, 0, cv::INTER_NEAREST);
    step.setTo(-1, r.source_frame < 0);
    r.stage1_step = step;
  }
  r.clean = clean;
  r.stage1 = stage1;
  r.likelihood = {};  // working resolution maps: dropped rather than shown misaligned
  r.omega_pixels = cv::countNonZero(omega);
  r.stage1_pixels = cv::countNonZero(omega & (source >= 0));
  r.stage2_pixels = cv::countNonZero(omega & (source == inpaint::kSourceSpatial));
  r.unfilled_pixels = cv::countNonZero(omega & (source == inpaint::kSourceUnfilled));
  ctx.setProgress(1.0, "full resolution");
}

}  // namespace fl::pipeline
