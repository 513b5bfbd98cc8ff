#pragma once
// Window-interior parsing with a split grammar by data-driven MCMC (thesis §6.2). S is every
// window of the lattice, rectified to a common size; the user gives only p_w, the number of
// leaf regions. Each iteration resets the windows to S and proposes a new window style by
// applying p_w - 1 rules: a leaf picked uniformly, hsplit/vsplit with uniform prior, ratio and
// thickness sampled from the row/column sums of the normalised gradient over all windows (the
// column profile is mirrored about the window axis so that splits stay horizontally
// symmetric). A rule is applied to all windows at once. The proposal is accepted by the
// Metropolis-Hastings ratio with forward/reverse proposal probabilities the products of the
// step probabilities. Likelihood: the product of P_split over splits (two max-gradient rows
// separated by 2 th within +-search scan lines of h_split; mean strength times a Gaussian on the
// offset) and P_leaf over leaves (exp(-3 max(S_r/W, S_c/H)), boundary gradients down-weighted).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/grammar/split_grammar.h"

namespace fl::grammar {

struct ParseOptions {
  int partitions = 4;            // §6.2: p_w, the number of leaf regions (user input)
  int iterations = 3000;         // §6.2: MCMC iterations (each a full re-derivation from S)
  int burn_in = 500;             // samples before this are not used for the spreads
  std::uint64_t seed = 1;        // MCMC seed
  int search_lines = 10;         // §6.2: +-10 scan lines searched for the max-gradient rows
  double offset_sigma = 3.0;     // §6.2: sigma of the Gaussian Delta on |R_g - h_split|, px
  double leaf_weight = 3.0;      // §6.2: P_leaf = exp(-3 * max(S_r/W, S_c/H))
  double boundary_margin = 0.12; // §6.2: gradients within this fraction of the window extent
                                 //        from a leaf's boundary get linearly less weight
  int min_region = 3;            // px: smallest leaf extent a split may produce
  double min_region_fraction = 0.15;  // §6.2 prior: a pane spans at least this fraction of the
                                      //   window along the split axis (no slivers at the frame)
  double max_thickness = 0.08;   // §6.2 prior: largest bar half-width proposed, fraction of the
                                 //   window extent along the split axis
  int window_side = 0;           // px of the common rectified window width; 0 = median width
  void Check() const;
};

// Constraints honoured when re-sampling: productions that must be part of every derivation
// (a split fixed at an offset) and regions that must stay leaves.
//   {"fixed": [{"region": "0", "op": "vsplit", "ratio": 0.3, "thickness": 0.02}, ...],
//    "leaves": ["0/1", ...]}
struct ParseConstraints {
  std::vector<Production> fixed;
  std::vector<std::string> leaves;
  static ParseConstraints fromJson(const nlohmann::json& j, const std::string& where);
  nlohmann::json toJson() const;
};

struct RuleSpread {
  std::string region;
  double ratio_sd = 0.0;      // posterior standard deviation of the ratio (fraction)
  double thickness_sd = 0.0;  // ... of the thickness (fraction)
  double support = 0.0;       // share of post-burn-in samples with this split at this region
};

struct ParseResult {
  ParseNode tree;                        // MAP parse tree
  std::vector<Production> derivation;    // its productions in order
  std::vector<RuleSpread> spreads;       // one per production of `derivation`
  double log_likelihood = 0.0;
  int iterations = 0;
  int accepted = 0;
  cv::Size window_size;                  // common rectified window size (px)
  cv::Mat row_profile, col_profile;      // CV_64F mean normalised |dI/dy| per row, |dI/dx| per col
};

// Rectifies each window quad (corners TL, BL, BR, TR in image coordinates) to `size`: CV_32F grey.
std::vector<cv::Mat> rectifyWindows(const cv::Mat& image, const std::vector<std::array<cv::Point2d, 4>>& quads,
                                    cv::Size size);

// Parses the windows of `image`. Throws InputError for fewer than 2 windows, windows outside the
// image, or windows too small for p_w; OptionError for bad options; Cancelled on stop.
ParseResult parseWindows(const cv::Mat& image, const std::vector<std::array<cv::Point2d, 4>>& quads,
                         const ParseOptions& options, const ParseConstraints& constraints = {},
                         const JobContext& ctx = JobContext());

// Log-likelihood of `tree` on the mean gradient images of the rectified windows (exposed for
// tests and the editor: scoring a hand-edited tree).
struct GradientData {
  cv::Mat gx, gy;  // CV_64F, window_size: mean normalised |dI/dx|, |dI/dy| over all windows
};
GradientData windowGradients(const std::vector<cv::Mat>& windows);
double logLikelihood(const ParseNode& tree, const GradientData& data, const ParseOptions& options);

// grammar.json: {"partitions", "window_size", "rules": [{"region","op","ratio","thickness",
// "spread", "thickness_spread", "support"}], "derivation": [...], "tree": {...}, "mcmc": {...},
// "windows": [{"window": k, "regions": [[x,y,w,h]...]}]} (leaf bounding boxes, image coords).
nlohmann::json toJson(const ParseResult& result, const std::vector<std::array<cv::Point2d, 4>>& quads);
// Split bars drawn on every window (red), leaves outlined (green), on a copy (CV_8UC3).
cv::Mat drawParseOverlay(const cv::Mat& image, const ParseResult& result,
                         const std::vector<std::array<cv::Point2d, 4>>& quads);

}  // namespace fl::grammar
