#pragma once
// A building model for the thesis's end product (§1.1, §2.1): a footprint polygon (metres)
// extruded to its height, one planar facade per footprint edge, a flat roof and a floor, as a
// closed (watertight) triangle mesh; clean facade texture maps tied to facades by index.
#include <array>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/geometry/polygon.h"

namespace fl::model {

// One facade: the footprint edge a -> b (counter-clockwise footprint, so the outside is on the
// right), width = |b - a|, from z = 0 to z = height.
struct Facade {
  cv::Point2d a, b;
  double width = 0.0;
  cv::Point3d normal;  // outward, horizontal, unit
};

// A clean texture map tied to a facade. `corners` are the facade's corners on the texture, in
// pixels, in the order top-left, top-right, bottom-right, bottom-left as seen from outside
// (top-left = upper end of edge start a). Empty corners = the full image.
struct FacadeTexture {
  cv::Mat image;  // 8-bit BGR
  std::vector<cv::Point2d> corners;
  std::string name;  // file stem used on export (e.g. "facade_3")
};

// Triangle: 3 position indices (into vertices) and 3 texture-coordinate indices (into uvs).
struct Triangle {
  std::array<int, 3> v{};
  std::array<int, 3> t{};
  int group = 0;  // facade index, or roofGroup() / floorGroup()
};

struct BuildingModel {
  std::string id;
  double height = 0.0;
  geometry::Polygon footprint;       // counter-clockwise, cleaned, local metres (origin subtracted)
  cv::Point2d origin;            // subtracted from the input coordinates (footprint bbox centre)
  std::vector<Facade> facades;   // facade i = edge i -> i+1
  std::vector<cv::Point3d> vertices;  // n bottom ring, then n top ring: shared, so closed
  std::vector<cv::Point2d> uvs;       // OBJ convention: (0,0) bottom-left of the image
  std::vector<Triangle> triangles;
  // Textures per facade index; each is already rectified (the facade's corners are the
  // image's corners when the user's 4 corners were not an axis-aligned rectangle).
  std::map<int, FacadeTexture> textures;

  int roofGroup() const { return static_cast<int>(facades.size()); }
  int floorGroup() const { return static_cast<int>(facades.size()) + 1; }
};

struct ExtrudeOptions {
  bool subtract_origin = true;  // centre the model (projected coordinates are ~1e5..1e6 m)
};

// Extrudes `footprint` to `height` metres. Clockwise footprints are reversed (facade indices
// then follow the reversed order, reported by the returned model). Throws InputError(where, ...)
// for < 3 points, a non-simple polygon, zero area or a non-positive/non-finite height.
BuildingModel extrudeFootprint(const geometry::Polygon& footprint, double height,
                               const std::string& where, const ExtrudeOptions& options = {});

// Ear-clipping triangulation of a simple counter-clockwise polygon: n-2 triangles of point
// indices, each counter-clockwise. Collinear points are handled (zero-area ears are clipped
// last). Throws InputError if the polygon is not simple.
std::vector<std::array<int, 3>> triangulate(const geometry::Polygon& ccw, const std::string& where);

// Ties `texture` to facade `facade` and sets that facade's texture coordinates. With 4
// corners that form an axis-aligned rectangle, the UVs pick that rectangle out of the image;
// with a general quadrilateral, the image is rectified (perspective warp of the quadrilateral
// to a rectangle with the facade's aspect ratio, ≤ max_side px) and the UVs span [0,1]^2.
// Throws InputError for a bad facade index, an empty image, corners outside the image or a
// degenerate quadrilateral.
void assignTexture(BuildingModel& model, int facade, FacadeTexture texture, int max_side = 4096);

// Texture coordinates of facade `facade`'s 4 corners (bottom-left, bottom-right, top-right,
// top-left as seen from outside), as stored on its triangles.
std::array<cv::Point2d, 4> facadeUvs(const BuildingModel& model, int facade);

// Mesh checks (used by tests and the CLI report).
struct MeshStats {
  int vertices = 0;
  int triangles = 0;
  int boundary_edges = 0;     // edges used by exactly one triangle
  int nonmanifold_edges = 0;  // edges used by more than two triangles
  int misoriented_edges = 0;  // edges traversed twice in the same direction
  double volume = 0.0;        // signed volume (positive = outward normals)
  bool watertight() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0;
  }
};
MeshStats meshStats(const BuildingModel& model);
cv::Point3d triangleNormal(const BuildingModel& model, const Triangle& tri);  // unit

}  // namespace fl::model
