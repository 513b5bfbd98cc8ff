#include "engine/semantics/wall.h"
#include "engine/core/stats.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/semantics/completion.h"

namespace fl::semantics {

namespace {

constexpr double kLog2Pi = 1.8378770664093453;

cv::Rect pixelRect(const cv::Rect2d& r, cv::Size size) {
  const cv::Rect i(cv::Point(static_cast<int>(std::floor(r.x)), static_cast<int>(std::floor(r.y))),
                   cv::Point(static_cast<int>(std::ceil(r.br().x)), static_cast<int>(std::ceil(r.br().y))));
  return i & cv::Rect(0, 0, size.width, size.height);
}

cv::Rect2d grow(const cv::Rect2d& r, double f) {
  return {r.x - f * r.width, r.y - f * r.height, r.width * (1 + 2 * f), r.height * (1 + 2 * f)};
}

struct Gauss {
  cv::Vec3d mean;
  cv::Matx33d inv;
  double logNorm = 0;  // -0.5 (3 log 2pi + log det)
  double logWeight = 0;
  double logPdf(const cv::Vec3d& x) const {
    const cv::Vec3d d = x - mean;
    return logNorm - 0.5 * d.dot(inv * d) + logWeight;
  }
};

Gauss makeGauss(const cv::Vec3d& mean, const cv::Matx33d& cov, double weight) {
  cv::Matx33d c = cov;
  for (int i = 0; i < 3; ++i) c(i, i) += 1e-3;  // never singular (flat synthetic colours)
  Gauss g;
  g.mean = mean;
  g.inv = c.inv(cv::DECOMP_CHOLESKY);
  g.logNorm = -0.5 * (3 * kLog2Pi + std::log(std::max(cv::determinant(c), 1e-300)));
  g.logWeight = std::log(std::max(weight, 1e-300));
  return g;
}

// A colour GMM (full covariances) fitted by EM on `x` (thesis §6.3 uses the Cluster package;
// OpenCV's cv::ml::EM was used before and took ~2 s for K = 1..9 on 800x600: it allocates per
// sample in every E step and seeds k-means from the global cv::theRNG). Initialisation:
// k-means++ seeded by `seed`, 5 Lloyd steps; then EM until the mean log-likelihood changes by
// less than 1e-4 nats or `max_iter`. Covariances get a floor of `reg` on the diagonal (8-bit,
// smoothed colours: a flat synthetic colour would otherwise give a singular component).
struct GmmFit {
  std::vector<cv::Vec3d> mean;
  std::vector<cv::Matx33d> cov;
  std::vector<double> weight;
  double logL = 0;  // total log-likelihood of x
  bool ok = false;
};

GmmFit fitGmm(const std::vector<cv::Vec3d>& x, int K, std::uint64_t seed, int max_iter, double reg) {
  GmmFit f;
  const int n = static_cast<int>(x.size());
  if (n < 2 * K) return f;
  const auto un = static_cast<std::size_t>(n), uk = static_cast<std::size_t>(K);
  Rng rng(seed);
  // k-means++ centres.
  std::vector<cv::Vec3d> c;
  c.push_back(x[static_cast<std::size_t>(rng.uniformInt(0, n - 1))]);
  std::vector<double> d2(un);
  for (std::size_t i = 0; i < un; ++i) d2[i] = cv::norm(x[i] - c[0], cv::NORM_L2SQR);
  while (c.size() < uk) {
    const cv::Vec3d& next = x[rng.categorical(d2)];
    c.push_back(next);
    for (std::size_t i = 0; i < un; ++i) d2[i] = std::min(d2[i], cv::norm(x[i] - next, cv::NORM_L2SQR));
  }
  std::vector<int> lab(un, 0);
  for (int it = 0; it < 5; ++it) {
    for (std::size_t i = 0; i < un; ++i) {
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < uk; ++k) {
        const double d = cv::norm(x[i] - c[k], cv::NORM_L2SQR);
        if (d < best) best = d, lab[i] = static_cast<int>(k);
      }
    }
    std::vector<cv::Vec3d> sum(uk, cv::Vec3d(0, 0, 0));
    std::vector<double> cnt(uk, 0.0);
    for (std::size_t i = 0; i < un; ++i) sum[static_cast<std::size_t>(lab[i])] += x[i], cnt[static_cast<std::size_t>(lab[i])] += 1;
    for (std::size_t k = 0; k < uk; ++k)
      if (cnt[k] > 0) c[k] = sum[k] * (1.0 / cnt[k]);
  }
  // Responsibilities from the hard labels, then EM.
  std::vector<double> r(un * uk, 0.0);
  for (std::size_t i = 0; i < un; ++i) r[i * uk + static_cast<std::size_t>(lab[i])] = 1.0;
  f.mean.assign(uk, cv::Vec3d(0, 0, 0));
  f.cov.assign(uk, cv::Matx33d::eye());
  f.weight.assign(uk, 1.0 / K);
  double prev = -std::numeric_limits<double>::infinity();
  std::vector<double> l(uk);
  for (int it = 0; it <= max_iter; ++it) {
    // M step.
    for (std::size_t k = 0; k < uk; ++k) {
      double nk = 0;
      cv::Vec3d mu(0, 0, 0);
      for (std::size_t i = 0; i < un; ++i) nk += r[i * uk + k], mu += r[i * uk + k] * x[i];
      if (nk < 3.0) return f;  // a component lost its pixels: this K does not fit (skipped)
      mu *= 1.0 / nk;
      cv::Matx33d cv3 = cv::Matx33d::zeros();
      for (std::size_t i = 0; i < un; ++i) {
        const cv::Vec3d d = x[i] - mu;
        cv3 += r[i * uk + k] * (d * d.t());
      }
      cv3 *= 1.0 / nk;
      for (int a = 0; a < 3; ++a) cv3(a, a) += reg;
      f.mean[k] = mu, f.cov[k] = cv3, f.weight[k] = nk / n;
    }
    // E step (and the log-likelihood of the parameters just estimated).
    std::vector<Gauss> g;
    for (std::size_t k = 0; k < uk; ++k) g.push_back(makeGauss(f.mean[k], f.cov[k], f.weight[k]));
    double ll = 0;
    for (std::size_t i = 0; i < un; ++i) {
      double mx = -std::numeric_limits<double>::infinity();
      for (std::size_t k = 0; k < uk; ++k) l[k] = g[k].logPdf(x[i]), mx = std::max(mx, l[k]);
      double s = 0;
      for (std::size_t k = 0; k < uk; ++k) s += (l[k] = std::exp(l[k] - mx));
      for (std::size_t k = 0; k < uk; ++k) r[i * uk + k] = l[k] / s;
      // cppcheck-suppress invalidFunctionArg ; s >= 1: the largest term is exp(mx - mx) = 1
      ll += mx + std::log(s);
    }
    f.logL = ll;
    if (ll - prev < 1e-4 * n) break;
    prev = ll;
  }
  f.ok = std::isfinite(f.logL);
  return f;
}


// The run [lo, hi] around `seed` where the (smoothed) profile stays >= thr.
std::pair<int, int> run(const std::vector<double>& f, int seed, double thr) {
  int lo = std::clamp(seed, 0, static_cast<int>(f.size()) - 1), hi = lo;
  while (lo > 0 && f[static_cast<std::size_t>(lo - 1)] >= thr) --lo;
  while (hi + 1 < static_cast<int>(f.size()) && f[static_cast<std::size_t>(hi) + 1] >= thr) ++hi;
  return {lo, hi};
}

}  // namespace

