#include "app/cli/semantics_output.h"

#include <algorithm>

#include <opencv2/imgproc.hpp>

namespace fl::cli {

nlohmann::json rectJson(const cv::Rect& r) { return {r.x, r.y, r.width, r.height}; }

nlohmann::json extentJson(const semantics::WallResult& wall, cv::Size image_size) {
  const double wallFraction = cv::countNonZero(wall.mask) / static_cast<double>(image_size.area());
  nlohmann::json extent{{"image", rectJson(wall.extent)},
                        {"rectified", rectJson(wall.extent)},
                        {"rectification", nullptr},
                        {"image_size", {image_size.width, image_size.height}},
                        {"wall_fraction", wallFraction}};
  if (!wall.ground_floor.empty()) extent["ground_floor"] = rectJson(wall.ground_floor);
  return extent;
}

cv::Mat wallOverlay(const cv::Mat& image, const semantics::WallResult& w) {
  cv::Mat out, tint;
  if (image.channels() == 1) cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else out = image.clone();
  tint = out.clone();
  tint.setTo(cv::Scalar(255, 128, 0), w.mask);
  cv::addWeighted(out, 0.55, tint, 0.45, 0, out);
  cv::rectangle(out, w.extent, cv::Scalar(255, 0, 0), std::max(1, out.cols / 400));
  return out;
}

nlohmann::json completedLatticeJson(const nlohmann::json& input, cv::Size image_size,
                                    const std::vector<std::array<cv::Point2d, 4>>& quads,
                                    const semantics::CompletionResult& r, const std::string& mode,
                                    const std::optional<cv::Rect2d>& extent) {
  CV_Assert(quads.size() == r.windows.size());
  const bool fresh = input.is_null();
  nlohmann::json j = fresh ? nlohmann::json{{"image", {{"width", image_size.width}, {"height", image_size.height}}},
                                            {"rectification", nullptr}}
                           : input;
  j["windows"] = nlohmann::json::array();
  for (const auto& w : r.windows) {
    nlohmann::json q = nlohmann::json::array();
    const auto& quad = quads[static_cast<std::size_t>(&w - r.windows.data())];
    for (const auto& p : quad) q.push_back({p.x, p.y});
    nlohmann::json node = nullptr;
    if (w.source >= 0 && !fresh) {
      const auto& src = input["windows"][static_cast<std::size_t>(w.source)];
      if (src.contains("node")) node = src["node"];
    }
    j["windows"].push_back({{"quad", q}, {"node", node}, {"inferred", w.inferred}, {"row", w.row}, {"col", w.col}});
    // The learned checks of §6.1's windows (CompletedWindow): null when not measured.
    auto num = [](double v) { return v >= 0 ? nlohmann::json(v) : nlohmann::json(nullptr); };
    j["windows"].back()["confidence"] = num(w.confidence);
    j["windows"].back()["window_evidence"] = num(w.window_evidence);
    j["windows"].back()["ring_wall"] = num(w.ring_wall);
  }
  j["completion"] = {{"mode", mode},
                     {"width", r.grid.width},
                     {"height", r.grid.height},
                     {"tx", r.grid.tx},
                     {"ty", r.grid.ty},
                     {"origin", {r.grid.origin.x, r.grid.origin.y}},
                     {"rows", r.grid.rows},
                     {"cols", r.grid.cols},
                     {"inferred", r.inferred},
                     {"rejected_outside_extent", r.rejected_extent},
                     {"rejected_plain_wall", r.rejected_wall},
                     {"rejected_off_wall", r.rejected_off_wall},
                     {"rejected_low_evidence", r.rejected_evidence},
                     {"extent", extent ? rectJson(cv::Rect(*extent)) : nlohmann::json(nullptr)}};
  return j;
}

nlohmann::json scrubReportJson(const semantics::ScrubResult& r, const semantics::ScrubOptions& o) {
  nlohmann::json rep{{"method", semantics::toString(o.method)},
                     {"bases", r.bases},
                     {"seed", o.seed},
                     {"tile", {r.grid.tile.width, r.grid.tile.height}},
                     {"tiles", r.grid.rects.size()},
                     {"full_tiles", r.full_tiles},
                     {"fractional_tiles", r.fractional_tiles},
                     {"replaced_tiles", r.replaced_tiles},
                     {"outlier_fraction", r.outlier_fraction},
                     {"iterations", r.iterations},
                     {"ppca_noise_variance", r.ppca_noise},
                     {"options",
                      {{"mad_scale", o.mad_scale},
                       {"mad_quantile", o.mad_quantile},
                       {"replace_fraction", o.replace_fraction},
                       {"margin_tiles", o.margin_tiles}}}};
  rep["tile_rects"] = nlohmann::json::array();
  for (const auto& t : r.grid.rects) rep["tile_rects"].push_back(rectJson(t));
  return rep;
}

}  // namespace fl::cli
