#include "engine/semantics/completion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::semantics {

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  double m = *mid;
  if (v.size() % 2 == 0) m = (m + *std::max_element(v.begin(), mid)) / 2;
  return m;
}

cv::Point2d centre(const cv::Rect2d& r) { return {r.x + r.width / 2, r.y + r.height / 2}; }

// Median magnitude of the t-vector along one axis: nearest neighbour offsets first (robust to a
// missing neighbour: most gaps are one cell), then every same-row/column pair divided by its
// integer cell count, near that first guess.
double spacing(const std::vector<GridWindow>& w, bool horizontal, double along, double across) {
  std::vector<double> nearest;
  for (std::size_t i = 0; i < w.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    const cv::Point2d ci = centre(w[i].rect);
    for (std::size_t j = 0; j < w.size(); ++j) {
      const cv::Point2d d = centre(w[j].rect) - ci;
      const double a = horizontal ? d.x : d.y, b = horizontal ? d.y : d.x;
      if (a > 0.5 * along && std::abs(b) < 0.5 * across) best = std::min(best, a);
    }
    if (std::isfinite(best)) nearest.push_back(best);
  }
  if (nearest.empty()) return 0.0;
  const double t0 = median(nearest);
  std::vector<double> refined;
  for (std::size_t i = 0; i < w.size(); ++i)
    for (std::size_t j = 0; j < w.size(); ++j) {
      const cv::Point2d d = centre(w[j].rect) - centre(w[i].rect);
      const double a = horizontal ? d.x : d.y, b = horizontal ? d.y : d.x;
      if (a <= 0.5 * along || std::abs(b) >= 0.5 * across) continue;
      const double k = std::round(a / t0);
      if (k >= 1 && std::abs(a / k - t0) < 0.25 * t0) refined.push_back(a / k);
    }
  return refined.empty() ? t0 : median(refined);
}

double fracDev(double v) { return v - std::round(v); }

}  // namespace

cv::Rect2d boundingBox(const std::array<cv::Point2d, 4>& q) {
  double x0 = q[0].x, y0 = q[0].y, x1 = q[0].x, y1 = q[0].y;
  for (const auto& p : q) x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  return {x0, y0, x1 - x0, y1 - y0};
}

std::array<cv::Point2d, 4> quadOf(const cv::Rect2d& r) {
  return {cv::Point2d(r.x, r.y), cv::Point2d(r.x, r.y + r.height), cv::Point2d(r.x + r.width, r.y + r.height),
          cv::Point2d(r.x + r.width, r.y)};
}

GridParams estimateGrid(std::vector<GridWindow>& w) {
  if (w.size() < 2)
    throw InputError("lattice", "has " + std::to_string(w.size()) + " window(s); completion needs at least 2");
  std::vector<double> ws, hs;
  for (const auto& g : w) {
    if (!(g.rect.width > 0 && g.rect.height > 0) || !std::isfinite(g.rect.x) || !std::isfinite(g.rect.y))
      throw InputError("lattice", "has a degenerate window (zero or non-finite size)");
    ws.push_back(g.rect.width);
    hs.push_back(g.rect.height);
  }
  GridParams p;
  p.width = median(ws);
  p.height = median(hs);
  p.tx = spacing(w, true, p.width, p.height);
  p.ty = spacing(w, false, p.height, p.width);
  if (p.tx <= 0 && p.ty <= 0)
    throw InputError("lattice", "its windows have no horizontal or vertical neighbours (not a lattice)");
  // A single row (or column): the missing t-vector is taken from the window's aspect, only so
  // that cells have a size; completion does not extend along that axis.
  const bool oneRow = p.ty <= 0, oneCol = p.tx <= 0;
  if (oneRow) p.ty = p.tx * p.height / p.width;
  if (oneCol) p.tx = p.ty * p.width / p.height;
  // The most likely node as origin: the one the grid anchored at it explains best (sum of
  // truncated squared offsets of all other nodes from their nearest grid point, in cells).
  double bestScore = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < w.size(); ++i) {
    const cv::Point2d ci = centre(w[i].rect);
    double s = 0;
    for (const auto& g : w) {
      const cv::Point2d d = centre(g.rect) - ci;
      const double e = std::hypot(fracDev(d.x / p.tx), fracDev(d.y / p.ty));
      s += std::min(e, 0.5) * std::min(e, 0.5);
    }
    if (s < bestScore - 1e-12) bestScore = s, p.origin_window = static_cast<int>(i);
  }
  const cv::Point2d o = centre(w[static_cast<std::size_t>(p.origin_window)].rect);
  int r0 = std::numeric_limits<int>::max(), c0 = r0, r1 = std::numeric_limits<int>::min(), c1 = r1;
  for (auto& g : w) {
    const cv::Point2d d = centre(g.rect) - o;
    g.col = static_cast<int>(std::lround(d.x / p.tx));
    g.row = static_cast<int>(std::lround(d.y / p.ty));
    r0 = std::min(r0, g.row), r1 = std::max(r1, g.row), c0 = std::min(c0, g.col), c1 = std::max(c1, g.col);
  }
  for (auto& g : w) g.row -= r0, g.col -= c0;
  p.origin = cv::Point2d(o.x + c0 * p.tx, o.y + r0 * p.ty);
  p.rows = r1 - r0 + 1;
  p.cols = c1 - c0 + 1;
  return p;
}

