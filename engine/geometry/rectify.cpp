#include "engine/geometry/rectify.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"
#include "engine/core/rng.h"

namespace fl::geometry {

void RectifyOptions::Check() const {
  require(min_segment_fraction >= 0 && min_segment_fraction < 0.5, "min_segment_fraction",
          "must be in [0, 0.5)");
  require(min_segment_px >= 2, "min_segment_px", "must be >= 2");
  require(inlier_angle_deg > 0 && inlier_angle_deg < 20, "inlier_angle_deg", "must be in (0, 20)");
  require(inlier_distance_px > 0, "inlier_distance_px", "must be > 0");
  require(ransac_iterations >= 1, "ransac_iterations", "must be >= 1");
  require(min_separation_deg > 0 && min_separation_deg <= 90, "min_separation_deg",
          "must be in (0, 90]");
  require(min_inliers >= 2, "min_inliers", "must be >= 2");
  require(max_size_factor >= 0.5, "max_size_factor", "must be >= 0.5");
  require(max_side >= 16, "max_side", "must be >= 16");
}

namespace {

// Pixel -> centred coordinates in units of half the larger image side (conditioning).
cv::Matx33d normalizer(cv::Size size) {
  const double s = 0.5 * std::max(size.width, size.height);
  return {1 / s, 0, -0.5 * size.width / s, 0, 1 / s, -0.5 * size.height / s, 0, 0, 1};
}

struct NormSeg {
  cv::Vec3d line;   // homogeneous line, (l0, l1) unit
  cv::Point2d mid;  // midpoint
  cv::Point2d dir;  // unit direction
  double w = 0;     // length (weight)
  double halfPx = 0;  // half the length in pixels
};

// Angle between a segment's direction and the direction from its midpoint to v, in [0, pi/2].
double vpAngle(const NormSeg& s, const cv::Vec3d& v) {
  const cv::Point2d d(v[0] - v[2] * s.mid.x, v[1] - v[2] * s.mid.y);
  const double n = std::hypot(d.x, d.y);
  if (n < 1e-12) return 0.0;  // v on the midpoint: consistent with any direction
  const double c = std::abs(d.x * s.dir.x + d.y * s.dir.y) / n;
  return std::acos(std::min(1.0, c));
}

cv::Vec3d normalizedVec(const cv::Vec3d& v) {
  const double n = cv::norm(v);
  return n > 0 ? v / n : v;
}

// Direction of v seen from the image centre (the origin of the normalized frame), in [0, pi).
double centreDirection(const cv::Vec3d& v) {
  // For a finite point the direction is (x/w, y/w); sign does not matter modulo pi.
  double a = std::atan2(v[1], v[0]);
  if (a < 0) a += CV_PI;
  if (a >= CV_PI) a -= CV_PI;
  return a;
}

double directionGap(double a, double b) {
  const double d = std::abs(a - b);
  return std::min(d, CV_PI - d);
}

struct VpFit {
  cv::Vec3d v;
  std::vector<int> inliers;
  double score = 0;
};

// Least-squares vanishing point: min sum w_i (l_i . v)^2, |v| = 1 (smallest eigenvector).
cv::Vec3d refine(const std::vector<NormSeg>& segs, const std::vector<int>& inliers) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (int i : inliers) {
    const auto& s = segs[static_cast<std::size_t>(i)];
    const Eigen::Vector3d l(s.line[0], s.line[1], s.line[2]);
    M += s.w * l * l.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  const Eigen::Vector3d v = es.eigenvectors().col(0);
  return {v[0], v[1], v[2]};
}

// Signed sine of the angle between a segment and the line from its midpoint to v.
double vpSine(const NormSeg& s, const cv::Vec3d& v) {
  const cv::Point2d d(v[0] - v[2] * s.mid.x, v[1] - v[2] * s.mid.y);
  const double n = std::hypot(d.x, d.y);
  if (n < 1e-12) return 0.0;
  return (s.dir.x * d.y - s.dir.y * d.x) / n;
}

// Geometric refinement: Gauss-Newton on the unit sphere minimising sum w_i sin^2(angle_i), the
// angular error (the algebraic least squares above weighs segments by their distance to v and
// is biased for far, nearly infinite points).
cv::Vec3d refineAngular(const std::vector<NormSeg>& segs, const std::vector<int>& inliers, cv::Vec3d v) {
  for (int iter = 0; iter < 10; ++iter) {
    // Tangent basis at v.
    const cv::Vec3d a = std::abs(v[0]) < 0.9 ? cv::Vec3d(1, 0, 0) : cv::Vec3d(0, 1, 0);
    const cv::Vec3d t1 = normalizedVec(a - a.dot(v) * v), t2 = v.cross(t1);
    Eigen::Matrix2d JtJ = Eigen::Matrix2d::Zero();
    Eigen::Vector2d Jtr = Eigen::Vector2d::Zero();
    const double h = 1e-6;
    for (int i : inliers) {
      const auto& s = segs[static_cast<std::size_t>(i)];
      const double r = vpSine(s, v);
      const double j1 = (vpSine(s, normalizedVec(v + h * t1)) - r) / h;
      const double j2 = (vpSine(s, normalizedVec(v + h * t2)) - r) / h;
      // The angle of a segment is known to ~ endpoint noise / length: weights length^2.
      const double wt = s.w * s.w;
      JtJ(0, 0) += wt * j1 * j1; JtJ(0, 1) += wt * j1 * j2; JtJ(1, 1) += wt * j2 * j2;
      Jtr(0) += wt * j1 * r; Jtr(1) += wt * j2 * r;
    }
    JtJ(1, 0) = JtJ(0, 1);
    JtJ += 1e-9 * Eigen::Matrix2d::Identity();
    const Eigen::Vector2d step = -JtJ.ldlt().solve(Jtr);
    if (!std::isfinite(step(0)) || !std::isfinite(step(1))) break;
    v = normalizedVec(v + step(0) * t1 + step(1) * t2);
    if (step.norm() < 1e-10) break;
  }
  return v;
}

// A family of parallel image lines (the vertical edges of a facade taken with a level camera,
// every edge of a frontal view) has its vanishing point at infinity, but the least-squares fit
// to noisy segments always returns a finite point, far away on a random side, which then tilts
// the rectification. Nested-model selection on the angular residuals (the same weights as
// refineAngular: the residual of segment i is sin(angle) x its length, homoscedastic for
// end-point noise): the free fit has 2 parameters, the fit constrained to infinity 1 (its
// direction, the principal direction of the segments, closed form). The point is put at infinity
// unless the extra parameter explains significantly more than noise:
//   F = (RSS_inf - RSS_free) / (RSS_free / (n - 2)) < F_crit(1, n - 2)
// (F_crit = 6.63, the 99% point for large n; a larger one for few segments).
struct InfinityTest {
  cv::Vec3d at_infinity;  // the best direction (w = 0)
  double F = 0;
  bool snap = false;
};

InfinityTest testInfinity(const std::vector<NormSeg>& segs, const std::vector<int>& inliers, const cv::Vec3d& v) {
  InfinityTest t;
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  double sumW = 0, rssFree = 0;
  for (int i : inliers) {
    const auto& sg = segs[static_cast<std::size_t>(i)];
    const double wt = sg.w * sg.w;
    const Eigen::Vector2d d(sg.dir.x, sg.dir.y);
    M += wt * d * d.transpose();
    sumW += wt;
    const double r = vpSine(sg, v);
    rssFree += wt * r * r;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M);
  const Eigen::Vector2d dir = es.eigenvectors().col(1);  // largest eigenvalue
  t.at_infinity = cv::Vec3d(dir(0), dir(1), 0.0);
  const double rssInf = std::max(0.0, sumW - es.eigenvalues()(1));
  const int n = static_cast<int>(inliers.size());
  if (n < 3) {
    t.snap = true;  // two segments always meet: no evidence of convergence
    return t;
  }
  const double dof = n - 2;
  const double noise = std::max(rssFree / dof, 1e-30);
  t.F = (rssInf - rssFree) / noise;
  // 99% points of F(1, k): 34.1 (k=1), 21.2 (2), 11.3 (5), 10.0 (10), 8.1 (20), 7.3 (40), 6.63.
  const double crit = dof <= 1 ? 34.1 : dof <= 2 ? 21.2 : dof <= 5 ? 11.3 : dof <= 10 ? 10.0
                      : dof <= 20 ? 8.1 : dof <= 40 ? 7.3 : 6.63;
  t.snap = t.F < crit;
  return t;
}

VpFit ransacVp(const std::vector<NormSeg>& segs, const std::vector<char>& available,
               const RectifyOptions& o, Rng& rng, const VpFit* other) {
  std::vector<int> pool;
  for (std::size_t i = 0; i < segs.size(); ++i)
    if (available[i]) pool.push_back(static_cast<int>(i));
  VpFit best;
  if (pool.size() < 2) return best;
  const double thr = o.inlier_angle_deg * CV_PI / 180.0;
  const double sep = o.min_separation_deg * CV_PI / 180.0;
  // Consistency as in J-linkage (Tardif 2009): the end points' distance from the line through
  // the midpoint and v, in pixels (short segments have noisy angles), capped in angle.
  auto consistent = [&](const NormSeg& sg, const cv::Vec3d& v) {
    const double a = vpAngle(sg, v);
    return a < thr && std::sin(a) * sg.halfPx < o.inlier_distance_px;
  };
  auto score = [&](const cv::Vec3d& v, std::vector<int>* inl) {
    double s = 0;
    for (int i : pool)
      if (consistent(segs[static_cast<std::size_t>(i)], v)) {
        s += segs[static_cast<std::size_t>(i)].w;
        if (inl) inl->push_back(i);
      }
    return s;
  };
  const int last = static_cast<int>(pool.size()) - 1;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const int i = pool[static_cast<std::size_t>(rng.uniformInt(0, last))];
    const int j = pool[static_cast<std::size_t>(rng.uniformInt(0, last))];
    if (i == j) continue;
    const cv::Vec3d v = normalizedVec(segs[static_cast<std::size_t>(i)].line.cross(segs[static_cast<std::size_t>(j)].line));
    if (cv::norm(v) < 1e-12) continue;
    if (other && directionGap(centreDirection(v), centreDirection(other->v)) < sep) continue;
    const double s = score(v, nullptr);
    if (s > best.score) {
      best.score = s;
      best.v = v;
    }
  }
  if (best.score <= 0) return best;
  // Refine on the inliers, then re-collect them once with the refined point.
  score(best.v, &best.inliers);
  if (static_cast<int>(best.inliers.size()) >= 2) {
    const cv::Vec3d r0 = normalizedVec(refine(segs, best.inliers));
    const cv::Vec3d r = refineAngular(segs, best.inliers, r0);
    if (!other || directionGap(centreDirection(r), centreDirection(other->v)) >= sep) {
      std::vector<int> inl;
      const double s = score(r, &inl);
      if (s >= 0.9 * best.score) {
        best.v = r;
        best.score = s;
        best.inliers = std::move(inl);
      }
    }
  }
  return best;
}

cv::Vec3d toPixels(const cv::Matx33d& N, const cv::Vec3d& v) {
  return normalizedVec(N.inv() * v);
}

// Scale + translation so that the mapped image fits [0, W) x [0, H) with about the input's
// area, each side at most max_size_factor x the input's larger side (and max_side).
Rectification finish(Rectification r, const Homography& Hn, cv::Size size, const RectifyOptions& o) {
  const cv::Point2d corners[4] = {{0, 0}, {0, double(size.height)}, {double(size.width), double(size.height)},
                                  {double(size.width), 0}};
  std::vector<cv::Point2d> mapped;
  for (const auto& c : corners) {
    const cv::Vec3d p = Hn * cv::Vec3d(c.x, c.y, 1.0);
    if (!(p[2] > 1e-12))
      throw InputError("rectification", "the vanishing line crosses the image: no rectified view "
                                        "exists (give the 4 corners of a facade rectangle instead)");
    mapped.emplace_back(p[0] / p[2], p[1] / p[2]);
  }
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : mapped) {
    x0 = std::min(x0, p.x); y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x); y1 = std::max(y1, p.y);
  }
  const double bw = x1 - x0, bh = y1 - y0;
  if (!(bw > 1e-12 && bh > 1e-12) || !std::isfinite(bw) || !std::isfinite(bh))
    throw InputError("rectification", "the rectifying homography is degenerate");
  double s = std::sqrt(double(size.area()) / (bw * bh));
  const double cap = std::min<double>(o.max_side, o.max_size_factor * std::max(size.width, size.height));
  s = std::min(s, cap / std::max(bw, bh));
  const Homography S(s, 0, -s * x0, 0, s, -s * y0, 0, 0, 1);
  r.H = normalized(S * Hn);
  r.size = cv::Size(std::max(1, static_cast<int>(std::ceil(s * bw))), std::max(1, static_cast<int>(std::ceil(s * bh))));
  return r;
}

