#include "engine/semantics/scrub.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/semantics/completion.h"

namespace fl::semantics {

namespace {

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::ptrdiff_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[static_cast<std::size_t>(k)];
}

double median(std::vector<double> v) { return quantile(std::move(v), 0.5); }

// Tiles as columns: X(d, n) with d = position * 3 + channel; obs(d, n) = pixel inside the image;
// out(p, n) = MAD outlier at position p.
struct TileData {
  int P = 0, D = 0, N = 0;
  RowMat X;
  std::vector<std::uint8_t> inside;  // P x N, [p * N + n]
  std::vector<std::uint8_t> outlier; // P x N
  std::vector<double> frac;          // outlier fraction of each tile's inside pixels
  std::vector<bool> full;            // tile entirely inside the image
};

TileData extractTiles(const cv::Mat& img3, const TileGrid& g) {
  TileData t;
  t.N = static_cast<int>(g.rects.size());
  t.P = g.tile.area();
  t.D = 3 * t.P;
  t.X = RowMat::Zero(t.D, t.N);
  t.inside.assign(static_cast<std::size_t>(t.P) * static_cast<std::size_t>(t.N), 0);
  t.outlier.assign(t.inside.size(), 0);
  t.full.assign(static_cast<std::size_t>(t.N), true);
  for (int n = 0; n < t.N; ++n) {
    const cv::Rect& r = g.rects[static_cast<std::size_t>(n)];
    for (int y = 0; y < g.tile.height; ++y)
      for (int x = 0; x < g.tile.width; ++x) {
        const int ix = r.x + x, iy = r.y + y;
        const int p = y * g.tile.width + x;
        if (ix < 0 || iy < 0 || ix >= img3.cols || iy >= img3.rows) {
          t.full[static_cast<std::size_t>(n)] = false;
          continue;
        }
        const cv::Vec3b& c = img3.at<cv::Vec3b>(iy, ix);
        for (int ch = 0; ch < 3; ++ch) t.X(3 * p + ch, n) = c[ch];
        t.inside[static_cast<std::size_t>(p) * static_cast<std::size_t>(t.N) + static_cast<std::size_t>(n)] = 1;
      }
  }
  return t;
}

// MAD outliers (§6.4). At every tile position the per-channel median over the tiles that see
// it is the background estimate; a pixel's deviation is the channel sum of absolute differences
// and the position's MAD the channel sum of the median absolute deviations (the thesis'
// footnote). The thesis thresholds "to treat 50% of pixels as outliers": applied literally to
// each pixel's own MAD that flags half of every tile (every tile would then be replaced whole
// by the 25% rule, which contradicts the figures). We apply the 50% to the MAD *map*: the
// spread floor is its `mad_quantile` quantile, so positions of low spread (plain wall) do not
// flag noise, and a pixel is an outlier when it deviates by more than mad_scale times
// max(its position's MAD, that floor).
// Deviations are measured on a slightly smoothed copy of the tiles (`smooth`, same layout):
// fine texture that is not aligned from tile to tile (bricks and mortar whose period is not the
// lattice's) would otherwise flag speckle everywhere, while foreground is large-scale. Isolated
// specks are then removed by a 3x3 opening.
void madOutliers(TileData& t, const RowMat& smooth, const TileGrid& g, const ScrubOptions& o) {
  const std::size_t N = static_cast<std::size_t>(t.N);
  std::vector<double> mad(static_cast<std::size_t>(t.P), -1.0);
  std::vector<double> med3(static_cast<std::size_t>(t.P) * 3, 0.0);
  std::vector<double> vals;
  for (int p = 0; p < t.P; ++p) {
    double m = 0;
    for (int ch = 0; ch < 3; ++ch) {
      vals.clear();
      for (std::size_t n = 0; n < N; ++n)
        if (t.inside[static_cast<std::size_t>(p) * N + n]) vals.push_back(smooth(3 * p + ch, static_cast<Eigen::Index>(n)));
      if (vals.size() < 3) break;
      const double md = median(vals);
      med3[3 * static_cast<std::size_t>(p) + static_cast<std::size_t>(ch)] = md;
      for (auto& v : vals) v = std::abs(v - md);
      m += median(vals);
      if (ch == 2) mad[static_cast<std::size_t>(p)] = m;
    }
  }
  std::vector<double> known;
  for (double m : mad)
    if (m >= 0) known.push_back(m);
  const double floor = std::max(quantile(known, o.mad_quantile), 1.0);
  for (int p = 0; p < t.P; ++p) {
    if (mad[static_cast<std::size_t>(p)] < 0) continue;  // seen by < 3 tiles: nothing to compare
    const double thr = o.mad_scale * std::max(mad[static_cast<std::size_t>(p)], floor);
    for (std::size_t n = 0; n < N; ++n) {
      if (!t.inside[static_cast<std::size_t>(p) * N + n]) continue;
      double e = 0;
      for (int ch = 0; ch < 3; ++ch)
        e += std::abs(smooth(3 * p + ch, static_cast<Eigen::Index>(n)) - med3[3 * static_cast<std::size_t>(p) + static_cast<std::size_t>(ch)]);
      if (e > thr) t.outlier[static_cast<std::size_t>(p) * N + n] = 1;
    }
  }
  // Foreground edges are soft (anti-aliased leaves, blur): grow each tile's mask a little.
  t.frac.assign(N, 0.0);
  for (std::size_t n = 0; n < N; ++n) {
    cv::Mat m(g.tile, CV_8U);
    for (int p = 0; p < t.P; ++p) m.at<std::uint8_t>(p / g.tile.width, p % g.tile.width) = t.outlier[static_cast<std::size_t>(p) * N + n];
    cv::morphologyEx(m, m, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    if (o.dilate_outliers > 0)
      cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, {2 * o.dilate_outliers + 1, 2 * o.dilate_outliers + 1}));
    int in = 0, out = 0;
    for (int p = 0; p < t.P; ++p) {
      const bool inside = t.inside[static_cast<std::size_t>(p) * N + n];
      const bool ol = inside && m.at<std::uint8_t>(p / g.tile.width, p % g.tile.width);
      t.outlier[static_cast<std::size_t>(p) * N + n] = ol ? 1 : 0;
      in += inside;
      out += ol;
    }
    t.frac[n] = in > 0 ? out / static_cast<double>(in) : 1.0;
  }
}

