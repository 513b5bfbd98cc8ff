#include "engine/synth/facade_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/io/image_io.h"
#include "engine/synth/occluders.h"
#include "engine/synth/render.h"

namespace fl::synth {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kDepth = 20.0;  // facade plane Z (metres)

// World placement of a facade texture: window grid centred on X = 0, building foot at Y = 0.
cv::Point2d textureOrigin(const FacadeOptions& fo) {
  const cv::Size2d m = facadeSizeMetres(fo);
  return {-(fo.cols * fo.column_spacing / 2 + fo.side_margin + fo.extra_left),
          -(m.height - fo.pavement_height)};
}

// Camera orbiting the point (0, yc, kDepth) at distance `dist`, rotated by yaw.
PinholeCamera orbitCamera(double yaw, double yc, double dist) {
  PinholeCamera c;
  c.R = rotationYawPitchRoll(yaw, 0, 0);
  c.C = cv::Vec3d(dist * std::sin(yaw), yc, kDepth - dist * std::cos(yaw));
  return c;
}

}  // namespace

void FacadeSceneOptions::Check() const {
  require(width >= 64 && width <= 8192, "width", "must be in [64, 8192]");
  require(height >= 64 && height <= 8192, "height", "must be in [64, 8192]");
  require(rows >= 1 && rows <= 20, "rows", "must be in [1, 20]");
  require(cols >= 1 && cols <= 40, "cols", "must be in [1, 40]");
  require(std::abs(perspective_deg) <= 45.0, "perspective", "must be in [-45, 45] degrees");
  require(occluders >= 0 && occluders <= 32, "occluders", "must be in [0, 32]");
  require(noise_sigma >= 0 && noise_sigma <= 30, "noise_sigma", "must be in [0, 30]");
}

