#pragma once
// Output files of the chapter-6 commands (complete, segment, scrub, facade), shared so that the
// one-shot `facade` command writes exactly what the single-step commands write.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"

namespace fl::cli {

nlohmann::json rectJson(const cv::Rect& r);  // [x, y, w, h]

// extent.json of `segment`: the extent in image and rectified coordinates (the images of
// chapter 6 are the rectified facade: "rectification": null, both the same), the wall fraction,
// the ground-floor band if one was added.
nlohmann::json extentJson(const semantics::WallResult& wall, cv::Size image_size);

// The wall mask tinted over the image with the extent rectangle (CV_8UC3).
cv::Mat wallOverlay(const cv::Mat& image, const semantics::WallResult& wall);

// lattice.json of `complete`: `input` (the lattice file as read, or null to start a fresh one for
// `image_size`) with "windows" replaced by the completed, row-major list (discovered windows keep
// their quad and "node", inferred ones are boxes with "inferred": true) and a "completion" block.
// `quads`: one per completed window, in image coordinates (FacadeJobResult::all_windows).
nlohmann::json completedLatticeJson(const nlohmann::json& input, cv::Size image_size,
                                    const std::vector<std::array<cv::Point2d, 4>>& quads,
                                    const semantics::CompletionResult& result, const std::string& mode,
                                    const std::optional<cv::Rect2d>& extent);

// report.json of `scrub` (with the tile rectangles).
nlohmann::json scrubReportJson(const semantics::ScrubResult& result, const semantics::ScrubOptions& options);

}  // namespace fl::cli
