#include "engine/mosaic/bundle_adjust.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <ceres/ceres.h>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "engine/core/error.h"

namespace fl::mosaic {

RobustLoss parseRobustLoss(const std::string& name) {
  if (name == "none") return RobustLoss::None;
  if (name == "huber") return RobustLoss::Huber;
  if (name == "cauchy") return RobustLoss::Cauchy;
  throw OptionError("ba_loss", "unknown robust loss '" + name + "' (expected none, huber or cauchy)");
}

std::string toString(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::None: return "none";
    case RobustLoss::Huber: return "huber";
    case RobustLoss::Cauchy: return "cauchy";
  }
  return "huber";
}

void BundleAdjustOptions::Check() const {
  require(span >= 1 && span <= 16, "ba_span", "must be in [1, 16] frames");
  require(max_seeds_per_pair >= 10, "ba_max_seeds_per_pair", "must be >= 10");
  require(lk_window >= 5 && lk_window <= 63 && lk_window % 2 == 1, "ba_lk_window",
          "must be odd and in [5, 63]");
  require(max_prediction_px > 0.0, "ba_max_prediction_px", "must be > 0");
  require(max_forward_backward_px > 0.0, "ba_max_forward_backward_px", "must be > 0");
  require(loss_scale_px > 0.0, "ba_loss_scale_px", "must be > 0");
  require(max_iterations >= 1 && max_iterations <= 1000, "ba_max_iterations", "must be in [1, 1000]");
  require(outlier_rounds >= 0 && outlier_rounds <= 10, "ba_outlier_rounds", "must be in [0, 10]");
  require(outlier_sigma >= 1.0, "ba_outlier_sigma", "must be >= 1");
  require(max_correction_px > 0.0, "ba_max_correction_px", "must be > 0");
}

namespace {

cv::Mat toGray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat gray;
  cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return gray;
}

// Pixel coordinates are normalised (centre 0, half-size 1) inside the solver so that the 8
// homography parameters have comparable scales; residuals are scaled back to pixels.
struct Normalizer {
  double cx = 0, cy = 0, s = 1;
  geometry::Homography N() const { return {1 / s, 0, -cx / s, 0, 1 / s, -cy / s, 0, 0, 1}; }
  geometry::Homography Ninv() const { return {s, 0, cx, 0, s, cy, 0, 0, 1}; }
};

// Observation x (normalised frame coords) of the reference-plane point X (normalised
// reference coords) through G = H_t,ref^-1 (8 parameters, G22 = 1).
struct Reprojection {
  Reprojection(double x, double y, double scale) : x_(x), y_(y), scale_(scale) {}
  template <typename T>
  bool operator()(const T* g, const T* X, T* r) const {
    const T w = g[6] * X[0] + g[7] * X[1] + T(1);
    const T u = (g[0] * X[0] + g[1] * X[1] + g[2]) / w;
    const T v = (g[3] * X[0] + g[4] * X[1] + g[5]) / w;
    r[0] = (u - T(x_)) * T(scale_);
    r[1] = (v - T(y_)) * T(scale_);
    return true;
  }
  double x_, y_, scale_;
};

// Observation with a constant homography (the reference frame, or trackRms' fixed cameras).
struct FixedReprojection {
  FixedReprojection(const geometry::Homography& G, double x, double y, double scale)
      : G_(G), x_(x), y_(y), scale_(scale) {}
  template <typename T>
  bool operator()(const T* X, T* r) const {
    const T w = T(G_(2, 0)) * X[0] + T(G_(2, 1)) * X[1] + T(G_(2, 2));
    const T u = (T(G_(0, 0)) * X[0] + T(G_(0, 1)) * X[1] + T(G_(0, 2))) / w;
    const T v = (T(G_(1, 0)) * X[0] + T(G_(1, 1)) * X[1] + T(G_(1, 2))) / w;
    r[0] = (u - T(x_)) * T(scale_);
    r[1] = (v - T(y_)) * T(scale_);
    return true;
  }
  geometry::Homography G_;
  double x_, y_, scale_;
};

