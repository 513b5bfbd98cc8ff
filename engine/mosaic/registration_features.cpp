// The registration's feature and pair helpers (fl::mosaic::detail): see registration_internal.h.
#include "engine/mosaic/registration_internal.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "engine/core/error.h"

namespace fl::mosaic::detail {

cv::Mat toGray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat gray;
  cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return gray;
}

Features detect(const cv::Mat& image, const cv::Mat& mask, const RegistrationOptions& o) {
  Features f;
  const cv::Mat gray = toGray(image);
  f.gray = gray;
  if (o.features == FeatureType::Orb) {
    // A low FAST threshold so plaster/brick textures still give corners; the Harris score
    // then keeps the best max_features.
    auto orb = cv::ORB::create(o.max_features, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31, 8);
    orb->detectAndCompute(gray, mask, f.keypoints, f.descriptors);
  } else {
    auto akaze = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, 0.0005f);
    akaze->detect(gray, f.keypoints, mask);
    cv::KeyPointsFilter::retainBest(f.keypoints, o.max_features);
    akaze->compute(gray, f.keypoints, f.descriptors);
  }
  return f;
}

namespace {

// Hamming distance of two binary descriptors, inlined (64-bit popcounts): the radius matcher
// calls it ~10^6 times per frame pair, where cv::hal's dispatch overhead dominated.
inline int hamming(const cv::Mat& da, int i, const cv::Mat& db, int j) {
  const uchar* a = da.ptr<uchar>(i);
  const uchar* b = db.ptr<uchar>(j);
  const int n = da.cols;
  int d = 0, k = 0;
  for (; k + 8 <= n; k += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a + k, 8);
    std::memcpy(&y, b + k, 8);
    d += __builtin_popcountll(x ^ y);
  }
  for (; k < n; ++k) d += __builtin_popcount(static_cast<unsigned>(a[k] ^ b[k]));
  return d;
}

}  // namespace

// Putative matches a -> b: best / second-best ratio test, optionally mutual. If `radius` > 0,
// candidates are restricted to keypoints of b within `radius` px of a's position (used on
// pre-aligned warped frames, where it is both faster and far less ambiguous).
std::vector<std::pair<int, int>> matchFeatures(const Features& fa, const Features& fb,
                                               const RegistrationOptions& o, double radius,
                                               const geometry::Homography& prior) {
  std::vector<std::pair<int, int>> out;
  const int na = static_cast<int>(fa.keypoints.size());
  const int nb = static_cast<int>(fb.keypoints.size());
  if (na < 2 || nb < 2) return out;
  constexpr int kBig = std::numeric_limits<int>::max();
  std::vector<int> bestA(na, -1), bestDistA(na, kBig), secondA(na, kBig);
  std::vector<int> bestB(nb, -1), bestDistB(nb, kBig);

  auto consider = [&](int i, int j) {
    const int d = hamming(fa.descriptors, i, fb.descriptors, j);
    if (d < bestDistA[i]) {
      secondA[i] = bestDistA[i];
      bestDistA[i] = d;
      bestA[i] = j;
    } else if (d < secondA[i]) {
      secondA[i] = d;
    }
    if (d < bestDistB[j]) {
      bestDistB[j] = d;
      bestB[j] = i;
    }
  };

  if (radius > 0.0) {
    // Grid of b's keypoints with cell size = radius.
    float maxX = 0, maxY = 0;
    for (const auto& k : fb.keypoints) {
      maxX = std::max(maxX, k.pt.x);
      maxY = std::max(maxY, k.pt.y);
    }
    const double cell = radius;
    const int gw = static_cast<int>(maxX / cell) + 1, gh = static_cast<int>(maxY / cell) + 1;
    std::vector<std::vector<int>> grid(static_cast<std::size_t>(gw) * gh);
    for (int j = 0; j < nb; ++j) {
      const int cx = static_cast<int>(fb.keypoints[j].pt.x / cell);
      const int cy = static_cast<int>(fb.keypoints[j].pt.y / cell);
      grid[static_cast<std::size_t>(cy) * gw + cx].push_back(j);
    }
    const double r2 = radius * radius;
    for (int i = 0; i < na; ++i) {
      const cv::Point2d pp = geometry::mapPoint(prior, cv::Point2d(fa.keypoints[i].pt));
      if (!(pp.x >= -radius && pp.y >= -radius && pp.x < maxX + radius && pp.y < maxY + radius))
        continue;
      const cv::Point2f p(static_cast<float>(std::max(0.0, pp.x)), static_cast<float>(std::max(0.0, pp.y)));
      const int cx = static_cast<int>(p.x / cell), cy = static_cast<int>(p.y / cell);
      for (int y = std::max(0, cy - 1); y <= std::min(gh - 1, cy + 1); ++y)
        for (int x = std::max(0, cx - 1); x <= std::min(gw - 1, cx + 1); ++x)
          for (int j : grid[static_cast<std::size_t>(y) * gw + x]) {
            const cv::Point2f d = fb.keypoints[j].pt - p;
            if (d.x * d.x + d.y * d.y <= r2) consider(i, j);
          }
    }
  } else {
    cv::BFMatcher matcher(cv::NORM_HAMMING);
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(fa.descriptors, fb.descriptors, knn, 2);
    for (const auto& m : knn) {
      if (m.empty()) continue;
      const int i = m[0].queryIdx;
      bestA[i] = m[0].trainIdx;
      bestDistA[i] = static_cast<int>(m[0].distance);
      secondA[i] = m.size() > 1 ? static_cast<int>(m[1].distance) : kBig;
    }
    if (o.cross_check) {
      std::vector<cv::DMatch> back;
      matcher.match(fb.descriptors, fa.descriptors, back);
      for (const auto& m : back) bestB[m.queryIdx] = m.trainIdx;
    }
  }

  for (int i = 0; i < na; ++i) {
    const int j = bestA[i];
    if (j < 0) continue;
    if (secondA[i] != kBig && bestDistA[i] >= o.ratio * secondA[i]) continue;
    if (o.cross_check && bestB[j] != i) continue;
    out.emplace_back(i, j);
  }
  return out;
}