// ---- PPCA with missing data (Tipping & Bishop 1999; EM as in Ilin & Raiko 2010) ----------------
struct Ppca {
  Eigen::VectorXd mu;
  RowMat W;            // D x q
  double v = 1.0;      // isotropic noise variance
  Eigen::MatrixXd Z;   // q x N posterior means
  int iterations = 0;
};

Ppca fitPpca(const RowMat& Y, const std::vector<std::uint8_t>& obs /* D x N */, int q, int iters,
             const JobContext& ctx) {
  const Eigen::Index D = Y.rows(), N = Y.cols();
  const auto O = [&](Eigen::Index d, Eigen::Index n) { return obs[static_cast<std::size_t>(d * N + n)] != 0; };
  Ppca m;
  m.mu = Eigen::VectorXd::Zero(D);
  double globalMean = 0;
  long globalCount = 0;
  for (Eigen::Index d = 0; d < D; ++d) {
    double s = 0;
    int c = 0;
    for (Eigen::Index n = 0; n < N; ++n)
      if (O(d, n)) s += Y(d, n), ++c;
    m.mu(d) = c ? s / c : 0.0;
    globalMean += s;
    globalCount += c;
  }
  globalMean /= std::max<long>(globalCount, 1);
  RowMat C = RowMat::Zero(D, N);
  for (Eigen::Index d = 0; d < D; ++d)
    for (Eigen::Index n = 0; n < N; ++n)
      if (O(d, n)) C(d, n) = Y(d, n) - m.mu(d);
  // Initialisation: PCA of the mean-filled data through the N x N Gram matrix.
  const Eigen::MatrixXd G = C.transpose() * C;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(G);
  const Eigen::VectorXd lam = es.eigenvalues().reverse();
  const Eigen::MatrixXd V = es.eigenvectors().rowwise().reverse();
  double rest = 0;
  for (Eigen::Index k = q; k < N; ++k) rest += std::max(lam(k), 0.0);
  m.v = std::max(rest / static_cast<double>(N * D) + 1e-3, 1.0);
  m.W = RowMat::Zero(D, q);
  for (int k = 0; k < q; ++k) {
    const double l = std::max(lam(k), 1e-9);
    const Eigen::VectorXd a = C * V.col(k) / std::sqrt(l);  // unit principal direction
    m.W.col(k) = a * std::sqrt(std::max(l / static_cast<double>(N) - m.v, 1e-3));
  }
  m.Z = Eigen::MatrixXd::Zero(q, N);
  std::vector<Eigen::MatrixXd> Sig(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(q, q));
  std::vector<bool> allObs(static_cast<std::size_t>(D), true);
  std::vector<long> nObs(static_cast<std::size_t>(D), 0);
  // The unobserved entries of each tile (outliers, pixels outside the image): usually a few
  // per cent, so the per-tile Gram matrices are WtW minus their rows (see gram below).
  std::vector<std::vector<Eigen::Index>> missing(static_cast<std::size_t>(N));
  RowMat Om(D, N);  // 1 = observed, 0 = not: the masks of the matrix products below
  long totalObs = 0;
  for (Eigen::Index d = 0; d < D; ++d)
    for (Eigen::Index n = 0; n < N; ++n) {
      Om(d, n) = O(d, n) ? 1.0 : 0.0;
      if (O(d, n)) ++nObs[static_cast<std::size_t>(d)], ++totalObs;
      else allObs[static_cast<std::size_t>(d)] = false, missing[static_cast<std::size_t>(n)].push_back(d);
    }
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(q, q);
  // A_n = sum of w_d w_d^T over the observed rows d of tile n.
  const auto gram = [&](const RowMat& W) {
    const Eigen::MatrixXd WtW = W.transpose() * W;
    std::vector<Eigen::MatrixXd> A(static_cast<std::size_t>(N), WtW);
    for (Eigen::Index n = 0; n < N; ++n)
      for (const Eigen::Index d : missing[static_cast<std::size_t>(n)])
        A[static_cast<std::size_t>(n)].noalias() -= W.row(d).transpose() * W.row(d);
    return A;
  };
  std::vector<Eigen::MatrixXd> A = gram(m.W);
  RowMat T(D, N);  // scratch: the masked residuals of each step (the one D x N buffer of the loop)
  double prevV = m.v;
  // The EM of Ilin & Raiko as matrix products over all pixels at once (the sums over observed
  // entries are products with the masked residuals); the same updates as one pixel at a time.
  for (int it = 0; it < iters; ++it) {
    ctx.throwIfCancelled();
    // E-step: posterior of each tile's latent coordinates given its observed pixels.
    T = Om.cwiseProduct(Y.colwise() - m.mu);
    const Eigen::MatrixXd B = m.W.transpose() * T;  // q x N
    Eigen::MatrixXd Stot = Eigen::MatrixXd::Zero(q, q);
    std::vector<Eigen::MatrixXd> S(static_cast<std::size_t>(N));
    // M_n = A_n + v I is symmetric positive definite (A_n = sum of w_d w_d^T over the tile's
    // observed rows, v > 0): one LDLT factorisation gives the posterior mean M_n^-1 B_n and
    // covariance v M_n^-1 by solves, with no explicit inverse (better conditioned than the
    // LU-based .inverse() used before, and robust when A_n = WtW - (unobserved rows) loses a
    // little definiteness to cancellation).
    Eigen::LDLT<Eigen::MatrixXd> post(q);
    for (Eigen::Index n = 0; n < N; ++n) {
      post.compute(A[static_cast<std::size_t>(n)] + m.v * I);
      m.Z.col(n) = post.solve(B.col(n));
      Sig[static_cast<std::size_t>(n)] = m.v * post.solve(I);
      S[static_cast<std::size_t>(n)] = m.Z.col(n) * m.Z.col(n).transpose() + Sig[static_cast<std::size_t>(n)];
      Stot += S[static_cast<std::size_t>(n)];
    }
    // M-step. The mean first (with the current W), then each pixel dimension's row of W from its
    // own observed tiles: the rows observed in every tile share one factorisation (all of them
    // solved at once), the others one per pixel (its 3 channels share the observation pattern).
    T.noalias() = m.W * m.Z;
    T = Om.cwiseProduct(Y - T);
    const Eigen::VectorXd resSum = T.rowwise().sum();
    for (Eigen::Index d = 0; d < D; ++d)
      m.mu(d) = nObs[static_cast<std::size_t>(d)] ? resSum(d) / static_cast<double>(nObs[static_cast<std::size_t>(d)])
                                                  : globalMean;
    T = Om.cwiseProduct(Y.colwise() - m.mu);
    const Eigen::MatrixXd Bw = m.Z * T.transpose();  // q x D: column d = sum over observed n of z_n (y_dn - mu_d)
    const double ridge = 1e-6 * Stot.trace() / q + 1e-9;
    const Eigen::LLT<Eigen::MatrixXd> fullLlt(Stot + ridge * I);
    const Eigen::MatrixXd Wfull = fullLlt.solve(Bw);  // q x D
    Eigen::LLT<Eigen::MatrixXd> llt(q);
    Eigen::MatrixXd Sd(q, q);
    for (Eigen::Index d = 0; d < D; ++d) {
      if (nObs[static_cast<std::size_t>(d)] == 0) {
        m.W.row(d).setZero();
        continue;
      }
      if (allObs[static_cast<std::size_t>(d)]) {
        m.W.row(d) = Wfull.col(d).transpose();
        continue;
      }
      if (d % 3 == 0) {  // channels 1, 2 of the pixel reuse channel 0's factorisation
        Sd = Stot;
        for (Eigen::Index n = 0; n < N; ++n)
          if (!O(d, n)) Sd -= S[static_cast<std::size_t>(n)];
        Sd.diagonal().array() += ridge;
        llt.compute(Sd);
      }
      m.W.row(d) = llt.solve(Bw.col(d)).transpose();
    }
    // Noise: the squared residuals of the observed entries plus w_d Sig_n w_d^T summed over them,
    // i.e. sum_n <Sig_n, A_n> with A_n of the new W (which the next E-step needs too).
    A = gram(m.W);
    T.noalias() = m.W * m.Z;
    T = Om.cwiseProduct((Y - T).colwise() - m.mu);
    double err = T.squaredNorm();
    for (Eigen::Index n = 0; n < N; ++n)
      err += Sig[static_cast<std::size_t>(n)].cwiseProduct(A[static_cast<std::size_t>(n)]).sum();
    m.v = std::max(err / static_cast<double>(std::max<long>(totalObs, 1)), 1e-3);
    m.iterations = it + 1;
    if (it >= 5 && std::abs(prevV - m.v) < 1e-5 * m.v) break;
    prevV = m.v;
  }
  return m;
}

