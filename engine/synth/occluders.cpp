#include "engine/synth/occluders.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "engine/core/rng.h"

namespace fl::synth {

namespace {

constexpr int kSuper = 3;  // supersampling of sprite masks (anti-aliased silhouettes)

struct Canvas {
  cv::Mat color;  // CV_32FC3, supersampled
  cv::Mat alpha;  // CV_32F, supersampled
  double ppm = 0.0;  // supersampled texels per metre
  cv::Point pt(double xm, double ym) const {
    return {static_cast<int>(std::lround(xm * ppm)), static_cast<int>(std::lround(ym * ppm))};
  }
  int len(double m) const { return std::max(1, static_cast<int>(std::lround(m * ppm))); }
};

Canvas makeCanvas(double wm, double hm, double ppm) {
  Canvas c;
  c.ppm = ppm * kSuper;
  const int w = std::max(2, static_cast<int>(std::ceil(wm * ppm))) * kSuper;
  const int h = std::max(2, static_cast<int>(std::ceil(hm * ppm))) * kSuper;
  c.color = cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0));
  c.alpha = cv::Mat(h, w, CV_32F, cv::Scalar(0));
  return c;
}

void rect(Canvas& c, double x, double y, double w, double h, const cv::Vec3f& col) {
  const cv::Rect r = cv::Rect(c.pt(x, y), c.pt(x + w, y + h)) &
                     cv::Rect(0, 0, c.color.cols, c.color.rows);
  if (r.empty()) return;
  c.color(r).setTo(cv::Scalar(col[0], col[1], col[2]));
  c.alpha(r).setTo(1.0);
}

void disc(Canvas& c, double x, double y, double radius, const cv::Vec3f& col) {
  cv::circle(c.color, c.pt(x, y), c.len(radius), cv::Scalar(col[0], col[1], col[2]), cv::FILLED);
  cv::circle(c.alpha, c.pt(x, y), c.len(radius), cv::Scalar(1.0), cv::FILLED);
}

// A tyre of radius `r` with a hub of radius `hub`, centred at height `y` at each x.
void wheels(Canvas& c, std::initializer_list<double> xs, double y, double r, double hub) {
  for (double wx : xs) {
    disc(c, wx, y, r, cv::Vec3f(25, 25, 25));
    disc(c, wx, y, hub, cv::Vec3f(150, 150, 150));
  }
}

// One of `colours`, each as likely.
cv::Vec3f anyOf(const std::vector<cv::Vec3f>& colours, Rng& rng) {
  return colours[rng.categorical(std::vector<double>(colours.size(), 1.0))];
}

// Multiplies the colour by (1 + amount * noise) where alpha > 0: surface texture.
void texture(Canvas& c, double cellMetres, double amount, std::uint64_t seed) {
  const cv::Mat n = valueNoise(c.color.size(), std::max(2.0, cellMetres * c.ppm), 3, seed);
  for (int y = 0; y < c.color.rows; ++y) {
    auto* p = c.color.ptr<cv::Vec3f>(y);
    const float* q = n.ptr<float>(y);
    for (int x = 0; x < c.color.cols; ++x) p[x] *= 1.0f + static_cast<float>(amount) * q[x];
  }
}

OccluderSprite finish(OccluderKind kind, Canvas& c, double ppm) {
  OccluderSprite s;
  s.kind = kind;
  s.pixels_per_metre = ppm;
  const cv::Size small(c.color.cols / kSuper, c.color.rows / kSuper);
  cv::Mat pre(c.color.size(), CV_32FC3);
  for (int y = 0; y < c.color.rows; ++y) {
    const auto* col = c.color.ptr<cv::Vec3f>(y);
    const float* a = c.alpha.ptr<float>(y);
    auto* p = pre.ptr<cv::Vec3f>(y);
    for (int x = 0; x < c.color.cols; ++x) p[x] = col[x] * a[x];
  }
  cv::resize(pre, s.sprite.premultiplied, small, 0, 0, cv::INTER_AREA);
  cv::resize(c.alpha, s.sprite.alpha, small, 0, 0, cv::INTER_AREA);
  s.width_m = small.width / ppm;
  s.height_m = small.height / ppm;
  return s;
}

