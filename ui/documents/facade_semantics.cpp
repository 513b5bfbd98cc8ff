#include "ui/documents/facade_semantics.h"

#include <algorithm>
#include <cmath>

#include <QByteArray>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/io/json_values.h"
#include "engine/lattice/rectification_json.h"

namespace fl::ui {

namespace {

double num(const nlohmann::json& j, const char* key, double def, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) return def;
  if (!j[key].is_number()) throw InputError(where + "." + key, "must be a number");
  const double v = j[key].get<double>();
  if (!std::isfinite(v)) throw InputError(where + "." + key, "must be finite");
  return v;
}

std::string pngBase64(const cv::Mat& m) {
  std::vector<uchar> png;
  if (!cv::imencode(".png", m, png)) throw fl::Error("project", "an image could not be encoded as PNG");
  return QByteArray(reinterpret_cast<const char*>(png.data()), static_cast<qsizetype>(png.size())).toBase64().toStdString();
}

cv::Mat pngFromBase64(const nlohmann::json& j, const char* key, int flags, const std::string& where) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_string())
    throw InputError(where, std::string("needs \"") + key + "\" (a PNG in base64)");
  const QByteArray png = QByteArray::fromBase64(QByteArray::fromStdString(j[key].get<std::string>()));
  const std::vector<uchar> buf(png.begin(), png.end());
  cv::Mat m = buf.empty() ? cv::Mat() : cv::imdecode(buf, flags);
  if (m.empty()) throw InputError(where + "." + key, "is not a readable PNG image");
  return m;
}

cv::Rect rectFrom(const nlohmann::json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 4) throw InputError(where, "needs [x, y, width, height]");
  for (const auto& v : j)
    if (!v.is_number_integer()) throw InputError(where, "needs integer [x, y, width, height]");
  return {j[0].get<int>(), j[1].get<int>(), j[2].get<int>(), j[3].get<int>()};
}

bool inside(const std::array<cv::Point2d, 4>& q, const cv::Point2d& p) {
  std::vector<cv::Point2f> c;
  for (const auto& v : q) c.emplace_back(static_cast<float>(v.x), static_cast<float>(v.y));
  return cv::pointPolygonTest(c, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)), false) >= 0;
}

}  // namespace

int FacadeSemantics::wallPixels() const { return wall_mask.empty() ? 0 : cv::countNonZero(wall_mask); }

int FacadeSemantics::inferredAt(const cv::Point2d& pos) const {
  for (std::size_t i = 0; i < inferred.size(); ++i)
    if (inside(inferred[i].quad, pos)) return static_cast<int>(i);
  return -1;
}

nlohmann::json FacadeSemantics::toJson() const {
  nlohmann::json j = nlohmann::json::object();
  if (!completion_mode.empty()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& w : inferred)
      a.push_back({{"quad", io::quadToJson(w.quad)}, {"row", w.row}, {"col", w.col}, {"accepted", w.accepted}});
    j["completion"] = {{"mode", completion_mode},
                       {"inferred", a},
                       {"rejected_outside_extent", completion_rejected_extent},
                       {"rejected_plain_wall", completion_rejected_wall}};
  }
  if (hasWall()) {
    j["wall"] = {{"mask_png_base64", pngBase64(wall_mask)},
                 {"width", wall_mask.cols},
                 {"height", wall_mask.rows},
                 {"extent", {extent.x, extent.y, extent.width, extent.height}},
                 {"components", wall_components},
                 {"edits", wall_edits}};
    if (!extent_rectified.empty())
      j["wall"]["extent_rectified"] = {extent_rectified.x, extent_rectified.y, extent_rectified.width,
                                       extent_rectified.height};
  }
  j["scrub"] = {{"method", scrub_method}, {"bases", scrub_bases}};
  if (!clean.empty()) {
    // PNG is lossless: the texture comes back pixel for pixel.
    j["scrub"]["clean"] = {{"png_base64", pngBase64(clean)},
                           {"width", clean.cols},
                           {"height", clean.rows},
                           {"tiles", tiles},
                           {"replaced_tiles", replaced_tiles},
                           {"outlier_fraction", outlier_fraction}};
    if (!outliers.empty()) j["scrub"]["clean"]["outliers_png_base64"] = pngBase64(outliers);
  }
  if (bricks) j["bricks"] = fl::lattice::toJson(*bricks);
  if (rectification) {
    j["rectification"] = fl::lattice::rectificationJson(*rectification);
    if (rectification->method == "manual") j["rectification"]["corners"] = io::quadToJson(rectify_corners);
  }
  return j;
}

