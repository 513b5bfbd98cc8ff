#include "engine/mosaic/timeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

float medianInPlace(float* v, int n) {
  const int k = n / 2;
  std::nth_element(v, v + k, v + n);
  if (n % 2 == 1) return v[k];
  // Even count: the lower middle is the largest of the (partitioned) lower half.
  const float lower = *std::max_element(v, v + k);
  return 0.5f * (lower + v[k]);
}

TimelineStats timelineStats(const unsigned char* values, int n, int channels, float* scratch) {
  TimelineStats s;
  s.count = n;
  if (n <= 0 || values == nullptr) return s;
  for (int c = 0; c < channels; ++c) {
    for (int i = 0; i < n; ++i) scratch[i] = values[i * channels + c];
    const float m = medianInPlace(scratch, n);
    for (int i = 0; i < n; ++i) scratch[i] = std::abs(float(values[i * channels + c]) - m);
    const float d = medianInPlace(scratch, n);
    s.median[c] = m;
    s.mad[c] = d;
    s.mad_sum += d;
  }
  return s;
}

TimelineStats timelineStats(const std::vector<cv::Vec3b>& timeline) {
  std::vector<float> scratch(timeline.size() + 1);
  return timelineStats(timeline.empty() ? nullptr : timeline.front().val,
                       static_cast<int>(timeline.size()), 3, scratch.data());
}

namespace {

template <int C>
void processRows(const std::vector<WarpedFrame>& frames, int y0, int y1, MedianMad& out,
                 std::vector<unsigned char>& values, std::vector<float>& scratch,
                 std::vector<int>& active, const JobContext& ctx) {
  const int W = out.median.cols;
  const bool cov8 = out.coverage.depth() == CV_8U;
  for (int y = y0; y < y1; ++y) {
    if (ctx.stopRequested()) return;  // the caller throws Cancelled
    active.clear();
    for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
      const cv::Rect& r = frames[f].roi;
      if (y >= r.y && y < r.y + r.height) active.push_back(f);
    }
    auto* med = out.median.ptr<unsigned char>(y);
    auto* mad = out.mad.ptr<float>(y);
    for (int x = 0; x < W; ++x) {
      int n = 0;
      for (int f : active) {
        const WarpedFrame& wf = frames[f];
        const int lx = x - wf.roi.x;
        if (lx < 0 || lx >= wf.roi.width) continue;
        const int ly = y - wf.roi.y;
        if (!wf.mask.ptr<unsigned char>(ly)[lx]) continue;
        const unsigned char* px = wf.image.ptr<unsigned char>(ly) + lx * C;
        for (int c = 0; c < C; ++c) values[n * C + c] = px[c];
        ++n;
      }
      if (cov8)
        out.coverage.ptr<unsigned char>(y)[x] = static_cast<unsigned char>(n);
      else
        out.coverage.ptr<unsigned short>(y)[x] = static_cast<unsigned short>(n);
      if (n == 0) {
        for (int c = 0; c < C; ++c) med[x * C + c] = 0;
        mad[x] = 0.0f;
        continue;
      }
      const TimelineStats s = timelineStats(values.data(), n, C, scratch.data());
      for (int c = 0; c < C; ++c)
        med[x * C + c] = static_cast<unsigned char>(std::min(255.0f, s.median[c] + 0.5f));
      mad[x] = s.mad_sum;
    }
  }
}

}  // namespace

