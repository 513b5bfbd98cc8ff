#include "engine/synth/nrt.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/synth/render.h"

namespace fl::synth {

namespace {
constexpr int kSuper = 4;
constexpr int kShift = 4;
cv::Point fx(const cv::Point2d& p) {
  const double s = kSuper * (1 << kShift);
  return {static_cast<int>(std::lround((p.x + 0.5) * s - 0.5 * (1 << kShift))),
          static_cast<int>(std::lround((p.y + 0.5) * s - 0.5 * (1 << kShift)))};
}
}  // namespace

void NrtOptions::Check() const {
  require(width >= 64 && width <= 4096, "width", "must be in [64, 4096]");
  require(height >= 64 && height <= 4096, "height", "must be in [64, 4096]");
  require(rows >= 2 && rows <= 64 && cols >= 2 && cols <= 64, "rows",
          "rows and cols must be in [2, 64]");
  require(deform == "rigid" || deform == "smooth", "deform", "must be rigid or smooth");
  require(missing >= 0 && missing <= rows * cols - 2, "missing",
          "must be in [0, rows*cols - 2]");
  require(distractors >= 0 && distractors <= 200, "distractors", "must be in [0, 200]");
  require(noise_sigma >= 0 && noise_sigma <= 60, "noise", "must be in [0, 60] grey levels");
  require(std::min(width / cols, height / rows) >= 10, "rows",
          "lattice too dense for the image: need at least 10 px per texel");
}

NrtScene generateNrt(const NrtOptions& o, const JobContext& ctx) {
  o.Check();
  Rng rng(o.seed);
  NrtScene s;
  s.rows = o.rows;
  s.cols = o.cols;
  s.deform = o.deform;

  // Lattice coordinates (col, row) -> displaced (smooth) -> affine (rotation, shear, aspect).
  const double ang = rng.uniform(-25, 25) * std::numbers::pi / 180;
  const double shear = rng.uniform(-10, 10) * std::numbers::pi / 180;
  const double aspect = rng.uniform(0.88, 1.12);
  const cv::Matx22d A(std::cos(ang), -std::sin(ang + shear) * aspect, std::sin(ang),
                      std::cos(ang + shear) * aspect);
  const bool smooth = o.deform == "smooth";
  const double amp = smooth ? rng.uniform(0.25, 0.4) : 0.0;  // in lattice spacings
  const double k1 = rng.uniform(0.6, 1.2) / std::max(o.rows, o.cols);
  const double k2 = rng.uniform(0.6, 1.2) / std::max(o.rows, o.cols);
  const double p1 = rng.uniform(0, 2 * std::numbers::pi), p2 = rng.uniform(0, 2 * std::numbers::pi);
  auto place = [&](double c, double r) {
    const double dx = amp * std::sin(2 * std::numbers::pi * k1 * r + p1) +
                      0.5 * amp * std::sin(2 * std::numbers::pi * k2 * (c + r) + p2);
    const double dy = amp * std::sin(2 * std::numbers::pi * k2 * c + p2) +
                      0.5 * amp * std::cos(2 * std::numbers::pi * k1 * (c - r) + p1);
    return A * cv::Vec2d(c + dx, r + dy);
  };
  std::vector<cv::Vec2d> raw;
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c) raw.push_back(place(c, r));
  // Fit into the image with a margin of one texel spacing.
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : raw)
    x0 = std::min(x0, p[0]), y0 = std::min(y0, p[1]), x1 = std::max(x1, p[0]), y1 = std::max(y1, p[1]);
  const double scale =
      std::min((o.width - 1) / (x1 - x0 + 1.4), (o.height - 1) / (y1 - y0 + 1.4));
  const cv::Point2d shift((o.width - 1) / 2.0 - scale * (x0 + x1) / 2,
                          (o.height - 1) / 2.0 - scale * (y0 + y1) / 2);
  // Row-major texel index, widened before the multiplication.
  auto at = [&](int r, int c) {
    return static_cast<std::size_t>(r) * static_cast<std::size_t>(o.cols) + static_cast<std::size_t>(c);
  };
  auto toImage = [&](const cv::Vec2d& p) { return cv::Point2d(p[0] * scale, p[1] * scale) + shift; };
  s.t1 = A * cv::Vec2d(scale, 0);
  s.t2 = A * cv::Vec2d(0, scale);
  // Radius: a fraction of the smallest neighbour distance actually present.
  double minDist = 1e300;
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c) {
      const auto p = toImage(raw[at(r, c)]);
      if (c + 1 < o.cols) minDist = std::min(minDist, cv::norm(p - toImage(raw[at(r, c + 1)])));
      if (r + 1 < o.rows) minDist = std::min(minDist, cv::norm(p - toImage(raw[at(r + 1, c)])));
    }
  s.texel_radius = 0.22 * minDist;

  // Missing texels.
  std::vector<char> absent(raw.size(), 0);
  for (int k = 0; k < o.missing;) {
    const auto i = static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(raw.size()) - 1));
    if (absent[i]) continue;
    absent[i] = 1;
    ++k;
  }
  std::vector<int> idOf(raw.size(), -1);
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c) {
      const auto i = at(r, c);
      NrtNode n;
      n.row = r;
      n.col = c;
      n.position = toImage(raw[i]);
      if (absent[i]) {
        n.id = -1;
        s.missing.push_back(n);
      } else {
        n.id = static_cast<int>(s.nodes.size());
        idOf[i] = n.id;
        s.nodes.push_back(n);
      }
    }
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c) {
      const int a = idOf[at(r, c)];
      if (a < 0) continue;
      if (c + 1 < o.cols && idOf[at(r, c + 1)] >= 0)
        s.right_edges.emplace_back(a, idOf[at(r, c + 1)]);
      if (r > 0 && idOf[at(r - 1, c)] >= 0)
        s.up_edges.emplace_back(a, idOf[at(r - 1, c)]);
    }

  // Distractors: off the lattice (at least 0.5 spacing from every lattice site, present or
  // missing) and apart from each other.
  for (int k = 0, tries = 0; k < o.distractors && tries < 5000; ++tries) {
    const double rad = s.texel_radius * rng.uniform(0.6, 1.3);
    const cv::Point2d p(rng.uniform(rad + 2, o.width - rad - 3), rng.uniform(rad + 2, o.height - rad - 3));
    bool ok = true;
    for (const auto& q : raw) ok = ok && cv::norm(toImage(q) - p) > 0.5 * minDist + rad;
    for (std::size_t j = 0; j < s.distractors.size(); ++j)
      ok = ok && cv::norm(s.distractors[j] - p) > rad + s.distractor_radii[j] + 3;
    if (!ok) continue;
    s.distractors.push_back(p);
    s.distractor_radii.push_back(rad);
    ++k;
  }
  ctx.throwIfCancelled();
  ctx.setProgress(0.5, "rendering");

  // Render: light, softly shaded background; dark texels; supersampled.
  cv::Mat big(o.height * kSuper, o.width * kSuper, CV_32F);
  const cv::Mat shade = valueNoise(big.size(), 120.0 * kSuper, 2, rng.split());
  for (int y = 0; y < big.rows; ++y) {
    float* p = big.ptr<float>(y);
    const float* q = shade.ptr<float>(y);
    for (int x = 0; x < big.cols; ++x) p[x] = 225.0f + 15.0f * q[x];
  }
  const int rfix = static_cast<int>(std::lround(s.texel_radius * kSuper * (1 << kShift)));
  for (const auto& n : s.nodes)
    cv::circle(big, fx(n.position), rfix, cv::Scalar(rng.uniform(30, 55)), cv::FILLED, cv::LINE_8, kShift);
  for (std::size_t j = 0; j < s.distractors.size(); ++j)
    cv::circle(big, fx(s.distractors[j]),
               static_cast<int>(std::lround(s.distractor_radii[j] * kSuper * (1 << kShift))),
               cv::Scalar(rng.uniform(30, 55)), cv::FILLED, cv::LINE_8, kShift);
  cv::Mat img;
  cv::resize(big, img, cv::Size(o.width, o.height), 0, 0, cv::INTER_AREA);
  if (o.noise_sigma > 0) {
    Rng noise(rng.split());
    for (int y = 0; y < img.rows; ++y) {
      float* p = img.ptr<float>(y);
      for (int x = 0; x < img.cols; ++x) p[x] += static_cast<float>(noise.normal(0, o.noise_sigma));
    }
  }
  img.convertTo(s.image, CV_8U);
  ctx.setProgress(1.0, "done");
  return s;
}

