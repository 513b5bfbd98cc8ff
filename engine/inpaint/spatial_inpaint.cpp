#include "engine/inpaint/spatial_inpaint.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <ctime>
#include <limits>
#include <memory>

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

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// The coarse levels of a CV_32FC3 image for the coarse-to-fine search: `half` cell (u, v) is
// the mean of pixels [2u, 2u+2) x [2v, 2v+2), `quarter` cell (u, v) the mean of half cells
// [2u, 2u+2) x [2v, 2v+2) (coordinates clamped at the image edge). Built lazily in 64 px tiles
// as the bands reach them: most of the mosaic is never searched (a few ms per image otherwise,
// more than the search itself at 18x360x240).
class Pyramid {
 public:
  static constexpr int kTile = 64;
  void reset(const cv::Mat* full) {
    full_ = full;
    half = cv::Mat((full->rows + 1) / 2, (full->cols + 1) / 2, CV_32FC3);
    quarter = cv::Mat((half.rows + 1) / 2, (half.cols + 1) / 2, CV_32FC3);
    tx_ = (full->cols + kTile - 1) / kTile;
    done_.assign(std::size_t(tx_) * ((full->rows + kTile - 1) / kTile), 0);
  }
  // Makes both levels valid over the full-resolution pixels `r` (clipped to the image).
  void ensure(cv::Rect r) {
    r &= cv::Rect(0, 0, full_->cols, full_->rows);
    if (r.empty()) return;
    for (int ty = r.y / kTile; ty <= (r.y + r.height - 1) / kTile; ++ty)
      for (int tx = r.x / kTile; tx <= (r.x + r.width - 1) / kTile; ++tx) {
        uchar& d = done_[std::size_t(ty) * tx_ + tx];
        if (!d) { build(tx, ty); d = 1; }
      }
  }
  cv::Mat half, quarter;

 private:
  static float at(const float* row, int i, const float*) { return row[i]; }
  static float at(const uchar* row, int i, const float* unit) { return unit[row[i]]; }
  template <typename T>
  static void downT(const cv::Mat& src, cv::Mat& dst, int u0, int v0, int u1, int v1) {
    const float* unit = unitTable();
    const int W = src.cols - 1, H = src.rows - 1;
    for (int v = v0; v < std::min(v1, dst.rows); ++v) {
      const T* a = src.ptr<T>(std::min(2 * v, H));
      const T* b = src.ptr<T>(std::min(2 * v + 1, H));
      float* o = dst.ptr<float>(v);
      for (int u = u0; u < std::min(u1, dst.cols); ++u) {
        const int x0 = 3 * std::min(2 * u, W), x1 = 3 * std::min(2 * u + 1, W);
        for (int k = 0; k < 3; ++k)
          o[3 * u + k] = 0.25f * ((at(a, x0 + k, unit) + at(a, x1 + k, unit)) +
                                  (at(b, x0 + k, unit) + at(b, x1 + k, unit)));
      }
    }
  }
  // `src` is the float Stage 1 mosaic or an 8-bit timeline frame (read as its floats).
  static void down(const cv::Mat& src, cv::Mat& dst, int u0, int v0, int u1, int v1) {
    if (src.depth() == CV_8U) downT<uchar>(src, dst, u0, v0, u1, v1);
    else downT<float>(src, dst, u0, v0, u1, v1);
  }
  void build(int tx, int ty) {
    constexpr int h = kTile / 2, q = kTile / 4;
    down(*full_, half, tx * h, ty * h, (tx + 1) * h, (ty + 1) * h);
    down(half, quarter, tx * q, ty * q, (tx + 1) * q, (ty + 1) * q);
  }
  const cv::Mat* full_ = nullptr;
  int tx_ = 0;
  std::vector<uchar> done_;
};

