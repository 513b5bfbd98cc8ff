#include "engine/lattice/tokenizers.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"

namespace fl::lattice {

double LineSegment::length() const { return cv::norm(b - a); }

void RectangleTokenizerOptions::Check() const {
  require(canny_low > 0 && canny_high >= canny_low, "canny_low/canny_high",
          "need 0 < canny_low <= canny_high");
  require(orientations >= 4 && orientations <= 32, "orientations", "must be in [4, 32]");
  require(filter_sigma > 0.3 && filter_sigma < 10, "filter_sigma", "must be in (0.3, 10)");
  require(filter_elongation >= 1 && filter_elongation <= 6, "filter_elongation",
          "must be in [1, 6]");
  require(min_line_pixels >= 3, "min_line_pixels", "must be >= 3");
  require(max_line_thickness > 0, "max_line_thickness", "must be > 0");
  require(tau_theta > 0 && tau_theta < 1, "tau_theta", "must be in (0, 1)");
  require(min_side >= 2, "min_side", "must be >= 2 px");
  require(max_side_fraction > 0 && max_side_fraction <= 1, "max_side_fraction",
          "must be in (0, 1]");
  require(refine_radius >= 0 && refine_radius <= 20, "refine_radius", "must be in [0, 20]");
  require(max_rectangles >= 1, "max_rectangles", "must be >= 1");
  require(duplicate_distance >= 0, "duplicate_distance", "must be >= 0");
  require(duplicate_fraction >= 0 && duplicate_fraction < 0.5, "duplicate_fraction", "must be in [0, 0.5)");
  require(nms_iou > 0 && nms_iou <= 1, "nms_iou", "must be in (0, 1]");
  require(coverage_threshold >= 0 && coverage_threshold < 255, "coverage_threshold", "must be in [0, 255)");
  require(coverage_power >= 0 && coverage_power <= 8, "coverage_power", "must be in [0, 8]");
  require(coverage_alignment >= 0 && coverage_alignment <= 8, "coverage_alignment", "must be in [0, 8]");
  require(surround_contrast >= 0 && surround_contrast <= 8, "surround_contrast", "must be in [0, 8]");
  require(std::isfinite(ext_max_gap), "ext_max_gap", "must be finite (< 0 = unlimited)");
  require(ext_side_support >= 0 && ext_side_support <= 1, "ext_side_support", "must be in [0, 1]");
  for (double f : extra_scales) require(f >= 0.1 && f < 1.0, "extra_scales", "each must be in [0.1, 1)");
}

void DotTokenizerOptions::Check() const {
  require(threshold >= -1 && threshold <= 255, "threshold", "must be -1 (Otsu) or 0..255");
  require(polarity >= -1 && polarity <= 1, "polarity", "must be -1, 0 or +1");
  require(min_area >= 1, "min_area", "must be >= 1");
  require(max_area_fraction > 0 && max_area_fraction <= 1, "max_area_fraction",
          "must be in (0, 1]");
}

void NccTokenizerOptions::Check() const {
  require(patch.width >= 0 && patch.height >= 0, "patch", "width and height must be >= 0");
  require(min_correlation > -1 && min_correlation < 1, "min_correlation", "must be in (-1, 1)");
  require(min_dominance > 0 && min_dominance <= 10, "min_dominance", "must be in (0, 10]");
  require(max_tokens >= 1, "max_tokens", "must be >= 1");
}

void MserTokenizerOptions::Check() const {
  require(delta >= 1, "delta", "must be >= 1");
  require(min_area >= 1, "min_area", "must be >= 1");
  require(max_area_fraction > 0 && max_area_fraction <= 1, "max_area_fraction",
          "must be in (0, 1]");
  require(duplicate_iou > 0 && duplicate_iou <= 1, "duplicate_iou", "must be in (0, 1]");
  require(max_tokens >= 1, "max_tokens", "must be >= 1");
}

namespace {

float bilinear(const cv::Mat& m, double x, double y) {
  x = std::clamp(x, 0.0, m.cols - 1.001);
  y = std::clamp(y, 0.0, m.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = m.ptr<float>(y0);
  const float* r1 = m.ptr<float>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) +
         fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

// Mean |grad I . n| along segment p->q (n its unit normal), shifted by `shift` along n. With
// `coverage` set, also the fraction of the samples whose |grad I . n| exceeds `threshold` —
// or, given ax, ay (|gx|, |gy| max-filtered, coverageImages), whose ax |n.x| + ay |n.y| does.
double sideGradient(const cv::Mat& gx, const cv::Mat& gy, cv::Point2d p, cv::Point2d q,
                    double shift, const cv::Mat* ax = nullptr, const cv::Mat* ay = nullptr,
                    double threshold = 0.0, double* coverage = nullptr) {
  const cv::Point2d d = q - p;
  const double len = cv::norm(d);
  if (len < 1e-9) {
    if (coverage) *coverage = 0.0;
    return 0.0;
  }
  const cv::Point2d u = d / len;
  const cv::Point2d n(-u.y, u.x);
  p += n * shift;
  const int samples = std::clamp(static_cast<int>(len), 2, 40);
  const bool tolerant = coverage && ax && ay;
  double sum = 0.0;
  int on = 0;
  for (int s = 0; s < samples; ++s) {
    const double f = (s + 0.5) / samples;
    const cv::Point2d x = p + d * f;
    const double g = std::abs(bilinear(gx, x.x, x.y) * n.x + bilinear(gy, x.x, x.y) * n.y);
    sum += g;
    if (tolerant)
      on += bilinear(*ax, x.x, x.y) * std::abs(n.x) + bilinear(*ay, x.x, x.y) * std::abs(n.y) > threshold;
    else
      on += g > threshold;
  }
  if (coverage) *coverage = static_cast<double>(on) / samples;
  return sum / samples;
}

// |gx| and |gy| max-filtered over 5 x 5: before refinement the edge coverage (quadScore) looks
// for an edge within 2 px of a side. A step edge's gradient is only ~2 px wide, and an
// unrefined hypothesis (the end points of two segments, §5.3.1) can sit a pixel or two off its
// edges: measured on the side itself a window's coverage could be 0 and the window never
// refined (test LatticeTokens.EdgeCoverageRanksWindowsOverQuadsSpanningSeveral: 25 of 30
// windows tokenized). Refined quads sit on their edges and are measured exactly (the tolerant
// measure after refinement too: synthetic facade seeds 3/4 F1 0.93/0.98 -> 0.88/0.88).
void coverageImages(const cv::Mat& gx, const cv::Mat& gy, cv::Mat& ax, cv::Mat& ay) {
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5));
  cv::dilate(cv::abs(gx), ax, k);
  cv::dilate(cv::abs(gy), ay, k);
}

bool intersectLines(cv::Point2d p1, cv::Point2d d1, cv::Point2d p2, cv::Point2d d2,
                    cv::Point2d& out) {
  const double den = d1.x * d2.y - d1.y * d2.x;
  if (std::abs(den) < 1e-9) return false;
  const cv::Point2d w = p2 - p1;
  const double t = (w.x * d2.y - w.y * d2.x) / den;
  out = p1 + d1 * t;
  return true;
}

double maxAbsCos(const std::array<cv::Point2d, 4>& c) {
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = c[(k + 3) % 4] - c[k];
    const cv::Point2d b = c[(k + 1) % 4] - c[k];
    const double na = cv::norm(a), nb = cv::norm(b);
    if (na < 1e-9 || nb < 1e-9) return 1.0;
    worst = std::max(worst, std::abs(a.dot(b)) / (na * nb));
  }
  return worst;
}

