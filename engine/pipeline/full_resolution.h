#pragma once
// Working resolution of the clean job: every decision of ch. 4 (registration, median/MAD and
// Ω, the building likelihood, Stage 1's choice of view, Stage 2's exemplars) is taken on frames
// scaled down to a working size, where its cost no longer grows with the sensor; the result is
// then composed at the frames' own resolution: the median of the full-resolution stabilised
// frames outside Ω, and inside Ω the working-resolution clean texture (upsampled) plus, where
// Stage 1 copied a frame, that frame's full-resolution detail (its high-pass), so a copied
// window keeps the sharpness the camera gave it.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/core/job.h"
#include "engine/pipeline/clean_job.h"

namespace fl::pipeline {

// Scale (<= 1) that brings a frame of `frame` to at most max_pixels (1 if it is smaller, or
// max_pixels <= 0).
double workingScale(cv::Size frame, std::int64_t max_pixels);

// Frame -> mosaic homography between resolutions: working = full scaled by `scale` (pixel
// centres kept, x_w + 1/2 = scale (x_f + 1/2)). Returns the full-resolution homography of a
// working-resolution one.
geometry::Homography toFullResolution(const geometry::Homography& working, double scale);

// Recomposes `r` (a clean of `frames` scaled by `scale`) at full resolution: mosaic size,
// offset and homographies, median, MAD, coverage, Ω, stage 1, clean and source map. Frames are
// the full-resolution inputs (all of them; r.mosaic.kept says which were registered). Checks
// the full-resolution buffers against `budget` before allocating them (fl::BudgetError).
void composeAtFullResolution(CleanJobResult& r, const std::vector<cv::Mat>& frames, double scale,
                             std::int64_t budget, const JobContext& ctx);

}  // namespace fl::pipeline
