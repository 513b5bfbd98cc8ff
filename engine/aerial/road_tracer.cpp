#include "engine/aerial/road_tracer.h"
#include "engine/core/stats.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "engine/aerial/road_ambiguity.h"
#include "engine/aerial/road_likelihood.h"
#include "engine/core/error.h"
#include "engine/core/rng.h"

namespace fl::aerial {

namespace {
constexpr double kPi = 3.14159265358979323846;

double wrapAngle(double a) {
  a = std::fmod(a, 2 * kPi);
  return a < 0 ? a + 2 * kPi : a;
}


// One filter iteration's input: a fix, or a step inside an outage.
struct Step {
  double t = 0.0;
  cv::Point2d gps;       // the fix, or the straight interpolation across an outage
  cv::Point2d smoothed;  // moving average of fixes (heading proposals)
  cv::Point2d robust;    // moving component-wise median of fixes (lost-track test, restarts)
  bool has_fix = true;
  double speed = 0.0;    // robust speed estimate, m/s
  double sigma = 0.0;    // outage steps: spread of the interpolation's likelihood term
};

// Genealogy for the fixed-lag smoother: per step the weighted cloud (after the update) and,
// for each particle, the index of its parent in the previous step's cloud (-1: a new lineage).
// Positions are offsets from the pass's first fix.
struct Snap {
  float x, y, w;
  std::int32_t parent;
  std::int8_t model;
};

// Fixed-lag smoothing through the resampling genealogy (see TracerOptions::smooth_lag).
// `history[s][i]`: particle i after step s's update, with its parent index in step s - 1.
template <class Snap>
void smoothEstimates(const std::vector<std::vector<Snap>>& history, int lag,
                     const cv::Point2d& origin, std::vector<TracedPoint>& points) {
  const int S = static_cast<int>(history.size());
  if (S == 0) return;
  const std::size_t N = history[0].size();
  std::vector<double> w(N), up(N);
  for (int t = 0; t < S; ++t) {
    // The last step of t's lineage within the lag: stop before a reinitialisation.
    int e = t;
    while (e < S - 1 && e < t + lag && history[static_cast<std::size_t>(e) + 1][0].parent >= 0) ++e;
    for (std::size_t i = 0; i < N; ++i) w[i] = history[static_cast<std::size_t>(e)][i].w;
    for (int s = e; s > t; --s) {
      std::fill(up.begin(), up.end(), 0.0);
      const auto& h = history[static_cast<std::size_t>(s)];
      for (std::size_t i = 0; i < N; ++i) up[static_cast<std::size_t>(h[i].parent)] += w[i];
      w.swap(up);
    }
    const auto& h = history[static_cast<std::size_t>(t)];
    double wm[3] = {0, 0, 0};
    for (std::size_t i = 0; i < N; ++i) wm[h[i].model] += w[i];
    const int dom = wm[2] > wm[1] ? 2 : 1;
    double sx = 0, sy = 0, sw = 0;
    for (std::size_t i = 0; i < N; ++i) {
      if (h[i].model != dom) continue;
      sx += w[i] * h[i].x, sy += w[i] * h[i].y, sw += w[i];
    }
    if (!(sw > 0)) continue;
    auto& p = points[static_cast<std::size_t>(t)];
    p.position = origin + cv::Point2d(sx / sw, sy / sw);
    p.model = dom;
  }
}

}  // namespace

double roadMeasurement(const AerialMap& map, RoadFilterBank& bank, const Particle& p) {
  const cv::Point2d c = map.worldToPixel({p.x, p.y});
  const cv::Point2d dir = map.transform.worldDirToPixel({std::sin(p.theta), std::cos(p.theta)});
  const int o = bank.orientationBin(dir.x, dir.y);
  const cv::Point2d nrm(std::cos(p.theta), -std::sin(p.theta));  // right of the heading
  const cv::Point2d e1 = map.worldToPixel(cv::Point2d(p.x, p.y) + 0.5 * p.m * nrm);
  const cv::Point2d e2 = map.worldToPixel(cv::Point2d(p.x, p.y) - 0.5 * p.m * nrm);
  const double edges = bank.response(RoadFilterBank::Edge, o, e1.x, e1.y) +
                       bank.response(RoadFilterBank::Edge, o, e2.x, e2.y);
  const double road = bank.response(RoadFilterBank::Road, o, c.x, c.y);
  // M1 = RG(x⁺,λ1) + RG(x⁻,λ1) + RG⁻(x,λ2); M2 = … + RG(x,λ2) (§3.2.2).
  return p.model == 1 ? edges - road : edges + road;
}

void TracerOptions::Check() const {
  gabor.Check();
  require(particles >= 10 && particles <= 1000000, "particles", "particles must be in [10, 1e6]");
  require(model_dark || model_bright, "models", "at least one road model (m1, m2) is needed");
  require(transition_stay >= 0 && transition_stay <= 1, "transition_stay",
          "mode transition probability must be in [0, 1]");
  require(sigma_theta_factor >= 0, "sigma_theta_factor", "must be >= 0");
  require(sigma_r_factor >= 0, "sigma_r_factor", "must be >= 0");
  require(sigma_m >= 0, "sigma_m", "must be >= 0");
  require(road_width_m > 0, "road_width", "road width must be > 0");
  require(width_min_factor > 0 && width_min_factor <= 1 && width_max_factor >= 1, "width_range",
          "road width factors must satisfy 0 < min <= 1 <= max");
  require(gps_sigma_m > 0, "gps_sigma", "GPS sigma must be > 0");
  require(gps_dmax_m > 0, "gps_dmax", "GPS d_max must be > 0");
  require(likelihood_gain > 0, "likelihood_gain", "must be > 0");
  require(init_radius_m >= 0, "init_radius", "must be >= 0");
  require(gps_heading_fraction >= 0 && gps_heading_fraction <= 1, "gps_heading_fraction",
          "must be in [0, 1]");
  require(speed_window >= 1, "speed_window", "must be >= 1");
  require(lost_fixes >= 1, "lost_fixes", "must be >= 1");
  require(fusion_bandwidth_m > 0, "fusion_bandwidth", "must be > 0 m");
  require(outage_sigma_growth >= 0, "outage_sigma_growth", "must be >= 0");
  require(gps_correlation_time_s >= 0 && gps_correlation_time_s <= 3600, "gps_correlation_time",
          "must be in [0, 3600] s");
  require(gps_white_sigma_m > 0, "gps_white_sigma", "must be > 0 m");
  require(std::isfinite(min_evidence), "min_evidence", "must be a number");
  require(evidence_window >= 0 && evidence_window <= 1000, "evidence_window", "must be in [0, 1000]");
  require(smooth_lag >= 0 && smooth_lag <= 100000, "smooth_lag", "must be in [0, 100000]");
  require(outage_heading_fraction >= 0 && outage_heading_fraction <= 1, "outage_heading_fraction",
          "must be in [0, 1]");
  require(learned_gain > 0 && learned_gain <= 100, "learned_gain", "must be in (0, 100]");
  require(learned_floor > 0 && learned_floor < 1, "learned_floor", "must be in (0, 1)");
  require(std::isfinite(track_min_gain), "track_min_gain", "must be a number");
  require(track_max_correction_m >= 0, "track_max_correction", "must be >= 0 m (0 = off)");
  require(fallback_median_fixes >= 0 && fallback_median_fixes <= 50, "fallback_median_fixes",
          "must be in [0, 50]");
  require(track_max_ambiguity >= 0 && std::isfinite(track_max_ambiguity), "track_max_ambiguity",
          "must be >= 0 (0 = off)");
  require(ambiguity_bias_sigma_m > 0 && ambiguity_bias_sigma_m <= 1000, "ambiguity_bias_sigma",
          "must be in (0, 1000] m");
  require(ambiguity_radius_m > 0 && ambiguity_radius_m <= 200, "ambiguity_radius",
          "must be in (0, 200] m");
  require(ambiguity_min_separation_m > 0 && ambiguity_min_separation_m < ambiguity_radius_m,
          "ambiguity_min_separation", "must be in (0, ambiguity_radius) m");
  require(ambiguity_evidence_ratio > 0 && ambiguity_evidence_ratio <= 1, "ambiguity_evidence_ratio",
          "must be in (0, 1]");
  require(std::isfinite(map_offset_m.x) && std::isfinite(map_offset_m.y) &&
              std::abs(map_offset_m.x) <= 1000 && std::abs(map_offset_m.y) <= 1000,
          "map_offset", "the map offset must be finite, within 1000 m per axis");
  require(ambiguity_warn >= 0 && std::isfinite(ambiguity_warn), "ambiguity_warn", "must be >= 0 (0 = off)");
}

double distanceToPolyline(const cv::Point2d& p, const std::vector<cv::Point2d>& poly) {
  double best = std::numeric_limits<double>::infinity();
  if (poly.size() == 1) return std::hypot(p.x - poly[0].x, p.y - poly[0].y);
  for (std::size_t i = 0; i + 1 < poly.size(); ++i) {
    const cv::Point2d a = poly[i], ab = poly[i + 1] - a;
    const double l2 = ab.dot(ab);
    const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    const cv::Point2d q = a + t * ab;
    best = std::min(best, std::hypot(p.x - q.x, p.y - q.y));
  }
  return best;
}

double meanDistanceToPolyline(const std::vector<cv::Point2d>& pts,
                              const std::vector<cv::Point2d>& poly) {
  if (pts.empty() || poly.empty()) return 0.0;
  double s = 0.0;
  for (const auto& p : pts) s += distanceToPolyline(p, poly);
  return s / static_cast<double>(pts.size());
}

void TraceControl::pause() {
  std::lock_guard lock(mutex_);
  paused_ = true;
  cv_.notify_all();
}

// After resume / step the waiting gate will pass: it counts as not blocked from now on, so a
// waitUntilBlocked() that follows waits for the next stop, not the one being left.
void TraceControl::resume() {
  std::lock_guard lock(mutex_);
  paused_ = false;
  budget_ = 0;
  epoch_ = false;
  blocked_ = false;
  cv_.notify_all();
}

void TraceControl::step(int iterations) {
  std::lock_guard lock(mutex_);
  paused_ = true;
  budget_ += std::max(0, iterations);
  if (budget_ > 0) blocked_ = false;
  cv_.notify_all();
}

void TraceControl::stepEpoch() {
  std::lock_guard lock(mutex_);
  paused_ = true;
  epoch_ = true;
  blocked_ = false;
  cv_.notify_all();
}

bool TraceControl::pausedRequested() const {
  std::lock_guard lock(mutex_);
  return paused_;
}

bool TraceControl::blocked() const {
  std::lock_guard lock(mutex_);
  return blocked_;
}

bool TraceControl::finished() const {
  std::lock_guard lock(mutex_);
  return finished_;
}

int TraceControl::iterationsPassed() const {
  std::lock_guard lock(mutex_);
  return passed_;
}

bool TraceControl::waitUntilBlocked(std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  return cv_.wait_for(lock, timeout, [this] { return blocked_ || finished_; });
}

bool TraceControl::gate(const std::stop_token& stop, bool nextHasFix) {
  std::unique_lock lock(mutex_);
  for (;;) {
    if (!paused_) break;
    if (budget_ > 0) {
      --budget_;
      break;
    }
    if (epoch_) {
      if (nextHasFix) epoch_ = false;  // this iteration ends the epoch
      break;
    }
    blocked_ = true;
    cv_.notify_all();
    const bool go = cv_.wait(lock, stop, [this] { return !paused_ || budget_ > 0 || epoch_; });
    blocked_ = false;
    if (!go) return false;  // stop requested
  }
  ++passed_;
  return true;
}

void TraceControl::markFinished() {
  std::lock_guard lock(mutex_);
  finished_ = true;
  blocked_ = false;
  cv_.notify_all();
}

void TraceControl::reset() {
  std::lock_guard lock(mutex_);
  blocked_ = epoch_ = finished_ = false;
  budget_ = passed_ = 0;
}

int tracerDecimation(double metresPerPixel, double target) {
  if (!(target > 0) || !(metresPerPixel > 0)) return 1;
  return std::max(1, static_cast<int>(std::lround(target / metresPerPixel)));
}

AerialMap mapForTracer(const AerialMap& map, double target) {
  const int k = tracerDecimation(map.metresPerPixel(), target);
  if (k <= 1 || map.image.empty()) return map;
  AerialMap out = map;
  const cv::Size sz(std::max(1, map.image.cols / k), std::max(1, map.image.rows / k));
  cv::resize(map.image, out.image, sz, 0, 0, cv::INTER_AREA);
  // Output pixel centre i sits at input pixel-centre coordinate (i + 0.5)·s − 0.5.
  const double sx = static_cast<double>(map.image.cols) / sz.width;
  const double sy = static_cast<double>(map.image.rows) / sz.height;
  const WorldTransform& t = map.transform;
  out.transform = {t.a * sx, t.d * sx, t.b * sy, t.e * sy,
                   t.c + t.a * (0.5 * sx - 0.5) + t.b * (0.5 * sy - 0.5),
                   t.f + t.d * (0.5 * sx - 0.5) + t.e * (0.5 * sy - 0.5)};
  out.size = sz;
  out.decimation = map.decimation * k;
  return out;
}

AerialMap loadTracerMap(const std::filesystem::path& path, double target) {
  MapLoadOptions lo;
  lo.target_metres_per_pixel = target > 0 ? target : 0.0;
  return loadAerialMap(path, lo);
}

std::vector<TrackFix> fixesFromGpx(const std::vector<io::GpsTrack>& tracks, const AerialMap& map,
                                   const std::string& where) {
  std::vector<TrackFix> out;
  std::size_t index = 0;
  double lastT = -std::numeric_limits<double>::infinity();
  for (const auto& trk : tracks)
    for (const auto& seg : trk.segments)
      for (const auto& p : seg) {
        const std::string at = "point " + std::to_string(index++);
        if (!std::isfinite(p.lat) || !std::isfinite(p.lon))
          throw InputError(where, at + ": latitude/longitude is not a number");
        if (!p.time_s)
          throw InputError(where, at + ": no <time> (the tracer needs timed fixes)");
        if (!std::isfinite(*p.time_s)) throw InputError(where, at + ": time is not a number");
        if (*p.time_s < lastT)
          throw InputError(where, at + ": time goes backwards (" + io::formatIsoTime(*p.time_s) +
                                      " after " + io::formatIsoTime(lastT) + ")");
        if (*p.time_s == lastT) continue;  // duplicate fix
        lastT = *p.time_s;
        out.push_back({*p.time_s, map.gpsToMap(p.lat, p.lon)});
      }
  if (out.size() < 2) throw InputError(where, "the track needs at least 2 timed points");
  return out;
}

namespace {

// One filtering pass over the fixes (forward, or the reversed track for the two-filter
// smoother). `bank` is created on first use and shared by the passes; `keep` receives the
// per-step clouds; progress runs from p0 to p1.
// `pass`/`passes`, `iter0` (iterations before this pass) and `timeEnd` (>= 0: the pass runs on
// the reversed track, its times are tEnd − t) describe the pass to the observer and the gate.
struct PassInfo {
  int pass = 0, passes = 1, iter0 = 0;
  double time_end = -1.0;
};
TraceResult traceOnce(const AerialMap& map, const std::vector<TrackFix>& fixes,
                      const TracerOptions& options, const JobContext& ctx,
                      const ParticleObserver& observer, TraceControl* control,
                      const PassInfo& info, std::unique_ptr<RoadFilterBank>& bankSlot,
                      const cv::Mat& prob, std::vector<std::vector<Snap>>* keep, double p0,
                      double p1) {
  const auto tStart = std::chrono::steady_clock::now();
  const std::string where = map.source.empty() ? std::string("track") : map.source.string();
  if (fixes.size() < 2) throw InputError("track", "the track needs at least 2 fixes");
  int inside = 0;
  for (std::size_t i = 0; i < fixes.size(); ++i) {
    const auto& f = fixes[i];
    if (!std::isfinite(f.time_s) || !std::isfinite(f.position.x) || !std::isfinite(f.position.y))
      throw InputError("track", "fix " + std::to_string(i) + " is not a finite number");
    if (i > 0 && f.time_s <= fixes[i - 1].time_s)
      throw InputError("track", "fix " + std::to_string(i) + ": time does not increase");
    inside += map.containsWorld(f.position) ? 1 : 0;
  }
  if (2 * inside < static_cast<int>(fixes.size())) {
    const cv::Rect2d b = map.worldBounds();
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "the track is outside the map: only %d of %zu fixes fall on it (map covers "
                  "x %.1f..%.1f, y %.1f..%.1f m; first fix at %.1f, %.1f)",
                  inside, fixes.size(), b.x, b.x + b.width, b.y, b.y + b.height,
                  fixes[0].position.x, fixes[0].position.y);
    throw InputError(where, buf);
  }
  if (inside < static_cast<int>(fixes.size()) && p0 == 0.0)
    ctx.warn(std::to_string(fixes.size() - static_cast<std::size_t>(inside)) +
             " GPS fixes lie outside the map (no image evidence there)");