struct Candidate {
  const cv::Mat* image;  // CV_32FC3 (the Stage 1 mosaic) or CV_8UC3 (a timeline frame W_t)
  cv::Mat centres;       // CV_8U: 255 where the whole patch is a usable exemplar
  std::shared_ptr<Pyramid> levels;  // CoarseToFine only
};

// Σ w (a - b)² over `n` floats with 8 independent lanes (so the compiler vectorises it without
// reassociating a single sum). Shared by every search so the speed ratios are algorithmic.
inline float weightedSsd(const float* a, const float* w, const float* b, int n) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) {
      const float e = a[i + k] - b[i + k];
      acc[k] += w[i + k] * e * e;
    }
  float d = 0.0f;
  for (; i < n; ++i) {
    const float e = a[i] - b[i];
    d += w[i] * e * e;
  }
  return d + ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

// A template at one level: `side` x `side` cells, values and weights (3 floats per cell).
struct Template {
  int side = 0, s = 1;
  std::vector<float> value, weight;
  // Rows that hold any weight (rows of unknown pixels cost nothing and are skipped).
  std::vector<int> rows;
};

Template makeTemplate(const cv::Mat& tpl, const cv::Mat& mask3, int s) {
  const int P = tpl.rows;
  Template t;
  t.s = s;
  t.side = (P + s - 1) / s;
  t.value.assign(std::size_t(t.side) * t.side * 3, 0.0f);
  t.weight.assign(t.value.size(), 0.0f);
  for (int y = 0; y < P; ++y)
    for (int x = 0; x < P; ++x) {
      const float m = mask3.at<cv::Vec3f>(y, x)[0];
      if (m == 0.0f) continue;
      const std::size_t c = (std::size_t(y / s) * t.side + x / s) * 3;
      const cv::Vec3f& v = tpl.at<cv::Vec3f>(y, x);
      for (int k = 0; k < 3; ++k) { t.value[c + k] += v[k]; t.weight[c + k] += 1.0f; }
    }
  for (std::size_t i = 0; i < t.value.size(); ++i)
    if (t.weight[i] > 0.0f) t.value[i] /= t.weight[i];  // cell mean of the known pixels
  for (int y = 0; y < t.side; ++y)
    for (int i = 0; i < 3 * t.side; ++i)
      if (t.weight[std::size_t(y) * 3 * t.side + i] > 0.0f) { t.rows.push_back(y); break; }
  return t;
}

// Weighted SSD of template `t` against the cells of `level` whose top-left cell is (x0, y0);
// stops once the sum reaches `bound` (+inf: never, the plain exhaustive evaluation).
inline float patchCost(const Template& t, const cv::Mat& level, int x0, int y0, float bound) {
  const int n = 3 * t.side;
  float d = 0.0f;
  if (level.depth() == CV_8U) {  // a timeline frame: its floats row by row (the same values)
    const float* unit = unitTable();
    float row[3 * 101];
    for (int y : t.rows) {
      const uchar* b = level.ptr<uchar>(y0 + y) + 3 * x0;
      for (int i = 0; i < n; ++i) row[i] = unit[b[i]];
      d += weightedSsd(t.value.data() + std::size_t(y) * n, t.weight.data() + std::size_t(y) * n, row, n);
      if (d >= bound) break;
    }
    return d;
  }
  for (int y : t.rows) {
    d += weightedSsd(t.value.data() + std::size_t(y) * n, t.weight.data() + std::size_t(y) * n,
                     level.ptr<float>(y0 + y) + 3 * x0, n);
    if (d >= bound) break;
  }
  return d;
}

struct Hit {
  float cost;
  int index;  // candidate
  cv::Point q;
};

// Keeps the K lowest-cost distinct hits, sorted.
class TopK {
 public:
  explicit TopK(std::size_t k) : k_(k) {}
  float bound() const {
    return hits_.size() < k_ ? std::numeric_limits<float>::infinity() : hits_.back().cost;
  }
  void offer(float cost, int index, cv::Point q) {
    if (cost >= bound()) return;
    for (const Hit& h : hits_)
      if (h.index == index && h.q == q) return;
    auto it = std::upper_bound(hits_.begin(), hits_.end(), cost,
                               [](float c, const Hit& h) { return c < h.cost; });
    hits_.insert(it, Hit{cost, index, q});
    if (hits_.size() > k_) hits_.pop_back();
  }
  const std::vector<Hit>& hits() const { return hits_; }