// Rank-q reconstruction of the columns of X (D x N) about their mean, through the Gram matrix.
RowMat lowRank(const RowMat& X, int q) {
  const Eigen::VectorXd mu = X.rowwise().mean();
  const RowMat C = X.colwise() - mu;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(C.transpose() * C);
  const Eigen::MatrixXd V = es.eigenvectors().rightCols(q);
  RowMat R = C * V * V.transpose();
  R.colwise() += mu;
  return R;
}

// Robust PCA (De la Torre & Black 2003): Geman-McClure rho(e) = e^2 / (e^2 + s^2) with per-pixel
// scale s from the MAD across tiles (the initial scale estimate), annealed from 3 s to s; IRLS
// from the median tile,
// each step a weighted rank-q fit done as EM on the weights (X~ = w X + (1 - w) R).
RowMat fitRpca(const RowMat& X, int q, int iters, const JobContext& ctx) {
  const Eigen::Index D = X.rows(), N = X.cols();
  Eigen::VectorXd sigma(D);
  std::vector<double> v(static_cast<std::size_t>(N));
  RowMat R(D, N);  // robust start: the per-pixel median tile (a PCA start would already
                   // contain the foreground, and IRLS would keep it: every residual small)
  for (Eigen::Index d = 0; d < D; ++d) {
    for (Eigen::Index n = 0; n < N; ++n) v[static_cast<std::size_t>(n)] = X(d, n);
    const double md = median(v);
    R.row(d).setConstant(md);
    for (auto& x : v) x = std::abs(x - md);
    sigma(d) = 1.4826 * median(v);
  }
  std::vector<double> sv(sigma.data(), sigma.data() + D);
  const double floor = std::max(median(sv), 1.0);
  for (Eigen::Index d = 0; d < D; ++d) sigma(d) = std::max(sigma(d), floor);
  for (int it = 0; it < iters; ++it) {
    ctx.throwIfCancelled();
    const double anneal = std::max(1.0, 3.0 - 2.0 * it / std::max(1.0, iters / 2.0));
    RowMat Xt(D, N);
    for (Eigen::Index d = 0; d < D; ++d) {
      const double s2 = (anneal * sigma(d)) * (anneal * sigma(d));
      for (Eigen::Index n = 0; n < N; ++n) {
        const double e = X(d, n) - R(d, n);
        const double w = s2 / (e * e + s2);
        Xt(d, n) = w * w * X(d, n) + (1 - w * w) * R(d, n);
      }
    }
    R = lowRank(Xt, q);
  }
  return R;
}