OccluderSprite makeTree(double ppm, Rng& rng) {
  const double crownR = rng.uniform(1.8, 2.6);
  const double height = rng.uniform(7.0, 9.5);
  const double w = 2 * crownR + 0.6;
  Canvas c = makeCanvas(w, height, ppm);
  const double cx = w / 2, cy = crownR + 0.3;
  // Trunk.
  const cv::Vec3f bark(40, 60, 80);
  rect(c, cx - 0.17, cy, 0.34, height - cy, bark);
  // Crown: a union of leaf clusters, darker underneath.
  const cv::Vec3f leafBase(rng.uniform(40, 60), rng.uniform(110, 140), rng.uniform(55, 80));
  for (int i = 0; i < 70; ++i) {
    const double a = rng.uniform(0, 2 * std::numbers::pi);
    const double r = crownR * std::sqrt(rng.uniform()) * 0.78;
    const double x = cx + r * std::cos(a), y = cy + r * std::sin(a) * 0.9;
    const double shadeK = 0.75 + 0.45 * (1.0 - (y - (cy - crownR)) / (2 * crownR));
    disc(c, x, y, crownR * rng.uniform(0.18, 0.32),
         leafBase * static_cast<float>(shadeK * rng.uniform(0.85, 1.15)));
  }
  texture(c, 0.12, 0.35, rng.split());
  return finish(OccluderKind::Tree, c, ppm);
}

// A branch from (x, y) (metres) of `length` in direction `angle` (radians, 0 = up), tapering
// from `width`; it forks into two thinner ones until `depth` runs out.
void branch(Canvas& c, double x, double y, double angle, double length, double width, int depth,
            const cv::Vec3f& bark, std::vector<cv::Point2d>& tips, Rng& rng) {
  const double x1 = x + length * std::sin(angle), y1 = y - length * std::cos(angle);
  const int w = std::max(1, c.len(width));
  cv::line(c.color, c.pt(x, y), c.pt(x1, y1), cv::Scalar(bark[0], bark[1], bark[2]), w, cv::LINE_8);
  cv::line(c.alpha, c.pt(x, y), c.pt(x1, y1), cv::Scalar(1.0), w, cv::LINE_8);
  if (depth == 0) {
    tips.emplace_back(x1, y1);
    return;
  }
  for (int side = -1; side <= 1; side += 2)
    branch(c, x1, y1, angle + side * rng.uniform(0.3, 0.7), length * rng.uniform(0.6, 0.8), width * 0.62,
           depth - 1, bark * static_cast<float>(rng.uniform(0.9, 1.1)), tips, rng);
}

OccluderSprite makeBranchyTreeImpl(double ppm, Rng& rng) {
  const double height = rng.uniform(8.0, 11.0);
  const double w = rng.uniform(6.0, 8.0);
  Canvas c = makeCanvas(w, height, ppm);
  const double cx = w / 2;
  const cv::Vec3f bark(rng.uniform(35, 55), rng.uniform(55, 75), rng.uniform(75, 100));
  const double trunkTop = height * rng.uniform(0.45, 0.55);
  rect(c, cx - 0.2, trunkTop, 0.4, height - trunkTop, bark);
  std::vector<cv::Point2d> tips;
  const int limbs = 3 + static_cast<int>(rng.uniform(0, 2.99));
  for (int i = 0; i < limbs; ++i)
    branch(c, cx, trunkTop + 0.1, rng.uniform(-0.9, 0.9), trunkTop * rng.uniform(0.35, 0.5), 0.26, 3, bark,
           tips, rng);
  // Sparse leaf clusters at the twigs' ends.
  const cv::Vec3f leaf(rng.uniform(40, 60), rng.uniform(100, 135), rng.uniform(60, 85));
  for (const cv::Point2d& t : tips)
    if (rng.uniform() < 0.6) disc(c, t.x, t.y, rng.uniform(0.25, 0.5), leaf * static_cast<float>(rng.uniform(0.8, 1.15)));
  texture(c, 0.08, 0.3, rng.split());
  return finish(OccluderKind::Tree, c, ppm);
}

