#pragma once
// Learned window evidence for the lattice (beyond §5.3.1, whose hand-made rectangle hypotheses
// fail on real photos: railings, cornices and shutter boxes outrank windows). A small U-Net,
// trained offline on the CMP facade base set (scripts/train_windows.py, resources/models/
// README.md), predicts per pixel whether it lies inside a window box shrunk to 60 % of its
// size. It is run with OpenCV's dnn module (no Python at run time) and serves twice:
//  (a) window hypotheses: the connected components of the thresholded heatmap, grown back by
//      1/0.6, become quad tokens ranked by their mean heat (windowTokens);
//  (b) a per-node unary term of the lattice MRF (§5.3.2): each link of a node adds a quarter
//      of weight x logit(mean heat inside its shrunk box), so the lattice prefers nodes that
//      look like windows and leaves the rest isolated (attachEvidence, logPhi in model.cpp).
// The net always sees the image scaled so its long side is `work_side` px (its training
// scale): the same facade at any resolution gives the same heatmap, so the same windows.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/lattice/token.h"

namespace fl::lattice {

struct LatticeGraph;

struct WindowEvidenceOptions {
  int work_side = 512;          // long side the net sees, px (its training scale, LONG_SIDE)
  // Heat above this is window (the net's sigmoid output). 0.4 rather than 0.5: CMP fold 0
  // (32 held-out facades, 3-channel model): F1 0.773 at 0.5, 0.809 at 0.4, 0.793 at 0.3.
  double threshold = 0.4;
  double shrink = 0.6;          // the net was trained on window boxes shrunk to 60 %
  // Hypotheses are also made at these higher thresholds: where two neighbours merged at
  // `threshold` they separate, and the MRF (B_ovl, §5.3.2) picks one reading per place.
  std::vector<double> extra_thresholds{0.7};
  double min_area = 6.0;        // px at the work scale: smaller components are noise
  int max_tokens = 2000;        // hypotheses kept, best mean heat first
  double unary_weight = 3.0;    // λ of the MRF unary λ·logit(heat) (0 = off)
  // The MRF's γ (eq. 5.2) and β (δ, §5.3.2) for learned tokens (discoverLattice): the
  // tokens are windows already, so a missing link costs more and their size noise (the
  // heatmap's box edges) less than for §5.3.1's rectangles. CMP, 30 facades held out of the
  // model's training (2 folds), all lattices' windows F1 at IoU 0.5 (token recall 0.767):
  //   γ 1.75 β 4 λ 1: 0.615 (P 0.96 R 0.45)   λ 3: 0.635   γ 3 λ 3: 0.765   β 2 λ 3: 0.733
  //   γ 3 β 2 λ 3: 0.775 (P 0.88 R 0.69)   γ 4 β 1 λ 3: 0.777   γ 5 β 1 λ 5: 0.779
  double gamma = 3.0;
  double beta = 2.0;
  double unary_clamp = 0.02;    // heat clamped to [c, 1 - c] before the logit
  // A 3-channel model also regresses each window's whole box (log width, log height in units
  // of 16 work px) at the pixels of its shrunk box: a component's box is then its heat-weighted
  // centroid and mean predicted size, not its bounding box grown by 1/shrink (which is as
  // ragged as the heatmap's edges). false = the grown bounding box for any model. Off by
  // default: the shipped extent head (200 fine-tuning steps) regresses boxes too large (frames
  // and balconies included); CMP fold 0, 32 facades: grown 0.773, extent 0.655, both 0.674.
  bool use_extent = false;
  // With an extent map: Extent = the regressed box only; Both = the grown bounding box and
  // the regressed box as two hypotheses per component (the MRF's B_ovl keeps one reading per
  // place, the one that fits the lattice).
  enum class ExtentMode { Extent, Both };
  ExtentMode extent_mode = ExtentMode::Both;
  // A second, finer pass for facades of tiny windows. At work_side the net sees some CMP
  // facades' windows 9 x 18 px (cmp_b0066) or 35 x 8 px (cmp_b0045): below the sizes it was
  // trained on (176 px crops, scale jitter 0.8-1.25), so their heat stays low and neighbours
  // merge. When the first pass's window hypotheses are small (median smaller side below
  // fine_max_window work px) or few (fewer than fine_min_tokens), the net runs again on the
  // image at fine_scale x work_side, where those windows have the sizes it knows, and the two
  // maps are fused at the finer resolution (per pixel the larger heat: the first pass keeps
  // the big windows it found). The working scale still follows the image, not its pixel count.
  // 1 = off. CMP, the 49 facades whose median window side is under 16 px at 512 (2,978
  // windows, 2 folds): F1 0.660 without; 0.683 at 14 px (6 facades get the pass), 0.692 at
  // 18 px (28), 0.682 at 22 px (46: precision falls); fine_scale 1.5 at 18 px 0.686.
  // 1.5 rather than 2, for the time budget: on the 47 CMP photos that get the pass (2 folds)
  // F1 0.757 at 2x, 0.749 at 1.5x, but the pass sees 0.56x the pixels: `bench lattice` on those
  // photos at 1024 px, CPU time of the whole command mean 846 -> 584 ms, max 1,863 -> 998 ms, so
  // the 1.5 s of the budget hold even on one core (one untiled 1.5x forward: 649 ms mean).
  double fine_scale = 1.5;
  double fine_max_window = 18.0;  // work px
  int fine_min_tokens = 8;
  void Check() const;
};

// A heatmap and how it maps to the coordinates it is used in: heat pixel (x, y) covers
// coordinates (x / scale, y / scale).
struct WindowHeatmap {
  cv::Mat heat;       // CV_32F in [0, 1]
  cv::Mat integral;   // CV_64F integral image of heat (cv::integral), for box means
  cv::Mat extent;     // CV_32FC2 (width, height) of the window box in heat px, or empty (1-channel model)
  double scale = 1.0; // heat pixels per coordinate unit
  // Heat pixels per pixel of the net's working scale (work_side): 1, or the fine pass's
  // fine_scale when the map was fused at that finer resolution. Sizes given in work px
  // (min_area) are multiplied by it.
  double work_factor = 1.0;
  // Mean heat over an axis-aligned box given in coordinates (0 when outside the map).
  double meanIn(const cv::Rect2d& box) const;
  // Mean heat over the token's bounding box shrunk by `shrink` around its centre: the region
  // the net was trained to fill for a true window.
  double windowness(const Token& t, double shrink) const;
  // The same map for coordinates scaled by `factor` (the heat is shared, not copied).
  WindowHeatmap rescaled(double factor) const;
};

// A loaded ONNX window model. Thread-safe (one forward pass at a time).
class WindowModel {
 public:
  // Throws InputError naming the file when it is missing or OpenCV cannot read it.
  static std::shared_ptr<WindowModel> load(const std::filesystem::path& onnx);
  ~WindowModel();
  // The heatmap of `image` (8-bit, 1, 3 or 4 channels) at the work scale, or fused with the
  // fine pass at fine_scale x the work scale (options.fine_*); scale maps image pixels to heat
  // pixels. Throws InputError for an empty image.
  WindowHeatmap heatmap(const cv::Mat& image, const WindowEvidenceOptions& options,
                        const JobContext& ctx = JobContext()) const;
  const std::filesystem::path& path() const { return path_; }
  double loadMs() const { return load_ms_; }

