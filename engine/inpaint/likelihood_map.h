#pragma once
// The building likelihood as images (thesis §4.2, eq. 4.1, Fig. 4.11): for every mosaic
// position p, the timeline patch Stage 1 would pick there, Ψ*_p = argmax_t B(Ψ^t_p) with
// B = p_motion · p_app, and its B, p_app and p_motion. The editor shows them as layers next to
// the median, MAD and Ω ("green building / red foreground" of Fig. 4.11).
#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/inpaint/appearance.h"
#include "engine/inpaint/timeline_frames.h"

namespace fl::inpaint {

struct LikelihoodMapOptions {
  // Patch centres evaluated at most (a regular grid of stride >= 1 over the imaged mosaic;
  // each centre's values fill its grid cell). The classifier is the cost: ~10 µs a patch.
  int max_centres = 20000;
  void Check() const;
};

struct LikelihoodMaps {
  // CV_32F, mosaic size. -1 where no whole timeline patch lies there (not imaged or at the
  // footprint's edge).
  cv::Mat building;  // B(Ψ*_p) = max_t p_motion(Ψ^t_p) p_app(Ψ^t_p)
  cv::Mat app;       // p_app(Ψ*_p)
  cv::Mat motion;    // p_motion(Ψ*_p)
  cv::Mat frame;     // CV_32S argmax t (-1 none)
  int stride = 1;
  int centres = 0;
  int evaluations = 0;  // classifier evaluations (branch and bound, see the .cpp)
  bool empty() const { return building.empty(); }
};

// Exact argmax over t (no T_motion / T_app gate: the raw likelihoods). Honours cancellation.
LikelihoodMaps likelihoodMaps(const TimelineFrames& tf, const AppearanceModel& appearance,
                              const LikelihoodMapOptions& options, const JobContext& ctx);

// CV_8UC3 display of a [0, 1] likelihood: red (0, foreground) through yellow to green (1,
// building), as in Fig. 4.11; black where the value is < 0 (no patch).
cv::Mat likelihoodVisualization(const cv::Mat& p);

}  // namespace fl::inpaint