// The same two residuals with analytic Jacobians (what Ceres solves with): u = a/w, v = b/w,
// a = g0 X + g1 Y + g2, b = g3 X + g4 Y + g5, w = g6 X + g7 Y + 1. About 3x cheaper to
// evaluate than the automatic differentiation of Reprojection (Jets of 10 duals); the
// adjusted homographies agree with the autodiff solution to 1e-6 px on the test sequences.
class ReprojectionCost : public ceres::SizedCostFunction<2, 8, 2> {
 public:
  ReprojectionCost(double x, double y, double scale) : x_(x), y_(y), s_(scale) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    const double* g = p[0];
    const double* X = p[1];
    const double iw = 1.0 / (g[6] * X[0] + g[7] * X[1] + 1.0);
    const double u = (g[0] * X[0] + g[1] * X[1] + g[2]) * iw;
    const double v = (g[3] * X[0] + g[4] * X[1] + g[5]) * iw;
    r[0] = (u - x_) * s_;
    r[1] = (v - y_) * s_;
    if (J == nullptr) return true;
    const double k = s_ * iw;
    if (J[0] != nullptr) {
      double* a = J[0];  // 2 x 8, row-major
      a[0] = k * X[0]; a[1] = k * X[1]; a[2] = k; a[3] = 0; a[4] = 0; a[5] = 0;
      a[6] = -k * u * X[0]; a[7] = -k * u * X[1];
      a[8] = 0; a[9] = 0; a[10] = 0; a[11] = k * X[0]; a[12] = k * X[1]; a[13] = k;
      a[14] = -k * v * X[0]; a[15] = -k * v * X[1];
    }
    if (J[1] != nullptr) {
      double* b = J[1];  // 2 x 2
      b[0] = k * (g[0] - u * g[6]); b[1] = k * (g[1] - u * g[7]);
      b[2] = k * (g[3] - v * g[6]); b[3] = k * (g[4] - v * g[7]);
    }
    return true;
  }

 private:
  double x_, y_, s_;
};

// The reference frame's observations: identity homography, only the point is free.
class IdentityReprojectionCost : public ceres::SizedCostFunction<2, 2> {
 public:
  IdentityReprojectionCost(double x, double y, double scale) : x_(x), y_(y), s_(scale) {}
  bool Evaluate(double const* const* p, double* r, double** J) const override {
    r[0] = (p[0][0] - x_) * s_;
    r[1] = (p[0][1] - y_) * s_;
    if (J != nullptr && J[0] != nullptr) {
      J[0][0] = s_; J[0][1] = 0; J[0][2] = 0; J[0][3] = s_;
    }
    return true;
  }

 private:
  double x_, y_, s_;
};

class StopCallback : public ceres::IterationCallback {
 public:
  explicit StopCallback(const JobContext& ctx, int maxIter) : ctx_(ctx), max_(maxIter) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    ctx_.setProgress(std::min(1.0, double(s.iteration + 1) / max_), "bundle adjustment");
    return ctx_.stopRequested() ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }

 private:
  const JobContext& ctx_;
  int max_;
};

// Initial reference-plane point of a track: mean of its observations mapped to the reference.
cv::Point2d initialPoint(const Track& tr, const std::vector<geometry::Homography>& H) {
  cv::Point2d m(0, 0);
  for (std::size_t k = 0; k < tr.frames.size(); ++k) m += geometry::mapPoint(H[tr.frames[k]], tr.points[k]);
  return m * (1.0 / static_cast<double>(tr.frames.size()));
}

}  // namespace