// ORB keypoints are located only to the pixel (worse on coarse pyramid levels), which shows as
// ~0.8 px pair residuals and several px of chained drift. Each putative match is therefore
// refined to sub-pixel accuracy by Lucas–Kanade tracking of a's point into b, started at the
// matched keypoint; matches LK cannot confirm within `max_shift` px are dropped.
void refineMatches(const cv::Mat& grayA, const cv::Mat& grayB, const std::vector<cv::Point2f>& src,
                   std::vector<cv::Point2f>& dst, std::vector<uchar>& keep, double max_shift) {
  keep.assign(src.size(), 1);
  if (src.empty()) return;
  std::vector<cv::Point2f> tracked = dst;
  std::vector<uchar> status;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(grayA, grayB, src, tracked, status, err, {15, 15}, 1,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01),
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  const float m2 = static_cast<float>(max_shift * max_shift);
  for (std::size_t k = 0; k < src.size(); ++k) {
    const cv::Point2f d = tracked[k] - dst[k];
    if (!status[k] || d.x * d.x + d.y * d.y > m2) {
      keep[k] = 0;
      continue;
    }
    dst[k] = tracked[k];
  }
}

// Deterministic seed per estimate: the options' seed mixed with a call-site key.
std::uint64_t mixSeed(std::uint64_t seed, std::uint64_t key) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (key + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Robust homography src -> dst (minimal 4-point samples), seeded so results are repeatable.
Estimate estimateHomography(const std::vector<cv::Point2f>& src, const std::vector<cv::Point2f>& dst,
                            const RegistrationOptions& o, std::uint64_t key) {
  Estimate e;
  if (src.size() < 4) return e;
  const std::uint64_t s = mixSeed(o.seed, key);
  cv::Mat H;
  cv::Mat mask;
  if (o.estimator == HomographyEstimator::Ransac) {
    cv::theRNG().state = s == 0 ? 1 : s;  // cv::RNG state must be non-zero
    H = cv::findHomography(src, dst, cv::RANSAC, o.ransac_reproj_px, mask, o.ransac_max_iters,
                           o.ransac_confidence);
  } else {
    cv::UsacParams p;
    p.confidence = o.ransac_confidence;
    p.isParallel = false;  // parallel USAC is not repeatable
    p.loIterations = 10;
    p.loMethod = cv::LOCAL_OPTIM_SIGMA;
    p.loSampleSize = 14;
    p.maxIterations = o.ransac_max_iters;
    p.neighborsSearch = cv::NEIGH_GRID;
    p.randomGeneratorState = static_cast<int>(s & 0x7fffffff);
    p.sampler = cv::SAMPLING_UNIFORM;
    p.score = cv::SCORE_METHOD_MAGSAC;
    p.threshold = o.ransac_reproj_px;
    H = cv::findHomography(src, dst, mask, p);
  }
  if (H.empty() || mask.empty()) return e;
  H.convertTo(H, CV_64F);
  for (int i = 0; i < 9; ++i) e.H.val[i] = H.at<double>(i / 3, i % 3);
  e.H = geometry::normalized(e.H);
  e.inlier.assign(mask.begin<uchar>(), mask.end<uchar>());
  e.inliers = cv::countNonZero(mask);
  e.ok = std::isfinite(cv::determinant(cv::Mat(e.H))) && std::abs(cv::determinant(cv::Mat(e.H))) > 1e-8;
  return e;
}

double rmsResidual(const geometry::Homography& H, const std::vector<cv::Point2f>& a,
                   const std::vector<cv::Point2f>& b) {
  if (a.empty()) return 0.0;
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const cv::Point2d q = geometry::mapPoint(H, cv::Point2d(a[i]));
    const double dx = q.x - b[i].x, dy = q.y - b[i].y;
    sum += dx * dx + dy * dy;
  }
  return std::sqrt(sum / static_cast<double>(a.size()));
}

