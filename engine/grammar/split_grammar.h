#pragma once
// Split grammar of window interiors (thesis §6.2): G = (V_N, V_T, R, S). Symbols are regions
// (x, y, w, h) and operators; every production has the form r : op[ratio, thickness] -> r1, r2.
// Convention of §6.2 (as engine/synth/facade.h): "vsplit" splits along the vertical coordinate
// at h_split = ratio * h, children (x, y, w, h_split - th) and (x, y + h_split + th, w,
// h - h_split - th); "hsplit" is the same along x. `thickness` (th, the half-width of the
// dividing bar) and `ratio` are fractions of the region's extent along the split axis. The
// start symbol S is a window of the lattice (rectified); a derivation is the list of
// productions applied in order; the parse tree encodes it.
//
// Region paths name nodes of the tree: "0" is S, "0/0" and "0/1" its two children, and so on.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace fl::grammar {

enum class SplitOp { HSplit, VSplit };
std::string toString(SplitOp op);                  // "hsplit" | "vsplit"
SplitOp splitOpFromString(const std::string& s, const std::string& where);  // throws InputError

// One production r : op[ratio, thickness] -> r/0, r/1.
struct Production {
  std::string region = "0";
  SplitOp op = SplitOp::VSplit;
  double ratio = 0.5;
  double thickness = 0.0;
  nlohmann::json toJson() const;
  static Production fromJson(const nlohmann::json& j, const std::string& where);
};

// A node of the parse tree. Leaves (terminals) have no children.
struct ParseNode {
  std::string path = "0";
  bool leaf = true;
  SplitOp op = SplitOp::VSplit;
  double ratio = 0.5;
  double thickness = 0.0;
  std::vector<ParseNode> children;  // two for a split

  int leafCount() const;
  // Nested JSON: {"region", "rule": "leaf"|"hsplit"|"vsplit", "ratio", "thickness", "children"}.
  nlohmann::json toJson() const;
  static ParseNode fromJson(const nlohmann::json& j, const std::string& where);
};

// Builds the tree of a derivation. Throws InputError if a production names a region that does
// not exist (yet) or is already split.
ParseNode treeFromDerivation(const std::vector<Production>& derivation);
// The derivation of a tree: productions in breadth-first order (parents before children).
std::vector<Production> derivationOf(const ParseNode& tree);

// Child rectangles of one split of `r` (§6.2 semantic rules).
void splitRegion(const cv::Rect2d& r, SplitOp op, double ratio, double thickness, cv::Rect2d& first,
                 cv::Rect2d& second);
// The tree applied to `region`: leaves (terminals) and bars (the dividing strips, one per split,
// with the split's path in `barPaths`), in depth-first order.
void applyTree(const ParseNode& tree, const cv::Rect2d& region, std::vector<cv::Rect2d>& leaves,
               std::vector<cv::Rect2d>& bars, std::vector<std::string>* barPaths = nullptr,
               std::vector<std::string>* leafPaths = nullptr);

}  // namespace fl::grammar
