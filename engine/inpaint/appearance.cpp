#include "engine/inpaint/appearance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::inpaint {

Appearance parseAppearance(const std::string& name) {
  if (name == "ssd") return Appearance::Ssd;
  if (name == "pca-knn") return Appearance::PcaKnn;
  if (name == "fb-knn") return Appearance::FbKnn;
  if (name == "fb-svm") return Appearance::FbSvm;
  if (name == "pca-svm") return Appearance::PcaSvm;
  throw OptionError("appearance", "unknown appearance model '" + name +
                                      "' (expected ssd, pca-knn, fb-knn, fb-svm or pca-svm)");
}

std::string toString(Appearance a) {
  switch (a) {
    case Appearance::Ssd: return "ssd";
    case Appearance::PcaKnn: return "pca-knn";
    case Appearance::FbKnn: return "fb-knn";
    case Appearance::FbSvm: return "fb-svm";
    case Appearance::PcaSvm: return "pca-svm";
  }
  return "?";
}

void AppearanceOptions::Check() const {
  require(patch >= 5 && patch % 2 == 1 && patch <= 61, "patch", "must be odd in [5, 61]");
  require(pca_components >= 2 && pca_components <= 200, "pca_components", "must be in [2, 200]");
  require(knn_k >= 1 && knn_k <= 100, "knn_k", "must be in [1, 100]");
  require(knn_threshold > 0.0 && knn_threshold < 1.0, "knn_threshold", "must be in (0, 1)");
  require(svm_gamma > 0.0, "svm_gamma", "must be > 0");
  require(!svm_c_grid.empty(), "svm_c_grid", "needs at least one C");
  for (double c : svm_c_grid) require(c > 0.0, "svm_c_grid", "C values must be > 0");
  require(folds >= 2 && folds <= 20, "folds", "must be in [2, 20]");
  require(max_per_class >= 20, "max_per_class", "must be >= 20");
  require(grid_step >= 1, "grid_step", "must be >= 1");
  require(harris_corners >= 0, "harris_corners", "must be >= 0");
  require(outlier_px > 0.0, "outlier_px", "must be > 0");
  require(ssd_h > 0.0, "ssd_h", "must be > 0");
  require(ssd_threshold > 0.0 && ssd_threshold < 1.0, "ssd_threshold", "must be in (0, 1)");
}

// ------------------------------------------------------------------------- filter bank

namespace {

// The two hot loops of p_app, compiled twice (AVX2 where the CPU has it, baseline SSE2
// otherwise; no FMA in either, so both give the same bits): the 34 filter-bank sums and the
// RBF distances to the support vectors, both run across independent sums in SIMD lanes.
__attribute__((target_clones("avx2", "default")))
void bankSums(const double* taps, const float* grey, int n, float* out) {
  constexpr int nk = 34;
  double acc[nk] = {};
  for (int i = 0; i < n; ++i) {
    const double gi = grey[i];
    const double* t = taps + std::size_t(i) * nk;
    for (int k = 0; k < nk; ++k) acc[k] += t[k] * gi;
  }
  for (int k = 0; k < nk; ++k) out[k] = float(acc[k]);
}

__attribute__((target_clones("avx2", "default")))
void rbfSums(const float* svT, int m, int d, const float* x, double neg_gamma, double* s, float* k_row) {
  std::fill(s, s + m, 0.0);
  int k = 0;
  for (; k <= d - 4; k += 4) {
    const float* c0 = svT + std::size_t(k) * m;
    const float* c1 = c0 + m;
    const float* c2 = c1 + m;
    const float* c3 = c2 + m;
    const float x0 = x[k], x1 = x[k + 1], x2 = x[k + 2], x3 = x[k + 3];
    for (int j = 0; j < m; ++j) {
      double t0 = c0[j] - x0;
      double t1 = c1[j] - x1;
      s[j] += t0 * t0 + t1 * t1;
      t0 = c2[j] - x2;
      t1 = c3[j] - x3;
      s[j] += t0 * t0 + t1 * t1;
    }
  }
  for (; k < d; ++k) {
    const float* ck = svT + std::size_t(k) * m;
    const float xk = x[k];
    for (int j = 0; j < m; ++j) {
      const double t0 = ck[j] - xk;
      s[j] += t0 * t0;
    }
  }
  for (int j = 0; j < m; ++j) k_row[j] = float(s[j] * neg_gamma);
}

}  // namespace

