#pragma once
// Synthetic near-regular textures (thesis §5.5.2, Figs. 5.28-5.29): dark dots (texels) on a
// 2-D lattice, rigidly placed (an affine lattice: rotation, shear, anisotropy) or smoothly
// deformed (a low-frequency displacement field), with missing texels, distractor blobs off the
// lattice and pixel noise. Thresholding + connected components recovers every present texel
// (the "perfect initialization" of §5.5.2), so grouping can be tested in isolation.
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"

namespace fl::synth {

struct NrtOptions {
  int width = 400;
  int height = 400;
  int rows = 8;
  int cols = 8;
  std::string deform = "smooth";  // "rigid" | "smooth"
  int distractors = 0;            // blobs off the lattice
  int missing = 0;                // lattice texels left out
  double noise_sigma = 0.0;       // grey levels
  std::uint64_t seed = 1;
  void Check() const;
};

struct NrtNode {
  int id = 0;  // index in NrtScene::nodes
  int row = 0, col = 0;
  cv::Point2d position;  // image coordinates of the texel centre
};

struct NrtScene {
  cv::Mat image;  // CV_8U grey (dark texels on a light background)
  int rows = 0, cols = 0;
  std::vector<NrtNode> nodes;                      // present texels, row-major
  std::vector<NrtNode> missing;                    // where the missing texels would be (id -1)
  std::vector<std::pair<int, int>> right_edges;    // node ids (i, j): j is right of i
  std::vector<std::pair<int, int>> up_edges;       // node ids (i, j): j is above i (row - 1)
  std::vector<cv::Point2d> distractors;            // blob centres
  std::vector<double> distractor_radii;
  double texel_radius = 0.0;                       // pixels
  cv::Vec2d t1, t2;                                // mean right / down lattice vectors (pixels)
  std::string deform;
};

NrtScene generateNrt(const NrtOptions& options, const JobContext& ctx = JobContext());

// truth.json: {"rows", "cols", "deform", "texel_radius", "t1", "t2", "nodes": [{"id", "row",
//  "col", "x", "y"}], "edges": {"right": [[i, j]], "up": [[i, j]]}, "missing": [{"row","col",
//  "x","y"}], "distractors": [{"x","y","r"}]}
nlohmann::json nrtTruthJson(const NrtScene& scene);
// Writes image.png and truth.json into `dir` (must exist).
void writeNrt(const NrtScene& scene, const std::filesystem::path& dir);

}  // namespace fl::synth