OccluderSprite makePole(double ppm, Rng& rng) {
  const double height = rng.uniform(5.5, 7.0);
  const double pw = rng.uniform(0.16, 0.24);
  const double arm = 1.2;
  Canvas c = makeCanvas(arm + pw + 0.3, height, ppm);
  const double x0 = 0.15;
  const float base = static_cast<float>(rng.uniform(60, 110));
  // Cylinder shading across the pole.
  const int steps = 8;
  for (int i = 0; i < steps; ++i) {
    const double t = (i + 0.5) / steps;
    const float k = static_cast<float>(0.55 + 0.8 * std::sin(std::numbers::pi * t * 0.9 + 0.2));
    rect(c, x0 + pw * i / steps, 0.35, pw / steps + 1e-3, height - 0.35, cv::Vec3f(base, base, base) * k);
  }
  rect(c, x0, height - 0.9, pw * 1.4, 0.9, cv::Vec3f(base, base, base) * 0.7f);  // base
  rect(c, x0, 0.35, arm, 0.08, cv::Vec3f(base, base, base));                      // arm
  rect(c, x0 + arm - 0.35, 0.15, 0.5, 0.25, cv::Vec3f(50, 50, 50));                // lamp head
  rect(c, x0 + arm - 0.3, 0.38, 0.4, 0.07, cv::Vec3f(200, 235, 245));              // glass
  return finish(OccluderKind::Pole, c, ppm);
}

OccluderSprite makeCar(double ppm, Rng& rng) {
  const double L = rng.uniform(3.9, 4.7), H = rng.uniform(1.4, 1.6);
  Canvas c = makeCanvas(L, H, ppm);
  const std::vector<cv::Vec3f> paints = {{40, 40, 170}, {150, 80, 30}, {200, 200, 200},
                                         {30, 30, 30},  {60, 130, 60}, {40, 160, 200}};
  const cv::Vec3f paint = anyOf(paints, rng);
  const double body = H * 0.55;
  rect(c, 0.05, H - body - 0.25, L - 0.1, body, paint);
  // Cabin (a trapezoid) with windows.
  const std::vector<cv::Point> cabin = {c.pt(L * 0.22, H - body - 0.25), c.pt(L * 0.32, 0.05),
                                        c.pt(L * 0.7, 0.05), c.pt(L * 0.84, H - body - 0.25)};
  cv::fillConvexPoly(c.color, cabin, cv::Scalar(paint[0], paint[1], paint[2]));
  cv::fillConvexPoly(c.alpha, cabin, cv::Scalar(1.0));
  const std::vector<cv::Point> win = {c.pt(L * 0.27, H - body - 0.3), c.pt(L * 0.345, 0.12),
                                      c.pt(L * 0.675, 0.12), c.pt(L * 0.78, H - body - 0.3)};
  cv::fillConvexPoly(c.color, win, cv::Scalar(80, 60, 45));
  rect(c, L * 0.5, 0.1, 0.08, H - body - 0.35, paint * 0.8f);  // B pillar
  rect(c, 0.05, H - body - 0.25 + body * 0.45, L - 0.1, 0.04, paint * 0.6f);  // door line
  rect(c, L - 0.25, H - body - 0.15, 0.18, 0.12, cv::Vec3f(180, 230, 250));  // headlight
  wheels(c, {L * 0.2, L * 0.8}, H - 0.32, 0.32, 0.16);
  texture(c, 0.3, 0.06, rng.split());
  return finish(OccluderKind::Car, c, ppm);
}

