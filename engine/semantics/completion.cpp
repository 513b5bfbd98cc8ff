#include "engine/semantics/completion.h"

#include <algorithm>
#include <cmath>
#include <iterator>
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

// Index of every window along one axis (0 = top floor / left bay). Windows whose centres are
// within half a window of the previous one share a floor (bay); the next floor is one index
// further unless the gap holds a whole missing floor (at least 1.75 t-vectors). Floors may so
// have their own heights (§6.1's adaptive grid: the ground floor is often taller).
std::vector<int> axisIndex(const std::vector<GridWindow>& w, bool horizontal, double t, double size) {
  std::vector<int> order(w.size());
  for (std::size_t i = 0; i < w.size(); ++i) order[i] = static_cast<int>(i);
  auto coord = [&](int i) {
    const cv::Point2d c = centre(w[static_cast<std::size_t>(i)].rect);
    return horizontal ? c.x : c.y;
  };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return coord(a) < coord(b); });
  std::vector<int> index(w.size(), 0);
  int current = 0;
  double clusterSum = coord(order[0]), prevMean = 0;
  int clusterN = 1;
  double prev = coord(order[0]);
  bool first = true;
  for (std::size_t k = 1; k <= order.size(); ++k) {
    const bool close = k < order.size() && coord(order[k]) - prev <= 0.5 * size;
    if (k < order.size() && close) {
      clusterSum += coord(order[k]), ++clusterN, prev = coord(order[k]);
      continue;
    }
    // Close the cluster order[k - clusterN, k).
    const double mean = clusterSum / clusterN;
    if (!first) {
      const double gap = mean - prevMean;
      current += t > 0 ? std::max(1, static_cast<int>(std::lround(gap / t - 0.25))) : 1;
    }
    for (std::size_t j = k - static_cast<std::size_t>(clusterN); j < k; ++j) index[static_cast<std::size_t>(order[j])] = current;
    first = false;
    prevMean = mean;
    if (k < order.size()) clusterSum = coord(order[k]), clusterN = 1, prev = coord(order[k]);
  }
  return index;
}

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
  // Rows and columns from the windows' own floors and bays (axisIndex), not from rounding every
  // offset by one t-vector: a taller ground floor is the next floor, not a phantom one between.
  const std::vector<int> rows = axisIndex(w, false, p.ty, p.height), cols = axisIndex(w, true, p.tx, p.width);
  for (std::size_t i = 0; i < w.size(); ++i) w[i].row = rows[i], w[i].col = cols[i];
  const GridWindow& ow = w[static_cast<std::size_t>(p.origin_window)];
  p.origin = centre(ow.rect) - cv::Point2d(ow.col * p.tx, ow.row * p.ty);
  p.rows = *std::max_element(rows.begin(), rows.end()) + 1;
  p.cols = *std::max_element(cols.begin(), cols.end()) + 1;
  return p;
}

CompletionMode completionModeFromString(const std::string& s) {
  if (s == "regular") return CompletionMode::Regular;
  if (s == "adaptive") return CompletionMode::Adaptive;
  throw OptionError("mode", "must be \"regular\" or \"adaptive\", not \"" + s + "\"");
}