 private:
  std::size_t k_;
  std::vector<Hit> hits_;
};

// The candidate set of one target patch: the usable centres of every candidate image inside
// the horizontal or the vertical band (each centre once), or the whole Stage 1 mosaic.
struct Region {
  std::vector<cv::Rect> rects;  // of centres, clipped to where a whole patch fits
  bool contains(cv::Point q) const {
    for (const cv::Rect& r : rects)
      if (r.contains(q)) return true;
    return false;
  }
  // Index of the first rect containing q (a centre belongs to the first band that holds it).
  int first(cv::Point q) const {
    for (int i = 0; i < int(rects.size()); ++i)
      if (rects[i].contains(q)) return i;
    return -1;
  }
};

// Plain exhaustive search: the full masked SSD at every centre of the region, no pruning.
void searchExhaustive(const std::vector<Candidate>& cands, const std::vector<int>& which,
                      const Region& region, const Template& full, int R, double& best,
                      cv::Point& bestQ, int& bestI) {
  const float inf = std::numeric_limits<float>::infinity();
  for (int i : which) {
    const Candidate& cand = cands[i];
    for (int ri = 0; ri < int(region.rects.size()); ++ri) {
      const cv::Rect& r = region.rects[ri];
      for (int cy = r.y; cy < r.y + r.height; ++cy) {
        const uchar* ok = cand.centres.ptr<uchar>(cy);
        for (int cx = r.x; cx < r.x + r.width; ++cx) {
          if (!ok[cx] || region.first({cx, cy}) != ri) continue;
          const float d = patchCost(full, *cand.image, cx - R, cy - R, inf);
          if (d < best) { best = d; bestQ = {cx, cy}; bestI = i; }
        }
      }
    }
  }
}

// Coarse-to-fine search over the same region (beyond the thesis, for interactive Stage 2):
//  1. every centre on the stride-4 grid ((q - R) divisible by 4) scored at the 4x4-cell level
//     (1/16 of the centres, 1/16 of the pixels), the best kCoarse kept over all images/bands;
//  2. each refined at the 2x2-cell level on the stride-2 grid around it (±2 px), best kMid kept;
//  3. each refined at full resolution in its 3x3 neighbourhood (±1 px), together with the
//     PatchMatch-style propagation candidates (the sources of already filled neighbours
//     shifted by their offset), with early termination against the best so far.
// Every evaluated centre belongs to the exhaustive region, so the result is never better
// than the exhaustive one, only (rarely) worse.
void searchCoarseToFine(const std::vector<Candidate>& cands, const std::vector<int>& which,
                        const Region& region, const Template& full, const Template& half,
                        const Template& quarter, int R, const std::vector<Hit>& propagated,
                        double& best, cv::Point& bestQ, int& bestI) {
  constexpr std::size_t kCoarse = 24, kMid = 6;
  TopK coarse(kCoarse);
  for (int i : which) {
    const Candidate& cand = cands[i];
    for (int ri = 0; ri < int(region.rects.size()); ++ri) {
      const cv::Rect& r = region.rects[ri];
      if (r.empty()) continue;
      // Pixels of the patches centred in r, plus the partial last cell of each level.
      cand.levels->ensure(cv::Rect(r.x - R, r.y - R, r.width + 2 * R + 4, r.height + 2 * R + 4));
      const int y0 = r.y + (((R - r.y) % 4) + 4) % 4, x0 = r.x + (((R - r.x) % 4) + 4) % 4;
      for (int cy = y0; cy < r.y + r.height; cy += 4) {
        const uchar* ok = cand.centres.ptr<uchar>(cy);
        for (int cx = x0; cx < r.x + r.width; cx += 4) {
          if (!ok[cx] || region.first({cx, cy}) != ri) continue;
          const float d = patchCost(quarter, cand.levels->quarter, (cx - R) / 4, (cy - R) / 4, coarse.bound());
          coarse.offer(d, i, {cx, cy});
        }
      }
    }
  }
  TopK mid(kMid);
  for (const Hit& h : coarse.hits()) {
    const Candidate& cand = cands[h.index];
    for (int dy = -2; dy <= 2; dy += 2)
      for (int dx = -2; dx <= 2; dx += 2) {
        const cv::Point q(h.q.x + dx, h.q.y + dy);
        if (!region.contains(q) || !cand.centres.at<uchar>(q)) continue;
        mid.offer(patchCost(half, cand.levels->half, (q.x - R) / 2, (q.y - R) / 2, mid.bound()), h.index, q);
      }
  }
  auto fine = [&](int i, cv::Point q) {
    const Candidate& cand = cands[i];
    if (!region.contains(q) || !cand.centres.at<uchar>(q)) return;
    const float d = patchCost(full, *cand.image, q.x - R, q.y - R, float(best));
    if (d < best) { best = d; bestQ = q; bestI = i; }
  };
  for (const Hit& h : propagated)
    if (std::find(which.begin(), which.end(), h.index) != which.end()) fine(h.index, h.q);
  for (const Hit& h : mid.hits())
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) fine(h.index, {h.q.x + dx, h.q.y + dy});
}