// Sanity of a frame-to-frame homography for a lateral scan: no mirror, no collapse, and the
// frame's area changes by less than 4x. Anything else is a wrong model, not a camera motion.
bool plausible(const geometry::Homography& H, cv::Size size) {
  const cv::Point2d c[4] = {{0, 0}, {double(size.width), 0},
                            {double(size.width), double(size.height)}, {0, double(size.height)}};
  std::vector<cv::Point2f> q;
  for (const auto& p : c) {
    const double w = H(2, 0) * p.x + H(2, 1) * p.y + H(2, 2);
    if (!(w > 1e-6)) return false;  // corner behind the camera / at infinity
    const cv::Point2d m = geometry::mapPoint(H, p);
    q.emplace_back(static_cast<float>(m.x), static_cast<float>(m.y));
  }
  if (!cv::isContourConvex(q)) return false;
  const double ratio = std::abs(cv::contourArea(q, true)) / (double(size.width) * size.height);
  return ratio > 0.25 && ratio < 4.0;
}

PairRegistration registerFeatures(const Features& fa, const Features& fb, cv::Size sizeA,
                                  const RegistrationOptions& o, const std::string& what,
                                  std::uint64_t key, double radius,
                                  const geometry::Homography& prior) {
  PairRegistration r;
  const auto matches = matchFeatures(fa, fb, o, radius, prior);
  r.matches = static_cast<int>(matches.size());
  if (r.matches < o.min_inliers) {
    throw InputError(what, "only " + std::to_string(r.matches) + " feature matches (" +
                               std::to_string(fa.keypoints.size()) + " and " +
                               std::to_string(fb.keypoints.size()) +
                               " features); cannot register (a blank wall with no features, or "
                               "frames that do not overlap?)");
  }
  std::vector<cv::Point2f> src, dst;
  for (const auto& [i, j] : matches) {
    src.push_back(fa.keypoints[i].pt);
    dst.push_back(fb.keypoints[j].pt);
  }
  if (static_cast<int>(src.size()) > o.max_matches) {
    // Enough for RANSAC and the plane search; an even stride keeps the spatial spread.
    const double stride = double(src.size()) / o.max_matches;
    std::vector<cv::Point2f> s2, d2;
    for (int k = 0; k < o.max_matches; ++k) {
      const auto idx = static_cast<std::size_t>(k * stride);
      s2.push_back(src[idx]);
      d2.push_back(dst[idx]);
    }
    src.swap(s2);
    dst.swap(d2);
  }
  if (o.subpixel) {
    std::vector<uchar> keep;
    refineMatches(fa.gray, fb.gray, src, dst, keep, 2.0);
    std::size_t n = 0;
    for (std::size_t k = 0; k < src.size(); ++k)
      if (keep[k]) {
        src[n] = src[k];
        dst[n] = dst[k];
        ++n;
      }
    src.resize(n);
    dst.resize(n);
  }
  Estimate e = estimateHomography(src, dst, o, key);
  if (e.ok && e.inliers >= o.min_inliers && o.max_planes > 1) {
    // RANSAC returns the plane with the most matches, which can be a large textured occluder
    // (a tree near the camera) instead of the facade. Other well-supported planes are
    // looked for among the outliers; for a camera scanning along the facade the facade is the
    // farthest plane, i.e. the one with the smallest image motion (§4.1.2: foreground
    // objects "move due to parallax").
    const auto motion = [&](const geometry::Homography& H) {
      double m = 0.0;
      for (double fy : {0.25, 0.5, 0.75})
        for (double fx : {0.25, 0.5, 0.75}) {
          const cv::Point2d p(fx * sizeA.width, fy * sizeA.height);
          const cv::Point2d q = geometry::mapPoint(H, p);
          m += std::hypot(q.x - p.x, q.y - p.y);
        }
      return m / 9.0;
    };
    double bestMotion = motion(e.H);
    searchFurtherPlanes(
        src, dst, o, o.max_planes, std::max(o.min_inliers, static_cast<int>(o.min_plane_support * e.inliers)), e,
        [&](int plane) { return key * 16 + static_cast<std::uint64_t>(plane); },
        [&](const Estimate& alt) { return plausible(alt.H, sizeA); },
        [&](const Estimate& alt, const std::vector<std::size_t>&) {
          // Only a clearly distinct plane counts: a facade's own residual points (just over
          // the threshold) can form a near-copy of the first plane with marginally smaller motion.
          const double m = motion(alt.H);
          if (m >= bestMotion - std::max(2.0, 0.05 * bestMotion)) return false;
          bestMotion = m;
          return true;
        });
  }
  if (!e.ok || e.inliers < o.min_inliers) {
    throw InputError(what, "only " + std::to_string(e.inliers) + " RANSAC inliers of " +
                               std::to_string(r.matches) +
                               " matches; cannot register (a blank wall with no features, or "
                               "frames that do not overlap?)");
  }
  if (!plausible(e.H, sizeA)) {
    throw InputError(what, "the estimated homography is degenerate (mirrors, collapses or "
                           "rescales the frame by more than 4x); cannot register");
  }
  r.H = e.H;
  r.inliers = e.inliers;
  for (std::size_t k = 0; k < src.size(); ++k)
    if (e.inlier[k]) {
      r.pts_a.push_back(src[k]);
      r.pts_b.push_back(dst[k]);
    }
  r.rms_px = rmsResidual(r.H, r.pts_a, r.pts_b);
  return r;
}

