#pragma once
// Lattice completion (thesis §6.1): the regular grid that best approximates a discovered window
// lattice (median window width/height, median horizontal/vertical t-vector magnitudes, the most
// likely node as origin), and the adaptive per-floor variant that places a missing window aligned
// with its row and column neighbours, sized like its horizontal neighbour. Inferred windows are
// marked `inferred`; no window is inferred outside the facade extent, nor where the wall mask
// says the cell is plain wall (a hidden window is covered by something that is *not* wall).
//
// Images are assumed rectified (lattice.json "rectification": null, or the rectified facade),
// so that the lattice is axis-aligned; window quads are reduced to their bounding boxes.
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
  void Check() const;
};

struct CompletedWindow {
  cv::Rect2d rect;
  int row = 0, col = 0;     // cell indices, 0 = top/left of the completed grid
  bool inferred = false;
  int source = -1;          // index of the input window, -1 for inferred ones
};

struct CompletionResult {
  GridParams grid;
  std::vector<CompletedWindow> windows;  // row-major
  int inferred = 0;
  int rejected_extent = 0;  // candidates outside the facade extent
  int rejected_wall = 0;    // candidates that are plain wall
};

// `extent`: the facade extent (§6.3), or nullopt for the image; `wall_mask` (CV_8U, optional,
// empty = none) the wall segmentation. `image_size` bounds everything.
CompletionResult completeLattice(const std::vector<cv::Rect2d>& windows, cv::Size image_size,
                                 const CompletionOptions& options,
                                 const std::optional<cv::Rect2d>& extent = std::nullopt,
                                 const cv::Mat& wall_mask = cv::Mat());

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