FilterBank::FilterBank(int patch) : patch_(patch) {
  const int r = patch / 2;
  const double scales[2] = {patch / 14.0, patch / 7.0};  // σ across the filter; 3σ along it
  auto normalise = [](std::vector<float>& k, bool zero_mean) {
    if (zero_mean) {
      const double m = std::accumulate(k.begin(), k.end(), 0.0) / double(k.size());
      for (float& v : k) v = float(v - m);
    }
    double l1 = 0.0;
    for (float v : k) l1 += std::abs(v);
    if (l1 > 0) for (float& v : k) v = float(v / l1);
  };
  for (double sv : scales) {
    const double su = 3.0 * sv;
    for (int o = 0; o < 8; ++o) {
      const double th = CV_PI * o / 8.0, c = std::cos(th), s = std::sin(th);
      std::vector<float> edge, bar;
      for (int y = -r; y <= r; ++y)
        for (int x = -r; x <= r; ++x) {
          const double u = x * c + y * s, v = -x * s + y * c;
          const double g = std::exp(-u * u / (2 * su * su) - v * v / (2 * sv * sv));
          edge.push_back(float(-v / (sv * sv) * g));
          bar.push_back(float((v * v / (sv * sv * sv * sv) - 1.0 / (sv * sv)) * g));
        }
      normalise(edge, true);
      normalise(bar, true);
      kernels_.push_back(std::move(edge));
      kernels_.push_back(std::move(bar));
    }
  }
  const double si = patch / 6.0;
  std::vector<float> gauss, log;
  for (int y = -r; y <= r; ++y)
    for (int x = -r; x <= r; ++x) {
      const double q = (x * x + y * y) / (2 * si * si);
      gauss.push_back(float(std::exp(-q)));
      log.push_back(float((q - 1.0) * std::exp(-q)));
    }
  normalise(gauss, false);
  normalise(log, true);
  kernels_.push_back(std::move(gauss));
  kernels_.push_back(std::move(log));
  CV_Assert(kernels_.size() == 34);
  const int n = patch * patch, nk = static_cast<int>(kernels_.size());
  taps_.assign(std::size_t(n) * nk, 0.0);
  for (int k = 0; k < nk; ++k)
    for (int i = 0; i < n; ++i) taps_[std::size_t(i) * nk + k] = double(kernels_[k][i]);
}

void FilterBank::features(const float* raw, float* out) const {
  const int n = patch_ * patch_;
  std::vector<float> grey(static_cast<std::size_t>(n));
  double mb = 0, mg = 0, mr = 0;
  for (int i = 0; i < n; ++i) {
    const float b = raw[3 * i], g = raw[3 * i + 1], r = raw[3 * i + 2];
    grey[i] = 0.114f * b + 0.587f * g + 0.299f * r;
    mb += b; mg += g; mr += r;
  }
  // Σ_i ker_k[i]·grey[i] for the 34 kernels at once: tap-major, so the 34 independent sums
  // run in SIMD lanes instead of one long dependent chain each (the same additions in the
  // same order per kernel: bit-identical features).
  bankSums(taps_.data(), grey.data(), n, out);
  out[34] = float(mb / n);
  out[35] = float(mg / n);
  out[36] = float(mr / n);
}

// ------------------------------------------------------------------------- features

namespace {

bool usesPca(Appearance a) { return a == Appearance::PcaKnn || a == Appearance::PcaSvm; }
bool usesSvm(Appearance a) { return a == Appearance::FbSvm || a == Appearance::PcaSvm; }

// Feature map fitted on a training set: PCA eigenpatches or the filter bank, then z-scored and
// divided by sqrt(dims) so that E|x - y|² ≈ 2 and the thesis's γ = 1 is a sensible RBF width.
class Featurizer {
 public:
  Featurizer(Appearance kind, int patch, int components)
      : pca_(usesPca(kind)), patch_(patch), components_(components), fb_(patch) {}

  void fit(const cv::Mat& raw) {
    cv::Mat f;
    if (pca_) {
      const int k = std::min({components_, raw.rows - 1, raw.cols});
      pcaModel_ = cv::PCA(raw, cv::noArray(), cv::PCA::DATA_AS_ROW, k);
      f = pcaModel_.project(raw);
    } else {
      f = bank(raw);
    }
    cv::reduce(f, mean_, 0, cv::REDUCE_AVG);
    cv::Mat centred = f - cv::repeat(mean_, f.rows, 1);
    cv::Mat sq;
    cv::reduce(centred.mul(centred), sq, 0, cv::REDUCE_AVG);
    cv::sqrt(sq, scale_);
    scale_ = cv::max(scale_, 1e-6);
    scale_ *= std::sqrt(double(f.cols));
  }