// The n keypoints with the strongest response (and their descriptors).
Features strongest(const Features& f, int n) {
  if (static_cast<int>(f.keypoints.size()) <= n) return f;
  std::vector<int> idx(f.keypoints.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) {
    return f.keypoints[a].response > f.keypoints[b].response;
  });
  idx.resize(static_cast<std::size_t>(n));
  Features out;
  out.gray = f.gray;
  out.descriptors = cv::Mat(n, f.descriptors.cols, f.descriptors.type());
  for (int k = 0; k < n; ++k) {
    out.keypoints.push_back(f.keypoints[idx[k]]);
    f.descriptors.row(idx[k]).copyTo(out.descriptors.row(k));
  }
  return out;
}

// Region of the reference frame covered by frame footprint `bounds`, as integer pixels.
cv::Rect toRect(const cv::Rect2d& r) {
  const int x0 = static_cast<int>(std::floor(r.x)), y0 = static_cast<int>(std::floor(r.y));
  const int x1 = static_cast<int>(std::ceil(r.x + r.width));
  const int y1 = static_cast<int>(std::ceil(r.y + r.height));
  return {x0, y0, x1 - x0, y1 - y0};
}

// Frame warped into `roi` of the reference frame with H (frame -> reference) plus its valid
// area (eroded so that detection ignores the black border).
void warpInto(const cv::Mat& frame, const geometry::Homography& H, const cv::Rect& roi, cv::Mat& out,
              cv::Mat& mask) {
  const geometry::Homography T = geometry::translation(-roi.x, -roi.y) * H;
  const cv::Mat gray = toGray(frame);
  cv::warpPerspective(gray, out, cv::Mat(T), roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  const cv::Mat ones(frame.size(), CV_8U, cv::Scalar(255));
  cv::warpPerspective(ones, mask, cv::Mat(T), roi.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, {15, 15}));
}

// Adjacent-pair residual in reference coordinates (see SequenceRegistration).
double chainResidual(const SequenceRegistration& reg, std::vector<double>* perFrame) {
  return pairResidual(reg, reg.to_reference, perFrame);
}

std::string pairName(const std::vector<std::string>& names, int a, int b) {
  return "frames " + std::to_string(a) + "→" + std::to_string(b) + " (" + names[a] + ", " +
         names[b] + ")";
}

