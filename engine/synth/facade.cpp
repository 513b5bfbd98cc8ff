#include "engine/synth/facade.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/synth/render.h"

namespace fl::synth {

namespace {

constexpr double kCornice = 0.55;   // metres: cornice band under the roof edge
constexpr double kRoofEdge = 0.3;   // metres: dark roof edge / parapet coping
// Drawing supersampling factor (anti-aliasing): 2, or 1 for large textures (whose details are
// several pixels wide anyway), set per call of generateFacade.
thread_local int kSuper = 2;

cv::Vec3f mix(const cv::Vec3f& a, const cv::Vec3f& b, double t) {
  const float tf = static_cast<float>(std::clamp(t, 0.0, 1.0));
  return a * (1.0f - tf) + b * tf;
}

// Rectangle in 1x texture pixels -> integer rectangle of the supersampled canvas.
cv::Rect superRect(const cv::Rect2d& r) {
  const int x0 = static_cast<int>(std::lround(r.x * kSuper));
  const int y0 = static_cast<int>(std::lround(r.y * kSuper));
  const int x1 = static_cast<int>(std::lround((r.x + r.width) * kSuper));
  const int y1 = static_cast<int>(std::lround((r.y + r.height) * kSuper));
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

void fill(cv::Mat& canvas, const cv::Rect2d& r, const cv::Vec3f& color) {
  const cv::Rect s = superRect(r) & cv::Rect(0, 0, canvas.cols, canvas.rows);
  if (!s.empty()) canvas(s).setTo(cv::Scalar(color[0], color[1], color[2]));
}

void shade(cv::Mat& canvas, const cv::Rect2d& r, double factor) {
  const cv::Rect s = superRect(r) & cv::Rect(0, 0, canvas.cols, canvas.rows);
  if (!s.empty()) canvas(s) *= factor;
}

cv::Vec3f jitterColor(Rng& rng, const cv::Vec3f& c, double rel) {
  const double k = 1.0 + rng.uniform(-rel, rel);
  return c * static_cast<float>(k);
}

SplitNode leaf() { return SplitNode{}; }
SplitNode split(const std::string& rule, double ratio, double th, SplitNode a, SplitNode b) {
  SplitNode n;
  n.rule = rule;
  n.ratio = ratio;
  n.thickness = th;
  n.children = {std::move(a), std::move(b)};
  return n;
}

// Window-interior grammars of typical facades (§6.2, Fig. 6.3): casements, transoms, sashes.
SplitNode randomGrammar(Rng& rng, double bar_w, double bar_h) {
  // bar_w / bar_h: bar half-width as a fraction of the glass width / height.
  switch (rng.uniformInt(0, 3)) {
    case 0:  // transom light over two casements
      return split("vsplit", rng.uniform(0.24, 0.34), bar_h, leaf(),
                   split("hsplit", 0.5, bar_w, leaf(), leaf()));
    case 1: {  // three panes (the second split is 0.5 of what is left: symmetric)
      const double th2 = bar_w * 1.5;
      return split("hsplit", 1.0 / 3.0, bar_w, leaf(), split("hsplit", 0.5, th2, leaf(), leaf()));
    }
    case 2:  // two casements
      return split("hsplit", 0.5, bar_w, leaf(), leaf());
    default:  // sash window: two rows of two panes
      return split("vsplit", 0.5, bar_h, split("hsplit", 0.5, bar_w, leaf(), leaf()),
                   split("hsplit", 0.5, bar_w, leaf(), leaf()));
  }
}

// The brick module at `ppm`: brick pitch (length incl. mortar, at least 18 px) and course pitch
// (height incl. mortar, at least 6 px), texture pixels.
cv::Size2d brickModule(double ppm) { return {std::max(0.25 * ppm, 18.0), std::max(0.083 * ppm, 6.0)}; }

void paintBrick(cv::Mat& canvas, const cv::Rect2d& area, double ppm, const cv::Vec3f& brick,
                const cv::Vec3f& mortar, Rng& rng) {
  fill(canvas, area, mortar);
  const double bw = brickModule(ppm).width, bh = brickModule(ppm).height;
  const double gap = std::max(0.01 * ppm, 1.5);  // mortar joint
  int course = 0;
  for (double y = area.y; y < area.y + area.height; y += bh, ++course) {
    const double offset = (course % 2) ? -bw * 0.5 : 0.0;
    for (double x = area.x + offset; x < area.x + area.width; x += bw) {
      const cv::Vec3f c = jitterColor(rng, brick, 0.12);
      cv::Rect2d r(x, y, bw - gap, bh - gap);
      r &= area;
      if (r.width > 0 && r.height > 0) fill(canvas, r, c);
    }
  }
}

void paintGlass(cv::Mat& canvas, const cv::Rect2d& r, const cv::Vec3f& dark,
                const cv::Vec3f& light, double streak, Rng& rng) {
  const cv::Rect s = superRect(r) & cv::Rect(0, 0, canvas.cols, canvas.rows);
  if (s.empty()) return;
  const double curtain = rng.bernoulli(0.3) ? rng.uniform(0.3, 0.7) : 0.0;  // drawn curtain
  const cv::Vec3f curtainColor = jitterColor(rng, cv::Vec3f(190, 205, 215), 0.08);
  for (int y = 0; y < s.height; ++y) {
    auto* p = canvas.ptr<cv::Vec3f>(s.y + y) + s.x;
    const double v = (y + 0.5) / s.height;
    for (int x = 0; x < s.width; ++x) {
      const double u = (x + 0.5) / s.width;
      // Sky reflection: lighter at the top, a diagonal bright streak.
      double t = 0.65 * (1.0 - v) + 0.2 * u;
      const double d = u + v - streak;
      t += 0.45 * std::exp(-d * d / 0.02);
      cv::Vec3f c = mix(dark, light, t);
      if (curtain > 0.0 && u < curtain * 0.5) c = mix(c, curtainColor, 0.7);
      p[x] = c;
    }
  }
}

}  // namespace

int SplitNode::leafCount() const {
  if (children.empty()) return 1;
  int n = 0;
  for (const auto& c : children) n += c.leafCount();
  return n;
}

nlohmann::json SplitNode::toJson() const {
  nlohmann::json j;
  j["rule"] = rule;
  if (rule != "leaf") {
    j["ratio"] = ratio;
    j["thickness"] = thickness;
    j["children"] = nlohmann::json::array();
    for (const auto& c : children) j["children"].push_back(c.toJson());
  }
  return j;
}

void applyGrammar(const SplitNode& node, const cv::Rect2d& region, std::vector<cv::Rect2d>& leaves,
                  std::vector<cv::Rect2d>& bars) {
  if (node.rule == "leaf" || node.children.size() != 2) {
    leaves.push_back(region);
    return;
  }
  const double x = region.x, y = region.y, w = region.width, h = region.height;
  if (node.rule == "vsplit") {  // §6.2: split along y at a*h, bar of half-width th
    const double hs = node.ratio * h, th = node.thickness * h;
    bars.emplace_back(x, y + hs - th, w, 2 * th);
    applyGrammar(node.children[0], {x, y, w, hs - th}, leaves, bars);
    applyGrammar(node.children[1], {x, y + hs + th, w, h - hs - th}, leaves, bars);
  } else {  // hsplit: split along x
    const double ws = node.ratio * w, th = node.thickness * w;
    bars.emplace_back(x + ws - th, y, 2 * th, h);
    applyGrammar(node.children[0], {x, y, ws - th, h}, leaves, bars);
    applyGrammar(node.children[1], {x + ws + th, y, w - ws - th, h}, leaves, bars);
  }
}

void FacadeOptions::Check() const {
  require(rows >= 1 && rows <= 40, "rows", "must be in [1, 40]");
  require(cols >= 1 && cols <= 80, "cols", "must be in [1, 80]");
  require(pixels_per_metre >= 5 && pixels_per_metre <= 400, "pixels_per_metre",
          "must be in [5, 400]");
  require(floor_height > 0 && window_height > 0 && window_height < floor_height * 0.85,
          "window_height", "must be positive and below 85% of floor_height");
  require(column_spacing > 0 && window_width > 0 && window_width < column_spacing * 0.85,
          "window_width", "must be positive and below 85% of column_spacing");
  require(window_variation >= 0 && window_variation <= 0.2, "window_variation",
          "must be in [0, 0.2]");
  require(position_jitter >= 0 && position_jitter <= 0.2, "position_jitter",
          "must be in [0, 0.2] metres");
  require(extra_left >= 0 && extra_right >= 0 && extra_left + extra_right <= 200, "extra_left",
          "extra wall widths must be in [0, 200] metres");
  require(side_margin >= 0 && ground_floor_height >= 2.8 && sky_height >= 0 &&
              pavement_height >= 0,
          "side_margin", "margins must be non-negative and the ground floor at least 2.8 m");
  require(wall == "auto" || wall == "brick" || wall == "plaster", "wall",
          "must be brick, plaster or auto");
  const cv::Size2d m = facadeSizeMetres(*this);
  require(m.width * pixels_per_metre * m.height * pixels_per_metre < 16e6, "pixels_per_metre",
          "texture would exceed 16 megapixels");
}

cv::Size2d facadeSizeMetres(const FacadeOptions& o) {
  return {2 * o.side_margin + o.extra_left + o.extra_right + o.cols * o.column_spacing,
          o.sky_height + kRoofEdge + kCornice + o.rows * o.floor_height + o.ground_floor_height +
              o.pavement_height};
}

FacadeTexture generateFacade(const FacadeOptions& o) {
  o.Check();
  Rng rng(o.seed);
  const double ppm = o.pixels_per_metre;
  const cv::Size2d sm = facadeSizeMetres(o);
  const cv::Size size(static_cast<int>(std::ceil(sm.width * ppm)),
                      static_cast<int>(std::ceil(sm.height * ppm)));
  FacadeTexture tex;
  tex.rows = o.rows;
  tex.cols = o.cols;
  tex.pixels_per_metre = ppm;
  tex.wall_style = o.wall == "auto" ? (rng.bernoulli(0.5) ? "brick" : "plaster") : o.wall;

  const double W = size.width;
  const double yRoof = o.sky_height * ppm;
  const double yCornice = yRoof + kRoofEdge * ppm;
  const double yFloors = yCornice + kCornice * ppm;
  const double yGround = yFloors + o.rows * o.floor_height * ppm;
  const double yPavement = yGround + o.ground_floor_height * ppm;
  tex.building = cv::Rect2d(0, yRoof, W, yPavement - yRoof);

  // Palette.
  const bool brick = tex.wall_style == "brick";
  const cv::Vec3f wallColor =
      brick ? jitterColor(rng, cv::Vec3f(60, 75, 150), 0.15)   // BGR red-brown brick
            : jitterColor(rng, rng.bernoulli(0.5) ? cv::Vec3f(150, 185, 205)   // ochre plaster
                                                  : cv::Vec3f(175, 178, 180),  // grey plaster
                          0.08);
  const cv::Vec3f mortar = jitterColor(rng, cv::Vec3f(165, 170, 175), 0.05);
  const cv::Vec3f frameColor = rng.bernoulli(0.6) ? jitterColor(rng, cv::Vec3f(225, 228, 230), 0.04)
                                                  : jitterColor(rng, cv::Vec3f(40, 60, 45), 0.2);
  const cv::Vec3f stone = jitterColor(rng, cv::Vec3f(170, 185, 195), 0.06);
  const cv::Vec3f glassDark = jitterColor(rng, cv::Vec3f(70, 55, 40), 0.15);
  const cv::Vec3f glassLight = jitterColor(rng, cv::Vec3f(215, 195, 170), 0.08);
  // Layout draws come from `rng`, texture detail from `paint`: the layout (windows, grammar,
  // door) of a seed does not depend on the texture's size or resolution.
  Rng paint(rng.split());

  kSuper = size.area() > 3'000'000 ? 1 : 2;
  cv::Mat canvas(size.height * kSuper, size.width * kSuper, CV_32FC3, cv::Scalar::all(0));
  // Sky gradient (painted on the plane: a simplification that keeps the truth exact).
  for (int y = 0; y < static_cast<int>(std::lround(yRoof * kSuper)); ++y) {
    const double t = y / std::max(1.0, yRoof * kSuper);
    canvas.row(y).setTo(cv::Scalar(235 - 20 * t, 205 - 10 * t, 175 - 5 * t));
  }
  // Wall.
  const cv::Rect2d wallArea(0, yFloors, W, yPavement - yFloors);
  if (brick) {
    paintBrick(canvas, wallArea, ppm, wallColor, mortar, paint);
    tex.brick_module = brickModule(ppm);
  } else {
    fill(canvas, wallArea, wallColor);
  }
  // Roof edge and cornice with dentils (corners for feature detectors).
  fill(canvas, {0, yRoof, W, kRoofEdge * ppm}, jitterColor(paint, cv::Vec3f(70, 72, 75), 0.1));
  fill(canvas, {0, yCornice, W, kCornice * ppm}, stone);
  fill(canvas, {0, yCornice + kCornice * ppm * 0.78, W, kCornice * ppm * 0.22}, stone * 0.8f);
  for (double x = 0.2 * ppm; x < W; x += 0.5 * ppm)
    fill(canvas, {x, yCornice + kCornice * ppm * 0.35, 0.22 * ppm, kCornice * ppm * 0.35},
         stone * 0.72f);
  // Ground floor: rusticated stone band with a door.
  fill(canvas, {0, yGround, W, yPavement - yGround}, stone * 0.92f);
  for (double y = yGround + 0.5 * ppm; y < yPavement - 0.1 * ppm; y += 0.5 * ppm)
    fill(canvas, {0, y, W, std::max(1.0, 0.04 * ppm)}, stone * 0.65f);
  fill(canvas, {0, yGround, W, std::max(1.0, 0.12 * ppm)}, stone * 0.75f);  // string course
  const int doorCol = rng.uniformInt(0, o.cols - 1);
  const double doorX = (o.extra_left + o.side_margin + (doorCol + 0.5) * o.column_spacing) * ppm;
  const cv::Rect2d door(doorX - 0.65 * ppm, yPavement - 2.6 * ppm, 1.3 * ppm, 2.6 * ppm);
  fill(canvas, door, frameColor * 0.9f);
  const cv::Vec3f doorWood = jitterColor(paint, cv::Vec3f(35, 55, 85), 0.2);
  const double df = std::max(1.5, 0.08 * ppm);
  fill(canvas, {door.x + df, door.y + df, door.width / 2 - 1.5 * df, door.height - df}, doorWood);
  fill(canvas, {door.x + door.width / 2 + 0.5 * df, door.y + df, door.width / 2 - 1.5 * df,
                door.height - df},
       doorWood);
  // Pavement.
  fill(canvas, {0, yPavement, W, size.height - yPavement},
       jitterColor(paint, cv::Vec3f(120, 122, 125), 0.08));

  // Windows: per-floor sizes, per-window jitter.
  const double frameT = std::max(1.5, 0.08 * ppm);
  const double barHalf = std::max(0.75, 0.035 * ppm);
  std::vector<double> floorW(static_cast<std::size_t>(o.rows)), floorH(floorW.size());
  for (int r = 0; r < o.rows; ++r) {
    floorW[static_cast<std::size_t>(r)] = o.window_width * (1 + rng.uniform(-1, 1) * o.window_variation);
    floorH[static_cast<std::size_t>(r)] = o.window_height * (1 + rng.uniform(-1, 1) * o.window_variation);
  }
  const double glassW0 = o.window_width * ppm - 2 * frameT;
  const double glassH0 = o.window_height * ppm - 2 * frameT;
  tex.grammar = randomGrammar(rng, barHalf / glassW0, barHalf / glassH0);
  const cv::Vec3f sill = stone * 1.05f;
  for (int r = 0; r < o.rows; ++r) {
    const double ww = floorW[static_cast<std::size_t>(r)] * ppm;
    const double wh = floorH[static_cast<std::size_t>(r)] * ppm;
    const double floorTop = yFloors + r * o.floor_height * ppm;
    for (int c = 0; c < o.cols; ++c) {
      const double cx = (o.extra_left + o.side_margin + (c + 0.5) * o.column_spacing) * ppm +
                        rng.normal(0, o.position_jitter * ppm);
      const double top = floorTop + (o.floor_height * ppm - wh) * 0.55 +
                         rng.normal(0, o.position_jitter * ppm);
      FacadeWindow w;
      w.row = r;
      w.col = c;
      w.rect = cv::Rect2d(cx - ww / 2, top, ww, wh);
      w.glass = cv::Rect2d(w.rect.x + frameT, w.rect.y + frameT, ww - 2 * frameT, wh - 2 * frameT);
      // Sill and lintel.
      fill(canvas, {w.rect.x - 0.1 * ppm, w.rect.y + wh, ww + 0.2 * ppm, 0.12 * ppm}, sill);
      fill(canvas, {w.rect.x - 0.05 * ppm, w.rect.y + wh + 0.12 * ppm, ww + 0.1 * ppm,
                    std::max(1.0, 0.04 * ppm)},
           sill * 0.55f);  // shadow under the sill
      fill(canvas, {w.rect.x - 0.08 * ppm, w.rect.y - 0.22 * ppm, ww + 0.16 * ppm, 0.2 * ppm},
           brick ? stone : wallColor * 0.88f);
      fill(canvas, w.rect, frameColor);
      std::vector<cv::Rect2d> leaves, bars;
      applyGrammar(tex.grammar, w.glass, leaves, bars);
      const double streak = paint.uniform(0.6, 1.4);
      for (const auto& l : leaves) paintGlass(canvas, l, glassDark, glassLight, streak, paint);
      // Recess shadow along the top and left of the glass.
      shade(canvas, {w.glass.x, w.glass.y, w.glass.width, std::max(1.0, 0.07 * ppm)}, 0.6);
      shade(canvas, {w.glass.x, w.glass.y, std::max(1.0, 0.05 * ppm), w.glass.height}, 0.75);
      tex.windows.push_back(w);
    }
  }

  // Staining and fine grain over the whole building, then band-limit.
  cv::Mat big;
  cv::resize(canvas, big, size, 0, 0, cv::INTER_AREA);
  const cv::Mat stain = valueNoise(size, 28.0, 3, paint.split());
  const cv::Mat grain = valueNoise(size, 2.0, 1, paint.split());
  const int yR = static_cast<int>(std::lround(yRoof));
  for (int y = yR; y < size.height; ++y) {
    auto* p = big.ptr<cv::Vec3f>(y);
    const float* s = stain.ptr<float>(y);
    const float* g = grain.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) p[x] *= 1.0f + 0.07f * s[x] + 0.04f * g[x];
  }
  cv::GaussianBlur(big, tex.image, cv::Size(0, 0), 0.8);

  // Wall mask: the building surface minus roof edge/cornice, windows with sills and lintels,
  // and the door.
  tex.wall_mask = cv::Mat(size, CV_8U, cv::Scalar(0));
  auto maskRect = [&](const cv::Rect2d& r, int v) {
    const cv::Rect i(static_cast<int>(std::floor(r.x)), static_cast<int>(std::floor(r.y)),
                     static_cast<int>(std::ceil(r.x + r.width) - std::floor(r.x)),
                     static_cast<int>(std::ceil(r.y + r.height) - std::floor(r.y)));
    const cv::Rect c = i & cv::Rect(0, 0, size.width, size.height);
    if (!c.empty()) tex.wall_mask(c).setTo(v);
  };
  maskRect({0, yFloors, W, yPavement - yFloors}, 255);
  for (const auto& w : tex.windows) {
    maskRect({w.rect.x - 0.1 * ppm, w.rect.y - 0.22 * ppm, w.rect.width + 0.2 * ppm,
              w.rect.height + 0.42 * ppm},
             0);
  }
  maskRect(door, 0);
  return tex;
}

}  // namespace fl::synth
