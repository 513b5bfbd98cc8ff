#pragma once
// Building footprints with a uniform-grid spatial index over their edges: ray casting for line
// of sight (§3.1.2: neighbours occlude), segment visibility for the roadmap (§3.1.4) and
// point-in-building tests.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/geometry/polygon.h"
#include "engine/io/geojson.h"

namespace fl::aerial {

struct Building {
  std::string id;
  geometry::Polygon footprint;  // counter-clockwise (y up, metres), open ring
  double height = 0.0;      // facade height h_B in metres
};

struct RayHit {
  int building = -1;  // index into Scene::buildings, -1 if nothing within range
  int edge = -1;      // edge i joins points[i] and points[i+1]
  double distance = 0.0;
  double edgeParam = 0.0;  // in [0,1] along the edge
  cv::Point2d point;
  cv::Point2d normal;  // outward unit normal of the edge
};

class Scene {
 public:
  Scene() = default;
  // Footprints must be simple (validated by the caller or buildingsFromFeatures); polygons are
  // reoriented counter-clockwise. `cell` is the grid cell size in metres.
  explicit Scene(std::vector<Building> buildings, double cell = 4.0);

  const std::vector<Building>& buildings() const { return buildings_; }
  int indexOf(const std::string& id) const;  // -1 if absent

  // Nearest edge hit by the ray from `origin` along unit `dir`, up to `maxDist`.
  RayHit castRay(const cv::Point2d& origin, const cv::Point2d& dir, double maxDist) const;
  // True if the open segment a–b crosses or touches any building edge, or runs inside one.
  bool segmentBlocked(const cv::Point2d& a, const cv::Point2d& b) const;
  // Index of the building containing p, or -1.
  int buildingAt(const cv::Point2d& p) const;
  // Distance from p to the nearest edge of building `b`.
  double distanceToBuilding(const cv::Point2d& p, int b) const;
  cv::Rect2d bounds() const { return bounds_; }
  cv::Rect2d buildingBounds(int b) const { return boxes_[static_cast<std::size_t>(b)]; }

 private:
  struct EdgeRef {
    int building;
    int edge;
  };
  // Calls f(edgeIndices, tExit) for the grid cells the segment a–b passes, in order; tExit is
  // the segment parameter where it leaves the cell. Stops when f returns true.
  template <class F>
  void visitCells(const cv::Point2d& a, const cv::Point2d& b, F&& f) const;

  std::vector<Building> buildings_;
  std::vector<cv::Rect2d> boxes_;
  std::vector<EdgeRef> edges_;
  std::vector<std::vector<int>> cells_;  // edge indices per grid cell
  cv::Rect2d bounds_;
  double cell_ = 4.0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> empty_;
};

// Buildings from GeoJSON footprints: each polygon of each feature is a building (id "ID" or
// "ID#k" for MultiPolygons). Height from properties.height, else `defaultHeight`. Errors name
// the file and feature: empty footprint, self-intersecting footprint, missing height when no
// default, duplicate ids.
std::vector<Building> buildingsFromFeatures(const io::FeatureCollection& fc,
                                            const std::string& where, double defaultHeight);

}  // namespace fl::aerial
