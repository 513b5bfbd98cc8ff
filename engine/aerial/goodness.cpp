#include "engine/aerial/goodness.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>

#include "engine/core/error.h"

namespace fl::aerial {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
}  // namespace

void ViewOptions::Check() const {
  require(fov_h_deg > 0 && fov_h_deg <= 360, "fov_h", "horizontal FOV must be in (0, 360] degrees");
  require(fov_v_deg > 0 && fov_v_deg < 180, "fov_v", "vertical FOV must be in (0, 180) degrees");
  require(d_min >= 0, "dmin", "d_min must be >= 0");
  require(d_max > d_min, "dmax", "d_max must be greater than d_min");
  require(rays >= 4 && rays <= 100000, "rays", "rays must be in [4, 100000]");
}

double verticalFraming(double distance, double buildingHeight, double fovVDeg) {
  // §3.1.2: p' at the top image row is h_p' = d·tan φ above the ground.
  const double hp = distance * std::tan(fovVDeg * kDeg);
  const double lo = std::min(hp, buildingHeight), hi = std::max(hp, buildingHeight);
  return hi > 0 ? lo / hi : 0.0;
}

cv::Point2d rayDirection(int k, int rays) {
  const double a = 2.0 * kPi * k / rays;
  return {std::cos(a), std::sin(a)};
}

RayGoodness rayGoodness(const Scene& scene, int target, const cv::Point2d& q,
                        const cv::Point2d& r, const ViewOptions& options) {
  RayGoodness g;
  g.hit = scene.castRay(q, r, options.d_max);
  if (g.hit.building < 0) return g;
  g.line_of_sight = target < 0 || g.hit.building == target;
  g.in_range = g.hit.distance >= options.d_min && g.hit.distance <= options.d_max;
  const double facing = -r.dot(g.hit.normal);
  g.incidence_ok = facing > 0 && facing >= std::cos(0.5 * options.fov_h_deg * kDeg) - 1e-12;
  if (!(g.line_of_sight && g.in_range && g.incidence_ok)) return g;
  g.foreshortening = facing;
  g.framing = verticalFraming(g.hit.distance,
                              scene.buildings()[static_cast<std::size_t>(g.hit.building)].height,
                              options.fov_v_deg);
  g.total = g.foreshortening * g.framing;
  return g;
}

double positionGoodness(const Scene& scene, int target, const cv::Point2d& q,
                        const ViewOptions& options) {
  if (scene.buildingAt(q) >= 0) return 0.0;
  double sum = 0.0;
  for (int k = 0; k < options.rays; ++k)
    sum += rayGoodness(scene, target, q, rayDirection(k, options.rays), options).total;
  return sum / options.rays;
}

double bestHeading(const std::vector<double>& g, const ViewOptions& options,
                   double* windowGoodness) {
  const int n = static_cast<int>(g.size());
  if (n == 0) return 0.0;
  const int w = std::clamp(static_cast<int>(std::lround(options.fov_h_deg / 360.0 * n)), 1, n);
  double sum = 0.0;
  for (int k = 0; k < w; ++k) sum += g[static_cast<std::size_t>(k)];
  double best = sum;
  int bestStart = 0;
  for (int s = 1; s < n; ++s) {
    sum += g[static_cast<std::size_t>((s + w - 1) % n)] - g[static_cast<std::size_t>(s - 1)];
    if (sum > best + 1e-12) best = sum, bestStart = s;
  }
  if (windowGoodness) *windowGoodness = best / w;
  // Centre of the window, as a math angle (ccw from east), then as a compass heading.
  const double centre = 360.0 * (bestStart + 0.5 * (w - 1)) / n;
  double heading = 90.0 - centre;
  heading = std::fmod(std::fmod(heading, 360.0) + 360.0, 360.0);
  return heading;
}

HeatMap goodnessHeatMap(const Scene& scene, const std::vector<int>& targets,
                        const cv::Rect2d& area, double resolution, const ViewOptions& options,
                        const JobContext& ctx) {
  options.Check();
  require(resolution > 0, "resolution", "heat map resolution must be > 0");
  const int cols = std::max(1, static_cast<int>(std::ceil(area.width / resolution)));
  const int rows = std::max(1, static_cast<int>(std::ceil(area.height / resolution)));
  HeatMap hm;
  hm.goodness = cv::Mat::zeros(rows, cols, CV_32F);
  // Pixel centres: X = x0 + (col + 0.5)·res, Y = y1 − (row + 0.5)·res.
  hm.transform = {resolution, 0.0, 0.0, -resolution, area.x + 0.5 * resolution,
                  area.y + area.height - 0.5 * resolution};
  const int single = targets.size() == 1 ? targets.front() : -1;
  std::atomic<int> nextRow{0}, doneRows{0};
  std::atomic<bool> cancelled{false};
  auto worker = [&] {
    for (int row = nextRow++; row < rows && !cancelled; row = nextRow++) {
      float* out = hm.goodness.ptr<float>(row);
      for (int col = 0; col < cols; ++col) {
        const cv::Point2d q = hm.transform.pixelToWorld(cv::Point2d(col, row));
        if (scene.buildingAt(q) >= 0) continue;
        double sum = 0.0;
        for (int k = 0; k < options.rays; ++k) {
          const RayGoodness g =
              rayGoodness(scene, single, q, rayDirection(k, options.rays), options);
          if (g.total <= 0) continue;
          if (targets.size() > 1 &&
              std::find(targets.begin(), targets.end(), g.hit.building) == targets.end())
            continue;
          sum += g.total;
        }
        out[col] = static_cast<float>(sum / options.rays);
      }
      ++doneRows;
      if (ctx.stopRequested()) cancelled = true;
    }
  };
  const unsigned nThreads = std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < nThreads; ++t) pool.emplace_back(worker);
  // The calling thread works too and reports progress between rows.
  worker();
  for (auto& t : pool) t.join();
  ctx.throwIfCancelled();
  ctx.setProgress(1.0, "goodness heat map");
  (void)doneRows;
  return hm;
}

}  // namespace fl::aerial