// Mean boundary gradient / 255 (§5.3.1). `weakest`: the weakest side's mean / 255. `coverage`
// (with threshold > 0): the edge coverage, the smallest fraction over the 4 sides of a side's
// samples with a normal gradient above `threshold` (grey levels per px) — on the side, or
// within 2 px given ax, ay (coverageImages): how much of each side actually lies on an image
// edge. Beyond §5.3.1: the mean gradient is earned just as well by a strong edge over half of
// each side, and on real facades the quads spanning a window column
// (long sides on the jambs of two windows, across the bare wall between floors), joining one
// window's top to the next one's bottom, or spanning railing bars then outrank the windows,
// whose frames are edged all round (CMP, 10 facades, token recall of the top 700 under IoU-0.6
// suppression: 0.66 by mean gradient, 0.81 by mean gradient x coverage at threshold 10,
// measured on the side).
double quadScore(const cv::Mat& gx, const cv::Mat& gy, const Token& t, double* weakest = nullptr,
                 const cv::Mat* ax = nullptr, const cv::Mat* ay = nullptr, double threshold = 0.0,
                 double* coverage = nullptr) {
  double s = 0.0, lo = 1e300, cov = 1.0;
  for (int k = 0; k < 4; ++k) {
    double c = 1.0;
    const double g =
        sideGradient(gx, gy, t.quad[k], t.quad[(k + 1) % 4], 0.0, ax, ay, threshold, coverage ? &c : nullptr);
    s += g;
    lo = std::min(lo, g);
    cov = std::min(cov, c);
  }
  if (weakest) *weakest = std::min(1.0, lo / 255.0);
  if (coverage) *coverage = cov;
  return std::min(1.0, s / (4.0 * 255.0));
}

// Shifts each side along its normal (within +-radius) to the strongest image edge and
// re-intersects adjacent sides (§5.3.1: corners "refined by the presence of actual image edges").
bool refineQuad(const cv::Mat& gx, const cv::Mat& gy, Token& t, int radius) {
  if (radius <= 0) return true;
  std::array<cv::Point2d, 4> p, d;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = t.quad[k], b = t.quad[(k + 1) % 4];
    const cv::Point2d dir = b - a;
    const double len = cv::norm(dir);
    if (len < 1e-9) return false;
    const cv::Point2d n(-dir.y / len, dir.x / len);
    double best = -1.0, bestShift = 0.0;
    for (int s = -radius; s <= radius; ++s) {
      const double g = sideGradient(gx, gy, a, b, s);
      if (g > best + 1e-9 || (std::abs(g - best) <= 1e-9 && std::abs(s) < std::abs(bestShift))) {
        best = g;
        bestShift = s;
      }
    }
    p[k] = a + n * bestShift;
    d[k] = dir;
  }
  std::array<cv::Point2d, 4> c;
  for (int k = 0; k < 4; ++k) {
    // Corner k joins side k-1 (ending at k) and side k (starting at k).
    if (!intersectLines(p[(k + 3) % 4], d[(k + 3) % 4], p[k], d[k], c[k])) return false;
    if (cv::norm(c[k] - t.quad[k]) > 3.0 * radius + 1.0) return false;
  }
  for (int k = 0; k < 4; ++k) t.quad[k] = c[k];
  t.center = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  return true;
}