// Within-tile exemplar inpainting: fills `hole` pixels of `tile` (CV_32FC3) patch by patch
// (most-known target first), copying from the fully known patch of the same tile with the least
// SSD over the target's known pixels. Falls back to diffusion when no source patch exists.
void inpaintWithinTile(cv::Mat& tile, cv::Mat hole /* CV_8U, 1 = fill */, const cv::Mat& inside, int patch,
                       const JobContext& ctx) {
  const int h = patch / 2;
  const int H = tile.rows, Wd = tile.cols;
  cv::Mat known = inside & (hole == 0);
  hole = hole & inside;
  std::vector<cv::Point> sources;
  for (int y = h; y + h < H; y += 2)
    for (int x = h; x + h < Wd; x += 2)
      if (cv::countNonZero(known(cv::Rect(x - h, y - h, patch, patch))) == patch * patch) sources.emplace_back(x, y);
  int guard = 0;
  while (cv::countNonZero(hole) > 0 && guard++ < 100000) {
    if (sources.empty()) break;
    if ((guard & 31) == 0) ctx.throwIfCancelled();
    // Target: the hole pixel with the most known pixels in its patch (onion peel by confidence).
    cv::Mat kf;
    known.convertTo(kf, CV_32F);
    cv::boxFilter(kf, kf, CV_32F, {patch, patch}, {-1, -1}, false, cv::BORDER_CONSTANT);
    double best = -1;
    cv::Point tgt(-1, -1);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < Wd; ++x)
        if (hole.at<std::uint8_t>(y, x) && kf.at<float>(y, x) > best) best = kf.at<float>(y, x), tgt = {x, y};
    if (best <= 0) break;  // no hole pixel touches known pixels (cannot happen with sources)
    double bestSsd = std::numeric_limits<double>::infinity();
    cv::Point src = sources.front();
    for (const auto& s : sources) {
      double ssd = 0;
      for (int dy = -h; dy <= h && ssd < bestSsd; ++dy)
        for (int dx = -h; dx <= h; ++dx) {
          const int ty = tgt.y + dy, tx = tgt.x + dx;
          if (ty < 0 || tx < 0 || ty >= H || tx >= Wd || !known.at<std::uint8_t>(ty, tx)) continue;
          const cv::Vec3f a = tile.at<cv::Vec3f>(ty, tx), b = tile.at<cv::Vec3f>(s.y + dy, s.x + dx);
          const cv::Vec3f e = a - b;
          ssd += e.dot(e);
        }
      if (ssd < bestSsd) bestSsd = ssd, src = s;
    }
    for (int dy = -h; dy <= h; ++dy)
      for (int dx = -h; dx <= h; ++dx) {
        const int ty = tgt.y + dy, tx = tgt.x + dx;
        if (ty < 0 || tx < 0 || ty >= H || tx >= Wd || !hole.at<std::uint8_t>(ty, tx)) continue;
        tile.at<cv::Vec3f>(ty, tx) = tile.at<cv::Vec3f>(src.y + dy, src.x + dx);
        hole.at<std::uint8_t>(ty, tx) = 0;
        known.at<std::uint8_t>(ty, tx) = 1;
      }
  }
  if (cv::countNonZero(hole) > 0) {  // diffusion fallback (tiny tiles / nothing to copy from)
    cv::Mat u8, filled;
    tile.convertTo(u8, CV_8UC3);
    cv::inpaint(u8, hole * 255, filled, 3, cv::INPAINT_TELEA);
    filled.convertTo(filled, CV_32FC3);
    filled.copyTo(tile, hole);
  }
}

}  // namespace