// H: a -> b for two frames adjacent in the kept sequence. With a prior (the previous pair's
// motion: the camera moves smoothly), guided matching searches only near the prediction —
// far cheaper than brute force over all descriptors and less fooled by repeated windows and
// bricks. Without one (or when the camera jerked), brute-force matching of the strongest 1000
// keypoints gives a coarse homography (16x cheaper than all-against-all), then guided
// matching uses every keypoint; brute force over all keypoints is the last resort.
PairRegistration registerAdjacent(const Features& fa, const Features& fb, cv::Size size,
                                  const RegistrationOptions& options, const std::string& what,
                                  int key, bool havePrior, const geometry::Homography& prior,
                                  const JobContext& ctx) {
  const double side = std::max(size.width, size.height);
  if (havePrior) {
    try {
      return registerFeatures(fa, fb, size, options, what, key, 0.06 * side + 10.0, prior);
    } catch (const InputError& e) {
      ctx.log(LogLevel::Debug, "guided matching failed, brute-force fallback: " + std::string(e.what()));
    }
  }
  try {
    const PairRegistration coarse =
        registerFeatures(strongest(fa, 1000), strongest(fb, 1000), size, options, what, key);
    return registerFeatures(fa, fb, size, options, what, key, 0.02 * side + 6.0, coarse.H);
  } catch (const InputError& e) {
    ctx.log(LogLevel::Debug, "coarse matching failed, brute force: " + std::string(e.what()));
  }
  return registerFeatures(fa, fb, size, options, what, key);
}

// w_max / w_min of H's projective denominator over the frame's corners: 1 for an affine
// (fronto-parallel) view, growing as the view turns away from the reference frame's plane.
double perspectiveRatio(const geometry::Homography& H, cv::Size size) {
  double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
  for (const cv::Point2d p : {cv::Point2d(0, 0), cv::Point2d(size.width, 0), cv::Point2d(size.width, size.height),
                              cv::Point2d(0, size.height)}) {
    const double w = std::abs(H(2, 0) * p.x + H(2, 1) * p.y + H(2, 2));
    lo = std::min(lo, w);
    hi = std::max(hi, w);
  }
  return lo > 0.0 ? hi / lo : std::numeric_limits<double>::infinity();
}

// First row of the reference frame taken as ground: below the facade's base, i.e. the lowest
// of the reference pairs' inliers (the dominant plane's points: multi-plane RANSAC keeps the
// farthest plane, §4.1.2), 99th percentile against strays, plus 2 % of the height. -1 when
// the inliers are too few to say or reach the bottom of the frame.
int groundRow(const SequenceRegistration& reg, cv::Size size) {
  std::vector<float> ys;
  const int ref = reg.reference;
  for (const auto& p : reg.pairs) {
    if (p.b == ref) for (const auto& q : p.pts_b) ys.push_back(q.y);
    if (p.a == ref) for (const auto& q : p.pts_a) ys.push_back(q.y);
  }
  if (ys.size() < 50) return -1;
  const std::size_t k = static_cast<std::size_t>(0.99 * double(ys.size() - 1));
  std::nth_element(ys.begin(), ys.begin() + static_cast<std::ptrdiff_t>(k), ys.end());
  const int row = static_cast<int>(std::ceil(ys[k] + 0.02 * size.height));
  return row < size.height - 8 ? row : -1;
}

// Removes kept frames `drop` (indices among the kept, each at an end of the kept run once
// those before it are gone) from every per-frame list of reg, keeping the pairs a chain.
void dropKept(SequenceRegistration& reg, std::vector<int> drop) {
  std::sort(drop.rbegin(), drop.rend());  // highest first: the lower indices stay valid
  for (const int t : drop) {
    const int last = static_cast<int>(reg.kept.size()) - 1;
    const auto at = [t](auto& v) { v.erase(v.begin() + t); };
    at(reg.kept);
    at(reg.to_reference);
    at(reg.chained);
    at(reg.frame_rms_px);
    at(reg.direct_shift_px);
    at(reg.direct_inliers);
    reg.pairs.erase(reg.pairs.begin() + (t == 0 ? 0 : std::min(t, last) - 1));
    for (int i = 0; i < static_cast<int>(reg.pairs.size()); ++i) {
      reg.pairs[i].a = i;
      reg.pairs[i].b = i + 1;
    }
    if (t < reg.reference) --reg.reference;
  }
}

}  // namespace fl::mosaic::detail