CompletionMode completionModeFromString(const std::string& s) {
  if (s == "regular") return CompletionMode::Regular;
  if (s == "adaptive") return CompletionMode::Adaptive;
  throw OptionError("mode", "must be \"regular\" or \"adaptive\", not \"" + s + "\"");
}

std::string toString(CompletionMode m) { return m == CompletionMode::Regular ? "regular" : "adaptive"; }

void CompletionOptions::Check() const {
  require(extend >= 0 && extend <= 10, "extend", "must be in [0, 10]");
  require(extent_tolerance >= 0 && extent_tolerance <= 1, "extent_tolerance", "must be in [0, 1]");
  require(max_wall_fraction > 0 && max_wall_fraction <= 1, "max_wall_fraction", "must be in (0, 1]");
  require(duplicate_overlap > 0 && duplicate_overlap < 1, "duplicate_overlap", "must be in (0, 1)");
  require(ring > 0 && ring <= 2, "ring", "must be in (0, 2]");
  require(min_ring_wall >= 0 && min_ring_wall <= 1, "min_ring_wall", "must be in [0, 1]");
  require(min_confidence >= 0 && min_confidence <= 1, "min_confidence", "must be in [0, 1]");
  require(heat_shrink > 0.1 && heat_shrink <= 1, "heat_shrink", "must be in (0.1, 1]");
}

namespace {
// Mean of a CV_32F map over the ring of `ringFrac` x the box's size around `box` (the box itself
// left out), clipped to the map; -1 when the ring is entirely outside it.
double ringMean(const cv::Mat& m, const cv::Rect2d& box, double ringFrac) {
  const cv::Rect bounds(0, 0, m.cols, m.rows);
  const double dx = ringFrac * box.width, dy = ringFrac * box.height;
  const cv::Rect outer = cv::Rect(cv::Point(static_cast<int>(std::floor(box.x - dx)), static_cast<int>(std::floor(box.y - dy))),
                                  cv::Point(static_cast<int>(std::ceil(box.br().x + dx)), static_cast<int>(std::ceil(box.br().y + dy)))) &
                         bounds;
  const cv::Rect inner = cv::Rect(cv::Point(static_cast<int>(std::floor(box.x)), static_cast<int>(std::floor(box.y))),
                                  cv::Point(static_cast<int>(std::ceil(box.br().x)), static_cast<int>(std::ceil(box.br().y)))) &
                         bounds;
  const double outerArea = outer.area(), innerArea = inner.area();
  if (outerArea - innerArea <= 0) return -1.0;
  const double sum = cv::sum(m(outer))[0] - (innerArea > 0 ? cv::sum(m(inner))[0] : 0.0);
  return sum / (outerArea - innerArea);
}

double windowHeat(const lattice::WindowHeatmap& h, const cv::Rect2d& box, double shrink) {
  const double w = box.width * shrink, hh = box.height * shrink;
  return h.meanIn({box.x + 0.5 * (box.width - w), box.y + 0.5 * (box.height - hh), w, hh});
}
}  // namespace