  // Steps: fixes, plus outage steps at the median interval where fixes are missing.
  std::vector<double> dts;
  for (std::size_t i = 1; i < fixes.size(); ++i) dts.push_back(fixes[i].time_s - fixes[i - 1].time_s);
  const double dt0 = upperMedian(dts);
  const int n = static_cast<int>(fixes.size());
  const int k = options.speed_window;
  std::vector<double> chord(fixes.size());
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - k), b = std::min(n - 1, i + k);
    const cv::Point2d d = fixes[static_cast<std::size_t>(b)].position - fixes[static_cast<std::size_t>(a)].position;
    chord[static_cast<std::size_t>(i)] =
        std::hypot(d.x, d.y) / (fixes[static_cast<std::size_t>(b)].time_s - fixes[static_cast<std::size_t>(a)].time_s);
  }
  std::vector<double> speed(fixes.size());
  std::vector<cv::Point2d> smooth(fixes.size()), robust(fixes.size());
  for (int i = 0; i < n; ++i) {
    const int a = std::max(0, i - k), b = std::min(n - 1, i + k);
    std::vector<double> w(chord.begin() + a, chord.begin() + b + 1);
    speed[static_cast<std::size_t>(i)] = upperMedian(w);
    // Component-wise median of the fixes around i: outliers do not move it.
    std::vector<double> xs, ys;
    for (int j = a; j <= b; ++j) {
      xs.push_back(fixes[static_cast<std::size_t>(j)].position.x);
      ys.push_back(fixes[static_cast<std::size_t>(j)].position.y);
    }
    robust[static_cast<std::size_t>(i)] = {upperMedian(xs), upperMedian(ys)};
    smooth[static_cast<std::size_t>(i)] = {std::accumulate(xs.begin(), xs.end(), 0.0) / xs.size(),
                                           std::accumulate(ys.begin(), ys.end(), 0.0) / ys.size()};
  }
  std::vector<Step> steps;
  for (int i = 0; i < n; ++i) {
    const auto& f = fixes[static_cast<std::size_t>(i)];
    if (i > 0) {
      const auto& p = fixes[static_cast<std::size_t>(i - 1)];
      const double gap = f.time_s - p.time_s;
      if (gap > 1.5 * dt0) {
        const int m = static_cast<int>(std::lround(gap / dt0)) - 1;
        const cv::Point2d d = f.position - p.position;
        const double v = std::hypot(d.x, d.y) / gap;  // mean speed across the outage
        for (int j = 1; j <= m; ++j) {
          const double u = static_cast<double>(j) / (m + 1);
          const double nearer = std::min(u, 1.0 - u) * gap * v;  // metres to the nearer fix
          steps.push_back({p.time_s + u * gap, p.position + u * d, p.position + u * d,
                           p.position + u * d, false, v,
                           options.gps_sigma_m + options.outage_sigma_growth * nearer});
        }
      }
    }
    steps.push_back({f.time_s, f.position, smooth[static_cast<std::size_t>(i)],
                     robust[static_cast<std::size_t>(i)], true, speed[static_cast<std::size_t>(i)]});
  }

  const bool learned = options.evidence == RoadEvidence::Learned;
  if (!bankSlot && !learned) {
    cv::Mat gray;
    cv::cvtColor(map.image, gray, cv::COLOR_BGR2GRAY);
    bankSlot = std::make_unique<RoadFilterBank>(gray, map.metresPerPixel(), options.gabor);
  }
  const auto tLoop = std::chrono::steady_clock::now();
  Rng rng(options.seed);
  const int N = options.particles;
  std::vector<Particle> ps(static_cast<std::size_t>(N));
  // The learned likelihood has no M1/M2: every particle keeps model 1.
  const int firstModel = options.model_dark || learned ? 1 : 2;
  const bool mixed = options.model_dark && options.model_bright && !learned;

  // Initial heading: direction of the (smoothed) track over the first few fixes.
  const cv::Point2d d0 = smooth[static_cast<std::size_t>(std::min(n - 1, 2 * k))] - smooth[0];
  const double theta0 = std::atan2(d0.x, d0.y);
  // Correlated GPS error: particles carry their bias (see TracerOptions).
  const bool biased = options.gps_correlation_time_s > 0;
  const double sb2 = 2.0 * options.gps_sigma_m * options.gps_sigma_m;
  const double sw2 = 2.0 * options.gps_white_sigma_m * options.gps_white_sigma_m;
  // Beyond 4 white sigmas from x + b a fix is an outlier for that particle (bounded term).
  const double wcap = 16.0 * options.gps_white_sigma_m * options.gps_white_sigma_m;
  // Particles uniformly in a disk around a GPS position (§3.2.1).
  auto scatter = [&](const cv::Point2d& centre, double heading) {
    for (auto& p : ps) {
      const double r = options.init_radius_m * std::sqrt(rng.uniform());
      const double a = rng.uniform(0, 2 * kPi);
      p.x = centre.x + r * std::cos(a);
      p.y = centre.y + r * std::sin(a);
      p.theta = wrapAngle(heading + rng.normal(0, 0.3));
      p.m = options.road_width_m;
      p.model = mixed ? (rng.bernoulli(0.5) ? 1 : 2) : firstModel;
      p.w = 1.0 / N;
      if (biased) {
        // The bias that explains the GPS position from here, weighted by its AR(1) prior.
        p.bx = centre.x - p.x + rng.normal(0, options.gps_white_sigma_m);
        p.by = centre.y - p.y + rng.normal(0, options.gps_white_sigma_m);
        p.w = std::exp(-(p.bx * p.bx + p.by * p.by) / sb2);
      }
    }
    if (biased) {
      double sum = 0.0;
      for (const auto& p : ps) sum += p.w;
      for (auto& p : ps) p.w = sum > 0 ? p.w / sum : 1.0 / N;
    }
  };
  scatter(fixes[0].position, theta0);
  int lostCount = 0;

  std::vector<double> logw(static_cast<std::size_t>(N));
  const double logFloor = std::log(options.learned_floor);
  // The particle's log-weight from the map: gain · M_o (§3.2.2), or gain · log max(P, floor).
  auto measurement = [&](const Particle& p) {
    if (learned) {
      const cv::Point2d c = map.worldToPixel({p.x, p.y});
      const double v = sampleBilinear(prob, c.x, c.y, 0.0f);
      return options.learned_gain * std::max(std::log(std::max(v, 1e-12)), logFloor);
    }
    return options.likelihood_gain * roadMeasurement(map, *bankSlot, p);
  };
  const double s2 = 2.0 * options.gps_sigma_m * options.gps_sigma_m;
  const double dmax2 = options.gps_dmax_m * options.gps_dmax_m;
  auto update = [&](const Step& st) {
    double mx = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < N; ++i) {
      const Particle& p = ps[static_cast<std::size_t>(i)];
      double lw = measurement(p);
      if (st.has_fix && options.dynamics == Dynamics::Texture && biased) {
        const double dx = p.x + p.bx - st.gps.x, dy = p.y + p.by - st.gps.y;
        lw -= std::min(dx * dx + dy * dy, wcap) / sw2;
      } else if (st.has_fix && options.dynamics == Dynamics::Texture) {
        // GPS as a likelihood bounded at d_max: an outlier cannot pull the cloud (§3.2.5).
        const double dx = p.x - st.gps.x, dy = p.y - st.gps.y;
        lw -= std::min(dx * dx + dy * dy, dmax2) / s2;
      } else if (!st.has_fix && options.outage_sigma_growth > 0 &&
                 options.dynamics == Dynamics::Texture) {
        // The outage interpolation, weak and bounded at the same multiple of its σ.
        const double dx = p.x + p.bx - st.gps.x, dy = p.y + p.by - st.gps.y;
        const double so2 = 2.0 * st.sigma * st.sigma, bound = dmax2 * (so2 / s2);
        lw -= std::min(dx * dx + dy * dy, bound) / so2;
      }
      logw[static_cast<std::size_t>(i)] = std::log(std::max(p.w, 1e-300)) + lw;
      mx = std::max(mx, logw[static_cast<std::size_t>(i)]);
    }
    double sum = 0.0;
    for (int i = 0; i < N; ++i) {
      const double w = std::exp(logw[static_cast<std::size_t>(i)] - mx);
      ps[static_cast<std::size_t>(i)].w = w;
      sum += w;
    }
    double sq = 0.0;
    for (auto& p : ps) {
      p.w /= sum;
      sq += p.w * p.w;
    }
    return 1.0 / sq;
  };

  TraceResult result;
  const bool smoothing = options.smooth_lag > 0 || keep != nullptr;
  std::vector<std::vector<Snap>> history;
  std::vector<std::int32_t> parent(static_cast<std::size_t>(N));
  std::iota(parent.begin(), parent.end(), 0);
  bool newLineage = true;
  const cv::Point2d origin = fixes[0].position;
  std::vector<double> cdf(static_cast<std::size_t>(N));
  std::vector<Particle> next(static_cast<std::size_t>(N));
  for (std::size_t s = 0; s < steps.size(); ++s) {
    if (control && (s > 0 || info.iter0 > 0)) {
      // Between iterations (never inside one): pausing does not touch the random stream.
      if (!control->gate(ctx.stopToken(), steps[s].has_fix)) ctx.throwIfCancelled();
      ctx.throwIfCancelled();
    }
    if ((s & 7) == 0) {
      ctx.throwIfCancelled();
      ctx.setProgress(p0 + (p1 - p0) * static_cast<double>(s) / steps.size(),
                      p0 == 0.0 ? "tracing the road" : "tracing the road backwards");
    }
    const Step& st = steps[s];
    if (s > 0 && lostCount >= options.lost_fixes) {
      // Heading of the smoothed GPS track around this step.
      const Step& prev = steps[s - 1];
      const cv::Point2d d = st.robust - prev.robust;
      scatter(st.robust, std::hypot(d.x, d.y) > 1e-6 ? std::atan2(d.x, d.y)
                                                        : std::atan2(std::sin(ps[0].theta), std::cos(ps[0].theta)));
      lostCount = 0;
      newLineage = true;
      ++result.reinitialisations;
      // A time a user can find in the track: the fix's clock time and the time into the track
      // (raw epoch seconds mean nothing to a reader).
      char into[32];
      std::snprintf(into, sizeof into, "%.0f s", st.t - steps[0].t);
      ctx.warn("trace: lost the road at " + io::formatIsoTime(st.t) + " (" + into +
               " into the track); particles re-distributed around the GPS position");
    } else if (s > 0) {
      const Step& prev = steps[s - 1];
      const double dt = st.t - prev.t;
      // Mixed-state phase 1: sample each particle's observation model from T (§3.2.3).
      if (mixed)
        for (auto& p : ps)
          if (!rng.bernoulli(options.transition_stay)) p.model = 3 - p.model;
      // Prediction (eq. 3.1).
      const bool gpsDriven = options.dynamics == Dynamics::Gps && st.has_fix && prev.has_fix;
      const cv::Point2d g = st.gps - prev.gps;
      const double Rgps = std::hypot(g.x, g.y), Tgps = std::atan2(g.x, g.y);
      const double R = gpsDriven ? Rgps : st.speed * dt;
      const double sTheta = options.sigma_theta_factor * std::sqrt(std::max(R, 0.0));
      const double sR = options.sigma_r_factor * R;
      const double rhoB = biased ? std::exp(-dt / options.gps_correlation_time_s) : 0.0;
      const double innovB = options.gps_sigma_m * std::sqrt(std::max(0.0, 1.0 - rhoB * rhoB));
      for (auto& p : ps) {
        if (biased) {
          p.bx = rhoB * p.bx + rng.normal(0, innovB);
          p.by = rhoB * p.by + rng.normal(0, innovB);
        }
        double theta;
        if (gpsDriven) {
          theta = Tgps + rng.normal(0, sTheta);
        } else if (st.has_fix ? rng.bernoulli(options.gps_heading_fraction)
                              : rng.bernoulli(options.outage_heading_fraction)) {
          // Toward where the GPS says the vehicle is (the bias taken off, when modelled).
          const double dx = st.smoothed.x - p.bx - p.x, dy = st.smoothed.y - p.by - p.y;
          theta = std::hypot(dx, dy) > 0.5 * R ? std::atan2(dx, dy) + rng.normal(0, sTheta)
                                               : p.theta + rng.normal(0, sTheta);
        } else {
          theta = p.theta + rng.normal(0, sTheta);  // texture-driven: around its own heading
        }
        const double r = R + rng.normal(0, sR);
        p.x += r * std::sin(theta);
        p.y += r * std::cos(theta);
        p.theta = wrapAngle(theta);
        p.m = std::clamp(p.m + rng.normal(0, options.sigma_m),
                         options.width_min_factor * options.road_width_m,
                         options.width_max_factor * options.road_width_m);
      }
    }
    const double ess = update(st);
    // Estimate (eq. 3.4): dominant model, then the weighted mean of its particles.
    double wm[3] = {0, 0, 0};
    for (const auto& p : ps) wm[p.model] += p.w;
    const int dom = wm[2] > wm[1] ? 2 : 1;
    double sx = 0, sy = 0, ss = 0, sc = 0, sm = 0, sw = 0;
    for (const auto& p : ps) {
      if (p.model != dom) continue;
      sx += p.w * p.x, sy += p.w * p.y, sm += p.w * p.m, sw += p.w;
      ss += p.w * std::sin(p.theta), sc += p.w * std::cos(p.theta);
    }
    TracedPoint tp;
    tp.time_s = st.t;
    tp.position = {sx / sw, sy / sw};
    tp.heading_deg = wrapAngle(std::atan2(ss, sc)) * 180.0 / kPi;
    tp.road_width_m = sm / sw;
    tp.model = dom;
    tp.ess = ess;
    tp.has_fix = st.has_fix;
    tp.gps = st.gps;
    tp.filtered = tp.position;
    result.points.push_back(tp);
    if (smoothing) {
      std::vector<Snap> snap(static_cast<std::size_t>(N));
      for (int i = 0; i < N; ++i) {
        const Particle& p = ps[static_cast<std::size_t>(i)];
        // Offsets from the first fix in float: millimetres over tens of kilometres.
        snap[static_cast<std::size_t>(i)] = {static_cast<float>(p.x - origin.x),
                                             static_cast<float>(p.y - origin.y),
                                             static_cast<float>(p.w),
                                             newLineage ? -1 : parent[static_cast<std::size_t>(i)],
                                             static_cast<std::int8_t>(p.model)};
      }
      history.push_back(std::move(snap));
      newLineage = false;
      std::iota(parent.begin(), parent.end(), 0);
    }
    if (st.has_fix) {
      const double dx = tp.position.x - st.robust.x, dy = tp.position.y - st.robust.y;
      lostCount = dx * dx + dy * dy > dmax2 ? lostCount + 1 : 0;
    }
    if (observer) {
      TraceFrame fr;
      fr.pass = info.pass;
      fr.passes = info.passes;
      fr.step = static_cast<int>(s);
      fr.steps = static_cast<int>(steps.size());
      fr.iteration = info.iter0 + static_cast<int>(s) + 1;
      fr.estimate = tp;
      if (info.time_end >= 0) fr.estimate.time_s = info.time_end - tp.time_s;
      fr.particles = &ps;
      observer(fr);
    }
    // Resample (systematic) when the effective sample size falls below N/2.
    if (ess < 0.5 * N) {
      double acc = 0.0;
      for (int i = 0; i < N; ++i) cdf[static_cast<std::size_t>(i)] = acc += ps[static_cast<std::size_t>(i)].w;
      const double u0 = rng.uniform() / N;
      int j = 0;
      for (int i = 0; i < N; ++i) {
        const double u = u0 + static_cast<double>(i) / N;
        while (j < N - 1 && cdf[static_cast<std::size_t>(j)] < u) ++j;
        next[static_cast<std::size_t>(i)] = ps[static_cast<std::size_t>(j)];
        next[static_cast<std::size_t>(i)].w = 1.0 / N;
        parent[static_cast<std::size_t>(i)] = j;
      }
      ps.swap(next);
      ++result.resamplings;
    }
    ++result.iterations;
  }
  if (options.smooth_lag > 0) smoothEstimates(history, options.smooth_lag, origin, result.points);
  if (keep) *keep = std::move(history);
  result.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - tLoop).count();
  result.seconds_setup = std::chrono::duration<double>(tLoop - tStart).count();
  result.seconds_filtering = bankSlot ? bankSlot->secondsFiltering() : 0.0;
  result.tiles = bankSlot ? bankSlot->tilesComputed() : 0;
  return result;
}

