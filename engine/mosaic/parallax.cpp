#include "engine/mosaic/parallax.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"
#include "engine/mosaic/pollution.h"

namespace fl::mosaic {

void ParallaxOptions::Check() const {
  require(work_pixels >= 1e4 && work_pixels <= 1e8, "work_pixels", "must be in [1e4, 1e8]");
  require(colour_factor > 0.0 && colour_factor <= 10.0, "colour_factor", "must be in (0, 10]");
  require(fit_px > 0.0 && fit_px <= 50.0, "fit_px", "must be in (0, 50] px");
  require(fit_rel >= 0.0 && fit_rel <= 1.0, "fit_rel", "must be in [0, 1]");
  require(static_share > 0.0 && static_share <= 1.0, "static_share", "must be in (0, 1]");
  require(front_px >= 0.0 && front_px <= 50.0, "front_px", "must be in [0, 50] px");
  require(min_spread_px >= 0.0 && min_spread_px <= 1000.0, "min_spread_px", "must be in [0, 1000] px");
  require(ground_tol_px >= 0.0 && ground_tol_px <= 50.0, "ground_tol_px", "must be in [0, 50] px");
  require(add_front_px >= front_px, "add_front_px", "must be >= front_px");
  require(add_min_gradient >= 0.0, "add_min_gradient", "must be >= 0");
  require(min_texture >= 0.0, "min_texture", "must be >= 0");
  require(iterations >= 0 && iterations <= 20, "iterations", "must be in [0, 20]");
}

namespace {

// A frame's footprint on the working mosaic.
cv::Rect scaledRoi(const cv::Rect& roi, double s, cv::Size work) {
  const int x0 = static_cast<int>(std::lround(roi.x * s)), y0 = static_cast<int>(std::lround(roi.y * s));
  const int x1 = static_cast<int>(std::lround((roi.x + roi.width) * s));
  const int y1 = static_cast<int>(std::lround((roi.y + roi.height) * s));
  return cv::Rect(x0, y0, x1 - x0, y1 - y0) & cv::Rect(0, 0, work.width, work.height);
}

// The flow of a pair of successive frames on their common footprint.
struct FrameFlow {
  cv::Rect roi;       // working mosaic
  cv::Mat flow;       // CV_32FC2: W_t's p is at p + flow in W_t+1
  cv::Mat explained;  // CV_8U: 1 where W_t+1(p + flow) has W_t's colour at p
};

// Every fitting pass visits the same pixels: the explained ones of a pair, every `step`-th row
// and column; body(Y, X, flow) gets working-mosaic coordinates.
template <class Body>
void forEachExplained(const FrameFlow& F, int step, Body&& body) {
  for (int y = 0; y < F.roi.height; y += step) {
    const uchar* ex = F.explained.ptr<uchar>(y);
    const cv::Vec2f* f = F.flow.ptr<cv::Vec2f>(y);
    for (int x = 0; x < F.roi.width; x += step)
      if (ex[x]) body(F.roi.y + y, F.roi.x + x, f[x]);
  }
}

}  // namespace

ParallaxOmega parallaxOmega(const std::vector<WarpedFrame>& warped, const cv::Mat& median,
                            const cv::Mat& coverage, const cv::Mat& mask, double threshold,
                            const std::vector<geometry::Homography>& to_mosaic, int reference,
                            cv::Size frame_size, int ground_row, int majority_size,
                            const ParallaxOptions& options, std::int64_t budget, const JobContext& ctx) {
  options.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const int N = static_cast<int>(warped.size());
  CV_Assert(median.type() == CV_8UC3 && mask.type() == CV_8U && mask.size() == median.size());
  CV_Assert(static_cast<int>(to_mosaic.size()) == N && reference >= 0 && reference < N);
  ParallaxOmega out;
  cv::Mat imaged;
  cv::compare(coverage, 0, imaged, cv::CMP_GT);
  const cv::Size S = median.size();
  const double s = std::min(1.0, std::sqrt(options.work_pixels / std::max(1.0, double(S.area()))));
  out.scale = s;
  const cv::Size W(std::max(1, static_cast<int>(std::lround(S.width * s))),
                   std::max(1, static_cast<int>(std::lround(S.height * s))));

  // Buffers sized by the data, before any is allocated: per pair of frames the flow (8 B) and
  // the explained mask (1 B) on their common footprint, plus one pair's scaled frames, DIS
  // pyramids and remap temporaries (~64 B a pixel); per working pixel the median, its grey and
  // gradient, ten accumulators and the decision maps (~64 B); per mosaic pixel the decision
  // maps scaled back and the majority filter's temporaries (~12 B).
  {
    double bytes = 64.0 * W.area() + 12.0 * S.area();
    double largest = 0.0;
    for (const WarpedFrame& f : warped) {
      const double a = scaledRoi(f.roi, s, W).area();
      bytes += 9.0 * a;
      largest = std::max(largest, a);
    }
    bytes += 64.0 * largest;
    checkBudget(bytes, budget, "sequence",
                "the parallax flow fields of " + std::to_string(N) + " frames");
  }

  cv::Mat med, grey, grad;
  cv::resize(median, med, W, 0, 0, cv::INTER_AREA);
  cv::cvtColor(med, grey, cv::COLOR_BGR2GRAY);
  {
    cv::Mat gx, gy;
    cv::Sobel(grey, gx, CV_32F, 1, 0, 3, 1.0 / 8.0);
    cv::Sobel(grey, gy, CV_32F, 0, 1, 3, 1.0 / 8.0);
    cv::magnitude(gx, gy, grad);
    cv::blur(grad, grad, {5, 5});
  }
  // The camera's displacement along the walk, in plane px of the working mosaic: the footprint
  // centre's displacement against the reference frame's.
  const cv::Point2d centre(0.5 * frame_size.width, 0.5 * frame_size.height);
  const cv::Point2d cref = geometry::mapPoint(to_mosaic[reference], centre);
  std::vector<cv::Point2f> cam(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) {
    const cv::Point2d c = geometry::mapPoint(to_mosaic[t], centre) - cref;
    cam[t] = cv::Point2f(static_cast<float>(c.x * s), static_cast<float>(c.y * s));
  }
  const float tau = static_cast<float>(options.colour_factor * threshold);

  // Each frame on the working mosaic, outside its footprint black (valid 0).
  const auto scaled = [&](int t, cv::Mat& img, cv::Mat& valid) {
    const WarpedFrame& wf = warped[t];
    const cv::Rect r = scaledRoi(wf.roi, s, W);
    cv::resize(wf.image, img, r.size(), 0, 0, cv::INTER_AREA);
    cv::resize(wf.mask, valid, r.size(), 0, 0, cv::INTER_NEAREST);
    cv::erode(valid, valid, cv::Mat());
    return r;
  };

  enum { kFrames, kSc, kScx, kScy, kPairs, kN, kStatic, kAcc };
  std::vector<cv::Mat> acc(kAcc);
  for (cv::Mat& m : acc) m = cv::Mat::zeros(W, CV_32F);
  // Pixels whose flow means something: the median is textured there (a flat sky or wall
  // matches any flow).
  const cv::Mat textured = grad >= options.min_texture;

  // Pass 1: flow W_t -> W_t+1 of successive frames (both sharp, a short baseline), and which
  // pixels it explains (W_t+1(p + f) has W_t's colour at p).
  std::vector<FrameFlow> ff(static_cast<std::size_t>(std::max(0, N - 1)));
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  const JobContext flowing = ctx.sub(0.0, 0.85);
  for (int t = 0; t + 1 < N; ++t) {
    flowing.throwIfCancelled();
    if (warped[t].image.type() != CV_8UC3 || warped[t + 1].image.type() != CV_8UC3) continue;
    cv::Mat ia, va, ib, vb;
    const cv::Rect ra = scaled(t, ia, va), rb = scaled(t + 1, ib, vb);
    FrameFlow& F = ff[t];
    F.roi = ra & rb;
    if (F.roi.width < 16 || F.roi.height < 16) {
      F.roi = cv::Rect();
      continue;
    }
    cv::Mat a = ia(F.roi - ra.tl()).clone(), b = ib(F.roi - rb.tl()).clone();
    const cv::Mat vA = va(F.roi - ra.tl()), vB = vb(F.roi - rb.tl());
    // Where one frame does not see the scene it takes the other's values, so the flow sees
    // no footprint edge (and is zero there).
    b.copyTo(a, vA == 0);
    a.copyTo(b, vB == 0);
    cv::Mat ga, gb;
    cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
    cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
    dis->calc(ga, gb, F.flow);
    cv::Mat map(F.roi.size(), CV_32FC2);
    for (int y = 0; y < map.rows; ++y) {
      const cv::Vec2f* f = F.flow.ptr<cv::Vec2f>(y);
      cv::Vec2f* q = map.ptr<cv::Vec2f>(y);
      for (int x = 0; x < map.cols; ++x) q[x] = cv::Vec2f(float(x) + f[x][0], float(y) + f[x][1]);
    }
    cv::Mat bw, vbw;
    cv::remap(b, bw, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::remap(vB, vbw, map, cv::noArray(), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
    F.explained = cv::Mat::zeros(F.roi.size(), CV_8U);
    for (int y = 0; y < map.rows; ++y) {
      const int Y = F.roi.y + y;
      const cv::Vec3b* pa = a.ptr<cv::Vec3b>(y);
      const cv::Vec3b* pb = bw.ptr<cv::Vec3b>(y);
      const uchar* v = vA.ptr<uchar>(y);
      const uchar* wv = vbw.ptr<uchar>(y);
      const uchar* tx = textured.ptr<uchar>(Y) + F.roi.x;
      uchar* ex = F.explained.ptr<uchar>(y);
      float* pairs = acc[kPairs].ptr<float>(Y) + F.roi.x;
      float* n = acc[kN].ptr<float>(Y) + F.roi.x;
      for (int x = 0; x < map.cols; ++x) {
        if (!v[x] || !tx[x]) continue;
        pairs[x] += 1.0f;
        if (!wv[x]) continue;
        const float e = float(std::abs(pa[x][0] - pb[x][0]) + std::abs(pa[x][1] - pb[x][1]) +
                              std::abs(pa[x][2] - pb[x][2]));
        if (e > tau) continue;
        ex[x] = 1;
        n[x] += 1.0f;
      }
    }
    flowing.setProgress(double(t + 1) / (N - 1), "parallax");
  }

  // The parallax model f_t(p) = k(p) β_t + g_t, fitted by alternating least squares over the
  // explained pixels: β_t the pair's baseline (in plane px: real walks stop, turn and step
  // sideways, so the footprints' displacement is only the start), g_t what the registration
  // left of the pair's plane motion, k(p) the point's offset from the plane. Residuals far
  // beyond the fit tolerance (what a moving object does) leave the sums after the first round.
  std::vector<cv::Point2f> beta(ff.size()), g(ff.size(), cv::Point2f(0, 0));
  for (std::size_t t = 0; t < ff.size(); ++t) beta[t] = cam[t + 1] - cam[t];
  cv::Mat K(W, CV_32F, cv::Scalar(0)), kden(W, CV_32F, cv::Scalar(0));
  const auto tolerance = [&](const cv::Vec2f& f) {
    return float(options.fit_px + options.fit_rel * std::hypot(f[0], f[1]));
  };
  // Pair t's flow at a pixel of offset k is what the model predicts, within the tolerance.
  const auto fitsModel = [&](std::size_t t, float k, const cv::Vec2f& f) {
    const float rx = f[0] - k * beta[t].x - g[t].x, ry = f[1] - k * beta[t].y - g[t].y;
    const float lim = tolerance(f);
    return rx * rx + ry * ry <= lim * lim;
  };
  const auto solveK = [&](bool robust) {
    cv::Mat num(W, CV_32F, cv::Scalar(0)), den(W, CV_32F, cv::Scalar(0));
    for (std::size_t t = 0; t < ff.size(); ++t) {
      const FrameFlow& F = ff[t];
      if (F.flow.empty()) continue;
      const cv::Point2f bt = beta[t], gt = g[t];
      forEachExplained(F, 1, [&](int Y, int X, const cv::Vec2f& f) {
        const float rx = f[0] - gt.x, ry = f[1] - gt.y;
        if (robust) {
          const float k = K.at<float>(Y, X);
          const float ex2 = rx - k * bt.x, ey2 = ry - k * bt.y, lim = 3.0f * tolerance(f);
          if (ex2 * ex2 + ey2 * ey2 > lim * lim) return;
        }
        num.at<float>(Y, X) += bt.x * rx + bt.y * ry;
        den.at<float>(Y, X) += bt.x * bt.x + bt.y * bt.y;
      });
    }
    for (int y = 0; y < W.height; ++y)
      for (int x = 0; x < W.width; ++x) {
        const float d = den.at<float>(y, x);
        K.at<float>(y, x) = d > 1e-3f ? num.at<float>(y, x) / d : 0.0f;
      }
    kden = den;
  };
  // Per pixel, the share of its explained pairs the current model fits: a moving object that
  // the flow follows is explained pair by pair but fits no single k over its timeline.
  cv::Mat consistent(W, CV_8U, cv::Scalar(1));
  const auto markConsistent = [&] {
    cv::Mat fit(W, CV_32F, cv::Scalar(0)), all(W, CV_32F, cv::Scalar(0));
    for (std::size_t t = 0; t < ff.size(); ++t) {
      const FrameFlow& F = ff[t];
      if (F.flow.empty()) continue;
      forEachExplained(F, 1, [&](int Y, int X, const cv::Vec2f& f) {
        all.at<float>(Y, X) += 1.0f;
        if (fitsModel(t, K.at<float>(Y, X), f)) fit.at<float>(Y, X) += 1.0f;
      });
    }
    consistent = (fit >= options.static_share * all) & (all >= 3.0f);
  };
  const auto solveBeta = [&](bool robust) {
    for (std::size_t t = 0; t < ff.size(); ++t) {
      const FrameFlow& F = ff[t];
      if (F.flow.empty()) continue;
      double skk = 0, sk = 0, n = 0, skfx = 0, skfy = 0, sfx = 0, sfy = 0;
      for (int y = 0; y < F.roi.height; y += 2) {
        const int Y = F.roi.y + y;
        const uchar* ex = F.explained.ptr<uchar>(y);
        const cv::Vec2f* f = F.flow.ptr<cv::Vec2f>(y);
        const float* k = K.ptr<float>(Y) + F.roi.x;
        const float* de = kden.ptr<float>(Y) + F.roi.x;
        for (int x = 0; x < F.roi.width; x += 2) {
          if (!ex[x] || !(de[x] > 1e-3f)) continue;
          if (robust && !consistent.at<uchar>(Y, F.roi.x + x)) continue;
          if (robust) {
            const float ex2 = f[x][0] - k[x] * beta[t].x - g[t].x, ey2 = f[x][1] - k[x] * beta[t].y - g[t].y;
            const float lim = 3.0f * tolerance(f[x]);
            if (ex2 * ex2 + ey2 * ey2 > lim * lim) continue;
          }
          skk += double(k[x]) * k[x];
          sk += k[x];
          n += 1.0;
          skfx += double(k[x]) * f[x][0];
          skfy += double(k[x]) * f[x][1];
          sfx += f[x][0];
          sfy += f[x][1];
        }
      }
      const double det = skk * n - sk * sk;
      if (n < 50.0 || !(det > 1e-9 * std::max(1.0, skk * n))) continue;
      beta[t] = cv::Point2f(float((n * skfx - sk * sfx) / det), float((n * skfy - sk * sfy) / det));
      g[t] = cv::Point2f(float((skk * sfx - sk * skfx) / det), float((skk * sfy - sk * skfy) / det));
    }
  };
  solveK(false);
  for (int it = 0; it < options.iterations; ++it) {
    flowing.throwIfCancelled();
    if (it > 0) markConsistent();
    solveBeta(it > 0);
    solveK(true);
  }
  // The fit is up to k β = (-k)(-β) and a common scale: the scale so that the baselines are
  // as long as the footprints' displacements, the sign so that the ground below the facade
  // lies in front of it (it does, the camera stands on it) or, without ground, so that the
  // baselines run with the footprints.
  {
    double b2 = 0, c2 = 0, dot = 0;
    for (std::size_t t = 0; t < ff.size(); ++t) {
      if (ff[t].flow.empty()) continue;
      const cv::Point2f d = cam[t + 1] - cam[t];
      b2 += beta[t].dot(beta[t]);
      c2 += d.dot(d);
      dot += beta[t].dot(d);
    }
    double scale = b2 > 0 && c2 > 0 ? std::sqrt(c2 / b2) : 1.0;
    int sign = dot >= 0 ? 1 : -1;
    out.sign_from_ground = false;
    const int gRow = ground_row >= 0 ? static_cast<int>(std::floor(ground_row * s)) : W.height;
    std::vector<float> ground;
    for (int y = std::max(0, gRow); y < W.height; ++y)
      for (int x = 0; x < W.width; ++x)
        if (kden.at<float>(y, x) > 1e-3f) ground.push_back(K.at<float>(y, x));
    if (ground.size() >= 500) {
      const std::size_t m = ground.size() / 2;
      std::nth_element(ground.begin(), ground.begin() + static_cast<std::ptrdiff_t>(m), ground.end());
      if (std::abs(ground[m]) * std::sqrt(c2 / std::max<std::size_t>(1, ff.size())) > 0.25) {
        sign = ground[m] * scale < 0 ? 1 : -1;
        out.sign_from_ground = true;
      }
    }
    out.sign_agrees_with_footprints = (dot >= 0 ? 1 : -1) == sign;
    for (auto& bt : beta) bt *= float(sign * scale);
    K *= 1.0 / (sign * scale);
  }
  // Camera positions along the walk from the baselines; their spread σ_c over the frames that
  // see a pixel: k σ_c is how far the point moves across its timeline.
  std::vector<cv::Point2f> pos(static_cast<std::size_t>(N), cv::Point2f(0, 0));
  for (int t = 0; t + 1 < N; ++t) pos[t + 1] = pos[t] + beta[t];
  for (int t = 0; t < N; ++t) {
    const cv::Rect r = scaledRoi(warped[t].roi, s, W);
    if (r.empty()) continue;
    cv::Mat valid;
    cv::resize(warped[t].mask, valid, r.size(), 0, 0, cv::INTER_NEAREST);
    const cv::Point2f c = pos[t];
    for (int y = 0; y < r.height; ++y) {
      const uchar* v = valid.ptr<uchar>(y);
      float* nf = acc[kFrames].ptr<float>(r.y + y) + r.x;
      float* sc = acc[kSc].ptr<float>(r.y + y) + r.x;
      float* scx = acc[kScx].ptr<float>(r.y + y) + r.x;
      float* scy = acc[kScy].ptr<float>(r.y + y) + r.x;
      for (int x = 0; x < r.width; ++x)
        if (v[x]) {
          nf[x] += 1.0f;
          sc[x] += c.x * c.x + c.y * c.y;
          scx[x] += c.x;
          scy[x] += c.y;
        }
    }
  }
  cv::Mat spread(W, CV_32F, cv::Scalar(0));
  for (int y = 0; y < W.height; ++y)
    for (int x = 0; x < W.width; ++x) {
      const float nf = acc[kFrames].at<float>(y, x);
      if (nf < 2.0f) continue;
      const float mx = acc[kScx].at<float>(y, x) / nf, my = acc[kScy].at<float>(y, x) / nf;
      spread.at<float>(y, x) = std::sqrt(std::max(0.0f, acc[kSc].at<float>(y, x) / nf - mx * mx - my * my));
    }

  // Pass 2: the explained pairs whose flow fits the model.
  for (std::size_t t = 0; t < ff.size(); ++t) {
    const FrameFlow& F = ff[t];
    if (F.flow.empty()) continue;
    forEachExplained(F, 1, [&](int Y, int X, const cv::Vec2f& f) {
      if (fitsModel(t, K.at<float>(Y, X), f)) acc[kStatic].at<float>(Y, X) += 1.0f;
    });
  }
  ff.clear();
  ctx.setProgress(0.9, "parallax");

  // Decisions on the working mosaic: 1 behind / on the plane, 2 in front, 3 ground.
  cv::Mat cls(W, CV_8U, cv::Scalar(0));
  cv::Mat kp(W, CV_32F, cv::Scalar(0));  // k σ_c: the parallax over the pixel's walk (px)
  for (int y = 0; y < W.height; ++y)
    for (int x = 0; x < W.width; ++x) {
      const float cov = acc[kPairs].at<float>(y, x);
      const float sp = spread.at<float>(y, x);
      if (cov < 3.0f || sp < options.min_spread_px) continue;
      if (acc[kStatic].at<float>(y, x) < options.static_share * cov) continue;
      const float p = K.at<float>(y, x) * sp;
      kp.at<float>(y, x) = p;
      cls.at<uchar>(y, x) = p < -options.front_px ? 2 : 1;
    }
  {
    // Where the decisions stood (debug log): pixels with a timeline of pairs, a spread, most
    // pairs explained, static.
    int withPairs = 0, spreadOk = 0, explainedMaj = 0, staticMaj = 0, front = 0, behind = 0;
    for (int y = 0; y < W.height; ++y)
      for (int x = 0; x < W.width; ++x) {
        const float cov = acc[kPairs].at<float>(y, x);
        if (cov < 3.0f) continue;
        ++withPairs;
        if (spread.at<float>(y, x) < options.min_spread_px) continue;
        ++spreadOk;
        if (acc[kN].at<float>(y, x) >= options.static_share * cov) ++explainedMaj;
        if (acc[kStatic].at<float>(y, x) >= options.static_share * cov) ++staticMaj;
        if (cls.at<uchar>(y, x) == 2) ++front;
        if (cls.at<uchar>(y, x) == 1) ++behind;
      }
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "parallax: scale %.2f, %d px with >= 3 pairs, %d spread, %d mostly explained, %d static "
                  "(%d in front, %d behind / on the plane)",
                  s, withPairs, spreadOk, explainedMaj, staticMaj, front, behind);
    ctx.log(LogLevel::Debug, buf);
  }
  const int gW = ground_row >= 0 ? static_cast<int>(std::floor(ground_row * s)) : W.height;
  if (options.ground_is_structure && gW < W.height) {
    // The ground's parallax at each row below the facade's base: the median over the row's
    // static pixels in front (a plane's k is linear in the row; the median keeps a car or a
    // trunk standing on it out of the estimate).
    std::vector<float> level(static_cast<std::size_t>(W.height), std::numeric_limits<float>::quiet_NaN());
    std::vector<float> row;
    for (int y = std::max(0, gW); y < W.height; ++y) {
      row.clear();
      for (int x = 0; x < W.width; ++x)
        if (cls.at<uchar>(y, x) == 2) row.push_back(kp.at<float>(y, x));
      if (row.size() < 20) continue;
      std::nth_element(row.begin(), row.begin() + static_cast<std::ptrdiff_t>(row.size() / 2), row.end());
      level[y] = row[row.size() / 2];
    }
    float last = std::numeric_limits<float>::quiet_NaN();
    for (int y = std::max(0, gW); y < W.height; ++y) {
      if (std::isnan(level[y])) level[y] = last;
      last = level[y];
      if (std::isnan(level[y])) continue;
      for (int x = 0; x < W.width; ++x)
        if (cls.at<uchar>(y, x) == 2 && std::abs(kp.at<float>(y, x) - level[y]) <= options.ground_tol_px)
          cls.at<uchar>(y, x) = 3;
    }
  }
  // Pixels too flat for a flow of their own take the class most of their decided
  // neighbourhood has (a smooth patch of a recessed wall is as recessed as its edges).
  {
    const int win = 2 * static_cast<int>(std::lround(6.0 * std::max(1.0, s * 2.0))) + 1;
    std::vector<cv::Mat> counts(4);
    for (int c = 1; c <= 3; ++c) cv::boxFilter((cls == c) / 255, counts[c], CV_32F, {win, win}, {-1, -1}, false);
    const float least = 0.1f * float(win * win);
    for (int y = 0; y < W.height; ++y)
      for (int x = 0; x < W.width; ++x) {
        if (cls.at<uchar>(y, x) != 0 || textured.at<uchar>(y, x)) continue;
        int best = 0;
        float most = least;
        for (int c = 1; c <= 3; ++c)
          if (counts[c].at<float>(y, x) > most) {
            most = counts[c].at<float>(y, x);
            best = c;
          }
        cls.at<uchar>(y, x) = static_cast<uchar>(best);
      }
  }
  cv::Mat release = (cls == 1) | (cls == 3);
  cv::Mat add;
  if (options.add_front)
    add = (cls == 2) & (kp < -options.add_front_px) & (grad >= options.add_min_gradient);
  else
    add = cv::Mat::zeros(W, CV_8U);

  // Back to the mosaic; the revised mask smoothed as §4.1.2's.
  cv::Mat releaseS, addS, frontS;
  cv::resize(release, releaseS, S, 0, 0, cv::INTER_NEAREST);
  cv::resize(add, addS, S, 0, 0, cv::INTER_NEAREST);
  cv::resize(cls == 2, frontS, S, 0, 0, cv::INTER_NEAREST);
  const cv::Mat behindS = [&] {
    cv::Mat b;
    cv::resize(cls == 1, b, S, 0, 0, cv::INTER_NEAREST);
    return b;
  }();
  const cv::Mat groundS = releaseS & ~behindS;
  const cv::Mat om = mask > 0;
  const int n = cv::countNonZero(imaged);
  const auto share = [&](const cv::Mat& m) { return n ? double(cv::countNonZero(m & imaged)) / n : 0.0; };
  out.removed_behind = share(om & behindS);
  out.removed_ground = share(om & groundS);
  out.kept_front = share(om & frontS);
  out.added_front = share(addS & ~om);
  cv::Mat revised = (om & ~releaseS) | (addS & imaged);
  out.mask = majorityFilter(revised, majority_size) & imaged;
  out.polluted_fraction = share(out.mask);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ctx.setProgress(1.0, "parallax");
  return out;
}

}  // namespace fl::mosaic