// Flips the rectified axes, if needed, so that image right/down stay right/down at the centre.
Homography keepOrientation(const Homography& Hn, cv::Size size) {
  const cv::Point2d c(0.5 * size.width, 0.5 * size.height);
  const double e = 0.01 * std::max(size.width, size.height);
  auto map = [&](cv::Point2d p) {
    const cv::Vec3d q = Hn * cv::Vec3d(p.x, p.y, 1.0);
    return cv::Point2d(q[0] / q[2], q[1] / q[2]);
  };
  const cv::Point2d m = map(c), dx = map(c + cv::Point2d(e, 0)) - m, dy = map(c + cv::Point2d(0, e)) - m;
  // Which rectified axis does image x follow? Swap axes if image x maps mostly onto y.
  Homography P = Homography::eye();
  if (std::abs(dx.y) > std::abs(dx.x)) P = Homography(0, 1, 0, 1, 0, 0, 0, 0, 1);
  const cv::Point2d px(P(0, 0) * dx.x + P(0, 1) * dx.y, P(1, 0) * dx.x + P(1, 1) * dx.y);
  const cv::Point2d py(P(0, 0) * dy.x + P(0, 1) * dy.y, P(1, 0) * dy.x + P(1, 1) * dy.y);
  const Homography F(px.x < 0 ? -1 : 1, 0, 0, 0, py.y < 0 ? -1 : 1, 0, 0, 0, 1);
  return F * P * Hn;
}

}  // namespace