CompletionResult completeLattice(const std::vector<cv::Rect2d>& rects, cv::Size imageSize,
                                 const CompletionOptions& o, const std::optional<cv::Rect2d>& extent,
                                 const cv::Mat& wall, const CompletionEvidence& ev) {
  o.Check();
  if (imageSize.width <= 0 || imageSize.height <= 0) throw InputError("image", "is empty");
  if (!wall.empty() && (wall.size() != imageSize || wall.type() != CV_8U))
    throw InputError("wall mask", "must be an 8-bit mask of the image's size");
  if (!ev.wall_prior.empty() && (ev.wall_prior.size() != imageSize || ev.wall_prior.type() != CV_32F))
    throw InputError("wall prior", "must be a float map of the image's size");
  const bool haveHeat = ev.heat && !ev.heat->heat.empty();
  // The learned checks of one box (window_evidence, ring_wall, confidence).
  auto check = [&](CompletedWindow& w) {
    if (haveHeat) w.window_evidence = windowHeat(*ev.heat, w.rect, o.heat_shrink);
    if (!ev.wall_prior.empty()) w.ring_wall = ringMean(ev.wall_prior, w.rect, o.ring);
    w.confidence = haveHeat ? w.window_evidence : w.ring_wall;
  };
  std::vector<GridWindow> gw;
  gw.reserve(rects.size());
  for (const auto& r : rects) gw.push_back({r, 0, 0});
  CompletionResult res;
  res.grid = estimateGrid(gw);
  const GridParams& g = res.grid;
  const bool oneRow = g.rows == 1, oneCol = g.cols == 1;

  // Discovered windows by cell (a second window in an occupied cell is kept, as discovered).
  std::map<std::pair<int, int>, int> cell;
  for (std::size_t i = 0; i < gw.size(); ++i) cell.emplace(std::make_pair(gw[i].row, gw[i].col), static_cast<int>(i));
  std::map<int, std::vector<double>> colX, rowY;
  for (const auto& w : gw) {
    colX[w.col].push_back(centre(w.rect).x);
    rowY[w.row].push_back(centre(w.rect).y);
  }
  const cv::Rect2d imageRect(0, 0, imageSize.width, imageSize.height);
  const cv::Rect2d bounds = extent ? (*extent & imageRect) : imageRect;

  for (std::size_t i = 0; i < gw.size(); ++i) {
    res.windows.push_back({gw[i].rect, gw[i].row, gw[i].col, false, static_cast<int>(i)});
    check(res.windows.back());
  }
  const int er = oneRow ? 0 : o.extend, ec = oneCol ? 0 : o.extend;
  for (int r = -er; r < g.rows + er; ++r)
    for (int c = -ec; c < g.cols + ec; ++c) {
      if (cell.count({r, c})) continue;
      cv::Point2d ctr = g.cellCentre(r, c);
      cv::Size2d size(g.width, g.height);
      if (o.mode == CompletionMode::Adaptive) {
        // Aligned with its column (x) and row (y) neighbours, sized like its horizontal
        // neighbour (the nearest discovered window of the same floor).
        if (colX.count(c)) ctr.x = median(colX[c]);
        if (rowY.count(r)) ctr.y = median(rowY[r]);
        int bestDc = std::numeric_limits<int>::max();
        for (const auto& w : gw)
          if (w.row == r && std::abs(w.col - c) < bestDc) bestDc = std::abs(w.col - c), size = w.rect.size();
      }
      const cv::Rect2d rect(ctr.x - size.width / 2, ctr.y - size.height / 2, size.width, size.height);
      const double tx = o.extent_tolerance * size.width, ty = o.extent_tolerance * size.height;
      const cv::Rect2d allowed(bounds.x - tx, bounds.y - ty, bounds.width + 2 * tx, bounds.height + 2 * ty);
      if ((rect & allowed).area() < rect.area() * (1 - 1e-9) || (rect & imageRect).area() < rect.area() * 0.5) {
        ++res.rejected_extent;
        continue;
      }
      if (!wall.empty()) {
        const cv::Rect ri = cv::Rect(cv::Point(static_cast<int>(std::floor(rect.x)), static_cast<int>(std::floor(rect.y))),
                                     cv::Point(static_cast<int>(std::ceil(rect.br().x)), static_cast<int>(std::ceil(rect.br().y)))) &
                            cv::Rect(0, 0, imageSize.width, imageSize.height);
        const double frac = ri.area() > 0 ? cv::countNonZero(wall(ri)) / static_cast<double>(ri.area()) : 1.0;
        if (frac >= o.max_wall_fraction) {
          ++res.rejected_wall;
          continue;
        }
      }
      bool dup = false;
      for (const auto& w : res.windows)
        if ((w.rect & rect).area() > o.duplicate_overlap * rect.area()) dup = true;
      if (dup) continue;
      CompletedWindow cw{rect, r, c, true, -1};
      check(cw);
      // Not on this facade's wall: the sky above the roof line, a neighbour, the street.
      if (!ev.wall_prior.empty() && cw.ring_wall >= 0 && cw.ring_wall < o.min_ring_wall) {
        ++res.rejected_off_wall;
        continue;
      }
      if (cw.confidence >= 0 && cw.confidence < o.min_confidence) {
        ++res.rejected_evidence;
        continue;
      }
      res.windows.push_back(cw);
      ++res.inferred;
    }
  int r0 = std::numeric_limits<int>::max(), c0 = r0;
  for (const auto& w : res.windows) r0 = std::min(r0, w.row), c0 = std::min(c0, w.col);
  for (auto& w : res.windows) w.row -= r0, w.col -= c0;
  res.grid.origin = g.cellCentre(r0, c0);
  res.grid.rows = 0, res.grid.cols = 0;
  for (const auto& w : res.windows) res.grid.rows = std::max(res.grid.rows, w.row + 1), res.grid.cols = std::max(res.grid.cols, w.col + 1);
  std::stable_sort(res.windows.begin(), res.windows.end(), [](const CompletedWindow& a, const CompletedWindow& b) {
    return a.row != b.row ? a.row < b.row : a.col < b.col;
  });
  return res;
}