  cv::Mat transform(const cv::Mat& raw) const {
    cv::Mat f = pca_ ? pcaModel_.project(raw) : bank(raw);
    f = (f - cv::repeat(mean_, f.rows, 1)) / cv::repeat(scale_, f.rows, 1);
    return f;
  }

 private:
  cv::Mat bank(const cv::Mat& raw) const {
    cv::Mat f(raw.rows, fb_.dims(), CV_32F);
    if (raw.rows < 64) {
      for (int i = 0; i < raw.rows; ++i) fb_.features(raw.ptr<float>(i), f.ptr<float>(i));
    } else {  // batches (likelihood maps): both cores
      cv::parallel_for_(cv::Range(0, raw.rows), [&](const cv::Range& r) {
        for (int i = r.start; i < r.end; ++i) fb_.features(raw.ptr<float>(i), f.ptr<float>(i));
      });
    }
    return f;
  }
  bool pca_;
  int patch_, components_;
  FilterBank fb_;
  cv::PCA pcaModel_;
  cv::Mat mean_, scale_;
};

// A classifier on features: probability of "building" per row.
class Classifier {
 public:
  Classifier(Appearance kind, const AppearanceOptions& o) : svm_(usesSvm(kind)), o_(o) {}

  void train(const cv::Mat& X, const std::vector<int>& y, double C) {
    cv::Mat labels(static_cast<int>(y.size()), 1, CV_32S);
    for (std::size_t i = 0; i < y.size(); ++i) labels.at<int>(static_cast<int>(i)) = y[i];
    if (svm_) {
      svm = cv::ml::SVM::create();
      svm->setType(cv::ml::SVM::C_SVC);
      svm->setKernel(cv::ml::SVM::RBF);
      svm->setGamma(o_.svm_gamma);
      svm->setC(C);
      svm->setTermCriteria({cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 20000, 1e-4});
      svm->train(X, cv::ml::ROW_SAMPLE, labels);
      // OpenCV's raw decision value has no fixed sign convention: orient it on the data.
      cv::Mat raw;
      svm->predict(X, raw, cv::ml::StatModel::RAW_OUTPUT);
      prepareRbf(X, raw);
      double pos = 0, neg = 0;
      int np = 0, nn = 0;
      for (int i = 0; i < X.rows; ++i) {
        if (y[i]) { pos += raw.at<float>(i); ++np; } else { neg += raw.at<float>(i); ++nn; }
      }
      sign_ = (np ? pos / np : 0.0) >= (nn ? neg / nn : 0.0) ? 1.0 : -1.0;
    } else {
      knn = cv::ml::KNearest::create();
      knn->setDefaultK(o_.knn_k);
      knn->setIsClassifier(true);
      cv::Mat yf;
      labels.convertTo(yf, CV_32F);
      knn->train(X, cv::ml::ROW_SAMPLE, yf);
      n_ = X.rows;
    }
  }

  // Probability of building for each row of X.
  std::vector<double> probability(const cv::Mat& X) const {
    std::vector<double> p(static_cast<std::size_t>(X.rows));
    if (svm_) {
      cv::Mat raw;
      if (rbf_exact_) rbfRaw(X, raw);
      else svm->predict(X, raw, cv::ml::StatModel::RAW_OUTPUT);
      for (int i = 0; i < X.rows; ++i)
        p[i] = 1.0 / (1.0 + std::exp(-2.0 * sign_ * raw.at<float>(i)));
    } else {
      // Distance-weighted vote of the k nearest neighbours (§4.2.3, [39]).
      const int k = std::min(o_.knn_k, n_);
      cv::Mat res, resp, dist;
      knn->findNearest(X, k, res, resp, dist);
      for (int i = 0; i < X.rows; ++i) {
        double ws = 0, wy = 0;
        for (int j = 0; j < k; ++j) {
          const double w = 1.0 / (std::sqrt(std::max(0.0f, dist.at<float>(i, j))) + 1e-3);
          ws += w;
          wy += w * resp.at<float>(i, j);
        }
        p[i] = ws > 0 ? wy / ws : 0.0;
      }
    }
    return p;
  }

  double threshold() const { return svm_ ? 0.5 : o_.knn_threshold; }

  cv::Ptr<cv::ml::SVM> svm;
  cv::Ptr<cv::ml::KNearest> knn;

