#pragma once
// Synthetic facade video with ground truth (thesis ch. 4): a pinhole camera translating
// roughly parallel to a planar facade (small rotation and position jitter, a constant slight
// yaw and upward pitch for some perspective, a few % exposure gain change per frame and per
// channel, mild sensor noise), with occluders (trees, poles, a car, a sign) on planes at their
// own depths between camera and facade. Every plane is rendered through its exact
// ray/plane homography with bilinear sampling and composited back to front, so parallax is
// right: near occluders sweep across the stabilised facade (minority-occluded timelines), the
// car close to the wall hides its middle in most or all frames (majority / unanimous, §4.1.2
// Fig. 4.9), a sign on the wall hides the same spot in every frame.
//
// Mosaic coordinates are the reference frame's image coordinates shifted by `offset` so that
// every frame's footprint fits: H_frame->mosaic = T(offset) * H_frame->ref, with the facade
// plane's homographies; ref = ceil(N/2) - 1 (0-based; §4.1.1 uses 1-based ceil(N/2)).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/geometry/homography.h"

namespace fl::synth {

struct SequenceOptions {
  int frames = 18;          // N (Building A has 18 frames, §4.1.1 Fig. 4.3)
  int width = 360;
  int height = 240;
  int occluders = 4;        // kinds cycle tree, van, sign, pole, tree, car, pole, sign
  int rows = 3;             // floors with windows (plus the ground floor band)
  double gain_jitter = 0.04;   // per-frame exposure gain in [1 - j, 1 + j] (§4.3 gain model)
  double noise_sigma = 1.0;    // sensor noise, grey levels
  std::uint64_t seed = 1;
  void Check() const;
};

struct SequenceOccluder {
  std::string kind;     // "tree" | "pole" | "car" | "van" | "sign"
  double depth = 0.0;   // metres from the camera path (the facade is at facade_depth)
  cv::Point2d origin;   // plane point (metres) of the sprite's top-left texel
  double width_m = 0.0;
  double height_m = 0.0;
};

struct SequenceFrame {
  std::string name;              // frame_000.png
  cv::Mat image;                 // CV_8UC3
  cv::Mat occluder_mask;         // CV_8U, 255 where an occluder covers the pixel (alpha >= 0.5)
  geometry::Homography to_mosaic;    // frame -> mosaic (facade plane)
  cv::Vec3d gain;                // per-channel (BGR) exposure gain applied to this frame
};

// Fractions of the imaged mosaic pixels (coverage > 0) per timeline category (§4.1.2 Fig. 4.9):
// hidden in no frame, in fewer than half, in at least half but not all, in all frames.
struct OcclusionStats {
  double clean = 0.0;
  double minority = 0.0;
  double majority = 0.0;
  double unanimous = 0.0;
};

struct SyntheticSequence {
  std::vector<SequenceFrame> frames;
  int reference = 0;             // 0-based
  cv::Size mosaic_size;
  cv::Point2d offset;            // mosaic = reference-frame coordinates + offset
  cv::Mat facade;                // CV_8UC3 clean facade in mosaic coords, black outside frames
  cv::Mat occlusion_count;       // CV_8U: frames that saw the facade at the mosaic pixel
  cv::Mat coverage;              // CV_8U: frames that imaged the mosaic pixel at all
  std::vector<SequenceOccluder> occluders;
  double facade_depth = 0.0;     // metres
  OcclusionStats stats;
};

// Generates the sequence. Deterministic for options.seed. Progress and cancellation via ctx.
SyntheticSequence generateSequence(const SequenceOptions& options,
                                   const JobContext& ctx = JobContext());

// Writes frames/frame_NNN.png, truth/facade.png, truth/homographies.json,
// truth/occlusion_count.png, truth/coverage.png, truth/frame_masks/frame_NNN.png into `dir`
// (which must exist; the CLI passes a StagedDirectory's temp path).
void writeSequence(const SyntheticSequence& seq, const std::filesystem::path& dir);

// The contents of truth/homographies.json:
// {"reference": r, "mosaic_size": [w,h], "offset": [tx,ty], "facade_depth": D,
//  "frames": [{"name": "frame_000.png", "H": [9 numbers, frame->mosaic, row-major],
//              "gain": [b,g,r]}...], "occluders": [...], "occlusion": {...}}
nlohmann::json sequenceTruthJson(const SyntheticSequence& seq);

// Per mosaic pixel counts recomputed from frame masks and homographies (used by the generator
// and by tests to check consistency): coverage = frames whose image contains the pixel,
// visible = of those, frames whose occluder mask is 0 there (nearest-neighbour lookup).
void countVisibility(const std::vector<SequenceFrame>& frames, cv::Size frameSize,
                     cv::Size mosaicSize, cv::Mat& coverage, cv::Mat& visible);

}  // namespace fl::synth