 private:
  WindowModel() = default;
  // One forward pass on the 8-bit BGR image scaled so its long side is `side` px.
  WindowHeatmap pass(const cv::Mat& bgr, int side, const JobContext& ctx) const;
  // The net on `small` as it is (padded to a multiple of 16): heat (and extent) of its size.
  WindowHeatmap forward(const cv::Mat& small, const JobContext& ctx) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path path_;
  double load_ms_ = 0;
};

// Window hypotheses from a heatmap (a): components of heat > threshold (and of each extra
// threshold), each grown by 1/shrink around its centre (or, with an extent map, the box of its
// centroid and mean predicted size), as quad tokens in the heatmap's
// coordinates; score = alignment = mean heat of the component; near-duplicates (IoU > 0.85)
// merged; best score first, at most max_tokens.
std::vector<Token> windowTokens(const WindowHeatmap& heatmap, const WindowEvidenceOptions& options);

// Whether WindowModel::heatmap runs the fine pass after the first pass gave `m`: fine_scale > 1
// and fewer than fine_min_tokens hypotheses at the threshold, or their median smaller side
// below fine_max_window work px. `medianSide` (optional) gets that median (0 with no tokens).
bool needsFinePass(const WindowHeatmap& m, const WindowEvidenceOptions& options, double* medianSide = nullptr);

// Sets graph.unary (b): per node unary_weight x logit(windowness), for every node (tokens,
// added and edited quads). A null heatmap or weight 0 clears it (the thesis's model).
void attachEvidence(LatticeGraph& graph, const WindowHeatmap* heatmap, const WindowEvidenceOptions& options);

// Where the default window model is looked for, in order: $FACADELAB_WINDOW_MODEL, next to
// the executable, <exe>/../share/facadelab/models (install), the source tree's
// resources/models (a build that is not installed).
std::vector<std::filesystem::path> windowModelSearchPath();
// The first existing file of windowModelSearchPath(), or nullopt.
std::optional<std::filesystem::path> findWindowModel();

}  // namespace fl::lattice