FacadeSemantics FacadeSemantics::fromJson(const nlohmann::json& j, const std::string& where, cv::Size imageSize) {
  if (!j.is_object()) throw InputError(where, "must be an object");
  FacadeSemantics s;
  if (j.contains("completion")) {
    const auto& c = j["completion"];
    const std::string w = where + ".completion";
    if (!c.is_object()) throw InputError(w, "must be an object");
    s.completion_mode = c.value("mode", std::string("adaptive"));
    if (s.completion_mode != "adaptive" && s.completion_mode != "regular")
      throw InputError(w + ".mode", "must be \"adaptive\" or \"regular\"");
    if (c.contains("inferred")) {
      if (!c["inferred"].is_array()) throw InputError(w + ".inferred", "must be an array");
      for (std::size_t i = 0; i < c["inferred"].size(); ++i) {
        const auto& e = c["inferred"][i];
        const std::string wi = w + ".inferred[" + std::to_string(i) + "]";
        if (!e.is_object() || !e.contains("quad")) throw InputError(wi, "needs a \"quad\"");
        InferredWindow iw;
        iw.quad = io::quadFromJson(e["quad"], wi + ".quad");
        iw.row = static_cast<int>(num(e, "row", 0, wi));
        iw.col = static_cast<int>(num(e, "col", 0, wi));
        iw.accepted = e.value("accepted", false);
        s.inferred.push_back(iw);
      }
    }
    s.completion_rejected_extent = static_cast<int>(num(c, "rejected_outside_extent", 0, w));
    s.completion_rejected_wall = static_cast<int>(num(c, "rejected_plain_wall", 0, w));
  }
  if (j.contains("wall")) {
    const auto& m = j["wall"];
    const std::string w = where + ".wall";
    if (!m.is_object() || !m.contains("mask_png_base64") || !m["mask_png_base64"].is_string())
      throw InputError(w, "needs \"mask_png_base64\" (the wall mask as a PNG)");
    const cv::Mat mask = pngFromBase64(m, "mask_png_base64", cv::IMREAD_GRAYSCALE, w);
    if (imageSize.width > 0 && mask.size() != imageSize)
      throw InputError(w, "the mask is " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) +
                              ", the facade image " + std::to_string(imageSize.width) + "x" +
                              std::to_string(imageSize.height));
    cv::threshold(mask, s.wall_mask, 127, 255, cv::THRESH_BINARY);
    if (m.contains("extent") && m["extent"].is_array() && m["extent"].size() == 4)
      s.extent = cv::Rect(m["extent"][0].get<int>(), m["extent"][1].get<int>(), m["extent"][2].get<int>(),
                          m["extent"][3].get<int>());
    if (m.contains("extent_rectified")) s.extent_rectified = rectFrom(m["extent_rectified"], w + ".extent_rectified");
    s.wall_components = static_cast<int>(num(m, "components", 0, w));
    s.wall_edits = static_cast<int>(num(m, "edits", 0, w));
  }
  if (j.contains("scrub") && j["scrub"].is_object()) {
    s.scrub_method = j["scrub"].value("method", std::string("ppca"));
    s.scrub_bases = static_cast<int>(num(j["scrub"], "bases", 8, where + ".scrub"));
    if (j["scrub"].contains("clean")) {
      const auto& c = j["scrub"]["clean"];
      const std::string w = where + ".scrub.clean";
      s.clean = pngFromBase64(c, "png_base64", cv::IMREAD_COLOR, w);
      if (c.contains("outliers_png_base64")) {
        s.outliers = pngFromBase64(c, "outliers_png_base64", cv::IMREAD_GRAYSCALE, w);
        if (s.outliers.size() != s.clean.size()) throw InputError(w, "the outlier mask is not the texture's size");
      }
      s.tiles = static_cast<int>(num(c, "tiles", 0, w));
      s.replaced_tiles = static_cast<int>(num(c, "replaced_tiles", 0, w));
      s.outlier_fraction = num(c, "outlier_fraction", 0, w);
    }
  }
  if (j.contains("bricks") && j["bricks"].is_object()) {
    const auto& b = j["bricks"];
    const std::string w = where + ".bricks";
    fl::lattice::BrickResult r;
    r.h = num(b, "h", 0, w);
    r.w = num(b, "w", 0, w);
    if (!(r.h > 0 && r.w > 0)) throw InputError(w, "needs positive \"h\" and \"w\"");
    if (b.contains("origin") && b["origin"].is_array() && b["origin"].size() == 2) {
      r.origin_x = b["origin"][0].get<double>();
      r.origin_y = b["origin"][1].get<double>();
    }
    if (b.contains("image") && b["image"].is_object())
      r.image_size = {b["image"].value("width", 0), b["image"].value("height", 0)};
    if (b.contains("power_ratio") && b["power_ratio"].is_object()) {
      r.power_ratio_h = num(b["power_ratio"], "h", 0, w);
      r.power_ratio_w = num(b["power_ratio"], "w", 0, w);
    }
    r.wall_pixels = static_cast<int>(std::clamp(num(b, "wall_pixels", 0, w), 0.0, 2.0e9));
    r.masked = b.contains("masked") && b["masked"].is_boolean() && b["masked"].get<bool>();
    if (b.contains("rows") && b["rows"].is_array())
      for (const auto& row : b["rows"]) {
        fl::lattice::BrickRow br{num(row, "y0", 0, w), num(row, "y1", 0, w), num(row, "offset", 0, w),
                                 num(row, "shift", 0, w), {}};
        if (row.is_object() && row.contains("spans")) {
          const auto& sp = row["spans"];
          if (!sp.is_array()) throw InputError(w + ".rows.spans", "must be a list of [x0, x1]");
          for (const auto& span : sp) {
            if (!span.is_array() || span.size() != 2 || !span[0].is_number() || !span[1].is_number())
              throw InputError(w + ".rows.spans", "must be a list of [x0, x1]");
            const double x0 = span[0].get<double>(), x1 = span[1].get<double>();
            if (!std::isfinite(x0) || !std::isfinite(x1) || x1 < x0)
              throw InputError(w + ".rows.spans", "needs finite x0 <= x1");
            br.spans.push_back({x0, x1});
          }
        }
        r.rows.push_back(std::move(br));
      }
    s.bricks = r;
  }
  if (j.contains("rectification") && !j["rectification"].is_null()) {
    s.rectification = fl::lattice::rectificationFromJson(j["rectification"], where + ".rectification");
    if (j["rectification"].contains("corners"))
      s.rectify_corners = io::quadFromJson(j["rectification"]["corners"], where + ".rectification.corners");
  }
  return s;
}

