#include "engine/model/building.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

namespace fl::model {

namespace {

double cross2(const cv::Point2d& o, const cv::Point2d& a, const cv::Point2d& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// p inside or on the boundary of the counter-clockwise triangle (a, b, c).
bool inTriangle(const cv::Point2d& p, const cv::Point2d& a, const cv::Point2d& b,
                const cv::Point2d& c, double eps) {
  return cross2(a, b, p) >= -eps && cross2(b, c, p) >= -eps && cross2(c, a, p) >= -eps;
}

}  // namespace

std::vector<std::array<int, 3>> triangulate(const geometry::Polygon& ccw, const std::string& where) {
  const auto& P = ccw.points;
  const int n = static_cast<int>(P.size());
  if (n < 3) throw InputError(where, "footprint has " + std::to_string(n) + " points");
  double scale = 0.0;
  for (const auto& p : P) scale = std::max({scale, std::abs(p.x), std::abs(p.y)});
  const double eps = 1e-12 * std::max(1.0, scale * scale);

  std::vector<int> idx(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) idx[static_cast<std::size_t>(i)] = i;
  std::vector<std::array<int, 3>> tris;
  tris.reserve(static_cast<std::size_t>(n - 2));

  // Strict (positive-area) ears first; a zero-area ear only when no strict one is left.
  auto findEar = [&](bool strict) -> int {
    const int m = static_cast<int>(idx.size());
    for (int k = 0; k < m; ++k) {
      const int ip = idx[static_cast<std::size_t>((k + m - 1) % m)];
      const int ic = idx[static_cast<std::size_t>(k)];
      const int in = idx[static_cast<std::size_t>((k + 1) % m)];
      const double c = cross2(P[ip], P[ic], P[in]);
      if (strict ? c <= eps : c < -eps) continue;
      bool empty = true;
      for (int q : idx) {
        if (q == ip || q == ic || q == in) continue;
        if (P[q] == P[ip] || P[q] == P[ic] || P[q] == P[in]) continue;
        if (strict && inTriangle(P[q], P[ip], P[ic], P[in], eps)) { empty = false; break; }
      }
      if (empty) return k;
    }
    return -1;
  };

  while (idx.size() > 3) {
    int k = findEar(true);
    if (k < 0) k = findEar(false);
    if (k < 0) throw InputError(where, "footprint cannot be triangulated (not a simple polygon)");
    const int m = static_cast<int>(idx.size());
    tris.push_back({idx[static_cast<std::size_t>((k + m - 1) % m)], idx[static_cast<std::size_t>(k)],
                    idx[static_cast<std::size_t>((k + 1) % m)]});
    idx.erase(idx.begin() + k);
  }
  tris.push_back({idx[0], idx[1], idx[2]});
  return tris;
}

BuildingModel extrudeFootprint(const geometry::Polygon& footprint, double height,
                               const std::string& where, const ExtrudeOptions& options) {
  if (!std::isfinite(height) || height <= 0.0)
    throw InputError(where, "building height must be a positive number of metres (got " +
                                std::to_string(height) + "); give --height or a height property");
  geometry::Polygon poly = geometry::cleaned(footprint);
  const int n = static_cast<int>(poly.points.size());
  if (n < 3) throw InputError(where, "footprint has " + std::to_string(n) + " distinct points");
  if (!geometry::isSimple(poly)) throw InputError(where, "footprint is not a simple polygon");
  const double area = geometry::signedArea(poly);
  if (!(std::abs(area) > 0.0)) throw InputError(where, "footprint has zero area");
  if (area < 0.0) std::reverse(poly.points.begin(), poly.points.end());

  BuildingModel m;
  m.height = height;
  if (options.subtract_origin) {
    cv::Point2d lo(std::numeric_limits<double>::max(), std::numeric_limits<double>::max());
    cv::Point2d hi = -lo;
    for (const auto& p : poly.points) {
      lo.x = std::min(lo.x, p.x); lo.y = std::min(lo.y, p.y);
      hi.x = std::max(hi.x, p.x); hi.y = std::max(hi.y, p.y);
    }
    m.origin = (lo + hi) * 0.5;
    for (auto& p : poly.points) p -= m.origin;
  }
  m.footprint = poly;
  const auto& P = poly.points;

  for (int i = 0; i < n; ++i) m.vertices.emplace_back(P[static_cast<std::size_t>(i)].x, P[static_cast<std::size_t>(i)].y, 0.0);
  for (int i = 0; i < n; ++i) m.vertices.emplace_back(P[static_cast<std::size_t>(i)].x, P[static_cast<std::size_t>(i)].y, height);

  // Facades: 4 UVs each (bottom-left, bottom-right, top-right, top-left), full image by default.
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    Facade f;
    f.a = P[static_cast<std::size_t>(i)];
    f.b = P[static_cast<std::size_t>(j)];
    const cv::Point2d d = f.b - f.a;
    f.width = std::hypot(d.x, d.y);
    f.normal = cv::Point3d(d.y / f.width, -d.x / f.width, 0.0);  // right of a -> b = outside
    m.facades.push_back(f);
    const int t0 = static_cast<int>(m.uvs.size());
    m.uvs.insert(m.uvs.end(), {{0, 0}, {1, 0}, {1, 1}, {0, 1}});
    m.triangles.push_back({{i, j, n + j}, {t0, t0 + 1, t0 + 2}, i});
    m.triangles.push_back({{i, n + j, n + i}, {t0, t0 + 2, t0 + 3}, i});
  }

