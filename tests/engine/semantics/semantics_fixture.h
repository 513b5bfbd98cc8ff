#pragma once
// Synthetic facades with occluders and an occluder-free truth for the semantics tests.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "engine/core/image_metrics.h"
#include "engine/core/rng.h"
#include "engine/semantics/completion.h"
#include "engine/synth/facade_scene.h"

namespace fl::semantics::testing {

struct OccludedFacade {
  cv::Mat image;     // with trees/poles and graffiti
  cv::Mat truth;     // the same facade, nothing in front of it
  cv::Mat occluded;  // CV_8U 255 where image differs from truth by occluders or graffiti
  synth::FacadeScene scene;  // the occluded scene (windows, wall mask, occluder mask)
  std::vector<cv::Rect2d> windows;  // every true window (boxes)
};

// Scenes are rendered without sensor noise so the occluder-free render is pixel-exact truth
// (the facade texture and camera do not depend on the occluders); noise is then added to the
// input only. Graffiti: thick random strokes in saturated paint colours on the wall.
inline OccludedFacade makeOccludedFacade(std::uint64_t seed, int occluders, int graffiti, double noise = 1.5) {
  synth::FacadeSceneOptions so;
  so.seed = seed;
  so.occluders = occluders;
  so.noise_sigma = 0.0;
  OccludedFacade f;
  f.scene = synth::generateFacadeScene(so);
  so.occluders = 0;
  f.truth = synth::generateFacadeScene(so).image;
  f.image = f.scene.image.clone();
  cv::Mat paint = cv::Mat::zeros(f.image.size(), CV_8U);
  Rng rng(seed * 7919 + 13);
  for (const auto& w : f.scene.windows) f.windows.push_back(boundingBox(w.corners));
  for (int k = 0; k < graffiti; ++k) {
    const auto& w = f.windows[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(f.windows.size()) - 1))];
    cv::Point p(static_cast<int>(w.x + rng.uniform(-0.3, 1.3) * w.width), static_cast<int>(w.br().y + rng.uniform(0.1, 0.6) * w.height));
    const cv::Scalar colour = k % 3 == 0 ? cv::Scalar(40, 40, 230) : k % 3 == 1 ? cv::Scalar(220, 60, 40) : cv::Scalar(30, 200, 60);
    for (int s = 0; s < 6; ++s) {
      const cv::Point q = p + cv::Point(static_cast<int>(rng.uniform(-20, 20)), static_cast<int>(rng.uniform(-12, 12)));
      cv::line(f.image, p, q, colour, 4, cv::LINE_AA);
      cv::line(paint, p, q, cv::Scalar(255), 4, cv::LINE_AA);
      p = q;
    }
  }
  if (noise > 0) {
    cv::Mat n(f.image.size(), CV_32FC3), img;
    cv::RNG r(seed);
    r.fill(n, cv::RNG::NORMAL, 0.0, noise);
    f.image.convertTo(img, CV_32FC3);
    img += n;
    img.convertTo(f.image, CV_8UC3);
  }
  f.occluded = f.scene.occluder_mask | paint;
  return f;
}


inline double iou(const cv::Mat& a, const cv::Mat& b) {
  const double i = cv::countNonZero((a != 0) & (b != 0)), u = cv::countNonZero((a != 0) | (b != 0));
  return u > 0 ? i / u : 1.0;
}

}  // namespace fl::semantics::testing