FacadeSemantics withInferredAccepted(FacadeSemantics s, int index, bool accepted) {
  if (index >= 0 && index < static_cast<int>(s.inferred.size()))
    s.inferred[static_cast<std::size_t>(index)].accepted = accepted;
  return s;
}

FacadeSemantics withInferredRejected(FacadeSemantics s, int index) {
  if (index >= 0 && index < static_cast<int>(s.inferred.size())) s.inferred.erase(s.inferred.begin() + index);
  return s;
}

FacadeSemantics withWallStroke(FacadeSemantics s, const cv::Point2d& from, const cv::Point2d& to, int radius,
                               bool erase) {
  if (s.wall_mask.empty()) return s;
  cv::Mat m = s.wall_mask.clone();  // the old value (undo) keeps its pixels
  const cv::Point a(cvRound(from.x), cvRound(from.y)), b(cvRound(to.x), cvRound(to.y));
  const int r = std::max(1, radius);
  cv::line(m, a, b, cv::Scalar(erase ? 0 : 255), 2 * r, cv::LINE_8);
  cv::circle(m, a, r, cv::Scalar(erase ? 0 : 255), cv::FILLED);
  cv::circle(m, b, r, cv::Scalar(erase ? 0 : 255), cv::FILLED);
  s.wall_mask = m;
  return s;
}

}  // namespace fl::ui