cv::Rect2d bbox(const Token& t) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : t.quad) {
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x);
    y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

// Mean gradient magnitude in the ring around the quad's bounding box, between margins m1 and
// m2 (px) outside it, from `integral` (cv::integral of |gx| + |gy|, CV_64F).
double ringGradient(const cv::Mat& integral, const Token& t, double m1, double m2) {
  const cv::Rect2d b = bbox(t);
  const double x0 = b.x, y0 = b.y, x1 = b.x + b.width, y1 = b.y + b.height;
  const int W = integral.cols - 1, H = integral.rows - 1;
  auto boxSum = [&](double ax, double ay, double bx, double by, double& area) {
    const int ix0 = std::clamp(static_cast<int>(std::lround(ax)), 0, W),
              iy0 = std::clamp(static_cast<int>(std::lround(ay)), 0, H),
              ix1 = std::clamp(static_cast<int>(std::lround(bx)), 0, W),
              iy1 = std::clamp(static_cast<int>(std::lround(by)), 0, H);
    area = static_cast<double>(ix1 - ix0) * (iy1 - iy0);
    if (area <= 0) return 0.0;
    return integral.at<double>(iy1, ix1) - integral.at<double>(iy0, ix1) - integral.at<double>(iy1, ix0) +
           integral.at<double>(iy0, ix0);
  };
  double aOut = 0, aIn = 0;
  const double sOut = boxSum(x0 - m2, y0 - m2, x1 + m2 + 1, y1 + m2 + 1, aOut);
  const double sIn = boxSum(x0 - m1, y0 - m1, x1 + m1 + 1, y1 + m1 + 1, aIn);
  const double a = aOut - aIn;
  return a > 0 ? (sOut - sIn) / a : 0.0;
}


// Greedy non-maximum suppression over `sorted` (best first): a quad whose bounding box overlaps
// an already kept one with IoU > `iou`, or whose corners all lie within `tol(t)` px of a kept
// one's, is dropped; stops at `maxKeep`. A uniform grid over the kept quads' centres makes it
// O(n) per query area (boxes with IoU > 0.5 have centres within the larger box's size).
template <class Tol>
std::vector<Token> suppressOverlaps(const std::vector<Token>& sorted, double iou, std::size_t maxKeep,
                                    Tol tol, const JobContext& ctx) {
  std::vector<Token> out;
  if (sorted.empty()) return out;
  double cell = 0;
  for (const auto& t : sorted) cell += std::max(tokenWidth(t), tokenHeight(t));
  cell = std::max(4.0, cell / static_cast<double>(sorted.size()));
  std::map<std::pair<int, int>, std::vector<std::size_t>> grid;
  std::vector<cv::Rect2d> boxes;
  auto cellOf = [&](double v) { return static_cast<int>(std::floor(v / cell)); };
  for (std::size_t i = 0; i < sorted.size() && out.size() < maxKeep; ++i) {
    if (i % 256 == 0) ctx.throwIfCancelled();
    const Token& t = sorted[i];
    const cv::Rect2d b = bbox(t);
    const double reach = std::max(b.width, b.height) + 2 * tol(t) + 1;
    const int cx0 = cellOf(t.center.x - reach), cx1 = cellOf(t.center.x + reach);
    const int cy0 = cellOf(t.center.y - reach), cy1 = cellOf(t.center.y + reach);
    bool dup = false;
    const double tl = tol(t);
    for (int cy = cy0; cy <= cy1 && !dup; ++cy)
      for (int cx = cx0; cx <= cx1 && !dup; ++cx) {
        const auto it = grid.find({cx, cy});
        if (it == grid.end()) continue;
        for (std::size_t k : it->second) {
          const Token& o = out[k];
          bool close = true;
          for (int c = 0; c < 4 && close; ++c) close = cv::norm(o.quad[c] - t.quad[c]) <= tl;
          if (!close && iou < 1.0) {
            const double in = (boxes[k] & b).area();
            close = in > iou * (boxes[k].area() + b.area() - in);
          }
          if (close) {
            dup = true;
            break;
          }
        }
      }
    if (dup) continue;
    grid[{cellOf(t.center.x), cellOf(t.center.y)}].push_back(out.size());
    out.push_back(t);
    boxes.push_back(b);
  }
  return out;
}

// The hypothesis ranking: the mean boundary gradient g_b of §5.3.1, times the edge coverage c
// (quadScore; stored in Token::coverage) to the power options.coverage_power, and the weakest
// side (Token::alignment) times c^coverage_alignment; optionally times the
// boundary-vs-surround contrast (g_b / (g_b + g_r))^p, g_r the mean gradient magnitude in a
// ring outside the quad (0.25 to 0.75 of its smaller side away): a window sits in smooth wall,
// a pane or a railing bar next to more edges. p = options.surround_contrast (0 = the thesis).
double windowScore(const cv::Mat& gx, const cv::Mat& gy, const cv::Mat* ax, const cv::Mat* ay,
                   const cv::Mat& integral, Token& t, const RectangleTokenizerOptions& options,
                   double* weakest) {
  const bool cov = options.coverage_threshold > 0;
  double gb = quadScore(gx, gy, t, weakest, ax, ay, options.coverage_threshold, cov ? &t.coverage : nullptr);
  if (cov) {
    gb *= std::pow(t.coverage, options.coverage_power);
    if (weakest) *weakest *= std::pow(t.coverage, options.coverage_alignment);
  }
  const double p = options.surround_contrast;
  if (p <= 0) return gb;
  const double s = std::min(tokenWidth(t), tokenHeight(t));
  const double m1 = std::max(2.0, 0.25 * s), m2 = m1 + std::max(3.0, 0.5 * s);
  const double gr = ringGradient(integral, t, m1, m2) / 255.0;
  return gb * std::pow(gb / (gb + gr + 1e-9), p);
}

}  // namespace

