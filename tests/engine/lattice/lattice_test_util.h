// Helpers shared by lattice_test.cpp and lattice_solver_test.cpp: synthetic dot grids (an NRT of
// dots with jitter, warp, rotation, distractors, missing dots and noise), the scoring of the
// lattice edges found on them against the grid, the dot-tokenizer options, the IoU of a
// window quad with a box, and a rendered synthetic facade with discovery run on it under the
// default options. Test-private: an unnamed namespace, one copy per test file.
#pragma once

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "engine/core/rng.h"
#include "engine/lattice/lattice.h"
#include "engine/synth/facade.h"
#include "engine/synth/render.h"

namespace fl::lattice {
namespace {

struct DotGrid {
  cv::Mat image;
  int rows = 0, cols = 0;
  double spacing = 0;
  std::vector<cv::Point2d> pos;   // row-major
  std::vector<char> present;      // row-major
};

struct DotGridSpec {
  int rows = 8, cols = 10;
  double spacing = 40;
  double jitter = 1.0;        // px, per dot
  double warp = 0.0;          // px amplitude of a smooth sinusoidal deformation
  double rotation_deg = 0.0;
  int distractors = 0;
  double missing = 0.0;       // fraction of missing dots
  double noise = 0.0;         // grey-level sigma
  std::uint64_t seed = 1;
};

inline DotGrid makeDots(const DotGridSpec& s) {
  Rng rng(s.seed);
  DotGrid g;
  g.rows = s.rows;
  g.cols = s.cols;
  g.spacing = s.spacing;
  const int w = static_cast<int>((s.cols + 2) * s.spacing), h = static_cast<int>((s.rows + 2) * s.spacing);
  g.image = cv::Mat(h, w, CV_8UC1, cv::Scalar(230));
  const double th = s.rotation_deg * CV_PI / 180, c = std::cos(th), sn = std::sin(th);
  const cv::Point2d mid(w / 2.0, h / 2.0);
  for (int r = 0; r < s.rows; ++r)
    for (int k = 0; k < s.cols; ++k) {
      double x = (k + 1.5) * s.spacing - mid.x, y = (r + 1.5) * s.spacing - mid.y;
      x += s.warp * std::sin(y / (3.0 * s.spacing)) + rng.normal(0, s.jitter);
      y += s.warp * std::sin(x / (4.0 * s.spacing)) + rng.normal(0, s.jitter);
      const cv::Point2d p(mid.x + c * x - sn * y, mid.y + sn * x + c * y);
      g.pos.push_back(p);
      const bool here = !rng.bernoulli(s.missing);
      g.present.push_back(here);
      if (here) cv::circle(g.image, cv::Point(cvRound(p.x), cvRound(p.y)), 5, cv::Scalar(30), -1, cv::LINE_AA);
    }
  for (int d = 0; d < s.distractors; ++d) {
    // Distractors between lattice points (never on them).
    for (int tries = 0; tries < 100; ++tries) {
      const cv::Point2d p(rng.uniform(10, w - 10), rng.uniform(10, h - 10));
      bool ok = true;
      for (const auto& q : g.pos) ok = ok && cv::norm(p - q) > 0.35 * s.spacing;
      if (!ok) continue;
      cv::circle(g.image, cv::Point(cvRound(p.x), cvRound(p.y)), 4, cv::Scalar(30), -1, cv::LINE_AA);
      break;
    }
  }
  if (s.noise > 0) {
    cv::Mat n(g.image.size(), CV_32F);
    cv::randn(n, 0, s.noise);  // cv RNG: deterministic for a fixed state
    cv::Mat f;
    g.image.convertTo(f, CV_32F);
    f += n;
    f.convertTo(g.image, CV_8U);
  }
  return g;
}

struct EdgeStats {
  int trueEdges = 0, recovered = 0, found = 0, falseEdges = 0;
  double recall() const { return trueEdges ? double(recovered) / trueEdges : 0; }
  double falseRate() const { return found ? double(falseEdges) / found : 0; }
};

// Grid cell (row-major index) of each node: the present dot within 0.3 spacings, else -1.
inline std::vector<int> gridCells(const DotGrid& g, const LatticeResult& r) {
  const auto& toks = r.graph.tokens;
  std::vector<int> cell(toks.size(), -1);
  for (std::size_t i = 0; i < toks.size(); ++i) {
    double best = 0.3 * g.spacing;
    for (std::size_t p = 0; p < g.pos.size(); ++p)
      if (g.present[p] && cv::norm(toks[i].center - g.pos[p]) < best) {
        best = cv::norm(toks[i].center - g.pos[p]);
        cell[i] = static_cast<int>(p);
      }
  }
  return cell;
}

inline EdgeStats scoreEdges(const DotGrid& g, const LatticeResult& r) {
  const std::vector<int> cell = gridCells(g, r);
  EdgeStats s;
  for (int r0 = 0; r0 < g.rows; ++r0)
    for (int c0 = 0; c0 < g.cols; ++c0) {
      const int p = r0 * g.cols + c0;
      if (!g.present[static_cast<std::size_t>(p)]) continue;
      if (c0 + 1 < g.cols && g.present[static_cast<std::size_t>(p + 1)]) ++s.trueEdges;
      if (r0 > 0 && g.present[static_cast<std::size_t>(p - g.cols)]) ++s.trueEdges;
    }
  for (const auto& e : r.edges) {
    ++s.found;
    const int a = cell[static_cast<std::size_t>(e.from)], b = cell[static_cast<std::size_t>(e.to)];
    if (a < 0 || b < 0) {
      ++s.falseEdges;
      continue;
    }
    const int ra = a / g.cols, ca = a % g.cols, rb = b / g.cols, cb = b % g.cols;
    if (e.dir == Dir::Right && ra == rb && cb == ca + 1) { ++s.recovered; continue; }
    if (e.dir == Dir::Up && ca == cb && rb == ra - 1) { ++s.recovered; continue; }
    // Across missing dots only (the relaxed lattice of §5.1 links over gaps): neither.
    bool gap = false;
    if (e.dir == Dir::Right && ra == rb && cb > ca + 1) {
      gap = true;
      for (int c = ca + 1; c < cb; ++c) gap = gap && !g.present[static_cast<std::size_t>(ra * g.cols + c)];
    }
    if (e.dir == Dir::Up && ca == cb && rb < ra - 1) {
      gap = true;
      for (int q = rb + 1; q < ra; ++q) gap = gap && !g.present[static_cast<std::size_t>(q * g.cols + ca)];
    }
    if (!gap) ++s.falseEdges;
  }
  return s;
}

inline LatticeOptions dotOptions(std::uint64_t seed = 7) {
  LatticeOptions o;
  o.tokenizer = TokenizerKind::Dots;
  o.mcmc.seed = seed;
  return o;
}

inline double quadIoU(const std::array<cv::Point2d, 4>& q, const cv::Rect2d& r) {
  std::vector<cv::Point2f> a, b, inter;
  for (const auto& p : q) a.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  b = {{float(r.x), float(r.y)}, {float(r.x), float(r.y + r.height)},
       {float(r.x + r.width), float(r.y + r.height)}, {float(r.x + r.width), float(r.y)}};
  const double i = cv::intersectConvexConvex(a, b, inter, true);
  const double u = std::abs(cv::contourArea(a)) + r.area() - i;
  return u > 0 ? i / u : 0.0;
}

// A frontal `synth facade` texture (default options but the seed) and the 8-bit BGR image the
// lattice code is given.
struct SynthFacade {
  synth::FacadeTexture texture;
  cv::Mat image;
};

inline SynthFacade synthFacade(std::uint64_t seed) {
  synth::FacadeOptions fo;
  fo.seed = seed;
  SynthFacade f;
  f.texture = synth::generateFacade(fo);
  f.image = synth::toBgr8(f.texture.image);
  return f;
}

// Discovery on synthFacade(seed) under the default LatticeOptions, the MCMC seeded with the same
// seed: the facade, the options used (for re-solves under the same model) and the result.
struct SynthFacadeDiscovery {
  SynthFacade facade;
  LatticeOptions options;
  LatticeResult result;
  double discover_ms = 0;  // wall time of discoverLattice alone (printed, never asserted)
};

inline SynthFacadeDiscovery discoverOnSynthFacade(std::uint64_t seed) {
  SynthFacadeDiscovery d;
  d.facade = synthFacade(seed);
  d.options.mcmc.seed = seed;
  const auto t0 = std::chrono::steady_clock::now();
  d.result = discoverLattice(d.facade.image, d.options);
  d.discover_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return d;
}

}  // namespace
}  // namespace fl::lattice