std::vector<Segment> detectSegments(const cv::Mat& image, const RectifyOptions& o) {
  o.Check();
  const cv::Mat gray = toGray8(image);
  cv::Ptr<cv::LineSegmentDetector> lsd = cv::createLineSegmentDetector(cv::LSD_REFINE_STD);
  std::vector<cv::Vec4f> raw;
  lsd->detect(gray, raw);
  const double minLen = std::max(o.min_segment_px, o.min_segment_fraction * std::max(gray.cols, gray.rows));
  std::vector<Segment> out;
  for (const auto& l : raw) {
    Segment s{{l[0], l[1]}, {l[2], l[3]}};
    if (s.length() >= minLen) out.push_back(s);
  }
  // LSD's output order depends only on the image: deterministic.
  return out;
}

Rectification estimateVanishingPoints(const std::vector<Segment>& segments, cv::Size size,
                                      const RectifyOptions& o) {
  o.Check();
  const cv::Matx33d N = normalizer(size);
  std::vector<NormSeg> segs;
  for (const auto& s : segments) {
    const cv::Vec3d a = N * cv::Vec3d(s.a.x, s.a.y, 1), b = N * cv::Vec3d(s.b.x, s.b.y, 1);
    NormSeg n;
    n.line = a.cross(b);
    const double ln = std::hypot(n.line[0], n.line[1]);
    if (ln < 1e-12) continue;
    n.line /= ln;
    n.mid = cv::Point2d(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
    n.dir = cv::Point2d(b[0] - a[0], b[1] - a[1]);
    n.w = std::hypot(n.dir.x, n.dir.y);
    n.dir /= n.w;
    n.halfPx = 0.5 * s.length();
    segs.push_back(n);
  }
  Rectification r;
  r.method = "auto";
  r.segments = static_cast<int>(segs.size());
  if (static_cast<int>(segs.size()) < 2 * o.min_inliers)
    throw InputError("image", "only " + std::to_string(segs.size()) +
                                  " line segments found: automatic rectification needs straight "
                                  "facade edges (give the 4 corners of a facade rectangle instead)");
  // Sequential RANSAC (the strongest family first, then the strongest family in a clearly
  // different direction). J-linkage would find every vanishing point of the scene; a facade
  // needs exactly two, and seeding the second by a direction gap is simpler and as robust
  // here. Each point is refined by least squares on its inliers.
  Rng rng(o.seed);
  std::vector<char> avail(segs.size(), 1);
  const VpFit first = ransacVp(segs, avail, o, rng, nullptr);
  if (static_cast<int>(first.inliers.size()) < o.min_inliers)
    throw InputError("image", "no dominant vanishing direction among " + std::to_string(segs.size()) +
                                  " line segments (give the 4 corners of a facade rectangle instead)");
  for (int i : first.inliers) avail[static_cast<std::size_t>(i)] = 0;
  const VpFit second = ransacVp(segs, avail, o, rng, &first);
  if (static_cast<int>(second.inliers.size()) < o.min_inliers)
    throw InputError("image", "only one vanishing direction found (" + std::to_string(first.inliers.size()) +
                                  " segments); a second, e.g. vertical edges, is needed "
                                  "(give the 4 corners of a facade rectangle instead)");
  // The vertical one is the family whose direction from the centre is closer to the image's y.
  const double g1 = directionGap(centreDirection(first.v), CV_PI / 2);
  const double g2 = directionGap(centreDirection(second.v), CV_PI / 2);
  const VpFit& vert = g1 <= g2 ? first : second;
  const VpFit& horiz = g1 <= g2 ? second : first;
  // Snap each point to infinity when its convergence is not significant (testInfinity).
  auto place = [&](const VpFit& f, double& F) {
    const InfinityTest t = testInfinity(segs, f.inliers, f.v);
    F = t.F;
    return t.snap ? t.at_infinity : f.v;
  };
  r.vp_vertical = toPixels(N, place(vert, r.convergence_F_vertical));
  r.vp_horizontal = toPixels(N, place(horiz, r.convergence_F_horizontal));
  r.inliers_vertical = static_cast<int>(vert.inliers.size());
  r.inliers_horizontal = static_cast<int>(horiz.inliers.size());
  return r;
}

Rectification rectificationFromVanishingPoints(Rectification r, cv::Size size, const RectifyOptions& o) {
  o.Check();
  const cv::Matx33d N = normalizer(size);
  const cv::Vec3d vh = normalizedVec(N * r.vp_horizontal), vv = normalizedVec(N * r.vp_vertical);
  Homography Hn;
  // Metric when both points are finite and orthogonality gives a real focal length:
  // v_h^T diag(1/f^2, 1/f^2, 1) v_v = 0 (square pixels, principal point at the centre).
  const double eps = 1e-3;  // |w| below this (normalized units): the point is "at infinity"
  double f2 = -1;
  if (std::abs(vh[2]) > eps && std::abs(vv[2]) > eps)
    f2 = -(vh[0] * vv[0] + vh[1] * vv[1]) / (vh[2] * vv[2]);
  r.metric = false;
  r.focal_px = 0;
  if (f2 > 0.04 && f2 < 400) {  // f in (0.2, 20) half-image-sides: a plausible camera
    const double f = std::sqrt(f2);
    const cv::Matx33d K(f, 0, 0, 0, f, 0, 0, 0, 1), Ki = K.inv();
    cv::Vec3d r1 = normalizedVec(Ki * vh), r2 = Ki * vv;
    r2 = normalizedVec(r2 - r1.dot(r2) * r1);
    const cv::Vec3d r3 = r1.cross(r2);
    const cv::Matx33d Rt(r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], r3[0], r3[1], r3[2]);
    Hn = Rt * Ki;
    // The plane's points must lie in front (positive depth): flip the overall sign if not.
    const cv::Vec3d c = Hn * cv::Vec3d(0, 0, 1);
    if (c[2] < 0) Hn = Hn * -1.0;
    r.metric = true;
    r.focal_px = f * 0.5 * std::max(size.width, size.height);
  } else {
    // Affine rectification: the vanishing line to infinity, then the two (now infinite)
    // directions onto the axes.
    cv::Vec3d l = vh.cross(vv);
    if (std::abs(l[2]) < 1e-9)
      throw InputError("rectification", "the vanishing line passes through the image centre "
                                        "(give the 4 corners of a facade rectangle instead)");
    l /= l[2];
    const cv::Matx33d Hp(1, 0, 0, 0, 1, 0, l[0], l[1], 1);
    const cv::Vec3d dh = Hp * vh, dv = Hp * vv;
    cv::Point2d a(dh[0], dh[1]), b(dv[0], dv[1]);
    a /= std::max(1e-12, cv::norm(a));
    b /= std::max(1e-12, cv::norm(b));
    const double det = a.x * b.y - a.y * b.x;
    if (std::abs(det) < 1e-6)
      throw InputError("rectification", "the two vanishing directions coincide");
    const cv::Matx33d A = cv::Matx33d(a.x, b.x, 0, a.y, b.y, 0, 0, 0, 1).inv();
    Hn = A * Hp;
  }
  Hn = keepOrientation(Homography(Hn * N), size);
  return finish(r, Hn, size, o);
}

