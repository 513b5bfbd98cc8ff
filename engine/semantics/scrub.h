#pragma once
// Foreground removal from one rectified facade image (thesis §6.4). The image is cut into tiles
// aligned with the window lattice (one tile per lattice cell, centred on the cell's window
// column/row, size = the median t-vectors), so that corresponding pixels of all tiles should show
// the same wall/window texture. Pixels that disagree with the other tiles are MAD outliers
// (per-position median across tiles, deviation summed over channels as the thesis' footnote);
// they are filled by one of four methods:
//   ppca      probabilistic PCA fitted by EM with the outliers as missing data (default). Tiles
//             with more than `replace_fraction` outliers are sampled de novo from the basis;
//             fractional tiles (cut by the image border) are handled as missing data too.
//   pca       standard PCA (`bases` components) of the full tiles, outliers included.
//   rpca      robust PCA with a Geman-McClure M-estimator (De la Torre & Black), MAD as the
//             initial scale, IRLS on the full tiles.
//   exemplar  within-tile exemplar inpainting, then whole-tile replacement of tiles with at
//             least `replace_fraction` outliers by a random nearby good tile (image-quilting-like).
// Every method replaces only the outlier pixels (and whole tiles marked for replacement); seams
// are blended by feathering the replacement mask.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::semantics {

enum class ScrubMethod { Ppca, Pca, Rpca, Exemplar };
ScrubMethod scrubMethodFromString(const std::string& s);  // OptionError("method") if unknown
std::string toString(ScrubMethod m);

struct ScrubOptions {
  ScrubMethod method = ScrubMethod::Ppca;  // §6.4: PPCA is the method of choice
  int bases = 8;                           // §6.4: 8-base PCA/PPCA (16 in Fig. 6.8)
  // A tile pixel is a MAD outlier when its deviation from the per-position median exceeds
  // mad_scale * max(MAD at that position, median MAD over positions). See scrub.cpp for why the
  // thesis' "50% outliers" threshold is applied to the positions' spread (mad_quantile).
  double mad_scale = 3.0;
  double mad_quantile = 0.5;      // §6.4: the spread floor is the 50% quantile of the MAD map
  double mad_smooth = 1.5;        // px: Gaussian sigma of the copy the deviations are measured on
  double replace_fraction = 0.25; // §6.4: tiles with >= 25% outliers are replaced / sampled
  int dilate_outliers = 1;        // px: grow the outlier mask (foreground edges are soft)
  int margin_tiles = 0;           // tiles beyond the lattice's cells (fractional at the border)
  int iterations = 40;            // EM iterations (PPCA) / IRLS iterations (RPCA)
  int patch = 7;                  // exemplar patch side (odd)
  double blend_sigma = 1.5;       // px: seam feathering
  std::uint64_t seed = 1;         // de-novo samples (PPCA), tile choice (exemplar)
  void Check() const;
};

struct TileGrid {
  cv::Size tile;                 // tile size, px
  std::vector<cv::Rect> rects;   // image coordinates (may extend beyond the image)
  std::vector<int> rows, cols;   // cell indices
};

// Tiles for the lattice cells spanned by `windows` (rectified image, boxes), plus `margin` cells
// around them, clipped to at least partly inside the image.
TileGrid tileGrid(const std::vector<cv::Rect2d>& windows, cv::Size image_size, int margin);

struct ScrubResult {
  cv::Mat clean;     // CV_8UC3
  cv::Mat outliers;  // CV_8U 255 = MAD outlier pixel (inside the tiled area)
  cv::Mat replaced;  // CV_8U 255 = pixel of a tile replaced / sampled whole
  cv::Mat tiled;     // CV_8U 255 = pixel covered by a tile
  TileGrid grid;
  int full_tiles = 0, fractional_tiles = 0, replaced_tiles = 0;
  double outlier_fraction = 0;  // of the tiled pixels
  int bases = 0;                // components actually used
  double ppca_noise = 0;        // PPCA: fitted isotropic noise variance sigma^2 (grey levels^2)
  int iterations = 0;
};

// `image` CV_8UC3 (or CV_8UC1), rectified; `windows` >= 2 boxes of the lattice (InputError
// "lattice" otherwise). Throws Cancelled through ctx.
ScrubResult scrubFacade(const cv::Mat& image, const std::vector<cv::Rect2d>& windows,
                        const ScrubOptions& options, const JobContext& ctx = JobContext());

// Beyond §6.4, for a facade without a lattice: square tiles, `tiles_across` per row, over
// `area` (the facade extent), whole tiles only. A plain wall repeats at any period, so the
// tile statistics still tell foreground from wall there (not on a wall with unfound windows).
TileGrid wallTileGrid(const cv::Rect& area, cv::Size image_size, int tiles_across);

// Scrubbing on a given tile grid (scrubFacade = tileGrid + scrubTiles). InputError "lattice"
// when the grid has fewer than 3 tiles inside the image.
ScrubResult scrubTiles(const cv::Mat& image, const TileGrid& grid, const ScrubOptions& options,
                       const JobContext& ctx = JobContext());

}  // namespace fl::semantics