MedianMad medianMadMosaic(const std::vector<WarpedFrame>& frames, cv::Size mosaic_size,
                          const JobContext& ctx) {
  if (frames.empty()) throw InputError("sequence", "no stabilised frames");
  const int type = frames.front().image.type();
  const int C = CV_MAT_CN(type);
  for (const auto& f : frames) {
    if (f.image.type() != type || CV_MAT_DEPTH(type) != CV_8U || (C != 1 && C != 3))
      throw InputError("sequence", "stabilised frames must all be 8-bit gray or BGR");
  }
  const int N = static_cast<int>(frames.size());
  MedianMad out;
  out.median = cv::Mat(mosaic_size, CV_8UC(C), cv::Scalar::all(0));
  out.mad = cv::Mat(mosaic_size, CV_32F, cv::Scalar(0));
  out.coverage = cv::Mat(mosaic_size, N <= 255 ? CV_8U : CV_16U, cv::Scalar(0));

  ctx.setProgress(0.0, "median");
  // Bands of rows sized to ~0.25 Mpx so that cancellation and progress are checked often;
  // each group of bands runs in parallel, the caller's thread reports between groups.
  const int H = mosaic_size.height;
  const int bandRows = std::clamp(250'000 / std::max(1, mosaic_size.width), 4, 256);
  const int threads = std::max(1, cv::getNumThreads());
  const int groupRows = bandRows * threads;
  auto lastPreview = std::chrono::steady_clock::now();
  for (int g0 = 0; g0 < H; g0 += groupRows) {
    ctx.throwIfCancelled();
    const int g1 = std::min(H, g0 + groupRows);
    const int bands = (g1 - g0 + bandRows - 1) / bandRows;
    cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
      // Per-thread buffers, allocated once per call (no per-pixel allocation).
      std::vector<unsigned char> values(static_cast<std::size_t>(N) * C);
      std::vector<float> scratch(static_cast<std::size_t>(N));
      std::vector<int> active;
      active.reserve(static_cast<std::size_t>(N));
      for (int b = range.start; b < range.end; ++b) {
        const int y0 = g0 + b * bandRows, y1 = std::min(g1, y0 + bandRows);
        if (C == 3)
          processRows<3>(frames, y0, y1, out, values, scratch, active, ctx);
        else
          processRows<1>(frames, y0, y1, out, values, scratch, active, ctx);
      }
    }, bands);
    ctx.throwIfCancelled();
    ctx.setProgress(double(g1) / H, "median");
    const auto now = std::chrono::steady_clock::now();
    if (now - lastPreview > std::chrono::milliseconds(500) && g1 < H) {
      lastPreview = now;
      ctx.publishPreview(out.median, "median (partial)");
    }
  }
  return out;
}

cv::Mat tolerantMad(const std::vector<WarpedFrame>& frames, const cv::Mat& median, const cv::Mat& coverage,
                    int radius, const JobContext& ctx) {
  if (radius < 0 || radius > 10) throw OptionError("radius", "must be in [0, 10] px");
  if (frames.empty()) throw InputError("sequence", "no stabilised frames");
  const int C = median.channels();
  if (median.depth() != CV_8U || (C != 1 && C != 3) || coverage.size() != median.size())
    throw InputError("sequence", "median must be 8-bit gray or BGR, the size of the coverage");
  for (const auto& f : frames)
    if (f.image.type() != median.type())
      throw InputError("sequence", "stabilised frames must have the median's type");
  // The median's range around each pixel; pixels no frame saw do not widen it (0 would make a
  // dark range at the mosaic's border).
  cv::Mat imaged = coverage > 0;
  cv::Mat lo, hi;
  {
    const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1});
    cv::Mat forMin = median.clone(), forMax = median.clone();
    forMin.setTo(cv::Scalar::all(255), ~imaged);
    cv::erode(forMin, lo, k);
    cv::dilate(forMax, hi, k);
  }
  const int N = static_cast<int>(frames.size());
  cv::Mat out(median.size(), CV_32F, cv::Scalar(0));
  ctx.setProgress(0.0, "tolerant MAD");
  cv::parallel_for_(cv::Range(0, median.rows), [&](const cv::Range& rows) {
    std::vector<float> d(static_cast<std::size_t>(N) * C);
    std::vector<int> active;
    for (int y = rows.start; y < rows.end; ++y) {
      if (ctx.stopRequested()) return;
      active.clear();
      for (int f = 0; f < N; ++f)
        if (y >= frames[f].roi.y && y < frames[f].roi.y + frames[f].roi.height) active.push_back(f);
      const unsigned char* l = lo.ptr<unsigned char>(y);
      const unsigned char* h = hi.ptr<unsigned char>(y);
      float* o = out.ptr<float>(y);
      for (int x = 0; x < median.cols; ++x) {
        int n = 0;
        for (const int f : active) {
          const WarpedFrame& wf = frames[f];
          const int lx = x - wf.roi.x;
          if (lx < 0 || lx >= wf.roi.width) continue;
          const int ly = y - wf.roi.y;
          if (!wf.mask.ptr<unsigned char>(ly)[lx]) continue;
          const unsigned char* px = wf.image.ptr<unsigned char>(ly) + lx * C;
          for (int c = 0; c < C; ++c) {
            const int v = px[c], a = l[x * C + c], b = h[x * C + c];
            d[static_cast<std::size_t>(c) * N + n] = static_cast<float>(v < a ? a - v : (v > b ? v - b : 0));
          }
          ++n;
        }
        if (n == 0) continue;
        float sum = 0.0f;
        for (int c = 0; c < C; ++c) sum += medianInPlace(d.data() + static_cast<std::size_t>(c) * N, n);
        o[x] = sum;
      }
    }
  });
  ctx.throwIfCancelled();
  ctx.setProgress(1.0, "tolerant MAD");
  return out;
}

}  // namespace fl::mosaic
