#pragma once
// Lattice completion (thesis §6.1): the regular grid that best approximates a discovered window
// lattice (median window width/height, median horizontal/vertical t-vector magnitudes, the most
// likely node as origin), and the adaptive per-floor variant that places a missing window aligned
// with its row and column neighbours, sized like its horizontal neighbour. Inferred windows are
// marked `inferred`; no window is inferred outside the facade extent, nor where the wall mask
// says the cell is plain wall (a hidden window is covered by something that is *not* wall).
//
// Beyond §6.1, for real photos (CompletionEvidence): an inferred window must sit on wall (the
// learned wall likelihood around it, so not on the sky or a neighbouring house), and each one is
// checked against the learned window evidence (the window net's heat inside it), which becomes
// its confidence.
//
// Images are assumed rectified (lattice.json "rectification": null, or the rectified facade),
// so that the lattice is axis-aligned; window quads are reduced to their bounding boxes.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/lattice/lattice.h"

namespace fl::semantics {

// The regular grid of §6.1. Cell (row, col) has its centre at origin + (col * tx, row * ty);
// row 0 / col 0 is the top-left cell of the discovered windows' index range.
struct GridParams {
  double width = 0, height = 0;  // median window size, px
  double tx = 0, ty = 0;         // median horizontal / vertical t-vector magnitudes, px
  cv::Point2d origin;            // centre of cell (0, 0)
  int origin_window = -1;        // index (into the input) of the node chosen as origin
  int rows = 0, cols = 0;        // index range spanned by the discovered windows
  cv::Point2d cellCentre(int row, int col) const { return origin + cv::Point2d(col * tx, row * ty); }
};

// One discovered window reduced to what completion needs.
struct GridWindow {
  cv::Rect2d rect;      // axis-aligned bounding box
  int row = 0, col = 0;  // cell indices (recomputed from geometry by estimateGrid)
};

// Rows are floors and columns bays, as the windows stand (per-floor heights, §6.1's adaptive
// grid): a floor whose gap to the previous one holds a whole t-vector more counts an empty floor
// between them.
// Estimates the grid from >= 2 windows (InputError "lattice" otherwise, or when the windows do
// not span two rows or two columns). Rows/columns are re-derived from geometry (robust to gaps
// left by occluded windows), and `windows[i].row/col` are set accordingly.
GridParams estimateGrid(std::vector<GridWindow>& windows);

enum class CompletionMode { Regular, Adaptive };
CompletionMode completionModeFromString(const std::string& s);  // "regular" | "adaptive"
std::string toString(CompletionMode mode);

struct CompletionOptions {
  CompletionMode mode = CompletionMode::Adaptive;  // §6.1: the per-floor variant
  // Extra rows/columns beyond the discovered index range that may hold inferred windows (inside
  // the extent only): a column hidden entirely behind a tree is then found, but so is a "window"
  // in a tree-covered ground floor (not wall either), hence 0 by default: §6.1 fills the grid
  // spanned by the discovered lattice.
  int extend = 0;
  // An inferred window must lie inside the extent up to this fraction of its size.
  double extent_tolerance = 0.1;
  // With a wall mask: a candidate whose rectangle is at least this fraction plain wall is not a
  // window (the ground floor, a blank bay). Windows are never wall (§6.3).
  double max_wall_fraction = 0.5;
  // Two windows closer than this fraction of the cell size are the same cell.
  double duplicate_overlap = 0.3;
  // With CompletionEvidence::wall_prior: the ring around a candidate (this fraction of its size
  // on every side) must have a mean wall likelihood of at least min_ring_wall, else it is not on
  // this facade (sky, roof, a neighbour, the street) and is rejected.
  // With CompletionEvidence::heat: candidates whose confidence is below min_confidence are
  // rejected (0 = keep all; a window hidden behind a tree shows little window evidence).
  // The two thresholds were chosen together on `eval complete --folds 2` over the 328 CMP
  // photos (20 % of the windows hidden, held-out nets): ring 0.35 / confidence 0 gave recall
  // 0.442 at precision 0.680 (0.427 / 0.825 with confidence 0.1) — the ring test rejected 1,247
  // candidates, most of them windows whose surround the wall net marks unsure. Ring 0.15 lets
  // those through (202 rejected) and the window evidence then sorts them: confidence 0.1 gives
  // 0.600 / 0.793, 0.2 gives 0.585 / 0.847, better on both counts than before.
  double ring = 0.35;
  double min_ring_wall = 0.15;
  double min_confidence = 0.2;  // without heat: on the ring wall; with heat: on the clipped score
  double heat_shrink = 0.6;  // the window net's heat is read inside the box shrunk to this (its training target)
  // With window evidence (CompletionEvidence::heat) the checks are combined into one score
  //   heat + support_weight * grid_support + ring_weight * ring_wall - wall_weight * wall_fraction
  // (grid_support: share of the cell's 4 grid neighbours that are discovered windows), and a
  // candidate is kept when the score is at least min_score; its confidence is the score clipped
  // to [0, 1]. Only a surround of wall likelihood below min_ring_wall_combined (sky, a
  // neighbour, the street) is still a veto; min_confidence then applies to the clipped score.
  // Without heat: the chained tests above (plain wall, ring, confidence = ring wall).
  // Chosen on `eval complete --folds 2 --overlays` over the first 60 CMP photos (held-out
  // nets, 499 hidden windows; dev subset): the chained tests gave recall 0.639 at precision
  // 0.886; this score 0.735 at 0.852 at min_score 0.65 (support is the strongest term: a gap in
  // a dense lattice of tiny windows, where the net's heat is near 0, cmp_b0045). On all 328
  // photos 0.65 gave 0.658 at 0.797, 0.7 gives 0.651 at 0.819 (chained tests: 0.575 at 0.850).
  double support_weight = 0.8;
  double ring_weight = 0.4;
  double wall_weight = 0.5;
  double min_score = 0.7;
  double min_ring_wall_combined = 0.05;
  // Several lattices (tiers, §6.1 on real facades): consecutive floors whose windows differ in
  // size by more than tier_ratio, or stand in other bays, are completed on a grid of their own.
  bool tiers = true;
  double tier_ratio = 1.4;
  void Check() const;
};

// Learned evidence for the inferred windows, in the coordinates of the completion (the frame).
struct CompletionEvidence {
  cv::Mat wall_prior;  // CV_32F of the image's size in [0, 1] (wall_evidence.h); empty: not used
  std::shared_ptr<const lattice::WindowHeatmap> heat;  // learned window evidence; null: not used
};

struct CompletedWindow {
  cv::Rect2d rect;
  int row = 0, col = 0;     // cell indices, 0 = top/left of the completed grid
  bool inferred = false;
  int source = -1;          // index of the input window, -1 for inferred ones
  // The learned checks (-1: not measured). window_evidence: mean window heat in the shrunk box;
  // ring_wall: mean wall likelihood around the box; confidence: window_evidence when there is
  // window evidence, else ring_wall, else -1 (unchecked). Discovered windows get the same numbers.
  double window_evidence = -1, ring_wall = -1, confidence = -1;
};

// Every grid cell completion considered for an inferred window, with what it measured and why it
// was kept or not (diagnostics: eval complete --overlays, the report).
enum class CandidateVerdict { Accepted, OutsideExtent, PlainWall, OffWall, LowConfidence, Duplicate };
const char* toString(CandidateVerdict v);
struct CompletionCandidate {
  cv::Rect2d rect;
  int row = 0, col = 0;  // cell indices of the estimated grid (before renumbering)
  double wall_fraction = -1;  // share of the box the wall mask calls wall (-1: no mask)
  double window_evidence = -1, ring_wall = -1, confidence = -1;
  // Share of the cell's 4 neighbours inside its tier's grid that hold a discovered window: a
  // gap in a dense regular lattice is more likely a hidden window than a cell at its edge.
  double grid_support = 0;
  CandidateVerdict verdict = CandidateVerdict::Accepted;
};

struct CompletionResult {
  GridParams grid;
  std::vector<CompletionCandidate> candidates;  // every candidate cell, accepted or not
  std::vector<CompletedWindow> windows;  // row-major
  int inferred = 0;
  int tiers = 1;            // lattices (tiers of floors) completed separately
  int rejected_extent = 0;  // candidates outside the facade extent
  int rejected_wall = 0;    // candidates that are plain wall
  int rejected_off_wall = 0;   // candidates not surrounded by wall (CompletionEvidence::wall_prior)
  int rejected_evidence = 0;   // candidates below min_confidence
};

// `extent`: the facade extent (§6.3), or nullopt for the image; `wall_mask` (CV_8U, optional,
// empty = none) the wall segmentation. `image_size` bounds everything.
CompletionResult completeLattice(const std::vector<cv::Rect2d>& windows, cv::Size image_size,
                                 const CompletionOptions& options,
                                 const std::optional<cv::Rect2d>& extent = std::nullopt,
                                 const cv::Mat& wall_mask = cv::Mat(), const CompletionEvidence& evidence = {});

// The same on a lattice discovery result: its windows (quads -> boxes); returns the completed
// windows as lattice::Window (quads TL, BL, BR, TR; node = the original node or -1, inferred).
std::vector<lattice::Window> completeLattice(const lattice::LatticeResult& lattice,
                                             const CompletionOptions& options,
                                             const std::optional<cv::Rect2d>& extent = std::nullopt,
                                             const cv::Mat& wall_mask = cv::Mat(),
                                             CompletionResult* details = nullptr);

cv::Rect2d boundingBox(const std::array<cv::Point2d, 4>& quad);
std::array<cv::Point2d, 4> quadOf(const cv::Rect2d& r);  // TL, BL, BR, TR

// Discovered windows blue, inferred ones red (Fig. 6.1), extent (if any) yellow. CV_8UC3.
cv::Mat drawCompletion(const cv::Mat& image, const CompletionResult& result,
                       const std::optional<cv::Rect2d>& extent = std::nullopt);

}  // namespace fl::semantics