std::vector<lattice::Window> completeLattice(const lattice::LatticeResult& lat, const CompletionOptions& o,
                                             const std::optional<cv::Rect2d>& extent, const cv::Mat& wall,
                                             CompletionResult* details) {
  std::vector<cv::Rect2d> rects;
  for (const auto& w : lat.windows) rects.push_back(boundingBox(w.quad));
  const CompletionResult r = completeLattice(rects, lat.image_size, o, extent, wall);
  std::vector<lattice::Window> out;
  for (const auto& w : r.windows) {
    lattice::Window lw;
    lw.quad = w.source >= 0 ? lat.windows[static_cast<std::size_t>(w.source)].quad : quadOf(w.rect);
    lw.node = w.source >= 0 ? lat.windows[static_cast<std::size_t>(w.source)].node : -1;
    lw.inferred = w.inferred;
    lw.row = w.row;
    lw.col = w.col;
    out.push_back(lw);
  }
  if (details) *details = r;
  return out;
}

cv::Mat drawCompletion(const cv::Mat& image, const CompletionResult& r, const std::optional<cv::Rect2d>& extent) {
  cv::Mat out;
  if (image.channels() == 1) cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  else out = image.clone();
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
  const int t = std::max(1, std::max(out.cols, out.rows) / 400);
  if (extent) cv::rectangle(out, cv::Rect(*extent), cv::Scalar(0, 255, 255), t);
  for (const auto& w : r.windows)
    cv::rectangle(out, cv::Rect(w.rect), w.inferred ? cv::Scalar(0, 0, 255) : cv::Scalar(255, 0, 0), t);
  return out;
}

}  // namespace fl::semantics