FacadeScene generateFacadeScene(const FacadeSceneOptions& o, const JobContext& ctx) {
  o.Check();
  Rng rng(o.seed);
  const cv::Size size(o.width, o.height);
  FacadeOptions fo;
  fo.rows = o.rows;
  fo.cols = o.cols;
  fo.seed = rng.split();
  const double yaw = o.perspective_deg * kDeg;

  // 1. Fit the building (window grid + 1.6 m, roof to foot) into the image with a margin: a
  //    camera with unit focal length, then scale + shift the image (= new intrinsics).
  const double halfW = fo.cols * fo.column_spacing / 2 + 1.6;
  const cv::Size2d m0 = facadeSizeMetres(fo);
  const double roofY = -(m0.height - fo.pavement_height - fo.sky_height);
  const double yc = (roofY - 0.4 + 0.3) / 2;
  // A moderate telephoto: the camera stands back ~1.5 building sizes (less extreme
  // foreshortening in oblique views).
  PinholeCamera cam = orbitCamera(yaw, yc, 1.5 * std::max(2 * halfW, -roofY));
  const geometry::Homography Hm = planeToImage(cam, kDepth, {0, 0}, 1.0);  // world metres -> image
  const std::vector<cv::Point2d> fit = {{-halfW, roofY - 0.4}, {halfW, roofY - 0.4},
                                        {halfW, 0.3}, {-halfW, 0.3}};
  const auto fitImg = geometry::mapPoints(Hm, fit);
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : fitImg) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  const double margin = 0.05;
  const double s = std::min(size.width * (1 - 2 * margin) / (x1 - x0),
                            size.height * (1 - 2 * margin) / (y1 - y0));
  const double tx = size.width / 2.0 - s * (x0 + x1) / 2, ty = size.height / 2.0 - s * (y0 + y1) / 2;
  cam.K = cv::Matx33d(s, 0, tx, 0, s, ty, 0, 0, 1);
  const geometry::Homography worldToImg = planeToImage(cam, kDepth, {0, 0}, 1.0);

  // 2. Extend the texture so it covers the whole image (margins, sky, pavement), and pick its
  //    resolution a bit finer than the finest image scale on the building.
  const geometry::Homography imgToWorld = worldToImg.inv();
  double left = 0, right = 0, sky = 1.5, below = 0.6;
  const double gridHalf = fo.cols * fo.column_spacing / 2 + fo.side_margin;
  for (const auto& c : {cv::Point2d(0, 0), cv::Point2d(size.width, 0),
                        cv::Point2d(size.width, size.height), cv::Point2d(0, size.height)}) {
    const cv::Vec3d h = imgToWorld * cv::Vec3d(c.x, c.y, 1);
    if (h[2] <= 1e-9) {  // ray misses the plane (grazing view): cap the extension
      (c.x < size.width / 2.0 ? left : right) = 40;
      continue;
    }
    const cv::Point2d w(h[0] / h[2], h[1] / h[2]);
    left = std::max(left, std::min(40.0, -w.x - gridHalf + 0.5));
    right = std::max(right, std::min(40.0, w.x - gridHalf + 0.5));
    sky = std::max(sky, std::min(20.0, roofY - w.y + 0.5));
    below = std::max(below, std::min(20.0, w.y + 0.5));
  }
  fo.extra_left = left;
  fo.extra_right = right;
  fo.sky_height = sky;
  fo.pavement_height = below;
  double ppm = 0;
  for (const auto& p : fit) {
    const cv::Point2d a = geometry::mapPoint(worldToImg, p);
    const cv::Point2d b = geometry::mapPoint(worldToImg, p + cv::Point2d(1, 0));
    const cv::Point2d c = geometry::mapPoint(worldToImg, p + cv::Point2d(0, 1));
    ppm = std::max({ppm, cv::norm(b - a), cv::norm(c - a)});
  }
  // Keep the texture below ~2.5 megapixels (the far side of oblique views is large in metres).
  const cv::Size2d texArea = facadeSizeMetres(fo);
  fo.pixels_per_metre =
      std::clamp(std::min(1.15 * ppm, std::sqrt(2.5e6 / (texArea.width * texArea.height))), 8.0, 150.0);
  ctx.throwIfCancelled();
  ctx.setProgress(0.1, "facade texture");
  const FacadeTexture tex = generateFacade(fo);
  ctx.throwIfCancelled();
  const cv::Point2d origin = textureOrigin(fo);
  const geometry::Homography texToImg = planeToImage(cam, kDepth, origin, fo.pixels_per_metre);

  // 3. Render the facade and the occluders (back to front).
  ctx.throwIfCancelled();
  ctx.setProgress(0.6, "rendering");
  FacadeScene scene;
  cv::Mat canvas = renderPlane(tex.image, texToImg, size);
  cv::Mat cover(size, CV_32F, cv::Scalar(0));
  struct Placed {
    OccluderSprite sprite;
    double depth;
    cv::Point2d origin;
  };
  std::vector<Placed> placed;
  const OccluderKind kinds[] = {OccluderKind::Tree, OccluderKind::Pole, OccluderKind::Sign,
                                OccluderKind::Car};
  for (int k = 0; k < o.occluders; ++k) {
    const OccluderKind kind = kinds[k % 4];
    double d = kDepth - rng.uniform(1.5, 6.0);
    if (kind == OccluderKind::Sign) d = kDepth - rng.uniform(0.2, 0.5);
    const double localPpm =
        std::clamp(1.3 * ppm * (kDepth - cam.C[2]) / (d - cam.C[2]), 8.0, 200.0);
    Placed p{makeOccluder(kind, localPpm, rng.split()), d, {}};
    const double slot = (k + 0.5) / o.occluders;
    const double x = (-halfW + 1.0 + (2 * halfW - 2.0) * slot + rng.uniform(-0.6, 0.6)) *
                     (d - cam.C[2]) / (kDepth - cam.C[2]);
    const double bottom = kind == OccluderKind::Sign ? -rng.uniform(2.8, 4.5) : 0.0;
    p.origin = {x - p.sprite.width_m / 2, bottom - p.sprite.height_m};
    placed.push_back(std::move(p));
  }
  std::stable_sort(placed.begin(), placed.end(),
                   [](const Placed& a, const Placed& b) { return a.depth > b.depth; });
  for (const auto& p : placed) {
    compositeSprite(canvas, cover,  p.sprite.sprite,
                    planeToImage(cam, p.depth, p.origin, p.sprite.pixels_per_metre));
    scene.occluder_kinds.push_back(toString(p.sprite.kind));
  }
  cv::RNG noise(rng.split());  // a fixed, documented generator, seeded from ours
  if (o.noise_sigma > 0) {
    cv::Mat n(canvas.size(), CV_32FC3);
    noise.fill(n, cv::RNG::NORMAL, 0.0, o.noise_sigma);
    canvas += n;
  }
  scene.image = toBgr8(canvas);
  scene.occluder_mask = cover >= 0.5f;
  cv::Mat wall;
  cv::warpPerspective(tex.wall_mask, wall, cv::Mat(texToImg), size, cv::INTER_LINEAR,
                      cv::BORDER_REPLICATE);
  scene.wall_mask = wall >= 128;

  // 4. Truth.
  scene.rows = tex.rows;
  scene.cols = tex.cols;
  scene.grammar = tex.grammar;
  scene.rectify = geometry::normalized(texToImg.inv());
  scene.rectified_size = tex.size();
  scene.pixels_per_metre = tex.pixels_per_metre;
  scene.wall_style = tex.wall_style;
  scene.brick_module = tex.brick_module;
  for (std::size_t i = 0; i < tex.windows.size(); ++i) {
    const auto& w = tex.windows[i];
    WindowQuad q;
    q.index = static_cast<int>(i);
    q.row = w.row;
    q.col = w.col;
    q.rectified = w.rect;
    const cv::Rect2d& r = w.rect;
    const std::vector<cv::Point2d> c = geometry::mapPoints(
        texToImg, {{r.x, r.y}, {r.x, r.y + r.height}, {r.x + r.width, r.y + r.height},
                   {r.x + r.width, r.y}});
    for (int j = 0; j < 4; ++j) q.corners[static_cast<std::size_t>(j)] = c[static_cast<std::size_t>(j)];
    cv::Mat poly(size, CV_8U, cv::Scalar(0));
    std::vector<cv::Point> pts;
    pts.reserve(c.size());
    for (const auto& p : c) pts.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
    cv::fillConvexPoly(poly, pts, cv::Scalar(255));
    const int area = cv::countNonZero(poly);
    q.occluded_fraction = area > 0 ? cv::countNonZero(poly & scene.occluder_mask) / double(area) : 0.0;
    scene.windows.push_back(q);
    if (w.col + 1 < tex.cols) scene.right_edges.emplace_back(q.index, q.index + 1);
    if (w.row > 0) scene.up_edges.emplace_back(q.index, q.index - tex.cols);
  }
  ctx.setProgress(1.0, "done");
  return scene;
}