Rectification estimateRectification(const cv::Mat& image, const RectifyOptions& o, const JobContext& ctx) {
  o.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  ctx.setProgress(0.0, "line segments");
  const std::vector<Segment> segs = detectSegments(image, o);
  ctx.throwIfCancelled();
  ctx.setProgress(0.5, "vanishing points");
  Rectification r = estimateVanishingPoints(segs, image.size(), o);
  r = rectificationFromVanishingPoints(r, image.size(), o);
  ctx.setProgress(1.0, "rectified");
  return r;
}

Rectification rectificationFromCorners(cv::Size size, const std::array<cv::Point2d, 4>& c,
                                       const RectifyOptions& o) {
  o.Check();
  for (const auto& p : c)
    if (!std::isfinite(p.x) || !std::isfinite(p.y))
      throw InputError("corners", "corners must be finite numbers");
  // Convex and in the order TL, BL, BR, TR (anti-clockwise on screen, y down): every turn has
  // the same sign.
  double sign = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d e1 = c[static_cast<std::size_t>((k + 1) % 4)] - c[static_cast<std::size_t>(k)];
    const cv::Point2d e2 = c[static_cast<std::size_t>((k + 2) % 4)] - c[static_cast<std::size_t>((k + 1) % 4)];
    const double z = e1.x * e2.y - e1.y * e2.x;
    if (std::abs(z) < 1e-6 || (sign != 0 && z * sign < 0))
      throw InputError("corners", "the 4 corners must form a convex quadrilateral, given as "
                                  "top-left, bottom-left, bottom-right, top-right");
    sign = z;
  }
  const double w = 0.5 * (cv::norm(c[3] - c[0]) + cv::norm(c[2] - c[1]));
  const double h = 0.5 * (cv::norm(c[1] - c[0]) + cv::norm(c[2] - c[3]));
  if (w < 2 || h < 2) throw InputError("corners", "the rectangle is smaller than 2 pixels");
  std::vector<cv::Point2f> src, dst;
  for (const auto& p : c) src.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  dst = {{0.f, 0.f}, {0.f, static_cast<float>(h)}, {static_cast<float>(w), static_cast<float>(h)},
         {static_cast<float>(w), 0.f}};
  const cv::Matx33d Hq = cv::getPerspectiveTransform(src, dst);
  Rectification r;
  r.method = "manual";
  return finish(r, keepOrientation(Hq, size), size, o);
}

cv::Mat warpRectified(const cv::Mat& image, const Rectification& r) {
  cv::Mat out;
  cv::warpPerspective(image, out, cv::Mat(r.H), r.size, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

double maxAxisDeviationDeg(const Homography& H, const std::array<cv::Point2d, 4>& quad) {
  double worst = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = mapPoint(H, quad[static_cast<std::size_t>(k)]);
    const cv::Point2d b = mapPoint(H, quad[static_cast<std::size_t>((k + 1) % 4)]);
    const double ang = std::atan2(std::abs(b.y - a.y), std::abs(b.x - a.x)) * 180.0 / CV_PI;  // [0, 90]
    worst = std::max(worst, std::min(ang, 90.0 - ang));
  }
  return worst;
}

}  // namespace fl::geometry