std::vector<LineSegment> detectLineSegments(const cv::Mat& image,
                                            const RectangleTokenizerOptions& options,
                                            const JobContext& ctx) {
  options.Check();
  const cv::Mat gray = toGray8(image);
  cv::Mat blurred, edges;
  cv::GaussianBlur(gray, blurred, cv::Size(0, 0), 0.8);
  cv::Canny(blurred, edges, options.canny_low, options.canny_high, 3, true);

  // The oriented filter bank (RFS edge filters at one scale): first derivative across the edge
  // of a Gaussian elongated along it, at `orientations` normal directions in [0, pi).
  const int nb = options.orientations;
  const double su = options.filter_sigma, sv = options.filter_sigma * options.filter_elongation;
  const int half = static_cast<int>(std::ceil(2.5 * sv));
  const int ks = 2 * half + 1;
  std::vector<std::vector<float>> kernels(static_cast<std::size_t>(nb),
                                          std::vector<float>(static_cast<std::size_t>(ks * ks)));
  for (int b = 0; b < nb; ++b) {
    const double th = CV_PI * b / nb, c = std::cos(th), s = std::sin(th);
    double l1 = 0.0;
    auto& k = kernels[static_cast<std::size_t>(b)];
    for (int y = -half; y <= half; ++y)
      for (int x = -half; x <= half; ++x) {
        const double u = x * c + y * s, v = -x * s + y * c;
        const double val = -u / (su * su) * std::exp(-0.5 * (u * u / (su * su) + v * v / (sv * sv)));
        k[static_cast<std::size_t>(y + half) * static_cast<std::size_t>(ks) + static_cast<std::size_t>(x + half)] = static_cast<float>(val);
        l1 += std::abs(val);
      }
    for (auto& v : k) v = static_cast<float>(v / (0.5 * l1));  // unit response to a unit step
  }
  cv::Mat padded;
  cv::Mat grayF;
  gray.convertTo(grayF, CV_32F);
  cv::copyMakeBorder(grayF, padded, half, half, half, half, cv::BORDER_REPLICATE);

  struct EdgePixel {
    int x, y, bin;
    float w;
  };
  std::vector<EdgePixel> pixels;
  std::vector<float> patch(static_cast<std::size_t>(ks * ks));
  for (int y = 0; y < edges.rows; ++y) {
    // Cancellation (Cancel answers within 200 ms): an edge-dense row costs ~8 x 361 MACs per edge pixel,
    // a few ms on a loaded core for a few rows; the stop token is an atomic load.
    if (y % 4 == 0) ctx.throwIfCancelled();
    const uchar* er = edges.ptr<uchar>(y);
    for (int x = 0; x < edges.cols; ++x) {
      if (!er[x]) continue;
      for (int r = 0; r < ks; ++r)
        std::copy_n(padded.ptr<float>(y + r) + x, ks, patch.data() + r * ks);
      int best = 0;
      float bestResp = -1.f;
      for (int b = 0; b < nb; ++b) {
        const float* k = kernels[static_cast<std::size_t>(b)].data();
        float acc = 0.f;
        for (int i = 0; i < ks * ks; ++i) acc += k[i] * patch[static_cast<std::size_t>(i)];
        acc = std::abs(acc);
        if (acc > bestResp) {
          bestResp = acc;
          best = b;
        }
      }
      pixels.push_back({x, y, best, bestResp});
    }
  }

  std::vector<LineSegment> lines;
  cv::Mat mask(edges.size(), CV_8U), labels;
  for (int b = 0; b < nb; ++b) {
    ctx.throwIfCancelled();
    mask.setTo(0);
    for (const auto& p : pixels)
      if (p.bin == b) mask.at<uchar>(p.y, p.x) = 255;
    const int n = cv::connectedComponents(mask, labels, 8, CV_32S);
    if (n <= 1) continue;
    struct Moments {
      double w = 0, x = 0, y = 0, xx = 0, xy = 0, yy = 0, lo = 1e300, hi = -1e300;
      int count = 0;
      cv::Point2d c, dir;
    };
    std::vector<Moments> m(static_cast<std::size_t>(n));
    for (const auto& p : pixels) {
      if (p.bin != b) continue;
      auto& q = m[static_cast<std::size_t>(labels.at<int>(p.y, p.x))];
      const double w = p.w;
      q.w += w;
      q.x += w * p.x;
      q.y += w * p.y;
      q.xx += w * p.x * p.x;
      q.xy += w * p.x * p.y;
      q.yy += w * p.y * p.y;
      ++q.count;
    }
    // Weighted least squares (total least squares with the filter responses as weights):
    // the line through the weighted centroid along the principal axis.
    std::vector<char> keep(static_cast<std::size_t>(n), 0);
    for (int i = 1; i < n; ++i) {
      auto& q = m[static_cast<std::size_t>(i)];
      if (q.count < options.min_line_pixels || q.w <= 0) continue;
      q.c = cv::Point2d(q.x / q.w, q.y / q.w);
      const double cxx = q.xx / q.w - q.c.x * q.c.x, cyy = q.yy / q.w - q.c.y * q.c.y,
                   cxy = q.xy / q.w - q.c.x * q.c.y;
      const double tr = cxx + cyy, det = cxx * cyy - cxy * cxy;
      const double disc = std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
      const double l1 = 0.5 * tr + disc, l2 = std::max(0.0, 0.5 * tr - disc);
      if (std::sqrt(l2) > options.max_line_thickness) continue;
      const double ang = 0.5 * std::atan2(2 * cxy, cxx - cyy);
      q.dir = cv::Point2d(std::cos(ang), std::sin(ang));
      (void)l1;
      keep[static_cast<std::size_t>(i)] = 1;
    }
    for (const auto& p : pixels) {
      if (p.bin != b) continue;
      const int l = labels.at<int>(p.y, p.x);
      if (!keep[static_cast<std::size_t>(l)]) continue;
      auto& q = m[static_cast<std::size_t>(l)];
      const double t = (p.x - q.c.x) * q.dir.x + (p.y - q.c.y) * q.dir.y;
      q.lo = std::min(q.lo, t);
      q.hi = std::max(q.hi, t);
    }
    for (int i = 1; i < n; ++i) {
      if (!keep[static_cast<std::size_t>(i)]) continue;
      const auto& q = m[static_cast<std::size_t>(i)];
      LineSegment s;
      s.centroid = q.c;
      s.a = q.c + q.dir * q.lo;
      s.b = q.c + q.dir * q.hi;
      double ang = std::atan2(q.dir.y, q.dir.x);
      if (ang < 0) ang += CV_PI;
      if (ang >= CV_PI) ang -= CV_PI;
      s.angle = ang;
      s.strength = q.w / q.count;
      s.pixels = q.count;
      if (s.length() >= options.min_line_pixels - 1) lines.push_back(s);
    }
  }
  return lines;
}

