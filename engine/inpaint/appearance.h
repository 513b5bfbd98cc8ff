#pragma once
// Appearance likelihoods p_app (thesis §4.2.2–4.2.3): SSD against the source region Φ (4.2),
// and learned classifiers on automatically labelled patches — PCA eigenpatches or the
// RFS-style filter bank (+ mean RGB, 37-d) with distance-weighted KNN or an RBF SVM.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/inpaint/timeline_frames.h"

namespace fl::inpaint {

enum class Appearance { Ssd, PcaKnn, FbKnn, FbSvm, PcaSvm };
Appearance parseAppearance(const std::string& name);  // ssd|pca-knn|fb-knn|fb-svm|pca-svm
std::string toString(Appearance a);

struct AppearanceOptions {
  Appearance kind = Appearance::FbSvm;  // §4.2.3: FB+SVM used for all thesis results
  int patch = 11;                       // §4.3 Stage 1 patch side
  int pca_components = 30;              // §4.2.3 "roughly the first 30 eigenpatches"
  int knn_k = 10;                       // §4.2.3 k = 10
  double knn_threshold = 0.85;          // §4.2.3 hard decision threshold of the weighted vote
  double svm_gamma = 1.0;               // §4.2.3 RBF γ = 1 (features scaled to unit mean |x|²)
  std::vector<double> svm_c_grid{0.1, 1.0, 10.0, 100.0};  // §4.2.3 C by cross-validation
  int folds = 5;                        // k-fold cross-validation (error report, C selection)
  int max_per_class = 600;              // training patches kept per class (speed)
  int grid_step = 8;                    // §4.2.3 positives: regular grid over Φ (px)
  int harris_corners = 300;             // §4.2.3 positives: Harris corners in Φ
  double outlier_px = 4.0;              // re-detected matches off the facade homography
  // SSD likelihood (4.2): p = exp(-min SSD / (|Ψ| h²)), searched in bands through p (speed).
  double ssd_h = 0.06;
  double ssd_threshold = 0.5;           // T_app for the SSD likelihood
  std::uint64_t seed = 0;
  void Check() const;
};

// Automatically labelled training patches (§4.2.3), raw BGR [0,1] rows of patch²·3 floats.
struct TrainingSet {
  cv::Mat raw;                  // CV_32F, one patch per row
  std::vector<int> labels;      // 1 building, 0 foreground
  int positives_grid = 0, positives_harris = 0, positives_inliers = 0;
  int negatives_outliers = 0, negatives_motion = 0;
  int negatives_junctions = 0;  // matched features whose patch straddles a motion boundary
  // Where the junction negatives were taken (mosaic px, frame index), before balancing.
  std::vector<cv::Point> junction_centers;
  std::vector<int> junction_frames;
};

// Per-pixel colour likelihood behind the τ_app gate of Stage 1 (§4.3: "a threshold on the
// appearance likelihood τ_app (learned from Gaussian color models)"): one Gaussian in BGR for
// the building (pixels of the positive training patches) and one for the foreground (pixels
// of the negative ones); building() is the posterior with equal priors.
struct ColourModel {
  cv::Vec3d mean_building, mean_foreground;
  cv::Matx33d icov_building, icov_foreground;  // inverse covariances
  double logdet_building = 0.0, logdet_foreground = 0.0;
  bool valid = false;
  double building(const cv::Vec3f& bgr) const;  // in [0, 1]; 1 if !valid
};

// Fits both Gaussians to the raw BGR pixels of `set` (rows of patch²·3 floats in [0, 1]).
ColourModel fitColourModel(const TrainingSet& set);

// Positives: grid over Φ, Harris corners in Φ (patch taken from the frame closest to the
// median), re-detected ORB matches consistent with the facade homographies (inliers).
// Negatives: matches inconsistent with them (RANSAC-style outliers), matched features at
// occlusion junctions (§4.2.3: the patch holds both foreground — p^t_motion < τ — and
// background pixels, each at least a quarter of it, whatever the match's residual) and
// high-motion pixels (p^t_motion < τ: moving foreground). `frames` are the original images,
// `to_mosaic` their frame->mosaic homographies, `omega` 255 = polluted, `median` CV_8UC3.
TrainingSet automaticLabels(const TimelineFrames& tf, const std::vector<cv::Mat>& frames,
                            const std::vector<geometry::Homography>& to_mosaic, const cv::Mat& median,
                            const cv::Mat& omega, const AppearanceOptions& options,
                            const JobContext& ctx);

// 34 filter responses (8 orientations x 2 scales x {edge, bar} + Gaussian + LoG) of the grey
// patch plus its mean B, G, R: 37 values (§4.2.3).
class FilterBank {
 public:
  explicit FilterBank(int patch);
  int dims() const { return 37; }
  void features(const float* raw, float* out) const;

 private:
  int patch_;
  std::vector<std::vector<float>> kernels_;  // 34 kernels of patch² taps
  std::vector<double> taps_;                 // the same, tap-major (patch² x 34)
};

// A trained p_app: probability of "building" for a raw patch, and the binary decision T_app.
class AppearanceModel {
 public:
  virtual ~AppearanceModel() = default;
  virtual double likelihood(const float* raw, cv::Point center) const = 0;
  virtual bool decision(double p) const = 0;
  // p_app of many patches: the rows of `raws` (patch²·3 floats each) centred at `centers`,
  // into `out` (same values as likelihood()). The default evaluates the rows in parallel; the
  // learned models run the classifier once on the whole batch.
  virtual void likelihoods(const cv::Mat& raws, const std::vector<cv::Point>& centers,
                           std::vector<double>& out) const;
  // k-fold cross-validation error on the training set (NaN for SSD).
  double cv_error = 0.0;
  int training_size = 0;
  std::string name;
};

// Learns the classifier of options.kind (not Ssd) from `set`. Deterministic for options.seed.
std::unique_ptr<AppearanceModel> trainAppearance(const TrainingSet& set,
                                                 const AppearanceOptions& options,
                                                 const JobContext& ctx);

// SSD likelihood (4.2) against Φ of the median mosaic (bands through the patch centre).
std::unique_ptr<AppearanceModel> ssdAppearance(const cv::Mat& median, const cv::Mat& omega,
                                               const AppearanceOptions& options);

// k-fold error of every feature/classifier pair on the same training set, for the report.
struct ClassifierError {
  std::string name;  // "pca-knn", ...
  double error = 0.0;
  int folds = 0;
};
std::vector<ClassifierError> compareClassifiers(const TrainingSet& set,
                                                const AppearanceOptions& options,
                                                const JobContext& ctx);

}  // namespace fl::inpaint
