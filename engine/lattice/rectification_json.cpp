#include "engine/lattice/rectification_json.h"

#include <array>
#include <cmath>

#include <opencv2/core.hpp>

#include "engine/core/error.h"

namespace fl::lattice {

namespace {
double number(const nlohmann::json& j, const char* key, double fallback, const std::string& where) {
  if (!j.contains(key) || j[key].is_null()) return fallback;
  if (!j[key].is_number()) throw InputError(where + "." + key, "must be a number");
  const double v = j[key].get<double>();
  if (!std::isfinite(v)) throw InputError(where + "." + key, "must be finite");
  return v;
}
}  // namespace

geometry::Rectification rectificationFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("H") || !j["H"].is_array() || j["H"].size() != 9)
    throw InputError(where + ".H", "needs 9 numbers (image -> rectified)");
  std::array<double, 9> a{};
  for (std::size_t i = 0; i < 9; ++i) {
    if (!j["H"][i].is_number()) throw InputError(where + ".H", "needs 9 numbers");
    a[i] = j["H"][i].get<double>();
    if (!std::isfinite(a[i])) throw InputError(where + ".H", "must be finite");
  }
  geometry::Rectification r;
  r.H = geometry::fromArray(a);
  // A singular H maps the image onto a line: nothing of chapter 6 can run in that frame.
  if (!(std::abs(cv::determinant(cv::Matx33d(r.H))) > 1e-12))
    throw InputError(where + ".H", "is singular (not a rectifying homography)");
  if (j.contains("size") && j["size"].is_array() && j["size"].size() == 2 && j["size"][0].is_number_integer() &&
      j["size"][1].is_number_integer())
    r.size = {j["size"][0].get<int>(), j["size"][1].get<int>()};
  if (r.size.width <= 0 || r.size.height <= 0 || r.size.width > 20000 || r.size.height > 20000)
    throw InputError(where + ".size", "needs [width, height] of the rectified image (1..20000 px)");
  if (j.contains("method") && !j["method"].is_string()) throw InputError(where + ".method", "must be a string");
  r.method = j.value("method", std::string("auto"));
  if (j.contains("metric") && !j["metric"].is_boolean()) throw InputError(where + ".metric", "must be true or false");
  r.metric = j.value("metric", false);
  r.focal_px = number(j, "focal_px", 0.0, where);
  r.segments = static_cast<int>(number(j, "segments", 0, where));
  return r;
}

std::optional<geometry::Rectification> latticeRectification(const nlohmann::json& lattice, const std::string& where) {
  if (!lattice.is_object() || !lattice.contains("rectification") || lattice["rectification"].is_null())
    return std::nullopt;
  return rectificationFromJson(lattice["rectification"], where + ".rectification");
}

}  // namespace fl::lattice
