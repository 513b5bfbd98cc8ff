#pragma once
// Small JSON values the project file and its editors share: a quad as [[x,y] TL, BL, BR, TR]
// and an optional number member. Header-only, so an engine library can read its own project
// section without linking the io library. Errors are InputError naming `where`.
#include <array>
#include <cmath>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/core/error.h"

namespace fl::io {

inline nlohmann::json quadToJson(const std::array<cv::Point2d, 4>& q) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : q) a.push_back({p.x, p.y});
  return a;
}

inline std::array<cv::Point2d, 4> quadFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 4) throw InputError(where, "needs 4 corners [[x,y] TL, BL, BR, TR]");
  std::array<cv::Point2d, 4> q;
  for (std::size_t c = 0; c < 4; ++c) {
    const auto& p = j[c];
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
      throw InputError(where, "corners must be [x, y] numbers");
    q[c] = {p[0].get<double>(), p[1].get<double>()};
    if (!std::isfinite(q[c].x) || !std::isfinite(q[c].y)) throw InputError(where, "corners must be finite");
  }
  return q;
}

// j[key] as a T, `fallback` when j is no object or has no such key; a key that is no number
// throws InputError(where.key).
template <class T>
T numberOr(const nlohmann::json& j, const char* key, T fallback, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  if (!j[key].is_number()) throw InputError(where + "." + key, "must be a number");
  return j[key].get<T>();
}

}  // namespace fl::io