// Systematic subsample of a weighted cloud (absolute positions), deterministic.
struct CloudPoint {
  cv::Point2d p;
  int model;
};
std::vector<CloudPoint> subsample(const std::vector<Snap>& cloud, const cv::Point2d& origin,
                                  int m) {
  std::vector<CloudPoint> out;
  double total = 0.0;
  for (const auto& q : cloud) total += q.w;
  if (!(total > 0)) return out;
  double acc = 0.0;
  std::size_t j = 0;
  for (int i = 0; i < m; ++i) {
    const double u = (i + 0.5) / m * total;
    while (j + 1 < cloud.size() && acc + cloud[j].w < u) acc += cloud[j++].w;
    out.push_back({origin + cv::Point2d(cloud[j].x, cloud[j].y), cloud[j].model});
  }
  return out;
}

// Road evidence along the output and the fallback to the GPS where there is none (see
// TracerOptions::min_evidence).
void applyEvidence(const AerialMap& map, RoadFilterBank* bank, const cv::Mat& prob,
                   const TracerOptions& o, const JobContext& ctx, TraceResult& r) {
  const std::size_t S = r.points.size();
  // The better model's response at a position, the road running along the traced heading;
  // with the learned likelihood, P(centreline) there.
  const auto evidenceAt = [&](const cv::Point2d& at, const TracedPoint& tp) {
    if (o.evidence == RoadEvidence::Learned) {
      const cv::Point2d c = map.worldToPixel(at);
      return static_cast<double>(sampleBilinear(prob, c.x, c.y, 0.0f));
    }
    Particle p;
    p.x = at.x, p.y = at.y;
    p.theta = tp.heading_deg * kPi / 180.0;
    p.m = tp.road_width_m > 0 ? tp.road_width_m : o.road_width_m;
    double best = -std::numeric_limits<double>::infinity();
    for (const int m : {1, 2}) {
      if ((m == 1 && !o.model_dark) || (m == 2 && !o.model_bright)) continue;
      p.model = m;
      best = std::max(best, roadMeasurement(map, *bank, p));
    }
    return best;
  };
  std::vector<double> ev(S, 0.0);
  double evTraced = 0.0, evGps = 0.0;
  int fixesSeen = 0;
  for (std::size_t s = 0; s < S; ++s) {
    ev[s] = evidenceAt(r.points[s].position, r.points[s]);
    if (!r.points[s].has_fix) continue;
    evTraced += ev[s];
    evGps += evidenceAt(r.points[s].gps, r.points[s]);
    ++fixesSeen;
  }
  r.evidence_traced = fixesSeen ? evTraced / fixesSeen : 0.0;
  r.evidence_gps = fixesSeen ? evGps / fixesSeen : 0.0;
  std::vector<double> shifts;
  for (const auto& tp : r.points)
    if (tp.has_fix) shifts.push_back(std::hypot(tp.position.x - tp.gps.x, tp.position.y - tp.gps.y));
  r.median_correction_m = upperMedian(shifts);
  const bool unconfirmed = o.evidence == RoadEvidence::Learned && o.track_min_gain >= -10.0 &&
                           !(r.evidence_traced >= r.evidence_gps + o.track_min_gain);
  const bool tooFar = o.track_max_correction_m > 0 && r.median_correction_m > o.track_max_correction_m;
  if (o.evidence == RoadEvidence::Learned) ambiguityTest(map, prob, o, r);
  r.ambiguous = !unconfirmed && !tooFar && o.track_max_ambiguity > 0 &&
                r.ambiguity > o.track_max_ambiguity;
  // Per-track fallback: the trace must stand on clearly more road than the fixes do, else the
  // map has not confirmed any correction and the output is the GPS (said so, not hidden).
  if (unconfirmed || tooFar || r.ambiguous) {
    r.track_fallback = true;
    r.fallback_points = static_cast<int>(S);
    std::vector<std::size_t> fixIdx;
    for (std::size_t s = 0; s < S; ++s)
      if (r.points[s].has_fix) fixIdx.push_back(s);
    const int K = o.fallback_median_fixes;
    std::vector<cv::Point2d> robust(S);
    for (std::size_t s = 0; s < S; ++s) robust[s] = r.points[s].gps;
    for (std::size_t j = 0; K > 0 && j < fixIdx.size(); ++j) {
      const std::size_t a = j >= static_cast<std::size_t>(K) ? j - K : 0;
      const std::size_t b = std::min(fixIdx.size() - 1, j + K);
      std::vector<double> xs, ys;
      for (std::size_t k = a; k <= b; ++k) {
        xs.push_back(r.points[fixIdx[k]].gps.x);
        ys.push_back(r.points[fixIdx[k]].gps.y);
      }
      robust[fixIdx[j]] = {upperMedian(xs), upperMedian(ys)};
    }
    for (std::size_t s = 0; s < S; ++s) {
      r.points[s].fallback = true;
      r.points[s].position = robust[s];
      r.points[s].evidence = evidenceAt(robust[s], r.points[s]);
    }
    char buf[360];
    if (unconfirmed)
      std::snprintf(buf, sizeof buf,
                    "trace: the map does not confirm the correction (road evidence %.2f along the "
                    "trace vs %.2f along the GPS); the output is the GPS track",
                    r.evidence_traced, r.evidence_gps);
    else if (tooFar)
      std::snprintf(buf, sizeof buf,
                    "trace: the correction (median %.1f m) is longer than %.1f m, more likely a "
                    "parallel road than the GPS bias; the output is the GPS track",
                    r.median_correction_m, o.track_max_correction_m);
    else
      std::snprintf(buf, sizeof buf,
                    "trace: ambiguous — a parallel road %.1f m to the %s of the trace (%.0f %% of "
                    "its road evidence) explains the GPS almost as well (odds %.2f); the output is "
                    "the GPS track",
                    std::abs(r.alternative_offset_m.x), r.alternative_offset_m.x > 0 ? "right" : "left",
                    100.0 * r.alternative_evidence, r.ambiguity);
    r.fallback_reason = buf + std::strlen("trace: ");
    ctx.warn(buf);
    return;
  }
  if (o.evidence == RoadEvidence::Learned && o.ambiguity_warn > 0 && r.ambiguity >= o.ambiguity_warn) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "trace: possibly on the wrong road — a parallel road %.1f m to the %s (%.0f %% of "
                  "the trace's road evidence) explains the GPS almost as well (odds %.2f)",
                  std::abs(r.alternative_offset_m.x), r.alternative_offset_m.x > 0 ? "right" : "left",
                  100.0 * r.alternative_evidence, r.ambiguity);
    ctx.warn(buf);
  }
  const int W = o.evidence_window;
  for (std::size_t s = 0; s < S; ++s) {
    const std::size_t a = s >= static_cast<std::size_t>(W) ? s - W : 0;
    const std::size_t b = std::min(S - 1, s + W);
    double sum = 0.0;
    for (std::size_t k = a; k <= b; ++k) sum += ev[k];
    r.points[s].evidence = sum / static_cast<double>(b - a + 1);
  }
  if (o.min_evidence < -10.0) return;
  // The fix itself (the outage interpolation between fixes): exactly the raw GPS there, so the
  // output is never worse than the GPS where the map cannot help.
  r.fallback_points = 0;
  for (auto& tp : r.points) {
    if (tp.evidence >= o.min_evidence) continue;
    tp.fallback = true;
    tp.position = tp.gps;
    ++r.fallback_points;
  }
}

}  // namespace

