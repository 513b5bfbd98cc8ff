#include "engine/mosaic/plane_align.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/video/tracking.hpp>

#include "engine/core/error.h"
#include "engine/core/memory.h"

namespace fl::mosaic {

void PlaneAlignOptions::Check() const {
  require(scale > 0.05 && scale <= 1.0, "scale", "must be in (0.05, 1]");
  require(rounds >= 1 && rounds <= 5, "rounds", "must be in [1, 5]");
  require(max_points >= 20 && max_points <= 100000, "max_points", "must be in [20, 100000]");
  require(min_inliers >= 8, "min_inliers", "must be >= 8");
  require(ransac_px > 0.0 && ransac_px < 50.0, "ransac_px", "must be in (0, 50) px");
  require(max_shift_px > 0.0, "max_shift_px", "must be > 0 px");
  require(min_coverage >= 2, "min_coverage", "must be >= 2 frames");
  require(region_mad_quantile > 0.0 && region_mad_quantile <= 1.0, "region_mad_quantile",
          "must be in (0, 1]");
  require(min_region_fraction >= 0.0 && min_region_fraction < 1.0, "min_region_fraction",
          "must be in [0, 1)");
}

namespace {

// A frame's gray image at the alignment scale: `roi` in the scaled mosaic.
struct Small {
  cv::Rect roi;
  cv::Mat gray;  // CV_8U
  cv::Mat mask;  // CV_8U 0/255, valid pixels
};

cv::Mat grayOf(const cv::Mat& frame) {
  if (frame.channels() == 1) return frame;
  cv::Mat g;
  cv::cvtColor(frame, g, frame.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return g;
}

// Warps the frame straight from its own pixels to the scaled mosaic (one interpolation, not a
// resize of W_t, whose rounding would offset frames against each other by up to half a pixel),
// low-passed first so the downscale does not alias, divided by its mean exposure gain.
Small warpSmall(const cv::Mat& frame, const geometry::Homography& to_mosaic, double s, cv::Size small_size,
                double gain) {
  Small f;
  const geometry::Homography Hs = geometry::normalized(cv::Matx33d(s, 0, 0, 0, s, 0, 0, 0, 1) * to_mosaic);
  const cv::Rect2d b = geometry::mappedBounds(Hs, frame.size());
  const int x0 = std::max(0, static_cast<int>(std::floor(b.x)));
  const int y0 = std::max(0, static_cast<int>(std::floor(b.y)));
  const int x1 = std::min(small_size.width, static_cast<int>(std::ceil(b.x + b.width)));
  const int y1 = std::min(small_size.height, static_cast<int>(std::ceil(b.y + b.height)));
  f.roi = cv::Rect(x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0));
  if (f.roi.empty()) return f;
  cv::Mat g = grayOf(frame);
  if (s < 0.99) {
    cv::Mat blurred;
    cv::GaussianBlur(g, blurred, {0, 0}, 0.5 / s);
    g = blurred;
  }
  if (std::abs(gain - 1.0) > 1e-3) {
    cv::Mat c;
    g.convertTo(c, CV_8U, 1.0 / gain);
    g = c;
  }
  const cv::Mat T(geometry::translation(-x0, -y0) * Hs);
  cv::warpPerspective(g, f.gray, T, f.roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  const cv::Mat ones(frame.size(), CV_8U, cv::Scalar(255));
  cv::warpPerspective(ones, f.mask, T, f.roi.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  cv::erode(f.mask, f.mask, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  return f;
}

// Per-pixel gray median over the frames that see it, the coverage, and how much the frames
// disagree with it beyond a pixel of misalignment: the median over the timeline of each value's
// distance to the median's range in the 3x3 neighbourhood (window edges a pixel off still
// agree, so the plane region keeps the edges the tracks need; parallax and occluders do not).
void consensus(const std::vector<Small>& fs, cv::Size size, cv::Mat& median, cv::Mat& mad, cv::Mat& coverage,
               cv::Mat& lo, cv::Mat& hi) {
  median = cv::Mat::zeros(size, CV_8U);
  mad = cv::Mat::zeros(size, CV_32F);
  coverage = cv::Mat::zeros(size, CV_8U);
  const int N = static_cast<int>(fs.size());
  const auto active = [&](int y, std::vector<int>& a) {
    a.clear();
    for (int t = 0; t < N; ++t)
      if (y >= fs[t].roi.y && y < fs[t].roi.y + fs[t].roi.height) a.push_back(t);
  };
  cv::parallel_for_(cv::Range(0, size.height), [&](const cv::Range& rows) {
    std::vector<float> v(static_cast<std::size_t>(N));
    std::vector<int> act;
    for (int y = rows.start; y < rows.end; ++y) {
      active(y, act);
      for (int x = 0; x < size.width; ++x) {
        int n = 0;
        for (const int t : act) {
          const cv::Rect& r = fs[t].roi;
          if (x < r.x || x >= r.x + r.width || !fs[t].mask.at<uchar>(y - r.y, x - r.x)) continue;
          v[n++] = fs[t].gray.at<uchar>(y - r.y, x - r.x);
        }
        if (n == 0) continue;
        std::nth_element(v.begin(), v.begin() + n / 2, v.begin() + n);
        median.at<uchar>(y, x) = static_cast<uchar>(v[n / 2]);
        coverage.at<uchar>(y, x) = static_cast<uchar>(std::min(n, 255));
      }
    }
  });
  cv::Mat forMin = median.clone();
  forMin.setTo(255, coverage == 0);
  cv::erode(forMin, lo, cv::Mat());
  cv::dilate(median, hi, cv::Mat());
  cv::parallel_for_(cv::Range(0, size.height), [&](const cv::Range& rows) {
    std::vector<float> d(static_cast<std::size_t>(N));
    std::vector<int> act;
    for (int y = rows.start; y < rows.end; ++y) {
      active(y, act);
      for (int x = 0; x < size.width; ++x) {
        const int a = lo.at<uchar>(y, x), b = hi.at<uchar>(y, x);
        int n = 0;
        for (const int t : act) {
          const cv::Rect& r = fs[t].roi;
          if (x < r.x || x >= r.x + r.width || !fs[t].mask.at<uchar>(y - r.y, x - r.x)) continue;
          const int g = fs[t].gray.at<uchar>(y - r.y, x - r.x);
          d[n++] = static_cast<float>(g < a ? a - g : (g > b ? g - b : 0));
        }
        if (n == 0) continue;
        std::nth_element(d.begin(), d.begin() + n / 2, d.begin() + n);
        mad.at<float>(y, x) = d[n / 2];
      }
    }
  });
}

}  // namespace

PlaneAlignResult alignToDominantPlane(std::vector<WarpedFrame>& warped, const std::vector<cv::Mat>& frames,
                                      const std::vector<geometry::Homography>& to_mosaic,
                                      const std::vector<cv::Vec3d>& exposure, cv::Size mosaic_size,
                                      const PlaneAlignOptions& options,
                                      std::int64_t memory_budget, const JobContext& ctx) {
  options.Check();
  const int N = static_cast<int>(frames.size());
  if (warped.size() != frames.size() || to_mosaic.size() != frames.size() || exposure.size() != frames.size())
    throw InputError("plane alignment", "frames, warped frames, homographies and gains differ in number");
  PlaneAlignResult res;
  res.to_mosaic = to_mosaic;
  res.shift_px.assign(static_cast<std::size_t>(N), 0.0);
  res.inlier_share.assign(static_cast<std::size_t>(N), 0.0);
  if (N < 3) return res;  // no consensus of two
  const auto sizeAt = [&](double sc) {
    return cv::Size(std::max(1, static_cast<int>(std::lround(mosaic_size.width * sc))),
                    std::max(1, static_cast<int>(std::lround(mosaic_size.height * sc))));
  };
  const double s = options.scale;
  const cv::Size small = sizeAt(s);
  // Per frame its scaled gray + mask, the canvas (median, MAD, coverage, range, region) and
  // the trackers' pyramids for the frames aligned at once (~40 bytes a scaled footprint pixel).
  {
    double bytes = 14.0 * double(small.area());
    double largest = 0.0;
    for (int t = 0; t < N; ++t) {
      const double a = geometry::mappedBounds(to_mosaic[t], frames[t].size()).area() * s * s;
      bytes += 2.0 * a;
      largest = std::max(largest, a);
    }
    bytes += 2.0 * 40.0 * largest + 2.0 * double(frames[0].total());  // two at a time + gray copies
    checkBudget(bytes, resolveMemoryBudget(memory_budget), "sequence",
                "the plane alignment of " + std::to_string(N) + " frames (" + std::to_string(small.width) +
                    "x" + std::to_string(small.height) + ")");
  }
  const auto gainOf = [&](int t) { return (exposure[t][0] + exposure[t][1] + exposure[t][2]) / 3.0; };
  std::vector<Small> fs(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) fs[t] = warpSmall(frames[t], res.to_mosaic[t], s, small, gainOf(t));

  std::vector<char> moved(static_cast<std::size_t>(N), 0);
  // The plane region of a consensus: seen by enough frames (of `have`), whose values agree.
  const auto planeRegion = [&](const cv::Mat& mad, const cv::Mat& coverage, int have) {
    cv::Mat seen = coverage >= std::max(1, std::min(options.min_coverage, have));
    std::vector<float> m;
    m.reserve(static_cast<std::size_t>(cv::countNonZero(seen)));
    for (int y = 0; y < mad.rows; ++y)
      for (int x = 0; x < mad.cols; ++x)
        if (seen.at<uchar>(y, x)) m.push_back(mad.at<float>(y, x));
    if (m.empty()) return cv::Mat(mad.size(), CV_8U, cv::Scalar(0));
    const std::size_t q =
        std::min(m.size() - 1, static_cast<std::size_t>(options.region_mad_quantile * double(m.size())));
    std::nth_element(m.begin(), m.begin() + static_cast<std::ptrdiff_t>(q), m.end());
    const float madMax = std::max(m[q], 3.0f);  // sensor noise agrees too
    return cv::Mat(seen & (mad <= madMax));
  };
  // The correction C (mosaic -> mosaic, W_t'(x) = W_t(C x)) that aligns frame t to the
  // consensus `median` on `region`; false when there is none to trust.
  const auto alignOne = [&](int t, const cv::Mat& median, const cv::Mat& region, int levels, double maxShift,
                            geometry::Homography& C, double& share) {
    const Small& f = fs[t];
    if (f.roi.area() < 32 * 32) return false;
    const cv::Mat mask = f.mask & region(f.roi);
    const int inRegion = cv::countNonZero(mask);
    if (inRegion < 500 || inRegion < options.min_region_fraction * cv::countNonZero(f.mask)) return false;
    // Corners of the consensus on the plane region, tracked into the frame (pyramidal
    // Lucas-Kanade, forward and back), then a RANSAC fit: the frame's own occluders (a
    // minority of the timeline, so the consensus is the facade there) and what is left of
    // parallax are outliers of that fit instead of pulling it.
    const cv::Mat tp = median(f.roi);
    std::vector<cv::Point2f> p0, p1, pb;
    cv::goodFeaturesToTrack(tp, p0, options.max_points, 0.003, 3.0, mask, 5);
    if (static_cast<int>(p0.size()) < options.min_inliers) return false;
    std::vector<uchar> st, stb;
    std::vector<float> err;
    const cv::TermCriteria tc(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01);
    cv::calcOpticalFlowPyrLK(tp, f.gray, p0, p1, st, err, {15, 15}, levels, tc);
    cv::calcOpticalFlowPyrLK(f.gray, tp, p1, pb, stb, err, {15, 15}, levels, tc);
    const double sc = s;
    const float maxMove = static_cast<float>(maxShift * sc);
    std::vector<cv::Point2f> a0, a1;
    for (std::size_t k = 0; k < p0.size(); ++k) {
      if (!st[k] || !stb[k]) continue;
      const cv::Point2f d = pb[k] - p0[k];
      if (d.x * d.x + d.y * d.y > 0.25f) continue;  // forward-backward disagree by > 0.5 px
      const cv::Point2f mv = p1[k] - p0[k];
      if (mv.x * mv.x + mv.y * mv.y > maxMove * maxMove) continue;
      a0.push_back(p0[k]);
      a1.push_back(p1[k]);
    }
    if (static_cast<int>(a0.size()) < options.min_inliers) return false;
    std::vector<uchar> inl;
    // An affine correction: what the chain leaves is mostly a shift, a slight rotation and
    // scale; projective terms fitted to the tracks of one frame's overlap extrapolate badly to
    // its far corners.
    const cv::Mat Af = cv::estimateAffine2D(a0, a1, inl, cv::RANSAC, options.ransac_px * sc, 2000, 0.995, 10);
    const int inliers = Af.empty() ? 0 : cv::countNonZero(inl);
    if (inliers < options.min_inliers) return false;
    cv::Matx33d Wd = cv::Matx33d::eye();
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 3; ++j) Wd(i, j) = Af.at<double>(i, j);
    // The fit maps consensus (template) pixels to the frame's, in the scaled ROI's coordinates.
    const geometry::Homography A = geometry::translation(-f.roi.x, -f.roi.y) * geometry::Homography(sc, 0, 0, 0, sc, 0, 0, 0, 1);
    const geometry::Homography Cm = geometry::normalized(A.inv() * Wd * A);
    // How far the correction moves the frame, over its footprint's corners (mosaic px).
    const cv::Rect big(cvRound(f.roi.x / sc), cvRound(f.roi.y / sc), cvRound(f.roi.width / sc),
                       cvRound(f.roi.height / sc));
    const geometry::Homography Cl = geometry::translation(-big.x, -big.y) * Cm * geometry::translation(big.x, big.y);
    const double shift = geometry::cornerDistance(Cl, geometry::Homography::eye(), big.size());
    share = double(inliers) / double(a0.size());
    if (!std::isfinite(shift) || shift > maxShift) return false;
    C = Cm;
    return true;
  };
  const auto apply = [&](int t, const geometry::Homography& C) {
    const geometry::Homography before = res.to_mosaic[t];
    res.to_mosaic[t] = geometry::normalized(C.inv() * res.to_mosaic[t]);
    res.shift_px[t] += geometry::cornerDistance(res.to_mosaic[t], before, frames[t].size());
    fs[t] = warpSmall(frames[t], res.to_mosaic[t], s, small, gainOf(t));
    moved[t] = 1;
  };
  const int rounds = options.rounds;
  for (int round = 0; round < rounds; ++round) {
    // One pyramid level: the corrections sought are a few pixels, and deeper levels let a
    // track jump to the next window of a repeated facade.
    const double maxShift = options.max_shift_px;
    const int levels = 1;
    const JobContext rc = ctx.sub(double(round) / rounds, double(round + 1) / rounds);
    rc.setProgress(0.0, "aligning to the facade plane");
    int corrected = 0;
    {
      cv::Mat median, mad, coverage, lo, hi;
      consensus(fs, small, median, mad, coverage, lo, hi);
      rc.throwIfCancelled();
      const cv::Mat region = planeRegion(mad, coverage, N);
      const int imaged = cv::countNonZero(coverage > 0);
      res.region_fraction = imaged ? double(cv::countNonZero(region)) / imaged : 0.0;
      std::vector<geometry::Homography> C(static_cast<std::size_t>(N), geometry::Homography::eye());
      std::vector<char> ok(static_cast<std::size_t>(N), 0);
      std::vector<double> share(static_cast<std::size_t>(N), 0.0);
      cv::parallel_for_(cv::Range(0, N), [&](const cv::Range& r) {
        for (int t = r.start; t < r.end; ++t) {
          if (ctx.stopRequested()) return;
          ok[t] = alignOne(t, median, region, levels, maxShift, C[t], share[t]) ? 1 : 0;
        }
      });
      rc.throwIfCancelled();
      for (int t = 0; t < N; ++t) {
        res.inlier_share[t] = share[t];
        if (!ok[t]) continue;
        apply(t, C[t]);
        ++corrected;
      }
    }
    res.corrected = corrected;
    ctx.log(LogLevel::Debug, "plane alignment round " + std::to_string(round + 1) + ": " +
                                 std::to_string(corrected) + "/" + std::to_string(N) +
                                 " frames corrected, plane region " +
                                 std::to_string(100.0 * res.region_fraction) + " % of the mosaic");
    rc.setProgress(1.0, "aligning to the facade plane");
  }
  for (int t = 0; t < N; ++t) {
    if (!moved[t]) continue;
    warped[t] = warpFrame(frames[t], res.to_mosaic[t], mosaic_size);
    compensateExposure(warped[t], exposure[t]);
  }
  return res;
}

}  // namespace fl::mosaic