void WallOptions::Check() const {
  require(band_inner >= 0 && band_inner < band_outer && band_outer <= 2, "band_outer",
          "the band must satisfy 0 <= band_inner < band_outer <= 2");
  require(max_components >= 1 && max_components <= 20, "max_components", "must be in [1, 20]");
  require(scale > 0 && scale <= 1, "scale", "must be in (0, 1]");
  require(smooth_sigma >= 0 && smooth_sigma <= 10, "smooth_sigma", "must be in [0, 10]");
  require(max_samples >= 200 && max_samples <= 1000000, "max_samples", "must be in [200, 1e6]");
  require(em_iterations >= 1 && em_iterations <= 1000, "em_iterations", "must be in [1, 1000]");
  require(cov_floor > 0 && cov_floor <= 100, "cov_floor", "must be in (0, 100]");
  require(band_share > 0 && band_share <= 1, "band_share", "must be in (0, 1]");
  require(morph_radius >= 0 && morph_radius <= 20, "morph_radius", "must be in [0, 20]");
  require(min_island >= 0 && min_island < 1, "min_island", "must be in [0, 1)");
  require(max_hole >= 0 && max_hole <= 10, "max_hole", "must be in [0, 10]");
  require(extent_threshold > 0 && extent_threshold < 1, "extent_threshold", "must be in (0, 1)");
  require(prior_floor >= 0 && prior_floor <= prior_seed && prior_seed <= 1, "prior_seed",
          "the prior thresholds must satisfy 0 <= prior_floor <= prior_seed <= 1");
  require(prior_accept >= prior_seed && prior_accept <= 1.01, "prior_accept",
          "must be in [prior_seed, 1.01] (above 1: never)");
  require(prior_min_confidence >= 0 && prior_min_confidence <= 1, "prior_min_confidence", "must be in [0, 1]");
}