OccluderSprite makeVan(double ppm, Rng& rng) {
  const double L = rng.uniform(5.2, 6.2), H = rng.uniform(2.3, 2.7);
  Canvas c = makeCanvas(L, H, ppm);
  const std::vector<cv::Vec3f> paints = {{235, 235, 235}, {40, 40, 170}, {150, 90, 30},
                                         {30, 140, 220}};
  const cv::Vec3f paint = anyOf(paints, rng);
  const double box = L * 0.72;
  rect(c, 0.05, 0.05, box, H - 0.4, paint);                          // cargo box
  rect(c, box + 0.05, H * 0.3, L - box - 0.1, H * 0.7 - 0.35, paint * 0.95f);  // cab
  rect(c, box + 0.15, H * 0.36, L - box - 0.35, H * 0.25, cv::Vec3f(80, 60, 45));  // cab window
  rect(c, 0.05, H - 0.55, L - 0.1, 0.12, paint * 0.55f);              // bumper line
  // Lettering / logo on the box.
  const cv::Vec3f ink = paint[0] > 200 ? cv::Vec3f(40, 40, 160) : cv::Vec3f(240, 240, 240);
  for (int i = 0; i < 4; ++i)
    rect(c, 0.4 + i * box * 0.2, H * 0.3, box * 0.14, H * 0.18, ink);
  rect(c, 0.4, H * 0.56, box * 0.7, H * 0.06, ink);
  wheels(c, {L * 0.16, L * 0.82}, H - 0.36, 0.36, 0.17);
  texture(c, 0.3, 0.05, rng.split());
  return finish(OccluderKind::Van, c, ppm);
}

OccluderSprite makeSign(double ppm, Rng& rng) {
  const double w = rng.uniform(1.8, 2.6), h = rng.uniform(1.0, 1.4);
  Canvas c = makeCanvas(w, h, ppm);
  const std::vector<cv::Vec3f> grounds = {{150, 60, 20}, {30, 30, 180}, {40, 120, 40},
                                          {20, 170, 230}};
  const cv::Vec3f ground = anyOf(grounds, rng);
  rect(c, 0, 0, w, h, cv::Vec3f(235, 235, 235));
  rect(c, 0.06, 0.06, w - 0.12, h - 0.12, ground);
  // "Lettering": bars of random lengths.
  for (int line = 0; line < 3; ++line) {
    double x = 0.15;
    const double y = 0.15 + line * (h - 0.3) / 3.0;
    while (x < w - 0.3) {
      const double l = rng.uniform(0.06, 0.3);
      rect(c, x, y, std::min(l, w - 0.15 - x), (h - 0.3) / 3.0 * 0.6, cv::Vec3f(240, 240, 240));
      x += l + rng.uniform(0.04, 0.12);
    }
  }
  return finish(OccluderKind::Sign, c, ppm);
}

}  // namespace

std::string toString(OccluderKind kind) {
  switch (kind) {
    case OccluderKind::Tree: return "tree";
    case OccluderKind::Pole: return "pole";
    case OccluderKind::Car: return "car";
    case OccluderKind::Van: return "van";
    case OccluderKind::Sign: return "sign";
  }
  return "unknown";
}

OccluderSprite makeOccluder(OccluderKind kind, double pixels_per_metre, std::uint64_t seed) {
  Rng rng(seed);
  switch (kind) {
    case OccluderKind::Tree: return makeTree(pixels_per_metre, rng);
    case OccluderKind::Pole: return makePole(pixels_per_metre, rng);
    case OccluderKind::Car: return makeCar(pixels_per_metre, rng);
    case OccluderKind::Van: return makeVan(pixels_per_metre, rng);
    case OccluderKind::Sign: return makeSign(pixels_per_metre, rng);
  }
  return makeTree(pixels_per_metre, rng);
}

OccluderSprite makeBranchyTree(double pixels_per_metre, std::uint64_t seed) {
  Rng rng(seed);
  return makeBranchyTreeImpl(pixels_per_metre, rng);
}

}  // namespace fl::synth