TraceResult traceRoad(const AerialMap& fullMap, const std::vector<TrackFix>& fixes,
                      const TracerOptions& options, const JobContext& ctx,
                      const ParticleObserver& observer, TraceControl* control,
                      const cv::Mat& roadProbabilityIn) {
  options.Check();
  // Marks the control finished however the trace ends (a waiting UI or test returns).
  struct Finish {
    TraceControl* c;
    ~Finish() {
      if (c) c->markFinished();
    }
  } finish{control};
  // §3.2.5 works at 1 m/px: a finer map is decimated (the filter's metres stay metres).
  // A known registration offset moves the map's pixels (and P on its grid), not the GPS.
  AerialMap map = mapForTracer(fullMap, options.working_resolution_m);
  map.transform.c += options.map_offset_m.x;
  map.transform.f += options.map_offset_m.y;
  std::unique_ptr<RoadFilterBank> bank;
  cv::Mat prob = roadProbabilityIn;
  const auto tNet = std::chrono::steady_clock::now();
  if (options.evidence == RoadEvidence::Learned) {
    if (prob.empty()) {
      const std::filesystem::path model =
          options.road_model.empty() ? defaultRoadModel() : options.road_model;
      if (model.empty())
        throw InputError("road model", "learned road evidence needs a model (roads.onnx) and none "
                                       "was found; give one or use the Gabor bank");
      prob = roadProbability(map.image, model);
    }
    if (prob.type() != CV_32F || prob.size() != map.pixelSize())
      throw InputError("road likelihood", "the road probability raster must be CV_32F at the "
                                          "tracer's working map size");
  }
  // The net (when it ran here) counts as setup, like the bank's integral images.
  const double netSeconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - tNet).count();
  if (!options.two_filter) {
    TraceResult r = traceOnce(map, fixes, options, ctx, observer, control, {0, 1, 0, -1.0}, bank,
                              prob, nullptr, 0.0, 1.0);
    applyEvidence(map, bank.get(), prob, options, ctx, r);
    r.seconds_setup += netSeconds;
    ctx.setProgress(1.0, "traced");
    return r;
  }
  // Two-filter smoothing (ours; the correction post-processes a whole track, §3.2): the same
  // filter also runs on the time-reversed track, and each step's estimate comes from where the
  // forward and the backward clouds agree — p(x_t | all fixes) ∝ p(x_t | past) · p(x_t | future),
  // the product taken with a Gaussian kernel between subsampled clouds. A branch one pass took
  // wrongly (straight on through a junction hidden by an outage, a road-like verge after a
  // turn) has no support in the other pass and drops out. Where the clouds do not meet at all,
  // the pass with the more recent real fix is kept.
  std::vector<std::vector<Snap>> hf, hb;
  TraceResult r = traceOnce(map, fixes, options, ctx, observer, control, {0, 2, 0, -1.0}, bank,
                            prob, &hf, 0.0, 0.5);
  std::vector<TrackFix> rev(fixes.rbegin(), fixes.rend());
  const double tEnd = fixes.back().time_s;
  for (auto& f : rev) f.time_s = tEnd - f.time_s;
  TraceResult rb = traceOnce(map, rev, options, ctx, observer, control,
                             {1, 2, r.iterations, tEnd}, bank, prob, &hb, 0.5, 1.0);
  const std::size_t S = r.points.size();
  if (rb.points.size() != S || hf.size() != S || hb.size() != S) {
    ctx.warn("trace: the backward pass has a different number of steps; forward estimate kept");
  } else {
    const cv::Point2d oF = fixes.front().position, oB = fixes.back().position;
    // Steps since the last real fix, forward and backward.
    std::vector<int> sinceF(S), sinceB(S);
    for (std::size_t s = 0; s < S; ++s)
      sinceF[s] = r.points[s].has_fix ? 0 : (s ? sinceF[s - 1] + 1 : 0);
    for (std::size_t s = S; s-- > 0;)
      sinceB[s] = r.points[s].has_fix ? 0 : (s + 1 < S ? sinceB[s + 1] + 1 : 0);
    const int M = std::min(options.particles, 256);
    const double h2 = 2.0 * options.fusion_bandwidth_m * options.fusion_bandwidth_m;
    for (std::size_t s = 0; s < S; ++s) {
      TracedPoint& tp = r.points[s];
      const std::size_t sb = S - 1 - s;
      const auto F = subsample(hf[s], oF, M), B = subsample(hb[sb], oB, M);
      if (F.empty() || B.empty()) continue;
      std::vector<double> aF(F.size(), 0.0), aB(B.size(), 0.0);
      double best = 0.0;
      for (std::size_t i = 0; i < F.size(); ++i)
        for (std::size_t j = 0; j < B.size(); ++j) {
          const cv::Point2d d = F[i].p - B[j].p;
          const double e = (d.x * d.x + d.y * d.y) / h2;
          if (e > 12.0) continue;
          const double k = std::exp(-e);
          aF[i] += k, aB[j] += k;
          best = std::max(best, k);
        }
      if (best < std::exp(-4.5)) {  // the clouds are more than 3 bandwidths apart
        if (sinceB[s] < sinceF[s]) {
          tp.position = rb.points[sb].position;
          tp.model = rb.points[sb].model;
        }
        continue;
      }
      double wm[3] = {0, 0, 0};
      for (std::size_t i = 0; i < F.size(); ++i) wm[F[i].model] += aF[i];
      for (std::size_t j = 0; j < B.size(); ++j) wm[B[j].model] += aB[j];
      const int dom = wm[2] > wm[1] ? 2 : 1;
      cv::Point2d acc(0, 0);
      double sw = 0.0;
      for (std::size_t i = 0; i < F.size(); ++i)
        if (F[i].model == dom) acc += aF[i] * F[i].p, sw += aF[i];
      for (std::size_t j = 0; j < B.size(); ++j)
        if (B[j].model == dom) acc += aB[j] * B[j].p, sw += aB[j];
      if (sw > 0) tp.position = acc * (1.0 / sw), tp.model = dom;
    }
  }
  r.iterations += rb.iterations;
  r.seconds += rb.seconds;
  r.seconds_setup += rb.seconds_setup + netSeconds;
  r.seconds_filtering = rb.seconds_filtering;  // the shared bank's total
  r.tiles = rb.tiles;
  r.resamplings += rb.resamplings;
  r.reinitialisations += rb.reinitialisations;
  applyEvidence(map, bank.get(), prob, options, ctx, r);
  if (r.fallback_points > 0 && !r.track_fallback)
    ctx.warn("trace: " + std::to_string(r.fallback_points) + " of " +
             std::to_string(r.points.size()) +
             " points have no road evidence on the map; they are the GPS there");
  ctx.setProgress(1.0, "traced");
  return r;
}

}  // namespace fl::aerial