cv::Rect facadeExtent(const cv::Mat& mask, const std::vector<cv::Rect2d>& windows, double threshold) {
  CV_Assert(mask.type() == CV_8U && !mask.empty());
  cv::Mat m01 = mask / 255, colSum, rowSum;
  cv::reduce(m01, colSum, 0, cv::REDUCE_SUM, CV_64F);
  cv::reduce(m01, rowSum, 1, cv::REDUCE_SUM, CV_64F);
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  std::vector<double> ws, hs;
  for (const auto& w : windows) {
    x0 = std::min(x0, w.x), x1 = std::max(x1, w.br().x), y0 = std::min(y0, w.y), y1 = std::max(y1, w.br().y);
    ws.push_back(w.width), hs.push_back(w.height);
  }
  bool pseudo = false;
  if (windows.empty()) {
    // No lattice: the run grows from the wall's centre of mass, the reference fraction is the
    // median over the central half of the image around it, and profiles are smoothed over a
    // twentieth of the image (the role of half a window).
    const cv::Moments m = cv::moments(mask, true);
    const cv::Point2d c = m.m00 > 0 ? cv::Point2d(m.m10 / m.m00, m.m01 / m.m00)
                                    : cv::Point2d(mask.cols / 2.0, mask.rows / 2.0);
    x0 = c.x - mask.cols / 4.0, x1 = c.x + mask.cols / 4.0, y0 = c.y - mask.rows / 4.0, y1 = c.y + mask.rows / 4.0;
    ws.push_back(mask.cols / 10.0), hs.push_back(mask.rows / 10.0);
    pseudo = true;
  }
  auto profile = [&](const cv::Mat& sums, int n, int len, double window) {
    std::vector<double> f(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) f[static_cast<std::size_t>(i)] = sums.at<double>(i) / len;
    // Smoothed over half a window so that window rows/columns do not cut the run.
    const int k = std::max(1, static_cast<int>(window / 2));
    std::vector<double> s(f.size());
    for (int i = 0; i < n; ++i) {
      double a = 0;
      int c = 0;
      for (int j = std::max(0, i - k); j <= std::min(n - 1, i + k); ++j) a += f[static_cast<std::size_t>(j)], ++c;
      s[static_cast<std::size_t>(i)] = a / c;
    }
    return s;
  };
  const std::vector<double> fc = profile(colSum.reshape(1, mask.cols), mask.cols, mask.rows, upperMedian(ws));
  const std::vector<double> fr = profile(rowSum.reshape(1, mask.rows), mask.rows, mask.cols, upperMedian(hs));
  auto span = [](const std::vector<double>& f, double a, double b) {
    std::vector<double> v;
    for (int i = std::max(0, static_cast<int>(a)); i < std::min(static_cast<int>(f.size()), static_cast<int>(b)); ++i)
      v.push_back(f[static_cast<std::size_t>(i)]);
    return v;
  };
  const double tc = threshold * upperMedian(span(fc, x0, x1)), tr = threshold * upperMedian(span(fr, y0, y1));
  const auto [cx0, cx1] = run(fc, static_cast<int>((x0 + x1) / 2), tc);
  const auto [ry0, ry1] = run(fr, static_cast<int>((y0 + y1) / 2), tr);
  if (pseudo) return {cx0, ry0, cx1 + 1 - cx0, ry1 + 1 - ry0};
  // The extent always contains the windows themselves.
  const int X0 = std::min(cx0, std::max(0, static_cast<int>(std::floor(x0))));
  const int X1 = std::max(cx1 + 1, std::min(mask.cols, static_cast<int>(std::ceil(x1))));
  const int Y0 = std::min(ry0, std::max(0, static_cast<int>(std::floor(y0))));
  const int Y1 = std::max(ry1 + 1, std::min(mask.rows, static_cast<int>(std::ceil(y1))));
  return {X0, Y0, X1 - X0, Y1 - Y0};
}