 private:
  // The RBF decision value of OpenCV's C_SVC (modules/ml/src/svm.cpp: calc_rbf, then
  // PredictBody's Σ_k α_k K(x, sv_{i_k}) − ρ), with the same operations in the same order per
  // support vector — float differences, double sums of pairs of squares, (float)(s·−γ), cv::exp
  // on the row, the α sum in index order — so the values are bit-identical; but the support
  // vectors are stored dimension-major, so the loop runs across support vectors in SIMD lanes
  // and without OpenCV's per-call setup and parallel_for_ on the ~15-view batches of Stage 1
  // (which cost more than the arithmetic). Checked against svm->predict on the whole training
  // set after training: any mismatch and predict() is used instead.
  void prepareRbf(const cv::Mat& X, const cv::Mat& reference) {
    rbf_exact_ = false;
    const cv::Mat sv = svm->getSupportVectors();
    cv::Mat alpha, idx;
    rho_ = svm->getDecisionFunction(0, alpha, idx);
    if (sv.empty() || sv.type() != CV_32F || alpha.type() != CV_64F || idx.type() != CV_32S) return;
    m_ = sv.rows;
    d_ = sv.cols;
    svT_.assign(std::size_t(m_) * d_, 0.0f);
    for (int j = 0; j < m_; ++j)
      for (int k = 0; k < d_; ++k) svT_[std::size_t(k) * m_ + j] = sv.at<float>(j, k);
    alpha_.assign(alpha.ptr<double>(), alpha.ptr<double>() + alpha.total());
    idx_.assign(idx.ptr<int>(), idx.ptr<int>() + idx.total());
    for (int i : idx_) if (i < 0 || i >= m_) return;
    neg_gamma_ = -svm->getGamma();
    cv::Mat mine;
    rbf_exact_ = true;
    rbfRaw(X, mine);
    rbf_exact_ = cv::norm(mine, reference, cv::NORM_INF) == 0.0;
  }
  void rbfRow(const float* x, double* s, float* k_row, float* out) const {
    rbfSums(svT_.data(), m_, d_, x, neg_gamma_, s, k_row);
    cv::Mat R(1, m_, CV_32F, k_row);
    cv::exp(R, R);
    double sum = -rho_;
    for (std::size_t i = 0; i < idx_.size(); ++i) sum += alpha_[i] * k_row[idx_[i]];
    *out = float(sum);
  }
  void rbfRaw(const cv::Mat& X, cv::Mat& raw) const {
    raw.create(X.rows, 1, CV_32F);
    auto rows = [&](const cv::Range& r) {
      std::vector<double> s(static_cast<std::size_t>(m_));
      std::vector<float> k_row(static_cast<std::size_t>(m_));
      for (int i = r.start; i < r.end; ++i) rbfRow(X.ptr<float>(i), s.data(), k_row.data(), raw.ptr<float>(i));
    };
    // Rows are independent (the same values in any order); small batches stay on this thread.
    if (X.rows >= 64) cv::parallel_for_(cv::Range(0, X.rows), rows);
    else rows(cv::Range(0, X.rows));
  }

  bool svm_;
  AppearanceOptions o_;
  double sign_ = 1.0;
  int n_ = 0;
  bool rbf_exact_ = false;
  int m_ = 0, d_ = 0;
  double rho_ = 0.0, neg_gamma_ = 0.0;
  std::vector<float> svT_;
  std::vector<double> alpha_;
  std::vector<int> idx_;
};

cv::Mat rowsOf(const cv::Mat& m, const std::vector<int>& idx) {
  cv::Mat out(static_cast<int>(idx.size()), m.cols, m.type());
  for (std::size_t i = 0; i < idx.size(); ++i) m.row(idx[i]).copyTo(out.row(static_cast<int>(i)));
  return out;
}

// k-fold error of (kind, C) on the set; folds assigned by a seeded shuffle.
double kfoldError(const TrainingSet& set, Appearance kind, const AppearanceOptions& o, double C,
                  const JobContext& ctx) {
  const int n = set.raw.rows;
  std::vector<int> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  Rng rng(o.seed ^ 0x5eedf01dULL);
  for (int i = n - 1; i > 0; --i) std::swap(order[i], order[rng.uniformInt(0, i)]);
  int wrong = 0;
  for (int f = 0; f < o.folds; ++f) {
    ctx.throwIfCancelled();
    std::vector<int> tr, te;
    for (int i = 0; i < n; ++i) (i % o.folds == f ? te : tr).push_back(order[i]);
    std::vector<int> ytr, yte;
    for (int i : tr) ytr.push_back(set.labels[i]);
    for (int i : te) yte.push_back(set.labels[i]);
    const cv::Mat rtr = rowsOf(set.raw, tr), rte = rowsOf(set.raw, te);
    Featurizer fz(kind, o.patch, o.pca_components);
    fz.fit(rtr);
    Classifier cl(kind, o);
    cl.train(fz.transform(rtr), ytr, C);
    const std::vector<double> p = cl.probability(fz.transform(rte));
    for (std::size_t i = 0; i < p.size(); ++i)
      // cppcheck-suppress containerOutOfBounds ; p has one entry per row of rte = per yte entry
      if ((p[i] >= cl.threshold()) != (yte[i] == 1)) ++wrong;
  }
  return double(wrong) / std::max(1, n);
}

class LearnedModel : public AppearanceModel {
 public:
  LearnedModel(Appearance kind, const AppearanceOptions& o)
      : fz(kind, o.patch, o.pca_components), cl(kind, o), dims_(o.patch * o.patch * 3) {}
  double likelihood(const float* raw, cv::Point) const override {
    cv::Mat row(1, dims_, CV_32F, const_cast<float*>(raw));
    return cl.probability(fz.transform(row))[0];
  }
  void likelihoods(const cv::Mat& raws, const std::vector<cv::Point>&,
                   std::vector<double>& out) const override {
    if (raws.rows == 0) {
      out.clear();
      return;
    }
    out = cl.probability(fz.transform(raws));
  }
  bool decision(double p) const override { return p >= cl.threshold(); }
  Featurizer fz;
  Classifier cl;

