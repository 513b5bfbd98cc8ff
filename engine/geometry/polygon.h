#pragma once
// Simple polygons in the plane (footprints in metres, image regions in pixels).
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace fl::geometry {

struct Polygon {
  std::vector<cv::Point2d> points;  // open ring (first point not repeated)
};

// Signed area (positive when counter-clockwise in a y-up frame).
double signedArea(const Polygon& poly);
double perimeter(const Polygon& poly);
// Even–odd point-in-polygon test.
bool contains(const Polygon& poly, const cv::Point2d& p);
// True if no two non-adjacent edges intersect and no edge is degenerate.
bool isSimple(const Polygon& poly);
// Segment–segment proper or touching intersection.
bool segmentsIntersect(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& c,
                       const cv::Point2d& d);
// Removes a repeated closing point and consecutive duplicates.
Polygon cleaned(const Polygon& poly);

}  // namespace fl::geometry
