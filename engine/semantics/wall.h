#pragma once
// Wall segmentation and facade extent from one image and its window lattice (thesis §6.3).
// Training pixels come from a band around every window (assumed wall); a single Gaussian W is
// the wall colour model. The whole image (smoothed, half resolution) is clustered by a colour
// GMM (EM, own implementation) whose number of components (< 10) is chosen by an information criterion
// (BIC, = MDL to first order); the maximum-likelihood wall cluster w = argmax_i N(W_mu; mu_i, R_i)
// labels the wall. Beyond the thesis: components that explain a large share of the band pixels
// are wall too (brick and mortar, stained plaster are several clusters of one wall). The mask is
// cleaned morphologically (open/close, small islands and holes removed) and the facade extent
// is read from its row and column sums (rectified images: the facade is axis-aligned).
#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::semantics {

struct WallOptions {
  double band_inner = 0.12;  // band starts this fraction of the window size outside it (frames, sills)
  double band_outer = 0.35;  // ... and ends here
  int max_components = 9;    // §6.3: N < 10, chosen by MDL
  double scale = 0.5;        // §6.3: clustered at half resolution
  double smooth_sigma = 1.0; // §6.3: Gaussian smoothing before clustering (px of the full image)
  int max_samples = 12000;   // pixels the GMMs are fitted on (a seeded subsample of the half-resolution image)
  int em_iterations = 40;    // EM iterations per K (at most)
  double cov_floor = 0.5;    // grey levels^2 added to each covariance's diagonal
  double band_share = 0.10;  // a component holding >= this share of the band pixels is wall too
  bool band_sides = true;    // the band only left and right of each window (not sills, balconies, lintels)
  bool cut_windows = true;   // the windows' boxes are removed from the mask (they are not wall)
  bool ground_floor = true;  // a ground-floor band of another material below the lattice is wall
  int morph_radius = 2;      // px: open/close radius of the cleanup
  double min_island = 0.002; // wall islands smaller than this fraction of the image are dropped
  double max_hole = 0.15;    // holes smaller than this fraction of the median window area are filled
  double extent_threshold = 0.35;  // a row/column is facade when its wall fraction is at least
                                   // this fraction of the median over the windows' span
  std::uint64_t seed = 1;    // EM initialisation
  // Beyond §6.3, with a per-pixel wall prior (a learned likelihood, wall_evidence.h): without a
  // lattice the wall colour is trained on the pixels with prior >= prior_seed (with one, on the
  // band as §6.3 does); a GMM wall pixel is kept only where prior >= prior_floor (sky, street
  // and neighbours that share the wall's colour are cut), and pixels with prior >= prior_accept
  // are wall whatever their cluster. A prior with less than 2 % of the image >= prior_seed is
  // not used (WallResult::used_prior false). Defaults for the wall net (wall.onnx): tuned with
  // `eval segment --wall-model wall_fold0.onnx --prior-floor F --prior-seed A --prior-accept A`
  // on the 22 CMP photos of fold 0 among the first 40 (held out of that net): floor/accept
  // 0.3/0.5 IoU 0.576, 0.4/0.5 0.574, 0.3/0.6 0.560, 0.2/0.7 0.542, 0.3/0.9 (the forest's) 0.518,
  // the net alone (>= 0.5) 0.560.
  double prior_seed = 0.5;
  double prior_floor = 0.3;
  double prior_accept = 0.5;
  // Per photo: the prior is used only when its confidence, the mean of |2p - 1| over the
  // image (1: every pixel sure, 0: every pixel 0.5), is at least this. A net on a photo unlike
  // its training set (an oblique street photo, a wall colour it never saw) is unsure over much
  // of the image, and §6.3's band colour then does better on its own. 0 = always use it.
  double prior_min_confidence = 0.0;
  // The facade extent (§6.3: the facade apart from sky, neighbours and street) also bounds the
  // wall: wall pixels outside it (a roof, a pavement or a neighbour the colour model and the
  // prior take for wall) are dropped and the extent is measured again on what is left.
  // Off by default: measured end to end from the photo (`eval segment --windows lattice
  // --clip-extent 1`, 2-fold held-out nets) it costs CMP 328 0.532 -> 0.491 (the extent cuts
  // true wall: top storeys, a wall wider than the lattice) for Paris 14 0.669 -> 0.680 and
  // LabelMeFacade 40 0.400 -> 0.404.
  bool clip_to_extent = false;
  void Check() const;
};

struct GmmComponent {
  cv::Vec3d mean;    // BGR
  cv::Matx33d cov;
  double weight = 0;
  double wall_likelihood = 0;  // N(W_mu; mean, cov), §6.3
  double band_share = 0;       // share of the band pixels assigned to it
  bool wall = false;
};

struct WallResult {
  cv::Mat mask;      // CV_8U 255 = wall (cleaned)
  cv::Mat raw_mask;  // CV_8U before cleanup
  cv::Mat band;      // CV_8U training band
  cv::Vec3d wall_mean;
  cv::Matx33d wall_cov;
  std::vector<GmmComponent> gmm;
  std::vector<double> bic;  // for 1..max_components components
  int wall_component = -1;  // the ML cluster
  cv::Rect extent;          // facade extent, image pixels
  cv::Rect ground_floor;    // the ground-floor band added to the wall (empty if none)
  bool used_prior = false;  // seeded / gated by a wall prior
  double prior_confidence = -1;  // mean |2p - 1| of the prior given (-1: none given)
  bool centre_seed = false; // no windows and no prior: trained on the image centre
};

// `image` 8-bit grey/colour; `windows` boxes. `prior` (optional): CV_32F of the image's size,
// a per-pixel wall probability in [0, 1] (see WallOptions::prior_*).
// With fewer than 2 windows there is no §6.3 band: the wall colour is trained on the prior's
// seed or, without a prior, on the central part of the image (a facade photo is framed on its
// facade), and the extent is read around that seed. InputError when the training pixels are
// too few (a lattice of another image, an image too small).
WallResult segmentWall(const cv::Mat& image, const std::vector<cv::Rect2d>& windows, const WallOptions& options,
                       const JobContext& ctx = JobContext(), const cv::Mat& prior = cv::Mat());

// Mean |2p - 1| of a CV_32F probability map (WallOptions::prior_min_confidence).
double priorConfidence(const cv::Mat& prior);

// Facade extent from the row/column sums of a wall mask: the run of rows (columns) around the
// windows whose wall fraction stays above options.extent_threshold x the median over the
// windows' span. With no windows, the mask's whole rows/columns are used and the run is taken
// around the mask's centre of mass.
cv::Rect facadeExtent(const cv::Mat& mask, const std::vector<cv::Rect2d>& windows, double threshold);

// gmm.json: {"components": [{"mean","cov","weight","wall_likelihood","band_share","wall"}],
// "bic": [...], "chosen": K, "wall_component": i, "wall_model": {"mean","cov"}}.
nlohmann::json gmmJson(const WallResult& r);

}  // namespace fl::semantics
