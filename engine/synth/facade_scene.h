#pragma once
// One photograph of a facade with ground truth (thesis ch. 5-6 inputs): the procedural facade
// (facade.h) seen by a pinhole camera rotated by `perspective_deg` about the vertical axis
// (the camera orbits the facade centre, so 0 is fronto-parallel), optionally with trees, lamp
// poles, signs and cars standing on their own planes in front of the wall.
//
// Truth: window quads in image coordinates (corners TL, BL, BR, TR; row 0 = top floor), the
// lattice's right/up neighbour edges by window index (index = row * cols + col), the shared
// window-interior split grammar (§6.2), the wall and occluder masks, and the rectifying
// homography image -> fronto-parallel facade (texture pixels, `rectified_size`,
// `pixels_per_metre`), under which every window quad is an axis-aligned rectangle.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"
#include "engine/synth/facade.h"

namespace fl::synth {

struct FacadeSceneOptions {
  int width = 800;
  int height = 600;
  int rows = 4;
  int cols = 5;
  double perspective_deg = 0.0;  // rotation about the vertical axis, [-45, 45]
  int occluders = 0;             // kinds cycle tree, pole, sign, car
  double noise_sigma = 1.5;      // grey levels
  std::uint64_t seed = 1;
  void Check() const;
};

struct WindowQuad {
  int index = 0;
  int row = 0;  // 0 = top floor
  int col = 0;  // 0 = leftmost
  std::array<cv::Point2d, 4> corners;  // image coordinates: TL, BL, BR, TR
  cv::Rect2d rectified;                // outer frame in rectified (texture) coordinates
  double occluded_fraction = 0.0;      // share of the quad's pixels under the occluder mask
};

struct FacadeScene {
  cv::Mat image;          // CV_8UC3
  cv::Mat wall_mask;      // CV_8U: 255 on the plain wall surface (occluders ignored)
  cv::Mat occluder_mask;  // CV_8U: 255 where an occluder covers the pixel (alpha >= 0.5)
  std::vector<WindowQuad> windows;
  int rows = 0;
  int cols = 0;
  std::vector<std::pair<int, int>> right_edges;  // (i, j): j is the right neighbour of i
  std::vector<std::pair<int, int>> up_edges;     // (i, j): j is the upper neighbour of i
  SplitNode grammar;
  geometry::Homography rectify;  // image -> rectified facade (texture pixels)
  cv::Size rectified_size;
  double pixels_per_metre = 0.0;
  std::string wall_style;
  cv::Size2d brick_module;  // brick walls: brick and course pitch, rectified (texture) pixels; 0 for plaster
  std::vector<std::string> occluder_kinds;
};

FacadeScene generateFacadeScene(const FacadeSceneOptions& options,
                                const JobContext& ctx = JobContext());

// truth.json: {"image_size", "rows", "cols", "windows": [{"index","row","col",
//   "corners": [[x,y] TL, BL, BR, TR], "rectified": [x,y,w,h], "occluded_fraction"}],
//   "edges": {"right": [[i,j]...], "up": [[i,j]...]}, "grammar": {...},
//   "rectifying_homography": [9, row-major, image -> rectified], "rectified_size",
//   "pixels_per_metre", "wall_style", "brick_module": {"brick_pitch", "course_pitch"} (brick
//   walls, rectified pixels), "occluders": [...], "masks": {...}}
nlohmann::json facadeTruthJson(const FacadeScene& scene);

// Writes image.png, truth.json, wall_mask.png, occluder_mask.png into `dir` (must exist).
void writeFacadeScene(const FacadeScene& scene, const std::filesystem::path& dir);

}  // namespace fl::synth