nlohmann::json nrtTruthJson(const NrtScene& s) {
  nlohmann::json j;
  j["rows"] = s.rows;
  j["cols"] = s.cols;
  j["deform"] = s.deform;
  j["texel_radius"] = s.texel_radius;
  j["t1"] = {s.t1[0], s.t1[1]};
  j["t2"] = {s.t2[0], s.t2[1]};
  j["nodes"] = nlohmann::json::array();
  for (const auto& n : s.nodes)
    j["nodes"].push_back({{"id", n.id}, {"row", n.row}, {"col", n.col}, {"x", n.position.x}, {"y", n.position.y}});
  nlohmann::json right = nlohmann::json::array(), up = nlohmann::json::array();
  for (const auto& e : s.right_edges) right.push_back({e.first, e.second});
  for (const auto& e : s.up_edges) up.push_back({e.first, e.second});
  j["edges"] = {{"right", right}, {"up", up}};
  j["missing"] = nlohmann::json::array();
  for (const auto& n : s.missing)
    j["missing"].push_back({{"row", n.row}, {"col", n.col}, {"x", n.position.x}, {"y", n.position.y}});
  j["distractors"] = nlohmann::json::array();
  for (std::size_t i = 0; i < s.distractors.size(); ++i)
    j["distractors"].push_back({{"x", s.distractors[i].x}, {"y", s.distractors[i].y}, {"r", s.distractor_radii[i]}});
  return j;
}

void writeNrt(const NrtScene& s, const std::filesystem::path& dir) {
  io::writeImage(dir / "image.png", s.image);
  atomicWriteFile(dir / "truth.json", nrtTruthJson(s).dump(2) + "\n");
}

}  // namespace fl::synth