double priorConfidence(const cv::Mat& prior) {
  CV_Assert(prior.type() == CV_32F && !prior.empty());
  cv::Mat d = cv::abs(prior * 2.0 - 1.0);
  return cv::mean(d)[0];
}

WallResult segmentWall(const cv::Mat& image, const std::vector<cv::Rect2d>& windows, const WallOptions& o,
                       const JobContext& ctx, const cv::Mat& prior) {
  o.Check();
  if (image.empty()) throw InputError("image", "is empty");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw InputError("image", "must be 8-bit grey or colour");
  if (!prior.empty() && (prior.type() != CV_32F || prior.size() != image.size()))
    throw InputError("wall prior", "must be a float map of the image's size");
  const bool lattice = windows.size() >= 2;
  const cv::Rect2d imageRect(0, 0, image.cols, image.rows);
  for (const auto& w : windows)
    if (!(w.width > 0 && w.height > 0) || (w & imageRect).area() <= 0)
      throw InputError("lattice", "has a window outside the image or of zero size (a lattice of another image?)");
  cv::Mat img3;
  if (image.channels() == 1) cv::cvtColor(image, img3, cv::COLOR_GRAY2BGR);
  else img3 = image;
  cv::Mat smooth;
  img3.convertTo(smooth, CV_64FC3);
  if (o.smooth_sigma > 0) cv::GaussianBlur(smooth, smooth, {0, 0}, o.smooth_sigma);
  WallResult res;
  ctx.setProgress(0.0, "wall band");

  // 1. Training band around every window, minus every window (and its frame margin).
  res.band = cv::Mat::zeros(image.size(), CV_8U);
  // Beyond Fig. 6.4's full ring: on real facades the pixels above and below a window are often
  // not wall (sills, balconies, lintels, shutters; CMP facade base), its left and right sides
  // are (piers between windows). band_sides keeps only those (measured on CMP + LabelMeFacade:
  // wall IoU 0.409 -> 0.458 and 0.483 -> 0.500 with the cut windows below; docs/benchmarks.md).
  for (const auto& w : windows) {
    if (o.band_sides) {
      const double a = o.band_inner * w.width, b = o.band_outer * w.width;
      const double y0 = w.y + 0.1 * w.height, h = 0.8 * w.height;
      res.band(pixelRect({w.x - b, y0, b - a, h}, image.size())).setTo(255);
      res.band(pixelRect({w.br().x + a, y0, b - a, h}, image.size())).setTo(255);
    } else {
      res.band(pixelRect(grow(w, o.band_outer), image.size())).setTo(255);
    }
  }
  if (!lattice) res.band.setTo(0);  // one window's band is no wall model (§6.3 trains around the lattice)
  // A prior sure of less than 2 % of the image (a photo unlike its training set, such as a
  // featureless wall) is not used: it would cut the wall the colour model finds.
  if (!prior.empty()) res.prior_confidence = priorConfidence(prior);
  res.used_prior = !prior.empty() && res.prior_confidence >= o.prior_min_confidence &&
                   cv::countNonZero(prior >= o.prior_seed) >= 0.02 * static_cast<double>(image.total());
  if (!lattice && res.used_prior) {
    // No lattice: the prior's sure wall is the training set. (With a lattice the band stays the
    // training set: a prior seed covering most of the image would make every colour "wall".)
    res.band = prior >= o.prior_seed;
  } else if (!lattice) {
    // Neither a lattice nor a prior: the central part of the photo is taken for wall.
    res.band(cv::Rect(image.cols / 4, image.rows / 5, std::max(1, image.cols / 2), std::max(1, 3 * image.rows / 5)))
        .setTo(255);
    res.centre_seed = true;
  }
  for (const auto& w : windows) res.band(pixelRect(grow(w, o.band_inner), image.size())).setTo(0);
  std::vector<cv::Vec3d> bandPx;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      if (res.band.at<std::uint8_t>(y, x)) bandPx.push_back(smooth.at<cv::Vec3d>(y, x));
  if (bandPx.size() < 50)
    throw InputError(lattice ? "lattice" : "image", lattice ? "leaves fewer than 50 wall pixels around its windows"
                                                            : "has fewer than 50 pixels to learn the wall colour from");

  // 2. The wall Gaussian W (trimmed twice at chi^2_3(0.99) against stray foreground).
  std::vector<bool> keep(bandPx.size(), true);
  for (int pass = 0; pass < 3; ++pass) {
    cv::Vec3d mu(0, 0, 0);
    double n = 0;
    for (std::size_t i = 0; i < bandPx.size(); ++i)
      if (keep[i]) mu += bandPx[i], n += 1;
    mu *= 1.0 / std::max(n, 1.0);
    cv::Matx33d cov = cv::Matx33d::zeros();
    for (std::size_t i = 0; i < bandPx.size(); ++i)
      if (keep[i]) {
        const cv::Vec3d d = bandPx[i] - mu;
        cov += d * d.t();
      }
    cov *= 1.0 / std::max(n - 1, 1.0);
    res.wall_mean = mu;
    res.wall_cov = cov;
    if (pass == 2) break;
    const Gauss g = makeGauss(mu, cov, 1.0);
    for (std::size_t i = 0; i < bandPx.size(); ++i) {
      const cv::Vec3d d = bandPx[i] - mu;
      keep[i] = d.dot(g.inv * d) <= 11.34;
    }
  }
  ctx.throwIfCancelled();

  // 3. Image GMM on the smoothed, subsampled image; K by BIC.
  cv::Mat small;
  cv::resize(smooth, small, {}, o.scale, o.scale, cv::INTER_AREA);
  const int total = small.rows * small.cols;
  const int ns = std::min(o.max_samples, total);
  std::vector<cv::Vec3d> samples(static_cast<std::size_t>(ns));
  Rng rng(o.seed);
  for (int i = 0; i < ns; ++i) {
    const int k = ns == total ? i : rng.uniformInt(0, total - 1);
    samples[static_cast<std::size_t>(i)] = small.at<cv::Vec3d>(k / small.cols, k % small.cols);
  }
  double bestBic = std::numeric_limits<double>::infinity();
  GmmFit best;
  int worse = 0;
  for (int K = 1; K <= o.max_components; ++K) {
    ctx.throwIfCancelled();
    ctx.setProgress(0.1 + 0.6 * K / o.max_components, "GMM, " + std::to_string(K) + " components");
    GmmFit fit = fitGmm(samples, K, o.seed * 1000003ULL + static_cast<std::uint64_t>(K), o.em_iterations,
                        o.cov_floor);
    if (!fit.ok) continue;
    const double params = K * (3 + 6) + (K - 1);
    const double bic = -2 * fit.logL + params * std::log(static_cast<double>(ns));
    res.bic.push_back(bic);
    if (bic < bestBic) {
      bestBic = bic, best = std::move(fit), worse = 0;
    } else if (++worse >= 2) {
      break;  // BIC rose twice in a row: past the minimum
    }
  }
  if (!best.ok) throw InputError("image", "its colours could not be clustered (EM failed)");
  const int K = static_cast<int>(best.mean.size());
  std::vector<Gauss> comps;
  double bestL = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < K; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    GmmComponent c;
    c.mean = best.mean[ui];
    c.cov = best.cov[ui];
    c.weight = best.weight[ui];
    // §6.3: p(G_i = W) = N(W_mu; mu_i, R_i), in logs.
    c.wall_likelihood = makeGauss(c.mean, c.cov, 1.0).logPdf(res.wall_mean);
    if (c.wall_likelihood > bestL) bestL = c.wall_likelihood, res.wall_component = i;
    comps.push_back(makeGauss(c.mean, c.cov, c.weight));
    res.gmm.push_back(c);
  }
  res.gmm[static_cast<std::size_t>(res.wall_component)].wall = true;

  // 4. Maximum a-posteriori component of every pixel (full resolution, smoothed).
  ctx.setProgress(0.75, "classifying");
  cv::Mat label(image.size(), CV_32S);
  for (int y = 0; y < image.rows; ++y) {
    if ((y & 63) == 0) ctx.throwIfCancelled();
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3d v = smooth.at<cv::Vec3d>(y, x);
      int arg = 0;
      double bl = -std::numeric_limits<double>::infinity();
      for (int i = 0; i < K; ++i) {
        const double l = comps[static_cast<std::size_t>(i)].logPdf(v);
        if (l > bl) bl = l, arg = i;
      }
      label.at<int>(y, x) = arg;
    }
  }
  std::vector<double> share(static_cast<std::size_t>(K), 0.0);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      if (res.band.at<std::uint8_t>(y, x)) share[static_cast<std::size_t>(label.at<int>(y, x))] += 1;
  for (int i = 0; i < K; ++i) {
    auto& c = res.gmm[static_cast<std::size_t>(i)];
    c.band_share = share[static_cast<std::size_t>(i)] / static_cast<double>(bandPx.size());
    if (c.band_share >= o.band_share) c.wall = true;
  }
  res.raw_mask = cv::Mat::zeros(image.size(), CV_8U);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      if (res.gmm[static_cast<std::size_t>(label.at<int>(y, x))].wall) res.raw_mask.at<std::uint8_t>(y, x) = 255;

  // 4b. Beyond the thesis' uniform-wall assumption: a ground floor of another material (a
  //     rusticated base, a shop front band) directly below the window lattice. Below the wall
  //     that continues under the lowest windows, if one non-wall component dominates the rows
  //     across the facade for a storey's height (0.4 to 1.6 t_y), those pixels are wall too.
  GridParams grid;
  bool haveGrid = false;
  if (o.ground_floor && lattice) {
    std::vector<GridWindow> gw;
    gw.reserve(windows.size());
    for (const auto& w : windows) gw.push_back({w, 0, 0});
    try {
      grid = estimateGrid(gw);
      haveGrid = true;
    } catch (const InputError&) {
      // One row or one column of windows: no storey height, no ground-floor band.
    }
  }
  if (haveGrid) {
    const cv::Rect cols = facadeExtent(res.raw_mask, windows, o.extent_threshold);
    double yb = 0;
    for (const auto& w : windows) yb = std::max(yb, w.br().y);
    const int x0 = cols.x, x1 = cols.br().x;
    auto rowShare = [&](int y, int comp) {  // comp < 0: share of wall pixels
      int c = 0;
      for (int x = x0; x < x1; ++x) {
        const int l = label.at<int>(y, x);
        c += comp < 0 ? res.gmm[static_cast<std::size_t>(l)].wall : (l == comp);
      }
      return c / static_cast<double>(std::max(1, x1 - x0));
    };
    int y = std::min(image.rows - 1, static_cast<int>(std::ceil(yb)));
    while (y < image.rows && rowShare(y, -1) >= 0.5) ++y;
    if (y < image.rows) {
      std::vector<double> hist(static_cast<std::size_t>(K), 0.0);
      const int skip = std::max(6, static_cast<int>(0.15 * grid.ty));  // string course, shadow line
      for (int yy = y; yy < std::min(image.rows, y + skip); ++yy)
        for (int x = x0; x < x1; ++x) hist[static_cast<std::size_t>(label.at<int>(yy, x))] += 1;
      const int comp = static_cast<int>(std::max_element(hist.begin(), hist.end()) - hist.begin());
      const int yLimit = std::min(image.rows, y + skip);
      while (y < yLimit && rowShare(y, comp) < 0.4) ++y;
      int y1 = y;
      while (y1 < image.rows && y1 - y < 1.6 * grid.ty && rowShare(y1, comp) >= 0.4) ++y1;
      if (!res.gmm[static_cast<std::size_t>(comp)].wall && y1 - y >= 0.4 * grid.ty) {
        res.ground_floor = cv::Rect(x0, y, x1 - x0, y1 - y);
        for (int yy = y; yy < y1; ++yy)
          for (int x = x0; x < x1; ++x)
            if (label.at<int>(yy, x) == comp) res.raw_mask.at<std::uint8_t>(yy, x) = 255;
      }
    }
  }

  // 4c. The prior gates the colour clusters (a sky or a pavement of the wall's colour is not
  //     wall) and accepts what it is sure of.
  if (res.used_prior) {
    res.raw_mask &= prior >= o.prior_floor;
    res.raw_mask |= prior >= o.prior_accept;
  }

  // 5. Cleanup: open/close, drop small islands, fill small holes.
  ctx.setProgress(0.9, "cleanup");
  cv::Mat m = res.raw_mask.clone();
  if (o.morph_radius > 0) {
    const cv::Mat se = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * o.morph_radius + 1, 2 * o.morph_radius + 1});
    cv::morphologyEx(m, m, cv::MORPH_OPEN, se);
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, se);
  }
  std::vector<double> areas;
  areas.reserve(windows.size());
  for (const auto& w : windows) areas.push_back(w.area());
  // Without windows a hole's scale is a hundredth of the image (about a window's area).
  const double holeMax = o.max_hole * (areas.empty() ? 0.01 * static_cast<double>(image.total()) : upperMedian(areas));
  const double islandMin = o.min_island * static_cast<double>(image.total());
  for (int pass = 0; pass < 2; ++pass) {
    cv::Mat target = pass == 0 ? m : (m == 0), lab, stats, cents;
    const int n = cv::connectedComponentsWithStats(target, lab, stats, cents, 8, CV_32S);
    // One pass over the labels (a mask per component was quadratic in the number of specks).
    std::vector<std::uint8_t> flip(static_cast<std::size_t>(n), 0);
    for (int i = 1; i < n; ++i) {
      const int a = stats.at<int>(i, cv::CC_STAT_AREA);
      flip[static_cast<std::size_t>(i)] = pass == 0 ? a < islandMin : a < holeMax;
    }
    for (int y = 0; y < m.rows; ++y) {
      const int* l = lab.ptr<int>(y);
      std::uint8_t* p = m.ptr<std::uint8_t>(y);
      for (int x = 0; x < m.cols; ++x)
        if (flip[static_cast<std::size_t>(l[x])]) p[x] = pass == 0 ? 0 : 255;
    }
  }
  // The lattice's windows are not wall (the mask is the wall without its windows, §6.3).
  if (o.cut_windows)
    for (const auto& w : windows) m(pixelRect(w, image.size())).setTo(0);
  res.mask = m;
  res.extent = facadeExtent(res.mask, windows, o.extent_threshold);
  if (o.clip_to_extent && res.extent.area() > 0) {
    cv::Mat inside = cv::Mat::zeros(m.size(), CV_8U);
    inside(res.extent & cv::Rect(0, 0, m.cols, m.rows)).setTo(255);
    res.mask &= inside;
    res.extent = facadeExtent(res.mask, windows, o.extent_threshold);
  }
  ctx.setProgress(1.0, "done");
  return res;
}

nlohmann::json gmmJson(const WallResult& r) {
  auto vec = [](const cv::Vec3d& v) { return nlohmann::json::array({v[0], v[1], v[2]}); };
  auto mat = [](const cv::Matx33d& c) {
    nlohmann::json a = nlohmann::json::array();
    for (int i = 0; i < 3; ++i) a.push_back({c(i, 0), c(i, 1), c(i, 2)});
    return a;
  };
  nlohmann::json j;
  j["colour_space"] = "BGR";
  j["wall_model"] = {{"mean", vec(r.wall_mean)}, {"cov", mat(r.wall_cov)}};
  j["components"] = nlohmann::json::array();
  for (const auto& c : r.gmm)
    j["components"].push_back({{"mean", vec(c.mean)}, {"cov", mat(c.cov)}, {"weight", c.weight},
                               {"log_wall_likelihood", c.wall_likelihood}, {"band_share", c.band_share},
                               {"wall", c.wall}});
  j["bic"] = r.bic;
  j["chosen"] = r.gmm.size();
  j["wall_component"] = r.wall_component;
  return j;
}

}  // namespace fl::semantics
