#pragma once
// A procedurally textured, fronto-parallel facade with ground truth: the texture every
// synthetic facade scene (single image, video sequence) is made from.
//
// Layout, top to bottom: sky, roof edge + cornice, `rows` floors of `cols` windows on a
// near-regular grid (window size varies per floor, positions jitter slightly: a near-regular
// texture, thesis §5.1), a ground-floor band with a door, and a strip of pavement. Windows have
// frames, sills, a recess shadow and glass with a reflection gradient; their interiors follow
// one split grammar shared by all windows (thesis §6.2 assumes the same rules for all windows).
// The wall is brick or plaster with low-frequency staining and fine noise. The texture is
// band-limited (slightly blurred) so that resampling it twice (render, then re-warp) agrees
// with rendering it once to a grey level or two.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace fl::synth {

// One node of a window-interior parse tree (thesis §6.2): r : op[ratio, thickness] -> r1, r2.
// Convention of §6.2: "vsplit" splits along the vertical coordinate (a horizontal bar, e.g. a
// transom): children (x, y, w, a*h - th) and (x, y + a*h + th, w, h - a*h - th). "hsplit"
// splits along x (a vertical bar, a mullion). `thickness` is th, the bar's half-width, as a
// fraction of the region's extent along the split axis; `ratio` is a, also a fraction.
// Leaves have rule "leaf" and no children.
struct SplitNode {
  std::string rule = "leaf";  // "leaf" | "vsplit" | "hsplit"
  double ratio = 0.5;
  double thickness = 0.0;
  std::vector<SplitNode> children;  // two for a split

  int leafCount() const;
  nlohmann::json toJson() const;
};

// Splits `region` by the grammar: appends leaf rectangles to `leaves` and bar rectangles to
// `bars` (each split's dividing strip).
void applyGrammar(const SplitNode& node, const cv::Rect2d& region, std::vector<cv::Rect2d>& leaves,
                  std::vector<cv::Rect2d>& bars);

struct FacadeOptions {
  int rows = 4;                      // floors with windows
  int cols = 5;                      // windows per floor
  double pixels_per_metre = 30.0;    // texture resolution
  double floor_height = 3.2;         // metres
  double column_spacing = 2.8;       // metres, window centre to centre
  double window_width = 1.3;         // metres, mean (varies per floor by window_variation)
  double window_height = 1.75;       // metres, mean
  double window_variation = 0.08;    // relative per-floor size variation
  double position_jitter = 0.02;     // metres, per-window position noise (near-regularity)
  double side_margin = 1.6;          // metres of wall left and right of the window grid
  double extra_left = 0.0;           // metres of plain wall added beyond the left margin
  double extra_right = 0.0;          // ... and beyond the right margin (wide views)
  double ground_floor_height = 4.0;  // metres, band with the door (not part of the lattice)
  double sky_height = 1.5;           // metres of sky above the roof edge
  double pavement_height = 0.6;      // metres of pavement below the facade
  std::string wall = "auto";         // "brick" | "plaster" | "auto" (chosen by the seed)
  std::uint64_t seed = 1;
  void Check() const;
};

struct FacadeWindow {
  int row = 0;        // 0 = top floor
  int col = 0;        // 0 = leftmost
  cv::Rect2d rect;    // outer frame, texture pixels
  cv::Rect2d glass;   // inside the frame (where the grammar applies), texture pixels
};

struct FacadeTexture {
  cv::Mat image;        // CV_32FC3 BGR, 0..255, band-limited
  cv::Mat wall_mask;    // CV_8U: 255 on the wall surface (not windows, door, sky, pavement)
  std::vector<FacadeWindow> windows;  // row-major: index = row * cols + col
  int rows = 0;
  int cols = 0;
  SplitNode grammar;    // interior of every window
  cv::Rect2d building;  // facade surface (roof edge to ground), texture pixels
  double pixels_per_metre = 0.0;
  std::string wall_style;  // "brick" | "plaster"
  // Brick walls: brick pitch (width, length incl. mortar) and course pitch (height), texture
  // pixels; the truth of §5.2's 2w and h. Zero for plaster.
  cv::Size2d brick_module;
  cv::Size size() const { return image.size(); }
};

// Size of the texture in metres for these options (deterministic, no randomness).
cv::Size2d facadeSizeMetres(const FacadeOptions& options);

// Generates the texture. Deterministic for options.seed.
FacadeTexture generateFacade(const FacadeOptions& options);

}  // namespace fl::synth