const char* toString(CandidateVerdict v) {
  switch (v) {
    case CandidateVerdict::Accepted: return "accepted";
    case CandidateVerdict::OutsideExtent: return "outside_extent";
    case CandidateVerdict::PlainWall: return "plain_wall";
    case CandidateVerdict::OffWall: return "off_wall";
    case CandidateVerdict::LowConfidence: return "low_confidence";
    case CandidateVerdict::Duplicate: return "duplicate";
  }
  return "?";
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
  require(support_weight >= 0 && support_weight <= 5, "support_weight", "must be in [0, 5]");
  require(ring_weight >= 0 && ring_weight <= 5, "ring_weight", "must be in [0, 5]");
  require(wall_weight >= 0 && wall_weight <= 5, "wall_weight", "must be in [0, 5]");
  require(min_score >= 0 && min_score <= 5, "min_score", "must be in [0, 5]");
  require(min_ring_wall_combined >= 0 && min_ring_wall_combined <= 1, "min_ring_wall_combined", "must be in [0, 1]");
  require(tier_ratio >= 1.05 && tier_ratio <= 10, "tier_ratio", "must be in [1.05, 10]");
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

// Consecutive floors whose windows differ in size by more than `ratio` (median width or height)
// or stand in other bays (fewer than half of a floor's windows within a quarter t-vector of a
// window column of the tier above) start a new tier; a tier of fewer than 2 windows joins the
// one above it (the first one: the one below). Returns the tiers' window indices, top first.
std::vector<std::vector<int>> splitTiers(const std::vector<GridWindow>& w, const GridParams& g, double ratio) {
  std::map<int, std::vector<int>> floors;
  for (std::size_t i = 0; i < w.size(); ++i) floors[w[i].row].push_back(static_cast<int>(i));
  auto medianOf = [&](const std::vector<int>& idx, bool width) {
    std::vector<double> v;
    for (int i : idx) v.push_back(width ? w[static_cast<std::size_t>(i)].rect.width : w[static_cast<std::size_t>(i)].rect.height);
    return median(v);
  };
  auto differs = [&](double a, double b) { return std::max(a, b) > ratio * std::min(a, b); };
  std::vector<std::vector<int>> tiers;
  for (const auto& [row, idx] : floors) {
    if (tiers.empty()) {
      tiers.push_back(idx);
      continue;
    }
    const std::vector<int>& t = tiers.back();
    bool split = differs(medianOf(idx, true), medianOf(t, true)) || differs(medianOf(idx, false), medianOf(t, false));
    if (!split && idx.size() >= 2) {
      int aligned = 0;
      for (int i : idx) {
        const double x = centre(w[static_cast<std::size_t>(i)].rect).x;
        for (int j : t)
          if (std::abs(centre(w[static_cast<std::size_t>(j)].rect).x - x) < 0.25 * g.tx) {
            ++aligned;
            break;
          }
      }
      split = 2 * aligned < static_cast<int>(idx.size());
    }
    if (split) tiers.push_back(idx);
    else tiers.back().insert(tiers.back().end(), idx.begin(), idx.end());
  }
  for (std::size_t k = 0; k < tiers.size();) {
    if (tiers.size() > 1 && tiers[k].size() < 2) {
      auto& into = k > 0 ? tiers[k - 1] : tiers[k + 1];
      into.insert(into.end(), tiers[k].begin(), tiers[k].end());
      tiers.erase(tiers.begin() + static_cast<std::ptrdiff_t>(k));
      k = 0;
      continue;
    }
    ++k;
  }
  return tiers;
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
  const cv::Rect2d imageRect(0, 0, imageSize.width, imageSize.height);
  const cv::Rect2d bounds = extent ? (*extent & imageRect) : imageRect;
  for (std::size_t i = 0; i < gw.size(); ++i) {
    res.windows.push_back({gw[i].rect, gw[i].row, gw[i].col, false, static_cast<int>(i)});
    check(res.windows.back());
  }
  const std::vector<std::vector<int>> tiers = o.tiers ? splitTiers(gw, g, o.tier_ratio) : std::vector<std::vector<int>>{};
  res.tiers = std::max<int>(1, static_cast<int>(tiers.size()));

  // One lattice (tier) completed: `tw` its windows with their rows/columns in `tg`, `rowOffset`
  // the global floor of its row 0, `members` their indices in `gw` / res.windows.
  auto completeTier = [&](const std::vector<GridWindow>& tw, const GridParams& tg, int rowOffset,
                          const std::vector<int>& members) {
    const bool oneRow = tg.rows == 1, oneCol = tg.cols == 1;
    // Discovered windows by cell (a second window in an occupied cell is kept, as discovered).
    std::map<std::pair<int, int>, int> cell;
    for (std::size_t i = 0; i < tw.size(); ++i) cell.emplace(std::make_pair(tw[i].row, tw[i].col), static_cast<int>(i));
    std::map<int, std::vector<double>> colX, rowY;
    for (const auto& w : tw) {
      colX[w.col].push_back(centre(w.rect).x);
      rowY[w.row].push_back(centre(w.rect).y);
    }
    for (std::size_t i = 0; i < tw.size(); ++i) {
      CompletedWindow& cw = res.windows[static_cast<std::size_t>(members[i])];
      cw.row = tw[i].row + rowOffset, cw.col = tw[i].col;
    }
    // Per-floor / per-bay positions (§6.1 adaptive): a floor (bay) with a discovered window is
    // where its windows are; an empty one between two is interpolated, beyond them one t-vector on.
    auto position = [&](const std::map<int, std::vector<double>>& known, int k, double t) {
      const auto it = known.find(k);
      if (it != known.end()) return median(it->second);
      const auto above = known.lower_bound(k);  // first key > k (k itself is absent)
      if (above != known.end() && above != known.begin()) {
        const auto below = std::prev(above);
        const double a = median(below->second), b = median(above->second);
        return a + (b - a) * (k - below->first) / static_cast<double>(above->first - below->first);
      }
      if (above == known.end()) {
        const auto last = std::prev(known.end());
        return median(last->second) + (k - last->first) * t;
      }
      return median(above->second) - (above->first - k) * t;
    };
    const int er = oneRow ? 0 : o.extend, ec = oneCol ? 0 : o.extend;
    for (int r = -er; r < tg.rows + er; ++r)
      for (int c = -ec; c < tg.cols + ec; ++c) {
        if (cell.count({r, c})) continue;
        cv::Point2d ctr = tg.cellCentre(r, c);
        cv::Size2d size(tg.width, tg.height);
        if (o.mode == CompletionMode::Adaptive) {
          // Aligned with its column (x) and row (y) neighbours, sized like its horizontal
          // neighbour (the nearest discovered window of the same floor).
          ctr.x = position(colX, c, tg.tx);
          ctr.y = position(rowY, r, tg.ty);
          int bestDc = std::numeric_limits<int>::max();
          for (const auto& w : tw)
            if (w.row == r && std::abs(w.col - c) < bestDc) bestDc = std::abs(w.col - c), size = w.rect.size();
        }
        const cv::Rect2d rect(ctr.x - size.width / 2, ctr.y - size.height / 2, size.width, size.height);
        CompletionCandidate cand;
        cand.rect = rect, cand.row = r + rowOffset, cand.col = c;
        {
          int inGrid = 0, held = 0;
          for (const auto& d : {std::make_pair(-1, 0), std::make_pair(1, 0), std::make_pair(0, -1), std::make_pair(0, 1)}) {
            const int rr = r + d.first, cc = c + d.second;
            if (rr < 0 || rr >= tg.rows || cc < 0 || cc >= tg.cols) continue;
            ++inGrid, held += cell.count({rr, cc}) > 0;
          }
          cand.grid_support = inGrid ? held / static_cast<double>(inGrid) : 0.0;
        }
        const double tx = o.extent_tolerance * size.width, ty = o.extent_tolerance * size.height;
        const cv::Rect2d allowed(bounds.x - tx, bounds.y - ty, bounds.width + 2 * tx, bounds.height + 2 * ty);
        const bool inside =
            !((rect & allowed).area() < rect.area() * (1 - 1e-9) || (rect & imageRect).area() < rect.area() * 0.5);
        if (!wall.empty() && inside) {
          const cv::Rect ri = cv::Rect(cv::Point(static_cast<int>(std::floor(rect.x)), static_cast<int>(std::floor(rect.y))),
                                       cv::Point(static_cast<int>(std::ceil(rect.br().x)), static_cast<int>(std::ceil(rect.br().y)))) &
                              cv::Rect(0, 0, imageSize.width, imageSize.height);
          cand.wall_fraction = ri.area() > 0 ? cv::countNonZero(wall(ri)) / static_cast<double>(ri.area()) : 1.0;
        }
        CompletedWindow cw{rect, r + rowOffset, c, true, -1};
        check(cw);
        cand.window_evidence = cw.window_evidence, cand.ring_wall = cw.ring_wall, cand.confidence = cw.confidence;
        bool dup = false;
        for (const auto& w : res.windows)
          if ((w.rect & rect).area() > o.duplicate_overlap * rect.area()) dup = true;
        // With window evidence the checks are combined, not chained as vetoes: the window net's
        // heat, the cell's place in the lattice (a gap among discovered neighbours), the wall
        // around it and §6.3's plain-wall mask each add to one score (CompletionOptions). A window
        // hidden in a regular lattice is so not thrown out by the colour model or a weak heat
        // alone. Only a surround that is no wall at all (sky, a neighbour) remains a veto.
        double score = -1;
        if (haveHeat) {
          score = cw.window_evidence + o.support_weight * cand.grid_support +
                  o.ring_weight * std::max(0.0, cw.ring_wall) - o.wall_weight * std::max(0.0, cand.wall_fraction);
          cw.confidence = cand.confidence = std::clamp(score, 0.0, 1.0);
        }
        const bool plainWall = !haveHeat && cand.wall_fraction >= o.max_wall_fraction;
        if (!inside) {
          cand.verdict = CandidateVerdict::OutsideExtent;
          ++res.rejected_extent;
        } else if (dup) {
          cand.verdict = CandidateVerdict::Duplicate;
        } else if (plainWall) {
          cand.verdict = CandidateVerdict::PlainWall;
          ++res.rejected_wall;
        } else if (!ev.wall_prior.empty() && cw.ring_wall >= 0 &&
                   cw.ring_wall < (haveHeat ? o.min_ring_wall_combined : o.min_ring_wall)) {
          // Not on this facade's wall: the sky above the roof line, a neighbour, the street.
          cand.verdict = CandidateVerdict::OffWall;
          ++res.rejected_off_wall;
        } else if (haveHeat && score < o.min_score) {
          // Rejected on the combined evidence; counted as plain wall when the mask says so.
          if (cand.wall_fraction >= o.max_wall_fraction) {
            cand.verdict = CandidateVerdict::PlainWall;
            ++res.rejected_wall;
          } else {
            cand.verdict = CandidateVerdict::LowConfidence;
            ++res.rejected_evidence;
          }
        } else if (cw.confidence >= 0 && cw.confidence < o.min_confidence) {
          cand.verdict = CandidateVerdict::LowConfidence;
          ++res.rejected_evidence;
        } else {
          res.windows.push_back(cw);
          ++res.inferred;
        }
        res.candidates.push_back(cand);
      }
  };

  if (tiers.size() <= 1) {
    std::vector<int> all(gw.size());
    for (std::size_t i = 0; i < gw.size(); ++i) all[i] = static_cast<int>(i);
    completeTier(gw, g, 0, all);
  } else {
    // Several lattices (§6.1 on real facades: a shop floor, an arched ground floor, bays of
    // another width): each tier is completed on its own grid, within its own floors.
    for (const auto& t : tiers) {
      std::vector<GridWindow> tw;
      int rowOffset = std::numeric_limits<int>::max();
      for (int i : t) tw.push_back(gw[static_cast<std::size_t>(i)]), rowOffset = std::min(rowOffset, gw[static_cast<std::size_t>(i)].row);
      GridParams tg;
      try {
        tg = estimateGrid(tw);
      } catch (const InputError&) {
        continue;  // a tier that is no lattice (its windows have no neighbours) keeps its windows
      }
      completeTier(tw, tg, rowOffset, t);
    }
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