namespace {

// The hypotheses of one scale (§5.3.1): line segments, all pairs of roughly parallel segments
// passing the interior-angle test, ranked by mean boundary gradient, the best 3 x max_rectangles
// refined on the image edges and re-scored. Coordinates of `gray`.
std::vector<Token> refinedHypotheses(const cv::Mat& gray, const RectangleTokenizerOptions& options,
                                     const JobContext& ctx) {
  ctx.setProgress(0.0, "line segments");
  std::vector<LineSegment> lines = detectLineSegments(gray, options, ctx);
  ctx.throwIfCancelled();
  ctx.setProgress(0.4, "rectangle hypotheses");
  // Longest first: in a pair (i < j) li is then the longer segment, and of several collinear
  // shorter partners of li the longest (the best line fit) comes first (the deduplication of the
  // extended hypotheses below keeps the first).
  std::stable_sort(lines.begin(), lines.end(),
                   [](const LineSegment& a, const LineSegment& b) { return a.length() > b.length(); });

  cv::Mat gx, gy;
  cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 0.25);
  cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 0.25);
  const double maxSide = options.max_side_fraction * std::max(gray.cols, gray.rows);
  std::vector<cv::Point2d> dirs(lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i)
    dirs[i] = (lines[i].b - lines[i].a) / std::max(1e-9, lines[i].length());

  // Side support of the extended hypotheses (RectangleTokenizerOptions::ext_side_support). For
  // each end point of each segment: the roughly perpendicular segments (|cos| < τ_θ, the
  // interior-angle tolerance of §5.3.1) whose lines pass within `reach` of it, or within 15 % of
  // the segment's length (a sill or lintel overhangs the frame's sides by a few px). Only the
  // extended hypothesis (ours, not the thesis's) is conditioned on it: the pruned ones are
  // rectangles with only the longer segment's side seen, which on a brick wall are the bulk of
  // all hypotheses and crowd the windows out of the refined pool (docs/benchmarks.md, brick facades).
  const double reach = 2.0 + options.refine_radius;
  std::vector<std::array<std::vector<int>, 2>> perpAt(lines.size());
  if (options.ext_side_support > 0) {
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const double r = std::max(reach, 0.15 * lines[i].length());
      for (std::size_t p = 0; p < lines.size(); ++p) {
        if (std::abs(dirs[i].dot(dirs[p])) >= options.tau_theta) continue;
        for (int e = 0; e < 2; ++e) {
          const cv::Point2d x = (e == 0 ? lines[i].a : lines[i].b) - lines[p].centroid;
          if (std::abs(x.x * dirs[p].y - x.y * dirs[p].x) <= r)
            perpAt[i][static_cast<std::size_t>(e)].push_back(static_cast<int>(p));
        }
      }
    }
  }
  // Do the perpendicular segments at end `e` of segment `l` cover at least ext_side_support of
  // the side from l's line to the parallel line at signed normal offset `sep`? A segment counts
  // only if it lies within the side (ends at most `reach` beyond either line): a rectangle's side
  // ends at its corners, a line crossing the band (a pole, a wall edge, a pilaster) is no side.
  std::vector<std::pair<double, double>> cover;
  auto sideSupported = [&](std::size_t l, int e, double sep) {
    const cv::Point2d nl(-dirs[l].y, dirs[l].x);
    const double len = std::abs(sep);
    cover.clear();
    for (int p : perpAt[l][static_cast<std::size_t>(e)]) {
      const LineSegment& lp = lines[static_cast<std::size_t>(p)];
      double t0 = (lp.a - lines[l].a).dot(nl), t1 = (lp.b - lines[l].a).dot(nl);
      if (sep < 0) t0 = -t0, t1 = -t1;
      const double lo = std::min(t0, t1), hi = std::max(t0, t1);
      if (lo < -reach || hi > len + reach) continue;
      cover.emplace_back(std::max(lo, 0.0), std::min(hi, len));
    }
    std::sort(cover.begin(), cover.end());
    double covered = 0, end = -1e300;  // length of the union of the intervals
    for (const auto& [a, b] : cover) {
      if (b <= end) continue;
      covered += b - std::max(a, end);
      end = b;
    }
    return covered >= options.ext_side_support * len;
  };

  // All pairs of roughly parallel segments: their end points form a quadrilateral that must
  // pass the interior-angle test max |cos θ_l| < τ_θ (§5.3.1).
  std::vector<Token> hyps;
  std::vector<std::array<cv::Point2d, 2>> extMade;  // far corners of li's extended hypotheses
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (i % 8 == 0) ctx.throwIfCancelled();  // each i pairs with up to thousands of lines
    extMade.clear();
    const LineSegment& li = lines[i];
    const cv::Point2d di = dirs[i];
    const cv::Point2d ni(-di.y, di.x);
    for (std::size_t j = i + 1; j < lines.size(); ++j) {
      const LineSegment& lj = lines[j];
      if (lj.length() < 1e-9) continue;
      const cv::Point2d dj = dirs[j];
      if (std::abs(di.x * dj.y - di.y * dj.x) > options.tau_theta) continue;  // not parallel
      cv::Point2d a2 = lj.a, b2 = lj.b;
      if (di.dot(dj) < 0) std::swap(a2, b2);
      // Separation between the two lines (normal distance of lj's centroid from li).
      const double sepSigned = (lj.centroid - li.centroid).dot(ni);
      const double sep = std::abs(sepSigned);
      if (sep < options.min_side || sep > maxSide) continue;
      // The thesis's hypothesis: the four end points. Edges of a window are often broken (a
      // mullion or sill interrupts the bottom edge, a reflection the side), so the end points
      // of the longer segment projected onto the other line give a second hypothesis: the
      // rectangle the longer side supports. Refinement and ranking decide between them.
      // (Sorted longest first: li is the longer segment.)
      const LineSegment& lo = li;
      const LineSegment& sh = lj;
      auto onShort = [&](const cv::Point2d& x) { return sh.centroid + dj * (x - sh.centroid).dot(dj); };
      const std::array<cv::Point2d, 4> ext = {lo.a, lo.b, onShort(lo.b), onShort(lo.a)};
      const std::array<cv::Point2d, 4> c = {li.a, li.b, b2, a2};
      // The extended rectangle has the shorter segment on its side only if that segment lies
      // along the longer one's span: within options.ext_max_gap span lengths of it (see there).
      bool extSupported = false;
      {
        const double s0 = (sh.a - lo.a).dot(di), s1 = (sh.b - lo.a).dot(di);
        const double inside = std::min(std::max(s0, s1), lo.length()) - std::max(std::min(s0, s1), 0.0);
        extSupported = options.ext_max_gap < 0 || inside > -options.ext_max_gap * lo.length();
      }
      // ... and it needs a side of its own (ext_side_support).
      if (extSupported && options.ext_side_support > 0)
        extSupported = sideSupported(i, 0, sepSigned) || sideSupported(i, 1, sepSigned);
      // The extended rectangle depends on the shorter segment only through its line: collinear
      // partners (the segments of one brick course, the sills of one floor) give the same
      // rectangle, which the final duplicate suppression (corners within duplicate_distance)
      // would merge anyway. Made once, from the longest of them.
      if (extSupported) {
        for (const auto& m : extMade)
          if (cv::norm(m[0] - ext[2]) <= options.duplicate_distance &&
              cv::norm(m[1] - ext[3]) <= options.duplicate_distance) {
            extSupported = false;
            break;
          }
      }
      bool same = !extSupported;
      if (extSupported) {
        const Token te = tokenFromCorners(ext, 0.0), tc = tokenFromCorners(c, 0.0);
        same = true;
        for (int k = 0; k < 4; ++k) same = same && cv::norm(te.quad[k] - tc.quad[k]) <= 2.0;
      }
      for (int variant = 0; variant < (same ? 1 : 2); ++variant) {
        const std::array<cv::Point2d, 4>& q = variant == 0 ? c : ext;
        if (maxAbsCos(q) >= options.tau_theta) continue;
        bool ok = true;
        for (int k = 0; k < 4 && ok; ++k) {
          const double s = cv::norm(q[(k + 1) % 4] - q[k]);
          ok = s >= options.min_side && s <= maxSide;
        }
        if (!ok) continue;
        if (variant == 1) extMade.push_back({ext[2], ext[3]});
        hyps.push_back(tokenFromCorners(q, 0.0));
      }
    }
  }
  cv::Mat integral;
  {
    cv::Mat mag = cv::abs(gx) + cv::abs(gy);
    cv::integral(mag, integral, CV_64F);
  }
  cv::Mat ax, ay;
  if (options.coverage_threshold > 0) coverageImages(gx, gy, ax, ay);
  for (std::size_t i = 0; i < hyps.size(); ++i) {
    if (i % 256 == 0) ctx.throwIfCancelled();  // thousands of hypotheses on a facade
    hyps[i].score = windowScore(gx, gy, ax.empty() ? nullptr : &ax, ay.empty() ? nullptr : &ay, integral, hyps[i],
                                options, nullptr);
  }
  std::sort(hyps.begin(), hyps.end(),
            [](const Token& a, const Token& b) { return a.score > b.score; });
  ctx.setProgress(0.7, "refining corners");

  // Refine the most promising hypotheses on the image edges, re-rank, drop duplicates.
  if (options.nms_iou < 1.0)
    hyps = suppressOverlaps(hyps, options.nms_iou, 3 * static_cast<std::size_t>(options.max_rectangles),
                            [&](const Token&) { return options.duplicate_distance; }, ctx);
  const std::size_t pre = std::min(hyps.size(), 3 * static_cast<std::size_t>(options.max_rectangles));
  std::vector<Token> refined;
  refined.reserve(pre);
  for (std::size_t i = 0; i < pre; ++i) {
    if (i % 32 == 0) ctx.throwIfCancelled();
    Token t = hyps[i];
    if (!refineQuad(gx, gy, t, options.refine_radius)) continue;
    t = tokenFromCorners(t.quad, 0.0);
    if (maxAbsCos(t.quad) >= options.tau_theta) continue;
    if (tokenWidth(t) < options.min_side || tokenHeight(t) < options.min_side) continue;
    t.score = windowScore(gx, gy, nullptr, nullptr, integral, t, options, &t.alignment);
    refined.push_back(t);
  }
  return refined;
}

}  // namespace