 private:
  int dims_;
};

class SsdModel : public AppearanceModel {
 public:
  SsdModel(const cv::Mat& median, const cv::Mat& omega, const AppearanceOptions& o) : o_(o) {
    median.convertTo(median_, CV_32FC3, 1.0 / 255.0);
    const int p = o.patch;
    cv::Mat phi = omega == 0;
    // Pixels outside any frame are black in the median: keep them out of Φ as well.
    cv::Mat grey;
    cv::cvtColor(median, grey, cv::COLOR_BGR2GRAY);
    phi &= grey > 0;
    cv::erode(phi, phiCentres_, cv::getStructuringElement(cv::MORPH_RECT, {p, p}), {-1, -1}, 1,
              cv::BORDER_CONSTANT, 0);
  }
  // exp(-min_q∈Φ |Ψ - Ψ_q|² / (|Ψ| h²)), q restricted to the horizontal and vertical bands of
  // half-width patch/2 through the centre (the facade grid makes matches line up).
  double likelihood(const float* raw, cv::Point c) const override {
    const int p = o_.patch, r = p / 2;
    double best = std::numeric_limits<double>::infinity();
    const cv::Rect img(0, 0, median_.cols, median_.rows);
    const cv::Rect bands[2] = {cv::Rect(0, c.y - 2 * r, median_.cols, 4 * r + 1) & img,
                               cv::Rect(c.x - 2 * r, 0, 4 * r + 1, median_.rows) & img};
    // Direct SSD with early termination (a partial sum above the best so far stops the
    // candidate): much cheaper here than a DFT correlation per evaluation.
    for (const cv::Rect& band : bands) {
      for (int cy = band.y + r; cy < band.y + band.height - r; ++cy) {
        const uchar* ok = phiCentres_.ptr<uchar>(cy);
        for (int cx = band.x + r; cx < band.x + band.width - r; ++cx) {
          if (!ok[cx]) continue;
          double d = 0.0;
          for (int y = 0; y < p && d < best; ++y) {
            const float* t = raw + 3 * p * y;
            const float* m = median_.ptr<float>(cy - r + y) + 3 * (cx - r);
            for (int i = 0; i < 3 * p; ++i) {
              const float e = t[i] - m[i];
              d += e * e;
            }
          }
          if (d < best) best = d;
        }
      }
    }
    if (!std::isfinite(best)) return 0.0;
    return std::exp(-std::max(0.0, best) / (double(p) * p * 3 * o_.ssd_h * o_.ssd_h));
  }
  bool decision(double p) const override { return p >= o_.ssd_threshold; }

 private:
  AppearanceOptions o_;
  cv::Mat median_, phiCentres_;
};

}  // namespace

void AppearanceModel::likelihoods(const cv::Mat& raws, const std::vector<cv::Point>& centers,
                                  std::vector<double>& out) const {
  CV_Assert(raws.type() == CV_32F && static_cast<int>(centers.size()) == raws.rows);
  out.assign(static_cast<std::size_t>(raws.rows), 0.0);
  cv::parallel_for_(cv::Range(0, raws.rows), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) out[static_cast<std::size_t>(i)] = likelihood(raws.ptr<float>(i), centers[i]);
  });
}

std::unique_ptr<AppearanceModel> ssdAppearance(const cv::Mat& median, const cv::Mat& omega,
                                               const AppearanceOptions& options) {
  options.Check();
  auto m = std::make_unique<SsdModel>(median, omega, options);
  m->name = "ssd";
  m->cv_error = std::numeric_limits<double>::quiet_NaN();
  return m;
}