  // Roof and floor: ear clipping (concave footprints), planar UVs over the bounding box.
  // cppcheck-suppress duplicateAssignExpression ; min and max both start at the first vertex
  double minx = P[0].x, maxx = P[0].x, miny = P[0].y, maxy = P[0].y;
  for (const auto& p : P) {
    minx = std::min(minx, p.x); maxx = std::max(maxx, p.x);
    miny = std::min(miny, p.y); maxy = std::max(maxy, p.y);
  }
  const int r0 = static_cast<int>(m.uvs.size());
  for (const auto& p : P)
    m.uvs.emplace_back((p.x - minx) / std::max(1e-9, maxx - minx),
                       (p.y - miny) / std::max(1e-9, maxy - miny));
  const auto tris = triangulate(poly, where);
  for (const auto& t : tris) {
    m.triangles.push_back({{n + t[0], n + t[1], n + t[2]}, {r0 + t[0], r0 + t[1], r0 + t[2]},
                           m.roofGroup()});
    m.triangles.push_back({{t[0], t[2], t[1]}, {r0 + t[0], r0 + t[2], r0 + t[1]}, m.floorGroup()});
  }
  return m;
}

void assignTexture(BuildingModel& model, int facade, FacadeTexture texture, int max_side) {
  const std::string where = texture.name.empty() ? "texture" : texture.name;
  const int nf = static_cast<int>(model.facades.size());
  if (facade < 0 || facade >= nf)
    throw InputError(where, "facade index " + std::to_string(facade) + " out of range: the building has " +
                                std::to_string(nf) + " facades (0.." + std::to_string(nf - 1) + ")");
  if (texture.image.empty()) throw InputError(where, "texture image is empty");
  if (texture.image.type() != CV_8UC3)
    throw InputError(where, "texture must be 8-bit BGR");
  const double w = texture.image.cols, h = texture.image.rows;
  std::array<cv::Point2d, 4> uv{cv::Point2d(0, 0), {1, 0}, {1, 1}, {0, 1}};  // BL, BR, TR, TL
  if (!texture.corners.empty()) {
    if (texture.corners.size() != 4) throw InputError(where, "need exactly 4 corners");
    const auto& c = texture.corners;  // TL, TR, BR, BL
    for (const auto& p : c)
      if (!(p.x >= 0 && p.x <= w && p.y >= 0 && p.y <= h))
        throw InputError(where, "corner (" + std::to_string(p.x) + ", " + std::to_string(p.y) +
                                    ") is outside the " + std::to_string(texture.image.cols) + "x" +
                                    std::to_string(texture.image.rows) + " texture");
    geometry::Polygon quad{{c[0], c[1], c[2], c[3]}};
    if (!geometry::isSimple(quad) || std::abs(geometry::signedArea(quad)) < 1.0)
      throw InputError(where, "the 4 corners do not form a simple quadrilateral (order: top-left, "
                              "top-right, bottom-right, bottom-left)");
    const bool rect = c[0].y == c[1].y && c[3].y == c[2].y && c[0].x == c[3].x && c[1].x == c[2].x &&
                      c[1].x > c[0].x && c[3].y > c[0].y;
    if (rect) {
      auto toUv = [&](const cv::Point2d& p) { return cv::Point2d(p.x / w, 1.0 - p.y / h); };
      uv = {toUv(c[3]), toUv(c[2]), toUv(c[1]), toUv(c[0])};
    } else {
      // Rectify: the quadrilateral onto a rectangle with the facade's metric aspect ratio, at the
      // source's resolution along its longer sides (perspective is not linear in UV space).
      const double fw = model.facades[static_cast<std::size_t>(facade)].width;
      const double fh = model.height;
      const double wp = std::max(cv::norm(c[1] - c[0]), cv::norm(c[2] - c[3]));
      const double hp = std::max(cv::norm(c[3] - c[0]), cv::norm(c[2] - c[1]));
      double ppm = std::max(wp / fw, hp / fh);
      ppm = std::min(ppm, static_cast<double>(max_side) / std::max(fw, fh));
      const int W = std::max(2, static_cast<int>(std::lround(ppm * fw)));
      const int H = std::max(2, static_cast<int>(std::lround(ppm * fh)));
      const cv::Point2f src[4] = {c[0], c[1], c[2], c[3]};
      const cv::Point2f dst[4] = {{0.f, 0.f}, {static_cast<float>(W), 0.f},
                                  {static_cast<float>(W), static_cast<float>(H)},
                                  {0.f, static_cast<float>(H)}};
      const cv::Mat Hm = cv::getPerspectiveTransform(src, dst);
      cv::Mat out;
      cv::warpPerspective(texture.image, out, Hm, cv::Size(W, H), cv::INTER_LINEAR,
                          cv::BORDER_REPLICATE);
      texture.image = out;
      texture.corners.clear();
    }
  }
  if (texture.name.empty()) texture.name = "facade_" + std::to_string(facade);
  const int t0 = model.triangles[2 * static_cast<std::size_t>(facade)].t[0];
  for (int k = 0; k < 4; ++k) model.uvs[static_cast<std::size_t>(t0) + k] = uv[static_cast<std::size_t>(k)];
  model.textures[facade] = std::move(texture);
}

std::array<cv::Point2d, 4> facadeUvs(const BuildingModel& model, int facade) {
  const auto& t1 = model.triangles.at(2 * static_cast<std::size_t>(facade));
  const auto& t2 = model.triangles.at(2 * static_cast<std::size_t>(facade) + 1);
  auto at = [&](int i) { return model.uvs.at(static_cast<std::size_t>(i)); };
  return {at(t1.t[0]), at(t1.t[1]), at(t1.t[2]), at(t2.t[2])};
}

cv::Point3d triangleNormal(const BuildingModel& model, const Triangle& tri) {
  const cv::Point3d& a = model.vertices[static_cast<std::size_t>(tri.v[0])];
  const cv::Point3d& b = model.vertices[static_cast<std::size_t>(tri.v[1])];
  const cv::Point3d& c = model.vertices[static_cast<std::size_t>(tri.v[2])];
  const cv::Point3d nrm = (b - a).cross(c - a);
  const double len = cv::norm(nrm);
  return len > 0 ? nrm * (1.0 / len) : cv::Point3d(0, 0, 0);
}

MeshStats meshStats(const BuildingModel& model) {
  MeshStats s;
  s.vertices = static_cast<int>(model.vertices.size());
  s.triangles = static_cast<int>(model.triangles.size());
  std::map<std::pair<int, int>, int> directed;
  for (const auto& t : model.triangles) {
    for (int k = 0; k < 3; ++k) ++directed[{t.v[static_cast<std::size_t>(k)], t.v[static_cast<std::size_t>((k + 1) % 3)]}];
    const cv::Point3d& a = model.vertices[static_cast<std::size_t>(t.v[0])];
    const cv::Point3d& b = model.vertices[static_cast<std::size_t>(t.v[1])];
    const cv::Point3d& c = model.vertices[static_cast<std::size_t>(t.v[2])];
    s.volume += a.dot(b.cross(c)) / 6.0;
  }
  std::map<std::pair<int, int>, int> undirected;
  for (const auto& [e, count] : directed) {
    if (count > 1) s.misoriented_edges += 1;
    undirected[{std::min(e.first, e.second), std::max(e.first, e.second)}] += count;
  }
  for (const auto& [e, count] : undirected) {
    if (count == 1) ++s.boundary_edges;
    if (count > 2) ++s.nonmanifold_edges;
  }
  return s;
}

}  // namespace fl::model