std::vector<Track> buildTracks(const std::vector<cv::Mat>& frames, const SequenceRegistration& reg,
                               const BundleAdjustOptions& options, const JobContext& ctx) {
  options.Check();
  const int N = static_cast<int>(frames.size());
  require(static_cast<int>(reg.to_reference.size()) == N, "registration",
          "has a different number of frames than the sequence");
  std::vector<cv::Mat> gray(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) gray[t] = toGray(frames[t]);
  const cv::Size size = frames.empty() ? cv::Size() : frames[0].size();
  const double margin = options.lk_window / 2.0 + 1.0;
  const auto inside = [&](const cv::Point2f& p) {
    return p.x >= margin && p.y >= margin && p.x < size.width - margin && p.y < size.height - margin;
  };
  ctx.setProgress(0.0, "bundle adjustment");
  const cv::TermCriteria term(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.005);
  const cv::Size win(options.lk_window, options.lk_window);

  // Pairs are independent: both cores build them, each into its own slot, concatenated in
  // pair order afterwards (the same tracks in the same order as a serial loop).
  const int npairs = static_cast<int>(reg.pairs.size());
  std::vector<std::vector<Track>> perPair(static_cast<std::size_t>(npairs));
  cv::parallel_for_(cv::Range(0, npairs), [&](const cv::Range& range) {
  for (int pi = range.start; pi < range.end; ++pi) {
    if (ctx.stopRequested()) return;
    const PairRegistration& p = reg.pairs[static_cast<std::size_t>(pi)];
    std::vector<Track>& tracks = perPair[static_cast<std::size_t>(pi)];
    const int a = p.a, b = p.b;
    if (a < 0 || b >= N || p.pts_a.empty()) continue;
    // Seeds: the pair's inliers, evenly subsampled.
    const std::size_t n = p.pts_a.size();
    const std::size_t m = std::min<std::size_t>(n, static_cast<std::size_t>(options.max_seeds_per_pair));
    std::vector<cv::Point2f> seeds;
    std::vector<std::size_t> seedIdx;
    for (std::size_t k = 0; k < m; ++k) {
      const std::size_t i = k * n / m;
      if (!inside(p.pts_a[i])) continue;
      seeds.push_back(p.pts_a[i]);
      seedIdx.push_back(i);
    }
    if (seeds.empty()) continue;
    std::vector<Track> local(seeds.size());
    for (std::size_t k = 0; k < seeds.size(); ++k) {
      local[k].frames = {a};
      local[k].points = {cv::Point2d(seeds[k])};
    }
    // Extend into a - span + 1 .. a + span (b = a + 1 included: its observation is re-measured
    // the same way as every other one, so that all observations share one estimator).
    //
    // Lucas–Kanade runs between frame a and frame u warped into a's pixels with the current
    // homographies (near-identity residual motion), with u's exposure matched to a's: tracking
    // directly between frames several steps apart biases LK by the perspective and exposure
    // change across its window, a systematic error no adjustment can undo.
    for (int u = std::max(0, a - options.span + 1); u <= std::min(N - 1, a + options.span); ++u) {
      if (u == a) continue;
      const geometry::Homography P = geometry::normalized(reg.to_reference[u].inv() * reg.to_reference[a]);
      cv::Mat warped, valid;
      cv::warpPerspective(gray[u], warped, cv::Mat(P), size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                          cv::BORDER_CONSTANT);
      cv::warpPerspective(cv::Mat(size, CV_8U, cv::Scalar(255)), valid, cv::Mat(P), size,
                          cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT);
      cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, win));
      if (cv::countNonZero(valid) < 64 * 64) continue;
      const double ma = cv::mean(gray[a], valid)[0], mu = cv::mean(warped, valid)[0];
      if (mu > 1.0) warped.convertTo(warped, CV_8U, ma / mu);
      std::vector<cv::Point2f> src;
      std::vector<std::size_t> which;
      for (std::size_t k = 0; k < seeds.size(); ++k) {
        const int x = cvRound(seeds[k].x), y = cvRound(seeds[k].y);
        if (!valid.at<uchar>(y, x)) continue;
        src.push_back(seeds[k]);
        which.push_back(k);
      }
      if (src.empty()) continue;
      std::vector<cv::Point2f> fwd = src, back = src;
      std::vector<uchar> st1, st2;
      std::vector<float> err;
      cv::calcOpticalFlowPyrLK(gray[a], warped, src, fwd, st1, err, win, 1, term,
                               cv::OPTFLOW_USE_INITIAL_FLOW);
      cv::calcOpticalFlowPyrLK(warped, gray[a], fwd, back, st2, err, win, 1, term,
                               cv::OPTFLOW_USE_INITIAL_FLOW);
      for (std::size_t k = 0; k < src.size(); ++k) {
        if (!st1[k] || !st2[k]) continue;
        const cv::Point2f dp = fwd[k] - src[k], db = back[k] - src[k];
        if (std::hypot(dp.x, dp.y) > options.max_prediction_px) continue;
        if (std::hypot(db.x, db.y) > options.max_forward_backward_px) continue;
        const cv::Point2d q = geometry::mapPoint(P, cv::Point2d(fwd[k]));  // a's px -> u's px
        if (!inside(cv::Point2f(static_cast<float>(q.x), static_cast<float>(q.y)))) continue;
        local[which[k]].frames.push_back(u);
        local[which[k]].points.push_back(q);
      }
    }
    for (auto& tr : local)
      if (tr.frames.size() >= 3) tracks.push_back(std::move(tr));
  }
  }, npairs);
  ctx.throwIfCancelled();
  std::vector<Track> tracks;
  for (auto& v : perPair)
    for (auto& tr : v) tracks.push_back(std::move(tr));
  return tracks;
}