nlohmann::json facadeTruthJson(const FacadeScene& s) {
  nlohmann::json j;
  j["image_size"] = {s.image.cols, s.image.rows};
  j["rows"] = s.rows;
  j["cols"] = s.cols;
  j["windows"] = nlohmann::json::array();
  for (const auto& w : s.windows) {
    nlohmann::json c = nlohmann::json::array();
    for (const auto& p : w.corners) c.push_back({p.x, p.y});
    j["windows"].push_back({{"index", w.index},
                            {"row", w.row},
                            {"col", w.col},
                            {"corners", c},
                            {"rectified", {w.rectified.x, w.rectified.y, w.rectified.width,
                                           w.rectified.height}},
                            {"occluded_fraction", w.occluded_fraction}});
  }
  nlohmann::json right = nlohmann::json::array(), up = nlohmann::json::array();
  for (const auto& e : s.right_edges) right.push_back({e.first, e.second});
  for (const auto& e : s.up_edges) up.push_back({e.first, e.second});
  j["edges"] = {{"right", right}, {"up", up}};
  j["corner_order"] = "TL, BL, BR, TR";
  j["grammar"] = s.grammar.toJson();
  j["grammar_convention"] =
      "thesis 6.2: vsplit splits along y (horizontal bar), hsplit along x; ratio and thickness "
      "(bar half-width) are fractions of the split region's extent along the split axis; "
      "applied to every window's glass area (inside the frame)";
  j["rectifying_homography"] = geometry::toArray(s.rectify);
  j["rectified_size"] = {s.rectified_size.width, s.rectified_size.height};
  j["pixels_per_metre"] = s.pixels_per_metre;
  j["wall_style"] = s.wall_style;
  if (s.brick_module.area() > 0)  // §5.2's truth: 2w and h, rectified pixels
    j["brick_module"] = {{"brick_pitch", s.brick_module.width}, {"course_pitch", s.brick_module.height}};
  j["occluders"] = s.occluder_kinds;
  j["masks"] = {{"wall", "wall_mask.png"}, {"occluder", "occluder_mask.png"}};
  return j;
}

void writeFacadeScene(const FacadeScene& scene, const std::filesystem::path& dir) {
  io::writeImage(dir / "image.png", scene.image);
  io::writeImage(dir / "wall_mask.png", scene.wall_mask);
  io::writeImage(dir / "occluder_mask.png", scene.occluder_mask);
  atomicWriteFile(dir / "truth.json", facadeTruthJson(scene).dump(2) + "\n");
}

}  // namespace fl::synth