std::vector<Token> rectangleTokens(const cv::Mat& image, const RectangleTokenizerOptions& options,
                                   const JobContext& ctx) {
  options.Check();
  const cv::Mat gray = toGray8(image);
  const int scales = 1 + static_cast<int>(options.extra_scales.size());
  std::vector<Token> refined = refinedHypotheses(gray, options, ctx.sub(0.0, 1.0 / scales));
  if (!options.extra_scales.empty()) {
    cv::Mat gx, gy;
    cv::Sobel(gray, gx, CV_32F, 1, 0, 3, 0.25);
    cv::Sobel(gray, gy, CV_32F, 0, 1, 3, 0.25);
    cv::Mat integral;
    cv::integral(cv::Mat(cv::abs(gx) + cv::abs(gy)), integral, CV_64F);
    for (std::size_t si = 0; si < options.extra_scales.size(); ++si) {
      const double f = options.extra_scales[si];
      cv::Mat small;
      cv::resize(gray, small, cv::Size(), f, f, cv::INTER_AREA);
      if (std::min(small.cols, small.rows) < 16) continue;
      RectangleTokenizerOptions so = options;
      so.min_side = std::max(2.0, options.min_side * f);
      const std::vector<Token> coarse =
          refinedHypotheses(small, so, ctx.sub(double(si + 1) / scales, double(si + 2) / scales));
      // Back to full size, refined and scored on the full image like the others.
      for (std::size_t i = 0; i < coarse.size(); ++i) {
        if (i % 32 == 0) ctx.throwIfCancelled();
        std::array<cv::Point2d, 4> q = coarse[i].quad;
        for (auto& p : q) p = (p + cv::Point2d(0.5, 0.5)) / f - cv::Point2d(0.5, 0.5);
        Token t = tokenFromCorners(q, 0.0);
        if (!refineQuad(gx, gy, t, options.refine_radius)) continue;
        t = tokenFromCorners(t.quad, 0.0);
        if (maxAbsCos(t.quad) >= options.tau_theta) continue;
        if (tokenWidth(t) < options.min_side || tokenHeight(t) < options.min_side) continue;
            t.score = windowScore(gx, gy, nullptr, nullptr, integral, t, options, &t.alignment);
        refined.push_back(t);
      }
    }
  }
  std::stable_sort(refined.begin(), refined.end(),
                   [](const Token& a, const Token& b) { return a.score > b.score; });
  const double dd = options.duplicate_distance;
  std::vector<Token> out = suppressOverlaps(
      refined, options.nms_iou, static_cast<std::size_t>(options.max_rectangles),
      [&](const Token& t) { return std::max(dd, options.duplicate_fraction * std::min(tokenWidth(t), tokenHeight(t))); },
      ctx);
  ctx.setProgress(1.0, "rectangles");
  return out;
}