std::unique_ptr<AppearanceModel> trainAppearance(const TrainingSet& set,
                                                 const AppearanceOptions& options,
                                                 const JobContext& ctx) {
  options.Check();
  if (options.kind == Appearance::Ssd)
    throw OptionError("appearance", "the SSD likelihood is not trained (use ssdAppearance)");
  int pos = 0;
  for (int l : set.labels) pos += l;
  const int neg = static_cast<int>(set.labels.size()) - pos;
  if (pos < 10 || neg < 10)
    throw InputError("training set",
                     "automatic labelling found " + std::to_string(pos) + " building and " +
                         std::to_string(neg) +
                         " foreground patches; at least 10 of each are needed (is there any "
                         "foreground, and is the facade textured?)");
  // C by k-fold cross-validation (SVM); KNN has no free parameter here.
  double C = options.svm_c_grid.front(), err = 0.0;
  if (usesSvm(options.kind)) {
    // The grid points are independent: evaluate them in parallel (same result in any order).
    const int n = static_cast<int>(options.svm_c_grid.size());
    std::vector<double> errs(static_cast<std::size_t>(n), 2.0);
    ctx.setProgress(0.0, "learning");
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
      for (int i = range.start; i < range.end; ++i)
        errs[i] = kfoldError(set, options.kind, options, options.svm_c_grid[i], ctx);
    });
    double best = 2.0;
    for (int i = 0; i < n; ++i)
      if (errs[i] < best) { best = errs[i]; C = options.svm_c_grid[i]; }
    err = best;
  } else {
    err = kfoldError(set, options.kind, options, C, ctx);
  }
  auto m = std::make_unique<LearnedModel>(options.kind, options);
  m->fz.fit(set.raw);
  m->cl.train(m->fz.transform(set.raw), set.labels, C);
  m->cv_error = err;
  m->training_size = set.raw.rows;
  m->name = toString(options.kind);
  ctx.setProgress(1.0, "learning");
  return m;
}

std::vector<ClassifierError> compareClassifiers(const TrainingSet& set,
                                                const AppearanceOptions& options,
                                                const JobContext& ctx) {
  std::vector<ClassifierError> out;
  const Appearance kinds[4] = {Appearance::PcaKnn, Appearance::FbKnn, Appearance::PcaSvm,
                               Appearance::FbSvm};
  for (Appearance k : kinds) {
    double best = 2.0;
    if (usesSvm(k)) {
      const int n = static_cast<int>(options.svm_c_grid.size());
      std::vector<double> errs(static_cast<std::size_t>(n), 2.0);
      cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
        for (int i = range.start; i < range.end; ++i)
          errs[i] = kfoldError(set, k, options, options.svm_c_grid[i], ctx);
      });
      for (double e : errs) best = std::min(best, e);
    } else {
      best = kfoldError(set, k, options, 1.0, ctx);
    }
    out.push_back({toString(k), best, options.folds});
  }
  return out;
}

// ------------------------------------------------------------------------- labelling