double trackRms(const std::vector<Track>& tracks, const std::vector<geometry::Homography>& to_reference) {
  double sum = 0.0;
  std::size_t n = 0;
  for (const Track& tr : tracks) {
    // Gauss–Newton on the track's point in reference coordinates (2 unknowns), minimising the
    // squared reprojection error in the observing frames; converges in a few steps from the
    // mean of the mapped observations.
    cv::Point2d X = initialPoint(tr, to_reference);
    for (int it = 0; it < 6; ++it) {
      double A00 = 0, A01 = 0, A11 = 0, b0 = 0, b1 = 0;
      for (std::size_t k = 0; k < tr.frames.size(); ++k) {
        const geometry::Homography G = to_reference[tr.frames[k]].inv();
        const double w = G(2, 0) * X.x + G(2, 1) * X.y + G(2, 2);
        const double u = (G(0, 0) * X.x + G(0, 1) * X.y + G(0, 2)) / w;
        const double v = (G(1, 0) * X.x + G(1, 1) * X.y + G(1, 2)) / w;
        const double ju0 = (G(0, 0) - u * G(2, 0)) / w, ju1 = (G(0, 1) - u * G(2, 1)) / w;
        const double jv0 = (G(1, 0) - v * G(2, 0)) / w, jv1 = (G(1, 1) - v * G(2, 1)) / w;
        const double ru = u - tr.points[k].x, rv = v - tr.points[k].y;
        A00 += ju0 * ju0 + jv0 * jv0;
        A01 += ju0 * ju1 + jv0 * jv1;
        A11 += ju1 * ju1 + jv1 * jv1;
        b0 += ju0 * ru + jv0 * rv;
        b1 += ju1 * ru + jv1 * rv;
      }
      const double det = A00 * A11 - A01 * A01;
      if (!(std::abs(det) > 1e-18)) break;
      const double dx = (A11 * b0 - A01 * b1) / det, dy = (A00 * b1 - A01 * b0) / det;
      X.x -= dx;
      X.y -= dy;
      if (dx * dx + dy * dy < 1e-12) break;
    }
    for (std::size_t k = 0; k < tr.frames.size(); ++k) {
      const cv::Point2d q = geometry::mapPoint(to_reference[tr.frames[k]].inv(), X);
      sum += (q.x - tr.points[k].x) * (q.x - tr.points[k].x) + (q.y - tr.points[k].y) * (q.y - tr.points[k].y);
      ++n;
    }
  }
  return n ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

BundleAdjustResult bundleAdjust(const std::vector<Track>& tracks,
                                const std::vector<geometry::Homography>& to_reference, int reference,
                                cv::Size frame_size, const BundleAdjustOptions& options,
                                const JobContext& ctx) {
  options.Check();
  const int N = static_cast<int>(to_reference.size());
  require(reference >= 0 && reference < N, "reference", "is not a frame of the sequence");
  BundleAdjustResult r;
  r.to_reference = to_reference;
  r.tracks = static_cast<int>(tracks.size());
  for (const Track& tr : tracks) r.observations += static_cast<int>(tr.frames.size());
  r.rms_before_px = trackRms(tracks, to_reference);
  r.rms_after_px = r.rms_before_px;
  if (tracks.empty()) return r;
  ctx.setProgress(0.0, "bundle adjustment");

  Normalizer nz;
  nz.cx = frame_size.width / 2.0;
  nz.cy = frame_size.height / 2.0;
  nz.s = std::max(frame_size.width, frame_size.height) / 2.0;
  const geometry::Homography Nm = nz.N(), Ni = nz.Ninv();

  // G_t = N H_t^-1 N^-1 (normalised reference -> normalised frame), scaled so G22 = 1.
  std::vector<std::array<double, 8>> g(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) {
    geometry::Homography G = Nm * to_reference[t].inv() * Ni;
    G *= 1.0 / G(2, 2);
    for (int i = 0; i < 8; ++i) g[t][i] = G.val[i];
  }
  std::vector<std::array<double, 2>> X(tracks.size());
  for (std::size_t k = 0; k < tracks.size(); ++k) {
    const cv::Point2d p = geometry::mapPoint(Nm, initialPoint(tracks[k], to_reference));
    X[k] = {p.x, p.y};
  }

  const auto makeLoss = [&]() -> ceres::LossFunction* {
    // Ceres applies the loss to the squared norm; its scale is the residual norm at which
    // the robust regime starts.
    switch (options.loss) {
      case RobustLoss::None: return nullptr;
      case RobustLoss::Huber: return new ceres::HuberLoss(options.loss_scale_px);
      case RobustLoss::Cauchy: return new ceres::CauchyLoss(options.loss_scale_px);
    }
    return nullptr;
  };
  // Residual norm (px) of observation o of track k under the current parameters.
  const auto residual = [&](std::size_t k, std::size_t o) {
    const Track& tr = tracks[k];
    const int t = tr.frames[o];
    const cv::Point2d x = geometry::mapPoint(Nm, tr.points[o]);
    double res[2];
    if (t == reference) {
      FixedReprojection(geometry::Homography::eye(), x.x, x.y, nz.s)(X[k].data(), res);
    } else {
      Reprojection(x.x, x.y, nz.s)(g[t].data(), X[k].data(), res);
    }
    return std::hypot(res[0], res[1]);
  };

  // Rounds of adjustment and track rejection: a robust loss bounds the pull of a wrong track
  // but does not remove it, and the few tracks on a near occluder that slipped through the
  // gates (a car parked by the wall moves almost like it) are consistent among themselves,
  // biasing the homographies where the facade data are weak (the frame corners). After each
  // round, tracks with an observation beyond outlier_sigma robust sigmas are dropped.
  std::vector<char> active(tracks.size(), 1);
  for (int round = 0; round <= options.outlier_rounds; ++round) {
    ceres::Problem problem;
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      if (!active[k]) continue;
      const Track& tr = tracks[k];
      for (std::size_t o = 0; o < tr.frames.size(); ++o) {
        const int t = tr.frames[o];
        const cv::Point2d x = geometry::mapPoint(Nm, tr.points[o]);
        if (t == reference) {
          problem.AddResidualBlock(new IdentityReprojectionCost(x.x, x.y, nz.s), makeLoss(),
                                   X[k].data());
        } else {
          problem.AddResidualBlock(new ReprojectionCost(x.x, x.y, nz.s), makeLoss(), g[t].data(),
                                   X[k].data());
        }
      }
    }
    ceres::Solver::Options so;
    so.linear_solver_type = N * 8 <= 1200 ? ceres::DENSE_SCHUR : ceres::ITERATIVE_SCHUR;
    so.preconditioner_type = ceres::SCHUR_JACOBI;
    so.max_num_iterations = options.max_iterations;
    so.num_threads = 1;  // repeatable to the last bit; the problem is small
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.function_tolerance = 1e-8;
    so.parameter_tolerance = 1e-10;
    const JobContext roundCtx = ctx.sub(double(round) / (options.outlier_rounds + 1),
                                        double(round + 1) / (options.outlier_rounds + 1));
    StopCallback stop(roundCtx, options.max_iterations);
    so.callbacks.push_back(&stop);
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    ctx.throwIfCancelled();
    r.iterations += static_cast<int>(summary.iterations.size());
    if (!summary.IsSolutionUsable()) {
      ctx.warn("bundle adjustment failed (" + summary.message + "); keeping the refined homographies");
      return r;
    }
    if (round == options.outlier_rounds) break;
    std::vector<double> all;
    for (std::size_t k = 0; k < tracks.size(); ++k)
      if (active[k])
        for (std::size_t o = 0; o < tracks[k].frames.size(); ++o) all.push_back(residual(k, o));
    if (all.empty()) break;
    std::nth_element(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2), all.end());
    // Residual norms of 2-D Gaussian errors are Rayleigh distributed: median = 1.1774 sigma.
    const double sigma = all[all.size() / 2] / 1.1774;
    const double limit = std::max(options.outlier_sigma * sigma, 0.02);
    int dropped = 0;
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      if (!active[k]) continue;
      for (std::size_t o = 0; o < tracks[k].frames.size(); ++o)
        if (residual(k, o) > limit) {
          active[k] = 0;
          ++dropped;
          break;
        }
    }
    r.rejected_tracks += dropped;
    if (dropped == 0) break;
  }
  std::vector<Track> kept;
  int kept_observations = 0;
  for (std::size_t k = 0; k < tracks.size(); ++k)
    if (active[k]) {
      kept.push_back(tracks[k]);
      r.kept.push_back(static_cast<int>(k));
      kept_observations += static_cast<int>(tracks[k].frames.size());
    }

  std::vector<geometry::Homography> H(static_cast<std::size_t>(N));
  for (int t = 0; t < N; ++t) {
    if (t == reference) {
      H[t] = geometry::Homography::eye();
      continue;
    }
    geometry::Homography G;
    for (int i = 0; i < 8; ++i) G.val[i] = g[t][i];
    G(2, 2) = 1.0;
    H[t] = geometry::normalized(Ni * G * Nm).inv();
    H[t] = geometry::normalized(H[t]);
    if (!std::isfinite(H[t](0, 0))) {
      ctx.warn("bundle adjustment produced a singular homography; keeping the refined ones");
      return r;
    }
    r.max_correction_px =
        std::max(r.max_correction_px, geometry::cornerDistance(H[t], to_reference[t], frame_size));
  }
  if (r.max_correction_px > options.max_correction_px) {
    ctx.warn("bundle adjustment moved a frame by " + std::to_string(r.max_correction_px) +
             " px (more than " + std::to_string(options.max_correction_px) +
             "); keeping the refined homographies");
    return r;
  }
  // Compared on the same (kept) tracks: the rejected ones are what the adjustment ignores.
  const double before = trackRms(kept, to_reference);
  const double after = trackRms(kept, H);
  if (!(after <= before)) {
    // Only possible when the robust loss discounts residuals the plain RMS counts fully.
    ctx.log(LogLevel::Debug, "bundle adjustment did not lower the track RMS; keeping the input");
    return r;
  }
  r.to_reference = std::move(H);
  r.rms_before_px = before;
  r.rms_after_px = after;
  r.tracks = static_cast<int>(kept.size());
  r.observations = kept_observations;
  r.applied = true;
  ctx.setProgress(1.0, "bundle adjustment");
  return r;
}

}  // namespace fl::mosaic