// Masked SSD of the whole band by DFT correlation.
void searchCorrelation(const Candidate& cand, const cv::Rect& band, const cv::Mat& tpl,
                       const cv::Mat& mask3, int P, double& best, cv::Point& bestQ, int& bestI,
                       int index) {
  const int R = P / 2;
  const cv::Rect img(0, 0, cand.image->cols, cand.image->rows);
  const cv::Rect centres = band & cv::Rect(R, R, img.width - 2 * R, img.height - 2 * R);
  if (centres.width <= 0 || centres.height <= 0) return;
  if (cv::countNonZero(cand.centres(centres)) == 0) return;
  const cv::Rect pix(centres.x - R, centres.y - R, centres.width + 2 * R, centres.height + 2 * R);
  cv::Mat res;
  const cv::Mat band8or32 = (*cand.image)(pix);
  cv::matchTemplate(band8or32.depth() == CV_8U ? unitImage(band8or32) : band8or32, tpl, res, cv::TM_SQDIFF, mask3);
  for (int y = 0; y < res.rows; ++y) {
    const float* rr = res.ptr<float>(y);
    const uchar* ok = cand.centres.ptr<uchar>(centres.y + y) + centres.x;
    for (int x = 0; x < res.cols; ++x)
      if (ok[x] && rr[x] < best) { best = rr[x]; bestQ = {centres.x + x, centres.y + y}; bestI = index; }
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
  cands.push_back({&img, erodeFull(known), {}});
  if (!o.exclude.empty() && (o.exclude.size() != S || o.exclude.type() != CV_8U))
    throw InputError("exclude", "Stage 2 exclusion mask must be 8-bit and the mosaic size");
  const cv::Mat notHole =
      erodeFull(o.exclude.empty() ? cv::Mat(imaged & ~target) : cv::Mat(imaged & ~target & (o.exclude == 0)));
  const int F = std::min(o.max_frames, N);
  for (int i = 0; i < F; ++i) {
    const int t = F == 1 ? N / 2 : static_cast<int>(std::lround(double(i) * (N - 1) / (F - 1)));
    cv::Mat frac, pv;
    patchMotion(tf.pmotion[t], tf.valid[t], P, tf.tau_motion, frac, pv);
    cands.push_back({&tf.image[t], pv & notHole & (frac >= o.T_motion), {}});
  }
  const bool pyramid = o.search == ExemplarSearch::CoarseToFine;
  if (pyramid)  // built lazily inside the search: their cost is search time
    for (Candidate& cand : cands) {
      cand.levels = std::make_shared<Pyramid>();
      cand.levels->reset(cand.image);
    }
  std::vector<int> all(cands.size());
  for (std::size_t i = 0; i < cands.size(); ++i) all[i] = int(i);
  const std::vector<int> mosaicOnly = {0};
  // Where each Stage 2 pixel was copied from (candidate, pixel): the propagation candidates.
  cv::Mat fromIndex(S, CV_32S, cv::Scalar(-1)), fromPixel(S, CV_32SC2, cv::Scalar(0, 0));
  const cv::Rect centreRect(R, R, S.width - 2 * R, S.height - 2 * R);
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
    std::vector<Hit> propagated;
    for (int y = 0; y < P; ++y)
      for (int x = 0; x < P; ++x) {
        const cv::Point d(c.x - R + x, c.y - R + y);
        if (front.target().at<uchar>(d) || !imaged.at<uchar>(d)) continue;
        mask3.at<cv::Vec3f>(y, x) = cv::Vec3f(1, 1, 1);
        const int fi = fromIndex.at<int>(d);
        if (!pyramid || fi < 0 || propagated.size() >= 8) continue;
        const cv::Vec2i sp = fromPixel.at<cv::Vec2i>(d);
        const cv::Point q(c.x + sp[0] - d.x, c.y + sp[1] - d.y);
        bool seen = false;
        for (const Hit& h : propagated) seen |= h.index == fi && h.q == q;
        if (!seen) propagated.push_back({0.0f, fi, q});
      }
    double best = std::numeric_limits<double>::infinity();
    cv::Point q;
    int bi = -1;
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = threadCpuMs();
    const cv::Rect hband(0, c.y - band, S.width, 2 * band + 1), vband(c.x - band, 0, 2 * band + 1, S.height);
    if (o.search == ExemplarSearch::Correlation) {
      for (std::size_t i = 0; i < cands.size(); ++i) {
        searchCorrelation(cands[i], hband, tpl, mask3, P, best, q, bi, static_cast<int>(i));
        searchCorrelation(cands[i], vband, tpl, mask3, P, best, q, bi, static_cast<int>(i));
      }
      if (bi < 0)  // nothing in the bands: the whole Stage 1 mosaic
        searchCorrelation(cands[0], cv::Rect(0, 0, S.width, S.height), tpl, mask3, P, best, q, bi, 0);
    } else {
      const Template full = makeTemplate(tpl, mask3, 1);
      Template half, quarter;
      if (pyramid) {
        half = makeTemplate(tpl, mask3, 2);
        quarter = makeTemplate(tpl, mask3, 4);
      }
      auto run = [&](const std::vector<int>& which, const Region& region) {
        if (pyramid) {
          searchCoarseToFine(cands, which, region, full, half, quarter, R, propagated, best, q, bi);
          // The coarse grid can miss a region narrower than its stride: the plain search then.
          if (bi < 0) searchExhaustive(cands, which, region, full, R, best, q, bi);
        } else {
          searchExhaustive(cands, which, region, full, R, best, q, bi);
        }
      };
      run(all, Region{{hband & centreRect, vband & centreRect}});
      if (bi < 0) run(mosaicOnly, Region{{centreRect}});  // nothing in the bands: the whole mosaic
    }
    res.search_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    res.search_cpu_ms += threadCpuMs() - c0;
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
        img.at<cv::Vec3f>(d) =
            src.depth() == CV_8U ? unitPixel(src, q.y + y, q.x + x) : src.at<cv::Vec3f>(q.y + y, q.x + x);
        res.source.at<int>(d) = kSourceSpatial;
        fromIndex.at<int>(d) = bi;
        fromPixel.at<cv::Vec2i>(d) = cv::Vec2i(q.x + x, q.y + y);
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