ScrubMethod scrubMethodFromString(const std::string& s) {
  if (s == "ppca") return ScrubMethod::Ppca;
  if (s == "pca") return ScrubMethod::Pca;
  if (s == "rpca") return ScrubMethod::Rpca;
  if (s == "exemplar") return ScrubMethod::Exemplar;
  throw OptionError("method", "must be ppca, pca, rpca or exemplar, not \"" + s + "\"");
}

std::string toString(ScrubMethod m) {
  switch (m) {
    case ScrubMethod::Ppca: return "ppca";
    case ScrubMethod::Pca: return "pca";
    case ScrubMethod::Rpca: return "rpca";
    case ScrubMethod::Exemplar: return "exemplar";
  }
  return "ppca";
}

void ScrubOptions::Check() const {
  require(bases >= 1 && bases <= 64, "bases", "must be in [1, 64]");
  require(mad_scale > 0 && mad_scale <= 100, "mad_scale", "must be in (0, 100]");
  require(mad_quantile >= 0 && mad_quantile <= 1, "mad_quantile", "must be in [0, 1]");
  require(mad_smooth > 0 && mad_smooth <= 20, "mad_smooth", "must be in (0, 20]");
  require(replace_fraction > 0 && replace_fraction <= 1, "replace_fraction", "must be in (0, 1]");
  require(dilate_outliers >= 0 && dilate_outliers <= 10, "dilate_outliers", "must be in [0, 10]");
  require(margin_tiles >= 0 && margin_tiles <= 5, "margin_tiles", "must be in [0, 5]");
  require(iterations >= 1 && iterations <= 1000, "iterations", "must be in [1, 1000]");
  require(patch >= 3 && patch <= 31 && patch % 2 == 1, "patch", "must be odd, in [3, 31]");
  require(blend_sigma >= 0 && blend_sigma <= 20, "blend_sigma", "must be in [0, 20]");
}