TrainingSet automaticLabels(const TimelineFrames& tf, const std::vector<cv::Mat>& frames,
                            const std::vector<geometry::Homography>& to_mosaic, const cv::Mat& median,
                            const cv::Mat& omega, const AppearanceOptions& o,
                            const JobContext& ctx) {
  o.Check();
  const int N = tf.frames(), p = o.patch, r = p / 2, dims = p * p * 3;
  const cv::Size S = tf.size;
  Rng rng(o.seed ^ 0xa77e1abe1ULL);
  std::vector<std::vector<float>> posRows, negRows;
  TrainingSet set;
  std::vector<float> buf(static_cast<std::size_t>(dims)), med(static_cast<std::size_t>(dims));
  cv::Mat median32;
  median.convertTo(median32, CV_32FC3, 1.0 / 255.0);

  cv::Mat imaged = cv::Mat::zeros(S, CV_8U);
  for (int t = 0; t < N; ++t) imaged |= tf.valid[t];
  cv::Mat phi = imaged & (omega == 0);
  cv::Mat phiC;
  cv::erode(phi, phiC, cv::getStructuringElement(cv::MORPH_RECT, {p, p}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, 0);
  auto inside = [&](cv::Point c) {
    return c.x >= r && c.y >= r && c.x < S.width - r && c.y < S.height - r;
  };
  // A building positive at c: the timeline patch closest to the median (so a minority
  // occluder in some frame never becomes a "building" example).
  auto addPositive = [&](cv::Point c) {
    if (!inside(c) || !phiC.at<uchar>(c)) return false;
    rawPatch(median32, c, p, med.data());
    double best = std::numeric_limits<double>::infinity();
    int bt = -1;
    for (int t = 0; t < N; ++t) {
      if (!tf.patch_valid[t].at<uchar>(c)) continue;
      rawPatch(tf.image[t], c, p, buf.data());
      double d = 0;
      for (int i = 0; i < dims; ++i) d += (buf[i] - med[i]) * (buf[i] - med[i]);
      if (d < best) { best = d; bt = t; }
    }
    if (bt < 0) return false;
    rawPatch(tf.image[bt], c, p, buf.data());
    posRows.push_back(buf);
    return true;
  };

  ctx.setProgress(0.0, "labelling");
  for (int y = r; y < S.height - r; y += o.grid_step)
    for (int x = r; x < S.width - r; x += o.grid_step)
      if (addPositive({x, y})) ++set.positives_grid;
  if (o.harris_corners > 0) {
    cv::Mat grey;
    cv::cvtColor(median, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::Point2f> corners;
    cv::goodFeaturesToTrack(grey, corners, o.harris_corners, 0.01, 5, phiC, 3, true, 0.04);
    for (const auto& c : corners)
      if (addPositive(cv::Point(cvRound(c.x), cvRound(c.y)))) ++set.positives_harris;
  }
  ctx.throwIfCancelled();

  // Re-detected ORB matches between successive frames, judged by the facade homographies:
  // consistent -> building (RANSAC inliers), inconsistent -> foreground (outliers).
  cv::Ptr<cv::ORB> orb = cv::ORB::create(1500);
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::KeyPoint>> kps(static_cast<std::size_t>(N));
  std::vector<cv::Mat> desc(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) {
    ctx.throwIfCancelled();
    cv::Mat g;
    if (frames[t].channels() == 3) cv::cvtColor(frames[t], g, cv::COLOR_BGR2GRAY);
    else g = frames[t];
    orb->detectAndCompute(g, cv::noArray(), kps[t], desc[t]);
    ctx.setProgress(0.2 + 0.5 * (t + 1) / N, "labelling");
  }
  auto toMosaic = [&](int t, cv::Point2f x) {
    const geometry::Homography& H = to_mosaic[t];
    const double w = H(2, 0) * x.x + H(2, 1) * x.y + H(2, 2);
    return cv::Point2d((H(0, 0) * x.x + H(0, 1) * x.y + H(0, 2)) / w,
                       (H(1, 0) * x.x + H(1, 1) * x.y + H(1, 2)) / w);
  };
  auto addFrom = [&](int t, cv::Point2d m, std::vector<std::vector<float>>& rows) {
    const cv::Point c(cvRound(m.x), cvRound(m.y));
    if (!inside(c) || !tf.patch_valid[t].at<uchar>(c)) return false;
    rawPatch(tf.image[t], c, p, buf.data());
    rows.push_back(buf);
    return true;
  };
  for (int t = 0; t + 1 < N; ++t) {
    ctx.throwIfCancelled();
    if (desc[t].empty() || desc[t + 1].empty()) continue;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(desc[t], desc[t + 1], knn, 2);
    for (const auto& m : knn) {
      if (m.size() < 2 || m[0].distance > 0.8f * m[1].distance) continue;
      const cv::Point2d a = toMosaic(t, kps[t][m[0].queryIdx].pt);
      const cv::Point2d b = toMosaic(t + 1, kps[t + 1][m[0].trainIdx].pt);
      const double e = std::hypot(a.x - b.x, a.y - b.y);
      // Occlusion junction (§4.2.3): the corner is made by a foreground contour against the
      // background, so the feature belongs to neither plane; whatever its residual (it can
      // even pass as a facade inlier), its patch is a negative.
      const cv::Point ca(cvRound(a.x), cvRound(a.y));
      if (inside(ca) && tf.patch_valid[t].at<uchar>(ca)) {
        int hot = 0;
        const cv::Mat& pm = tf.pmotion[t];
        for (int y = ca.y - r; y <= ca.y + r; ++y)
          for (int x = ca.x - r; x <= ca.x + r; ++x) hot += pm.at<float>(y, x) < tf.tau_motion;
        const double f = double(hot) / double(p * p);
        if (f >= 0.25 && f <= 0.75) {
          if (addFrom(t, a, negRows)) {
            ++set.negatives_junctions;
            set.junction_centers.push_back(ca);
            set.junction_frames.push_back(t);
          }
          continue;
        }
      }
      if (e < 1.5) {
        // Inliers inside Ω may sit on a foreground object at the facade's depth: keep Φ only.
        const cv::Point c(cvRound(a.x), cvRound(a.y));
        if (inside(c) && phi.at<uchar>(c) && addFrom(t, a, posRows)) ++set.positives_inliers;
      } else if (e > o.outlier_px) {
        if (addFrom(t, a, negRows)) ++set.negatives_outliers;
      }
    }
  }
  // High-motion pixels (p^t_motion < τ_motion): occlusion junctions and moving foreground.
  const int perFrame = std::max(1, 2 * o.max_per_class / std::max(1, N));
  for (int t = 0; t < N; ++t) {
    ctx.throwIfCancelled();
    std::vector<cv::Point> cand;
    cv::Mat hot = (tf.pmotion[t] < tf.tau_motion) & tf.patch_valid[t];
    cv::findNonZero(hot, cand);
    for (int i = 0; i < perFrame && !cand.empty(); ++i) {
      const int j = rng.uniformInt(0, static_cast<int>(cand.size()) - 1);
      if (addFrom(t, cv::Point2d(cand[j]), negRows)) ++set.negatives_motion;
    }
  }
  // Balance: at most max_per_class of each, by a seeded shuffle.
  auto cap = [&](std::vector<std::vector<float>>& rows) {
    for (int i = static_cast<int>(rows.size()) - 1; i > 0; --i)
      std::swap(rows[i], rows[rng.uniformInt(0, i)]);
    if (static_cast<int>(rows.size()) > o.max_per_class) rows.resize(o.max_per_class);
  };
  cap(posRows);
  cap(negRows);
  set.raw.create(static_cast<int>(posRows.size() + negRows.size()), dims, CV_32F);
  int row = 0;
  for (const auto& v : posRows) {
    std::copy(v.begin(), v.end(), set.raw.ptr<float>(row++));
    set.labels.push_back(1);
  }
  for (const auto& v : negRows) {
    std::copy(v.begin(), v.end(), set.raw.ptr<float>(row++));
    set.labels.push_back(0);
  }
  ctx.setProgress(1.0, "labelling");
  return set;
}

}  // namespace fl::inpaint

namespace fl::inpaint {

double ColourModel::building(const cv::Vec3f& bgr) const {
  if (!valid) return 1.0;
  const cv::Vec3d c(bgr[0], bgr[1], bgr[2]);
  const cv::Vec3d db = c - mean_building, df = c - mean_foreground;
  const double qb = (db.t() * icov_building * db)(0), qf = (df.t() * icov_foreground * df)(0);
  // log N_b - log N_f, then the posterior with equal priors (clamped against overflow).
  const double l = -0.5 * (qb - qf) - 0.5 * (logdet_building - logdet_foreground);
  return 1.0 / (1.0 + std::exp(std::clamp(-l, -50.0, 50.0)));
}

ColourModel fitColourModel(const TrainingSet& set) {
  ColourModel m;
  if (set.raw.empty() || set.raw.cols % 3 != 0) return m;
  cv::Vec3d sum[2] = {{0, 0, 0}, {0, 0, 0}};
  cv::Matx33d sq[2] = {cv::Matx33d::zeros(), cv::Matx33d::zeros()};
  double n[2] = {0, 0};
  for (int i = 0; i < set.raw.rows; ++i) {
    const int l = set.labels[static_cast<std::size_t>(i)] ? 1 : 0;
    const float* row = set.raw.ptr<float>(i);
    for (int k = 0; k + 2 < set.raw.cols; k += 3) {
      const cv::Vec3d c(row[k], row[k + 1], row[k + 2]);
      sum[l] += c;
      sq[l] += c * c.t();
      n[l] += 1;
    }
  }
  if (n[0] < 10 || n[1] < 10) return m;
  cv::Vec3d mean[2];
  cv::Matx33d icov[2];
  double logdet[2];
  for (int l = 0; l < 2; ++l) {
    mean[l] = sum[l] * (1.0 / n[l]);
    cv::Matx33d cov = sq[l] * (1.0 / n[l]) - mean[l] * mean[l].t();
    // Regularised: a flat patch class would otherwise have a singular covariance.
    for (int d = 0; d < 3; ++d) cov(d, d) += 1e-4;
    const double det = cv::determinant(cov);
    if (!(det > 0)) return m;
    icov[l] = cov.inv(cv::DECOMP_CHOLESKY);
    logdet[l] = std::log(det);
  }
  m.mean_foreground = mean[0];
  m.mean_building = mean[1];
  m.icov_foreground = icov[0];
  m.icov_building = icov[1];
  m.logdet_foreground = logdet[0];
  m.logdet_building = logdet[1];
  m.valid = true;
  return m;
}

}  // namespace fl::inpaint