std::vector<Token> dotTokens(const cv::Mat& image, const DotTokenizerOptions& options,
                             const JobContext& ctx) {
  options.Check();
  const cv::Mat gray = toGray8(image);
  cv::Mat bin;
  if (options.threshold < 0) {
    cv::threshold(gray, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  } else {
    cv::threshold(gray, bin, options.threshold, 255, cv::THRESH_BINARY);
  }
  double minV = 0, maxV = 0;
  cv::minMaxLoc(gray, &minV, &maxV);
  if (maxV - minV < 8) return {};  // blank image: nothing to threshold
  int polarity = options.polarity;
  if (polarity == 0) polarity = cv::countNonZero(bin) * 2 <= bin.rows * bin.cols ? 1 : -1;
  if (polarity < 0) cv::bitwise_not(bin, bin);
  ctx.throwIfCancelled();
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
  const double maxArea = options.max_area_fraction * gray.rows * gray.cols;
  std::vector<Token> out;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < options.min_area || area > maxArea) continue;
    const cv::Rect2d r(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                       stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    Token t = tokenFromRect(r, 1.0);
    t.center = cv::Point2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1));
    out.push_back(t);
  }
  return out;
}

std::vector<Token> mserTokens(const cv::Mat& image, const MserTokenizerOptions& options,
                              const JobContext& ctx) {
  options.Check();
  const cv::Mat gray = toGray8(image);
  const int maxArea = std::max(options.min_area + 1,
                               static_cast<int>(options.max_area_fraction * gray.total()));
  auto mser = cv::MSER::create(options.delta, options.min_area, maxArea);
  std::vector<std::vector<cv::Point>> regions;
  std::vector<cv::Rect> boxes;
  mser->detectRegions(gray, regions, boxes);
  ctx.throwIfCancelled();
  // Larger, more stable regions first; nested near-duplicates are merged into the first.
  std::vector<std::size_t> order(regions.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return boxes[a].area() > boxes[b].area();
  });
  std::vector<Token> out;
  std::vector<cv::Rect> kept;
  for (std::size_t idx : order) {
    const cv::Rect& r = boxes[idx];
    bool dup = false;
    for (const auto& k : kept) {
      const double inter = (r & k).area();
      const double uni = r.area() + k.area() - inter;
      if (uni > 0 && inter / uni > options.duplicate_iou) {
        dup = true;
        break;
      }
    }
    if (dup) continue;
    kept.push_back(r);
    Token t = tokenFromRect(cv::Rect2d(r), 1.0);
    cv::Point2d c(0, 0);
    for (const auto& p : regions[idx]) c += cv::Point2d(p.x, p.y);
    t.center = c / static_cast<double>(std::max<std::size_t>(1, regions[idx].size()));
    out.push_back(t);
    if (static_cast<int>(out.size()) >= options.max_tokens) break;
  }
  return out;
}