TileGrid tileGrid(const std::vector<cv::Rect2d>& windows, cv::Size size, int margin) {
  std::vector<GridWindow> gw;
  gw.reserve(windows.size());
  for (const auto& r : windows) gw.push_back({r, 0, 0});
  const GridParams p = estimateGrid(gw);
  std::map<int, std::vector<double>> colX, rowY;
  for (const auto& w : gw) {
    colX[w.col].push_back(w.rect.x + w.rect.width / 2);
    rowY[w.row].push_back(w.rect.y + w.rect.height / 2);
  }
  TileGrid g;
  g.tile = cv::Size(std::max(4, static_cast<int>(std::lround(p.tx))), std::max(4, static_cast<int>(std::lround(p.ty))));
  for (int r = -margin; r < p.rows + margin; ++r)
    for (int c = -margin; c < p.cols + margin; ++c) {
      // Centred on its column's / row's windows (per-floor alignment as in §6.1).
      cv::Point2d ctr = p.cellCentre(r, c);
      if (colX.count(c)) ctr.x = median(colX[c]);
      if (rowY.count(r)) ctr.y = median(rowY[r]);
      const cv::Rect rect(static_cast<int>(std::lround(ctr.x - g.tile.width / 2.0)),
                          static_cast<int>(std::lround(ctr.y - g.tile.height / 2.0)), g.tile.width, g.tile.height);
      if ((rect & cv::Rect(0, 0, size.width, size.height)).area() < rect.area() / 10) continue;
      g.rects.push_back(rect);
      g.rows.push_back(r);
      g.cols.push_back(c);
    }
  return g;
}

