#pragma once
// Shared by lattice.cpp, lattice_residual.cpp and lattice_like.cpp (not installed, not part of
// the engine's API).
#include <array>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/lattice/lattice.h"

namespace fl::lattice::detail {

// The axis-aligned bounding box of a quad.
cv::Rect2d quadBox(const std::array<cv::Point2d, 4>& q);

// A window box that covers more than a fifth of the smaller of itself and an already accepted
// box is the same window seen twice (residual lattices and row attachment must not repeat one).
bool overlapsAny(const cv::Rect2d& b, const std::vector<cv::Rect2d>& taken);

// The row attachment (LatticeOptions::attach_min_heat): hot tokens outside every lattice that sit
// on a lattice's row or column join it, each with a link to a neighbour of that row/column
// (lattice_residual.cpp); res.edges, lattices, windows and detections are updated together.
void attachToRows(LatticeResult& res, const LatticeOptions& options);

// After the first solve of the learned tokens: residual rounds (LatticeOptions::residual_rounds)
// then the row attachment (attach_min_heat). `image` and the tokens are in work coordinates.
void solveResiduals(LatticeResult& res, TokenKind kind, const cv::Mat& image, const LatticeOptions& options,
                    const JobContext& ctx);

// The installed window model (findWindowModel), loaded once per process; null when there is
// none or it cannot be read.
std::shared_ptr<const WindowModel> installedWindowModel();

// Mean heat in the patch shrunk by `shrink` around its centre (WindowHeatmap::windowness).
double patchHeat(const WindowHeatmap& heat, const cv::Rect2d& patch, double shrink);

// The tokens of "windows like this one" (LatticeOptions::like_default_model): the drawn window
// (ncc.patch), the model's hypotheses of its size, the patch's NCC peaks; one per place.
std::vector<Token> likeTokens(const cv::Mat& image, const NccTokenizerOptions& ncc, const WindowHeatmap& heat,
                              const LatticeOptions& options, const JobContext& ctx);

// LatticeOptions::bootstrap_rounds, one round: the NCC peaks of the best lattice's best window
// join the tokens and everything is solved again; `res` is replaced when that finds more
// windows. Returns whether it was.
bool bootstrapLike(LatticeResult& res, const cv::Mat& image, const LatticeOptions& options, const JobContext& ctx);

}  // namespace fl::lattice::detail
