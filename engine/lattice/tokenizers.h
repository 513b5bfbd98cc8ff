#pragma once
// Image tokenizers (thesis §5.3.1, §5.4): rectangles from pairs of parallel line segments for
// windows, thresholded blobs for synthetic dot NRTs, MSER regions for general NRTs. The grouping
// code (model.h, mcmc.h) is the same for all of them; only the pair term B differs.
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/lattice/token.h"

namespace fl::lattice {

// A straight line segment fitted to one connected component of same-orientation edge pixels.
struct LineSegment {
  cv::Point2d a, b;        // end points (extreme projections of the pixels on the line)
  cv::Point2d centroid;    // weighted centroid
  double angle = 0.0;      // direction of a->b in radians, [0, pi)
  double strength = 0.0;   // mean filter response of its pixels
  int pixels = 0;
  double length() const;
};

struct RectangleTokenizerOptions {
  double canny_low = 40.0;          // Canny hysteresis thresholds on the 8-bit grey image
  double canny_high = 110.0;
  int orientations = 8;             // §5.3.1: 8 orientation bins from an oriented filter bank
  double filter_sigma = 1.2;        // §5.3.1: RFS edge filter, one scale: sigma across the edge
  double filter_elongation = 3.0;   // RFS: sigma along the edge = 3 x sigma across
  int min_line_pixels = 15;         // §5.3.1: keep lines of more than 15 edge pixels
  double max_line_thickness = 1.5;  // px, rms distance of a component's pixels from its line
  double tau_theta = 0.3;           // §5.3.1: max |cos θ_l| < τ_θ: 0.3 perspective, 0.1 rectified
  double min_side = 6.0;            // px: smallest quad side
  double max_side_fraction = 0.5;   // largest quad side as a fraction of the image's size
  int refine_radius = 3;            // px: corner refinement searches side shifts within +-r
  int max_rectangles = 700;         // §5.3.1: keep the top 700 by mean boundary gradient
  double duplicate_distance = 2.0;  // px: quads whose corners all lie this close are merged
  double duplicate_fraction = 0.0;  // ... or within this fraction of the quad's smaller side
  // Non-maximum suppression: a hypothesis whose bounding box overlaps a better one's with IoU
  // above this is dropped, before refinement (of the ranked hypotheses, the best
  // 3 x max_rectangles survivors are refined) and after it. The
  // thesis keeps the top 700 by boundary gradient alone; on real facades those are near-copies
  // of the strongest few windows' panes (CMP, 30 facades: 47 % of the windows have a hypothesis
  // among the top 700, 72 % with suppression at 0.6). Off by default (1): with more diverse
  // tokens the pane lattices of the synthetic facades outrank the window lattice (seed 4 or 6
  // F1 0 at 0.6 / 0.7), and on CMP the F1 gain is within the MCMC's variation (0.22-0.25).
  double nms_iou = 1.0;
  // Edge coverage (tokenizers.cpp, quadScore; beyond §5.3.1): c = the smallest fraction, over
  // the 4 sides, of a side's samples whose normal gradient exceeds coverage_threshold (grey
  // levels per px; 0 = off: the thesis's mean boundary gradient, Token::coverage stays 1).
  // The ranking score is the mean boundary gradient x c^coverage_power, and Token::alignment
  // (the weakest side, which ranks lattices and resolves overlapping windows, §5.5) is
  // multiplied by c^coverage_alignment: a quad half on an edge (spanning two windows of a
  // column, or railing bars) is a worse window than a fully edged frame of weaker contrast.
  // Before refinement the edge is looked for within 2 px of the side, after it on the side.
  // At threshold 10: CMP 35 facades, seed 1, window F1 0.195 (off) -> 0.291 (ranking only) ->
  // 0.329 (ranking and alignment) -> 0.351 (2 px tolerance before refinement); synthetic
  // facades seeds 1-10, F1 of every lattice's windows 0.45 -> 0.89 (best lattice 0.94 -> 0.91).
  // On by default since the polished MAP and the sqrt(area) lattice ranking (lattice.cpp,
  // mcmc.h): synthetic facades seeds 1-10 x 5 MCMC seeds, best-lattice F1 >= 0.9 in 49 of 50
  // (42 with it off, mean 0.985 vs 0.935); CMP seeds 1-3 0.37-0.39 (0.25-0.26 off). Before
  // them it was opt-in: on its own it broke
  // ui_facade_test splitEditorAddsAndRemovesSplits (a reflection lowered the coverage of a
  // window's jamb, and a 2/3-width quad won) and facade_cli_test seed 5 (the door joined a
  // window column two floors up, and completion filled the door's row with 4 false windows).
  double coverage_threshold = 10.0;
  double coverage_power = 1.0;
  double coverage_alignment = 1.0;
  // Exponent p of the boundary-vs-surround contrast in the ranking (windowScore in
  // tokenizers.cpp); 0 = the thesis's mean boundary gradient. CMP 30: F1 0.229 -> 0.204..0.247
  // (depending on the detection rule), synthetic seeds 4 and 6 drop below 0.9: off by default.
  double surround_contrast = 0.0;
  // The "extended side" hypothesis of a segment pair (the longer segment's end points projected
  // onto the other line) is made only when the shorter segment lies within this many lengths of
  // the longer one's span (0 = overlapping; < 0 = any pair, as before). Without a limit every
  // pair of brick-course segments makes one: `bench facade`'s brick scene (seed 3, 1319
  // segments) spends 2.2 s CPU in rectangle tokens, 0.63 s at 1. Synthetic facades seeds 1-10,
  // best-lattice F1: unlimited 0.82/1.00/0.90/0.95/1.00/0.98/0.93/0.86/0.95/0.98; 1:
  // 0.90/0.90/1.00/1.00/1.00/1.00/1.00/0.97/0.76/0.88 (the brick seeds 1 and 8 >= 0.9); 0: seed 9
  // F1 0. Off by default: at 1, facade_cli_test seed 5 completes 4 false windows (the
  // best-lattice choice, not the tokens, is what is fragile). (Numbers before ext_side_support.)
  // A gap is a poor test of support: a window's sill or top often pairs with the collinear
  // sill of its neighbour in the row (plaster seed 9 loses 5 of 20 windows' tokens at 1), and a
  // brick course's segments overlap their neighbours' spans anyway. ext_side_support below
  // asks for the side instead.
  double ext_max_gap = -1.0;
  // Side support of the extended hypotheses: the extended rectangle is made only when roughly
  // perpendicular segments lying within one of its two sides (ending at most 2 + refine_radius
  // px beyond its corners; at the longer segment's end, or up to 15 % of its length inside it)
  // cover at least this fraction of that side (0 = no condition). The thesis's hypothesis of
  // every pair (its four end points, §5.3.1) is made regardless; with the perpendicular support
  // the extended one is a rectangle with three sides seen. Brick walls are why: their courses
  // give hundreds of short collinear segments and no vertical ones (a course is 6 px high, the
  // joints shorter than min_line_pixels), so without it every pair of course segments made an
  // extended rectangle (`bench facade`, seed 3: 611 k of 630 k hypotheses, 1.8 s of the 2.2 s
  // of the tokens). Measured, together with the collinear deduplication (tokenizers.cpp), on
  // synth facades seeds 1-10: see docs/benchmarks.md (brick facades).
  double ext_side_support = 0.7;
  // Multi-scale edges (§5.3.1 uses one scale): hypotheses are also made on the image
  // downscaled by each factor here (< 1), mapped back, refined and ranked on the full image with
  // the others. Coarser edges bridge the breaks fine texture (railings, shutters, mullions) cuts
  // into a window's frame. Empty = one scale.
  std::vector<double> extra_scales;
  void Check() const;
};

// Straight lines of §5.3.1: Canny edge pixels, orientation bin of the strongest of
// `orientations` oriented edge filters (first derivative of an elongated Gaussian, the RFS
// edge filters at one scale; not Sobel), 8-connected components per bin, weighted
// least-squares line fit (weights = filter response), >= min_line_pixels pixels. Polls `ctx`
// for cancellation every few image rows (the filter bank is the tokenizer's longest loop).
std::vector<LineSegment> detectLineSegments(const cv::Mat& image,
                                            const RectangleTokenizerOptions& options,
                                            const JobContext& ctx = JobContext());

// Rectangle (quadrilateral) hypotheses of §5.3.1 from all pairs of roughly parallel segments
// passing the interior-angle test, corners refined on image edges, ranked by mean boundary
// gradient, the best max_rectangles kept (best first). A blank image gives no tokens.
std::vector<Token> rectangleTokens(const cv::Mat& image, const RectangleTokenizerOptions& options,
                                   const JobContext& ctx = JobContext());

struct DotTokenizerOptions {
  int threshold = -1;        // grey threshold; -1 = Otsu
  int polarity = 0;          // +1 bright dots, -1 dark dots, 0 = whichever is the minority
  int min_area = 3;          // px
  double max_area_fraction = 0.02;  // of the image area
  void Check() const;
};

// §5.5.2: threshold + connected components; one point token per component (its bounding box
// as the quad, its centroid as the centre).
std::vector<Token> dotTokens(const cv::Mat& image, const DotTokenizerOptions& options,
                             const JobContext& ctx = JobContext());

struct MserTokenizerOptions {
  int delta = 5;                    // OpenCV MSER parameters
  int min_area = 30;
  double max_area_fraction = 0.05;  // of the image area
  double duplicate_iou = 0.7;       // nested regions with box IoU above this are merged
  int max_tokens = 700;
  void Check() const;
};

// §5.4: MSER regions (OpenCV) as point tokens (bounding box quad, region centroid).
std::vector<Token> mserTokens(const cv::Mat& image, const MserTokenizerOptions& options,
                              const JobContext& ctx = JobContext());

struct NccTokenizerOptions {
  cv::Rect patch;                 // the user-selected texel (image pixels); required
  double min_correlation = 0.5;   // NCC peaks below this are not tokens
  double min_dominance = 0.5;     // region-of-dominance radius, x the patch's smaller side
  int max_tokens = 700;
  void Check() const;
};

// §5.4 (Fig. 5.10): normalised cross-correlation of a user-selected patch with the image
// (cv::matchTemplate, TM_CCOEFF_NORMED) and its peaks selected by regions of dominance (Liu et
// al.): a peak's radius of dominance is its distance to the nearest higher correlation value;
// peaks dominating at least min_dominance x the patch size are tokens (point tokens, the patch
// rectangle as the quad, B = 1). Throws InputError when the patch is empty or leaves the image.
std::vector<Token> nccTokens(const cv::Mat& image, const NccTokenizerOptions& options,
                             const JobContext& ctx = JobContext());

}  // namespace fl::lattice
