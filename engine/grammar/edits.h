#pragma once
// A window-interior parse (thesis §6.2) with a user's locks, and the edits on it. The editor's
// split tool holds one of these; each hand edit ("move this split", "add a split to this pane",
// "this pane must not split") is a pure function here that returns the edited copy, and the
// editor's undo command only stores the before and after values. The locks are the parser's
// own ParseConstraints (fixed productions, no-split leaves), so a re-parse keeps what the user
// did. Plain values, no Qt.
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/grammar/parser.h"
#include "engine/grammar/split_grammar.h"

namespace fl::grammar {

using Quad = std::array<cv::Point2d, 4>;  // TL, BL, BR, TR (image coordinates)

// The windows the parse was run on, the MAP tree, the per-rule spreads and the user's locks.
struct EditableParse {
  std::vector<Quad> quads;
  ParseNode tree;
  std::vector<RuleSpread> spreads;
  ParseConstraints constraints;  // fixed splits, no-split leaves
  cv::Size window_size;
  double log_likelihood = 0.0;
  int partitions = 0, iterations = 0, accepted = 0;

  bool empty() const { return quads.empty(); }
  const RuleSpread* spread(const std::string& path) const;
  bool isFixed(const std::string& path) const;
  bool isNoSplitLeaf(const std::string& path) const;

  static EditableParse fromResult(const ParseResult& r, std::vector<Quad> quads, ParseConstraints constraints,
                                  int partitions);
  // grammar.json (toJson(ParseResult, quads)) with the constraints.
  nlohmann::json exportJson() const;
  // Project form; fromJson throws fl::InputError naming `where`.
  nlohmann::json toJson() const;
  static EditableParse fromJson(const nlohmann::json& j, const std::string& where);
};

// A split of the tree in window-unit coordinates ([0,1]^2): its region and dividing bar.
struct SplitGeometry {
  std::string path;
  SplitOp op;
  cv::Rect2d region, bar;
  double ratio, thickness;
};
struct LeafGeometry {
  std::string path;
  cv::Rect2d rect;
};
void treeGeometry(const ParseNode& tree, std::vector<SplitGeometry>& splits, std::vector<LeafGeometry>& leaves);
// The node at `path` ("0", "0/1", ...), nullptr if the tree has none.
const ParseNode* findNode(const ParseNode& tree, const std::string& path);

// Moves split `path` to `ratio` and locks it (and the splits it lies in) as fixed productions.
EditableParse withSplitMoved(EditableParse g, const std::string& path, double ratio);
// Sets the bar half-width of split `path` (fraction of the region's extent) and locks it likewise.
EditableParse withSplitThickness(EditableParse g, const std::string& path, double thickness);
// Toggles the "must not split" lock of leaf `path`.
EditableParse withLeafLockToggled(EditableParse g, const std::string& path);
// Unlocks split `path` (removes its fixed production).
EditableParse withSplitUnlocked(EditableParse g, const std::string& path);
// Splits leaf `path` by `op` at `ratio` (window units within the leaf, clamped so both panes
// stay non-empty) with the median bar thickness of the tree's splits; the new split and the
// splits it lies in are locked, so a re-parse keeps it; p_w (partitions) grows by one.
// Unchanged if `path` is not a leaf.
EditableParse withSplitAdded(EditableParse g, const std::string& path, SplitOp op, double ratio);
// Removes split `path` and everything below it (its region becomes one leaf, unlocked); the
// locks below it go; p_w shrinks accordingly. Unchanged if `path` is not a split, or if the
// tree would be left with fewer than 2 panes (p_w >= 2, §6.2).
EditableParse withSplitRemoved(EditableParse g, const std::string& path);

}  // namespace fl::grammar