std::vector<Token> nccTokens(const cv::Mat& image, const NccTokenizerOptions& options,
                             const JobContext& ctx) {
  options.Check();
  const cv::Mat gray = toGray8(image);
  const cv::Rect p = options.patch;
  if (p.width < 3 || p.height < 3)
    throw InputError("patch", "the ncc tokenizer needs a patch of at least 3x3 pixels (--patch x,y,w,h), got " +
                                  std::to_string(p.width) + "x" + std::to_string(p.height));
  if ((p & cv::Rect(0, 0, gray.cols, gray.rows)) != p)
    throw InputError("patch", "the patch " + std::to_string(p.x) + "," + std::to_string(p.y) + "," +
                                  std::to_string(p.width) + "," + std::to_string(p.height) + " is not inside the " +
                                  std::to_string(gray.cols) + "x" + std::to_string(gray.rows) + " image");
  if (p.width >= gray.cols || p.height >= gray.rows)
    throw InputError("patch", "the patch must be smaller than the image");
  cv::Mat tmpl = gray(p);
  double tMin = 0, tMax = 0;
  cv::minMaxLoc(tmpl, &tMin, &tMax);
  if (tMax - tMin < 4) return {};  // a flat patch correlates with nothing
  ctx.setProgress(0.0, "correlation");
  cv::Mat ncc;
  cv::matchTemplate(gray, tmpl, ncc, cv::TM_CCOEFF_NORMED);
  ctx.throwIfCancelled();
  // Local maxima (3x3) above the threshold, then regions of dominance among them: sorted by
  // height, each peak's radius is the distance to the nearest higher peak (the nearest higher
  // value lies on the slope towards such a peak, so this is the radius up to plateaus).
  cv::Mat dil;
  cv::dilate(ncc, dil, cv::Mat());
  struct Peak {
    cv::Point pos;
    float v;
  };
  std::vector<Peak> peaks;
  for (int y = 0; y < ncc.rows; ++y) {
    const float* r = ncc.ptr<float>(y);
    const float* d = dil.ptr<float>(y);
    for (int x = 0; x < ncc.cols; ++x)
      if (std::isfinite(r[x]) && r[x] >= options.min_correlation && r[x] >= d[x]) peaks.push_back({{x, y}, r[x]});
  }
  std::stable_sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) { return a.v > b.v; });
  const double minR = options.min_dominance * std::min(p.width, p.height);
  const double minR2 = minR * minR;
  std::vector<Token> out;
  std::vector<cv::Point> higher;  // every peak seen so far (all higher or equal)
  for (const auto& pk : peaks) {
    if (static_cast<int>(out.size()) >= options.max_tokens) break;
    bool dominated = false;
    for (const auto& h : higher) {
      const double dx = h.x - pk.pos.x, dy = h.y - pk.pos.y;
      if (dx * dx + dy * dy < minR2) {
        dominated = true;
        break;
      }
    }
    higher.push_back(pk.pos);
    if (dominated) continue;
    Token t = tokenFromRect(cv::Rect2d(pk.pos.x, pk.pos.y, p.width, p.height), pk.v);
    out.push_back(t);
  }
  ctx.setProgress(1.0, "ncc peaks");
  return out;
}

}  // namespace fl::lattice