// The photo as 8-bit BGR (grey is expanded); a clear error for anything else.
static cv::Mat checkedBgr(const cv::Mat& image) {
  if (image.empty()) throw InputError("image", "is empty");
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw InputError("image", "must be 8-bit grey or colour");
  if (image.channels() == 3) return image;
  cv::Mat bgr;
  cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

ScrubResult scrubFacade(const cv::Mat& image, const std::vector<cv::Rect2d>& windows, const ScrubOptions& o,
                        const JobContext& ctx) {
  o.Check();
  const cv::Mat img3 = checkedBgr(image);
  for (const auto& w : windows)
    if ((w & cv::Rect2d(0, 0, image.cols, image.rows)).area() <= 0)
      throw InputError("lattice", "has a window outside the image (a lattice of another image?)");
  ctx.setProgress(0.0, "tiles");
  return scrubTiles(img3, tileGrid(windows, image.size(), o.margin_tiles), o, ctx);
}

TileGrid wallTileGrid(const cv::Rect& area, cv::Size size, int tiles_across) {
  TileGrid g;
  const cv::Rect a = area & cv::Rect(0, 0, size.width, size.height);
  if (a.empty() || tiles_across < 1) return g;
  // Square tiles: a plain wall has no period of its own, so any tile shows the same texture.
  const int side = std::max(4, a.width / tiles_across);
  g.tile = cv::Size(side, side);
  for (int r = 0; a.y + (r + 1) * side <= a.br().y; ++r)
    for (int c = 0; a.x + (c + 1) * side <= a.br().x; ++c) {
      g.rects.emplace_back(a.x + c * side, a.y + r * side, side, side);
      g.rows.push_back(r);
      g.cols.push_back(c);
    }
  return g;
}

ScrubResult scrubTiles(const cv::Mat& image, const TileGrid& grid, const ScrubOptions& o, const JobContext& ctx) {
  o.Check();
  const cv::Mat img3 = checkedBgr(image);
  ScrubResult res;
  res.grid = grid;
  const TileGrid& g = res.grid;
  TileData t = extractTiles(img3, g);
  if (t.N < 3) throw InputError("lattice", "spans fewer than 3 tiles; MAD needs at least 3");
  ctx.setProgress(0.1, "MAD outliers");
  {
    cv::Mat blurred;
    cv::GaussianBlur(img3, blurred, {0, 0}, o.mad_smooth);
    const TileData bt = extractTiles(blurred, g);
    madOutliers(t, bt.X, g, o);
  }
  const std::size_t N = static_cast<std::size_t>(t.N);
  auto at = [&](int p, std::size_t n) { return static_cast<std::size_t>(p) * N + n; };
  std::vector<bool> heavy(N), fullTile(N);
  for (std::size_t n = 0; n < N; ++n) {
    heavy[n] = t.frac[n] >= o.replace_fraction;
    fullTile[n] = t.full[n];
    res.full_tiles += t.full[n];
  }
  res.fractional_tiles = t.N - res.full_tiles;

  // Reconstruction of every tile (columns of R); hasRecon = the method produced this tile.
  RowMat R = t.X;
  std::vector<bool> hasRecon(N, false);
  Rng rng(o.seed);
  ctx.setProgress(0.2, toString(o.method));
  const JobContext sub = ctx.sub(0.2, 0.9);
  if (o.method == ScrubMethod::Ppca) {
    std::vector<std::uint8_t> obs(static_cast<std::size_t>(t.D) * N, 0);
    for (int p = 0; p < t.P; ++p)
      for (std::size_t n = 0; n < N; ++n)
        if (t.inside[at(p, n)] && !t.outlier[at(p, n)])
          for (int ch = 0; ch < 3; ++ch) obs[(3 * static_cast<std::size_t>(p) + static_cast<std::size_t>(ch)) * N + n] = 1;
    const int q = std::min(o.bases, t.N - 1);
    const Ppca m = fitPpca(t.X, obs, q, o.iterations, sub);
    res.bases = q;
    res.ppca_noise = m.v;
    res.iterations = m.iterations;
    for (std::size_t n = 0; n < N; ++n) {
      Eigen::VectorXd z = m.Z.col(static_cast<Eigen::Index>(n));
      if (heavy[n])  // §6.4: too little data for a reconstruction: a sample de novo
        for (int k = 0; k < q; ++k) z(k) = rng.normal();
      R.col(static_cast<Eigen::Index>(n)) = m.mu + m.W * z;
      hasRecon[n] = true;
    }
  } else if (o.method == ScrubMethod::Pca || o.method == ScrubMethod::Rpca) {
    std::vector<Eigen::Index> idx;
    for (std::size_t n = 0; n < N; ++n)
      if (fullTile[n]) idx.push_back(static_cast<Eigen::Index>(n));
    if (idx.size() < 2) throw InputError("lattice", "has fewer than 2 full tiles inside the image (PCA/RPCA need full tiles; use ppca)");
    RowMat X(t.D, static_cast<Eigen::Index>(idx.size()));
    for (std::size_t k = 0; k < idx.size(); ++k) X.col(static_cast<Eigen::Index>(k)) = t.X.col(idx[k]);
    const int q = std::min(o.bases, static_cast<int>(idx.size()) - 1);
    res.bases = q;
    RowMat Rf;
    if (o.method == ScrubMethod::Pca) {
      // cv::PCA on the full tiles (rows = tiles), outliers included: the thesis' baseline.
      cv::Mat data(static_cast<int>(idx.size()), t.D, CV_64F);
      for (std::size_t k = 0; k < idx.size(); ++k)
        for (int d = 0; d < t.D; ++d) data.at<double>(static_cast<int>(k), d) = X(d, static_cast<Eigen::Index>(k));
      cv::PCA pca(data, cv::noArray(), cv::PCA::DATA_AS_ROW, q);
      const cv::Mat back = pca.backProject(pca.project(data));
      Rf.resize(t.D, static_cast<Eigen::Index>(idx.size()));
      for (std::size_t k = 0; k < idx.size(); ++k)
        for (int d = 0; d < t.D; ++d) Rf(d, static_cast<Eigen::Index>(k)) = back.at<double>(static_cast<int>(k), d);
      res.iterations = 1;
    } else {
      Rf = fitRpca(X, q, o.iterations, sub);
      res.iterations = o.iterations;
    }
    for (std::size_t k = 0; k < idx.size(); ++k) {
      R.col(idx[k]) = Rf.col(static_cast<Eigen::Index>(k));
      hasRecon[static_cast<std::size_t>(idx[k])] = true;
    }
  } else {  // exemplar
    std::vector<cv::Mat> tiles(N);
    for (std::size_t n = 0; n < N; ++n) {
      sub.setProgress(0.8 * static_cast<double>(n) / static_cast<double>(N), "within-tile inpainting");
      cv::Mat tile(g.tile, CV_32FC3), hole(g.tile, CV_8U), inside(g.tile, CV_8U);
      for (int p = 0; p < t.P; ++p) {
        const int y = p / g.tile.width, x = p % g.tile.width;
        for (int ch = 0; ch < 3; ++ch) tile.at<cv::Vec3f>(y, x)[ch] = static_cast<float>(t.X(3 * p + ch, static_cast<Eigen::Index>(n)));
        hole.at<std::uint8_t>(y, x) = t.outlier[at(p, n)];
        inside.at<std::uint8_t>(y, x) = t.inside[at(p, n)];
      }
      if (!heavy[n]) inpaintWithinTile(tile, hole, inside, o.patch, sub);
      tiles[n] = tile;
    }
    // Whole-tile replacement: a random one of the 3 nearest good tiles (same floor preferred:
    // floors differ in window size).
    for (std::size_t n = 0; n < N; ++n) {
      if (heavy[n]) {
        std::vector<std::pair<double, std::size_t>> cand;
        for (std::size_t k = 0; k < N; ++k)
          if (!heavy[k] && fullTile[k])
            cand.push_back({2.0 * std::abs(g.rows[n] - g.rows[k]) + std::abs(g.cols[n] - g.cols[k]) + 1e-3 * static_cast<double>(k), k});
        if (cand.empty()) continue;  // nothing good to copy: left as is
        std::sort(cand.begin(), cand.end());
        const std::size_t pick = cand[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(std::min<std::size_t>(3, cand.size())) - 1))].second;
        tiles[n] = tiles[pick].clone();
      }
      for (int p = 0; p < t.P; ++p)
        for (int ch = 0; ch < 3; ++ch)
          R(3 * p + ch, static_cast<Eigen::Index>(n)) = tiles[n].at<cv::Vec3f>(p / g.tile.width, p % g.tile.width)[ch];
      hasRecon[n] = true;
    }
  }
  ctx.throwIfCancelled();
  ctx.setProgress(0.9, "compositing");

  // Each image pixel belongs to the tile whose centre is nearest (tiles may overlap by a pixel).
  cv::Mat owner(image.size(), CV_32S, cv::Scalar(-1)), ownerDist(image.size(), CV_64F, cv::Scalar(1e9));
  for (std::size_t n = 0; n < N; ++n) {
    const cv::Rect& r = g.rects[n];
    const cv::Rect ri = r & cv::Rect(0, 0, image.cols, image.rows);
    for (int y = ri.y; y < ri.br().y; ++y)
      for (int x = ri.x; x < ri.br().x; ++x) {
        const double d = std::max(std::abs(x + 0.5 - (r.x + r.width / 2.0)) / r.width,
                                  std::abs(y + 0.5 - (r.y + r.height / 2.0)) / r.height);
        if (d < ownerDist.at<double>(y, x)) ownerDist.at<double>(y, x) = d, owner.at<int>(y, x) = static_cast<int>(n);
      }
  }
  res.outliers = cv::Mat::zeros(image.size(), CV_8U);
  res.replaced = cv::Mat::zeros(image.size(), CV_8U);
  res.tiled = cv::Mat::zeros(image.size(), CV_8U);
  cv::Mat alpha = cv::Mat::zeros(image.size(), CV_32F);
  cv::Mat recon;
  img3.convertTo(recon, CV_32FC3);
  long tiledPx = 0, outPx = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const int n = owner.at<int>(y, x);
      if (n < 0) continue;
      const std::size_t un = static_cast<std::size_t>(n);
      const cv::Rect& r = g.rects[un];
      const int p = (y - r.y) * g.tile.width + (x - r.x);
      res.tiled.at<std::uint8_t>(y, x) = 255;
      ++tiledPx;
      const bool ol = t.outlier[at(p, un)] != 0;
      if (ol) res.outliers.at<std::uint8_t>(y, x) = 255, ++outPx;
      if (!hasRecon[un]) continue;
      cv::Vec3f& c = recon.at<cv::Vec3f>(y, x);
      for (int ch = 0; ch < 3; ++ch)
        c[ch] = static_cast<float>(std::clamp(R(3 * p + ch, n), 0.0, 255.0));
      if (heavy[un]) {
        alpha.at<float>(y, x) = 1.f;
        res.replaced.at<std::uint8_t>(y, x) = 255;
      } else if (ol) {
        alpha.at<float>(y, x) = 1.f;
      }
    }
  for (std::size_t n = 0; n < N; ++n) res.replaced_tiles += heavy[n] && hasRecon[n];
  res.outlier_fraction = tiledPx > 0 ? static_cast<double>(outPx) / static_cast<double>(tiledPx) : 0.0;
  // Seams: feather the replacement mask outwards (full replacement stays full).
  if (o.blend_sigma > 0) {
    cv::Mat grown, soft;
    const int k = std::max(1, static_cast<int>(std::ceil(o.blend_sigma)));
    cv::dilate(alpha, grown, cv::getStructuringElement(cv::MORPH_RECT, {2 * k + 1, 2 * k + 1}));
    cv::GaussianBlur(grown, soft, {0, 0}, o.blend_sigma);
    alpha = cv::max(alpha, soft);
    alpha.setTo(0, res.tiled == 0);
  }
  cv::Mat orig, a3, out;
  img3.convertTo(orig, CV_32FC3);
  cv::cvtColor(alpha, a3, cv::COLOR_GRAY2BGR);
  out = recon.mul(a3) + orig.mul(cv::Scalar::all(1.0) - a3);
  out.convertTo(res.clean, CV_8UC3);
  ctx.setProgress(1.0, "done");
  return res;
}

}  // namespace fl::semantics
