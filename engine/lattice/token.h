#pragma once
// Tokens: the candidate texels a tokenizer extracts from an image (thesis §5.3.1, §5.4). Each
// token becomes a node of the lattice MRF (§5.3.2).
#include <array>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace fl::lattice {

// What produced the tokens; decides the texture-specific pair term B (§5.3.2, §5.4):
// quads (rectangles, edited/added quads) use B = B_col·B_CR·B_DH·B_ovl·B_XC, points (dots,
// MSER, NCC peaks) use B = 1.
enum class TokenKind { Quad, Point };

struct Token {
  // Corners in image coordinates, in the thesis's order p0..p3 (anti-clockwise on screen):
  // top-left, bottom-left, bottom-right, top-right. p0p3 is the top side, p1p2 the bottom.
  std::array<cv::Point2d, 4> quad;
  cv::Point2d center;   // centroid (for quads: mean of the corners)
  double score = 1.0;   // boundary strength in [0, 1]: mean normal gradient on the boundary / 255
  // Edge alignment in [0, 1]: the weakest side's mean normal gradient / 255 (a window is bounded
  // by edges on all four sides; a quad spanning two windows is not), for rectangle tokens times
  // the edge coverage (RectangleTokenizerOptions::coverage_alignment). Ranks lattices (§5.5).
  double alignment = 1.0;
  // Edge coverage in [0, 1]: the smallest fraction of a side lying on an image edge (rectangle
  // tokenizer, RectangleTokenizerOptions::coverage_threshold; 1 when not measured).
  double coverage = 1.0;
};

// Axis-aligned quad from a rectangle (x, y, w, h), corners in the order above.
Token tokenFromRect(const cv::Rect2d& r, double score = 1.0);
// Token from any 4 corners: reorders them into TL, BL, BR, TR and sets the centre.
Token tokenFromCorners(const std::array<cv::Point2d, 4>& corners, double score = 1.0);
// Width (mean of top and bottom sides) and height (mean of left and right sides).
double tokenWidth(const Token& t);
double tokenHeight(const Token& t);

}  // namespace fl::lattice
