#pragma once
// GPS correction by particle-filter road tracing on an aerial map (§3.2): state [x, y, θ, m]
// plus the observation model O (mixed-state, §3.2.3), GPS-driven or texture-driven dynamics
// (§3.2.1), road models M1 (dark road, bright parallel edges) and M2 (bright road) on the
// lazily computed Gabor bank (§3.2.2), dominant-model weighted-mean estimate (eq. 3.4).
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <stop_token>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/road_filters.h"
#include "engine/core/job.h"
#include "engine/io/gpx.h"

namespace fl::aerial {

enum class Dynamics { Gps, Texture };
// What the particle weight reads from the map: the thesis's Gabor/NCC bank with road models M1
// and M2 (§3.2.2), or the learned P(road centreline) of engine/aerial/road_likelihood.h.
enum class RoadEvidence { Gabor, Learned };

struct TracerOptions {
  GaborBankOptions gabor;
  int particles = 1000;                  // §3.2.5
  Dynamics dynamics = Dynamics::Texture; // §3.2.1 (texture-driven: robust to bad GPS)
  bool model_dark = true;                // M1 §3.2.2
  bool model_bright = true;              // M2 §3.2.2
  double transition_stay = 0.7;          // T = [[0.7, 0.3], [0.3, 0.7]] §3.2.5
  double sigma_theta_factor = 0.1;       // σ_Θ = f·√R, f from 0.05 to 0.1 §3.2.1
  double sigma_r_factor = 0.2;           // σ_r = 0.2·R §3.2.1
  double sigma_m = 0.3;                  // road-width diffusion per step, metres §3.2.1
  double road_width_m = 10.0;            // initial m (λ2 ≈ road width) §3.2.5
  double width_min_factor = 0.5;         // m stays in [min, max] × road_width_m
  double width_max_factor = 2.0;
  double gps_sigma_m = 8.0;              // GPS likelihood spread (texture mode)
  double gps_dmax_m = 20.0;              // GPS likelihood bounded at d_max §3.2.5
  double likelihood_gain = 5.0;          // w ∝ exp(gain · M_o) (3 before the two-filter smoother)
  double init_radius_m = 15.0;           // particles start uniformly in this disk §3.2.1
  // Texture mode: this fraction of particles draws its heading toward the (smoothed) GPS
  // position instead of around its own heading, so turns at junctions are proposed.
  double gps_heading_fraction = 0.2;
  int speed_window = 3;                  // ±fixes for the robust speed estimate R_t
  // Lost-track recovery: when the estimate stays farther than d_max from the (median-smoothed)
  // GPS for this many consecutive fixes — e.g. the cloud took a wrong branch in an outage, where
  // the bounded GPS term cannot pull it back — particles are re-distributed around the GPS
  // position, as the guidance planner re-initialises around the current fix (§3.2.4).
  int lost_fixes = 3;
  // Fixed-lag smoothing of the estimate (ours, for post-processing a whole track, which is
  // what §3.2 frames the correction as): the estimate at step t is the dominant-model weighted
  // mean (eq. 3.4) of the particles at t that are ancestors of the weighted cloud `smooth_lag`
  // steps later, following the resampling genealogy. Branches of the cloud that died later —
  // a wrong road after a junction, the start before it settled — no longer pull the estimate.
  // 0 = the plain filter estimate. Reinitialisations end a lineage.
  int smooth_lag = 10;
  // Two-filter smoothing: also trace the time-reversed track and fuse the two clouds per step
  // (see traceRoad). Kernel bandwidth of the fusion, metres.
  bool two_filter = true;
  double fusion_bandwidth_m = 3.0;
  // Inside a GPS outage this fraction of particles draws its heading toward the straight
  // interpolation between the fixes either side (ours: proposes the turn an outage hides; the
  // interpolation never enters the likelihood).
  double outage_heading_fraction = 0.1;
  // Inside an outage the interpolation also enters the likelihood as a weak, bounded GPS term
  // whose spread grows with the distance to the nearer real fix: σ = gps_sigma + f · that
  // distance (ours; 0 = no term). It separates the branches at a junction the outage hides
  // (straight on vs the turn toward where the fixes resume).
  double outage_sigma_growth = 0.5;
  // Correlated GPS error (ours; real receivers' errors stay correlated for tens of seconds —
  // `facadelab-cli eval gps` on the Chicago traces): each particle carries its own GPS bias b,
  // an AR(1) process with this correlation time and stationary spread gps_sigma_m per axis;
  // the GPS term scores x + b against the fix with gps_white_sigma_m. The GPS then says how
  // the vehicle moved, and the road texture where under the biased fixes the road is — the
  // persistent bias of §3.2 is removed instead of followed. 0 = independent fixes (the
  // thesis's GPS term with gps_sigma_m).
  double gps_correlation_time_s = 0.0;
  double gps_white_sigma_m = 2.5;
  // Fallback where the map shows no road (ours): the estimate must stand on road evidence —
  // the better road model's response at the estimate, averaged over ±evidence_window steps —
  // of at least min_evidence; elsewhere the output is the GPS fix itself and the point says
  // fallback. Never worse than the GPS where the texture cannot help. < -10 = off.
  double min_evidence = -100.0;
  int evidence_window = 5;
  // The filter works on the map at about this resolution (metres per pixel): the thesis's
  // tracer runs at 1 m/px (§3.2.5) and λ1, λ2, the 61-pixel tiles and the NCC windows are sized
  // for it. A finer map (a 0.1 m/px orthophoto) is decimated by round(this / its m/px) —
  // loadTracerMap reads it so through GDAL (overviews when the file has them), traceRoad
  // decimates an in-memory map the same way. 0 = use the map as it is.
  double working_resolution_m = 1.0;
  // Road evidence (see RoadEvidence). Learned: w ∝ max(P, learned_floor)^learned_gain with P
  // the net's centreline probability at the particle (bilinear), read from `road_model`
  // (empty = defaultRoadModel()) unless traceRoad is given the probability raster. The floor
  // bounds what one dark pixel can do to a particle, as d_max bounds the GPS term (§3.2.5).
  RoadEvidence evidence = RoadEvidence::Gabor;
  std::filesystem::path road_model;
  double learned_gain = 1.0;
  double learned_floor = 0.05;
  // Per-track fallback (ours): when the output's mean road evidence along the whole track is
  // not above the raw fixes' by this margin — the map does not confirm that the trace moved
  // onto a road — the whole output is the GPS, and the result says so (track_fallback).
  // Learned evidence only (P is comparable between positions); < -10 = off. 0.1: on the SpaceNet
  // tiles (models that never saw the tile) no track ends worse than its GPS (0.05: 3 of 66).
  double track_min_gain = 0.1;
  // Also when the median distance between the output and the fixes exceeds this (metres; 0 =
  // off): a correction several GPS sigmas long more likely moved the track onto a parallel
  // road (parking aisles 20 m apart) than removed a bias, and the GPS is the safer answer.
  double track_max_correction_m = 0.0;
  // A track that falls back may be the GPS with its outliers taken out: the component-wise
  // median of the fixes within ±this many fixes (0 = the fixes themselves, never worse than
  // them). On the SpaceNet tiles ±2 lowers the mean (0.68x raw against 0.72x) but leaves 9 of 66
  // tracks a little worse than their raw fixes (corners are cut), hence off by default.
  int fallback_median_fixes = 0;
  // Ambiguity fallback (ours; learned evidence): a trace onto the nearest road is only as good
  // as the GPS's say over which road that is. The traced path is moved sideways (along its
  // normal) by up to ±ambiguity_radius_m; every other peak of its mean P that is at least
  // ambiguity_min_separation_m away and reaches ambiguity_evidence_ratio × the trace's own P
  // is a parallel road that the map supports as well (parking aisles, a divided road). Its
  // posterior odds against the traced road come from the track's GPS bias alone, a zero-mean
  // Gaussian of spread ambiguity_bias_sigma_m per axis (eval gps: robust sigma 4.54 m):
  // exp(−((b̄ − v)² − b̄²) / 2σ²), b̄ the median cross-track GPS − trace offset, v the
  // alternative's sideways offset. When those odds exceed track_max_ambiguity the map cannot say which road the
  // GPS was on, and the whole output is the GPS (said so). 0 = off.
  // Off by default: on the SpaceNet tiles it finds the tracks traced onto the wrong aisle but
  // also tracks whose large bias it removed, so falling back costs more than it saves
  // (docs/benchmarks.md). Without the fallback a trace whose odds reach ambiguity_warn still
  // says so (a warning and TraceResult::ambiguity).
  double track_max_ambiguity = 0.0;
  double ambiguity_warn = 0.1;
  double ambiguity_bias_sigma_m = 4.5;
  double ambiguity_radius_m = 25.0;
  double ambiguity_min_separation_m = 6.0;
  double ambiguity_evidence_ratio = 0.8;
  // The map's registration offset (world metres, x east, y north), when known: the map — its
  // image and P(road) — is traced as if its georeference were moved by this; the GPS frame and
  // the output stay. `trace` over several tracks estimates it (map_registration.h), and a single
  // track (the editor's) traces like them with it. 0 = the map as it is.
  cv::Point2d map_offset_m;
  std::uint64_t seed = 0;
  void Check() const;
};

// One GPS fix in map metres (projected with AerialMap::gpsToMap).
struct TrackFix {
  double time_s = 0.0;
  cv::Point2d position;
};

struct TracedPoint {
  double time_s = 0.0;
  cv::Point2d position;     // corrected, map metres
  double heading_deg = 0.0; // clockwise from north
  double road_width_m = 0.0;
  int model = 1;            // dominant model: 1 = M1 dark, 2 = M2 bright
  double ess = 0.0;         // effective sample size after the update
  bool has_fix = true;      // false for steps inside a GPS outage
  cv::Point2d gps;          // the fix (or the outage interpolation)
  cv::Point2d filtered;     // the forward filter's estimate (eq. 3.4) before smoothing
  bool fallback = false;    // no road evidence here: the position is the GPS fix
  double evidence = 0.0;    // road evidence at the output position (see min_evidence)
};

struct Particle {
  double x = 0, y = 0, theta = 0, m = 0;  // θ: radians clockwise from north
  int model = 1;
  double w = 0;
  double bx = 0, by = 0;  // GPS bias (fix − position) when gps_correlation_time_s > 0
};

struct TraceResult {
  std::vector<TracedPoint> points;
  int iterations = 0;
  double seconds = 0.0;            // the particle-filter loop (setup excluded)
  double seconds_setup = 0.0;      // gray image, median filter, integral images
  double seconds_filtering = 0.0;  // lazy Gabor/NCC responses, inside `seconds`
  std::int64_t tiles = 0;
  int resamplings = 0;
  int reinitialisations = 0;   // lost-track recoveries
  int fallback_points = 0;     // points without road evidence, output as the GPS fix
  bool track_fallback = false; // the whole output is the GPS (see track_min_gain)
  double evidence_traced = 0.0;  // mean road evidence along the output before any fallback
  double evidence_gps = 0.0;     // the same along the fixes
  double median_correction_m = 0.0;  // median distance output − fix before any fallback
  // The ambiguity test (see track_max_ambiguity; learned evidence): the posterior odds of the
  // best parallel alternative against the traced road (0 = none found or not computed), its
  // sideways offset from the trace (metres, + = right of the direction of travel; y unused)
  // and its mean P against the trace's.
  double ambiguity = 0.0;
  cv::Point2d alternative_offset_m;
  double alternative_evidence = 0.0;
  bool ambiguous = false;  // the track fell back because of it (track_fallback is set too)
  std::string fallback_reason;  // why the whole track fell back (empty: it did not)
  double iterationsPerSecond() const { return seconds > 0 ? iterations / seconds : 0.0; }
  // Rate without the lazy NCC filtering.
  double filterIterationsPerSecond() const {
    const double s = seconds - seconds_filtering;
    return s > 0 ? iterations / s : 0.0;
  }
};

// What the observer sees after each particle-filter iteration (the editor's live cloud).
struct TraceFrame {
  int pass = 0;          // 0 = forward; 1 = the time-reversed pass of the two-filter smoother
  int passes = 1;
  int step = 0;          // iteration within the pass, 0 … steps - 1
  int steps = 0;
  int iteration = 0;     // iterations done so far in the whole trace, this one included
  TracedPoint estimate;  // this iteration's filter estimate (eq. 3.4); time in track time
  const std::vector<Particle>* particles = nullptr;  // weighted cloud after the update
};
// Called on the tracer's thread after each iteration; may be empty.
using ParticleObserver = std::function<void(const TraceFrame&)>;

// Pause / step / resume of a running trace from another thread (the editor's tracer controls).
// The tracer passes gate() between iterations and blocks there while paused, so pausing never
// changes what is computed: a trace that was paused, stepped and resumed ends with exactly the
// path of an uninterrupted run with the same seed. A stop request (Cancel) wakes a paused gate.
class TraceControl {
 public:
  void pause();   // blocks at the next gate
  void resume();  // runs freely (drops pending steps)
  // Lets `iterations` more iterations run, then pauses (pauses first if running).
  void step(int iterations);
  // Lets the iterations up to and including the next one with a GPS fix run (one GPS epoch;
  // outage steps in between pass), then pauses.
  void stepEpoch();
  bool pausedRequested() const;
  // The tracer is waiting at a gate (the shown frame is its state).
  bool blocked() const;
  // Waits until the tracer blocks at a gate or finishes; false on timeout.
  bool waitUntilBlocked(std::chrono::milliseconds timeout) const;
  bool finished() const;
  int iterationsPassed() const;  // gates passed

  // Tracer side: called before every iteration but the first; `nextHasFix` says whether the
  // iteration about to run has a GPS fix. Returns false when `stop` was requested while waiting.
  bool gate(const std::stop_token& stop, bool nextHasFix);
  void markFinished();
  void reset();  // before a new trace

 private:
  mutable std::mutex mutex_;
  mutable std::condition_variable_any cv_;
  bool paused_ = false, blocked_ = false, epoch_ = false, finished_ = false;
  int budget_ = 0;
  int passed_ = 0;
};

// Traces the road under a GPS track. Fixes must be in time order; a gap longer than 1.5× the
// median interval is an outage, bridged by steps without GPS. Throws InputError for fewer
// than 2 fixes, non-finite values, time going backwards, or a track outside the map.
// A map finer than options.working_resolution_m is decimated first (see there); the result's
// positions are map metres either way. `control` (may be null) pauses / steps the filter.
// `roadProbability` (RoadEvidence::Learned; may be empty): P(road centreline) per pixel of
// mapForTracer(map, options.working_resolution_m), CV_32F — when a caller traces many tracks on
// one map, it computes it once (roadProbability() of road_likelihood.h) instead of per trace.
TraceResult traceRoad(const AerialMap& map, const std::vector<TrackFix>& fixes,
                      const TracerOptions& options, const JobContext& ctx,
                      const ParticleObserver& observer = {}, TraceControl* control = nullptr,
                      const cv::Mat& roadProbability = cv::Mat());

// The observation M_o of a particle (its model, width, heading) on the map's bank (§3.2.2).
double roadMeasurement(const AerialMap& map, RoadFilterBank& bank, const Particle& p);

// The decimation factor for a map of `metresPerPixel` to work at about `target` m/px:
// round(target / metresPerPixel), at least 1 (1 when target <= 0).
int tracerDecimation(double metresPerPixel, double target);
// The map as the tracer uses it: decimated in memory (area average) when it is finer than
// `target` m/px, else the same map (shared pixels). The world transform follows the pixels.
AerialMap mapForTracer(const AerialMap& map, double target);
// Loads a map file for the tracer: read through GDAL at about `target` m/px (overviews when
// the file has them), so a fine orthophoto never lands in memory at full resolution.
AerialMap loadTracerMap(const std::filesystem::path& path, double target);

// GPX segments to map metres, validated: "track.gpx: point 12: time goes backwards" etc.
std::vector<TrackFix> fixesFromGpx(const std::vector<io::GpsTrack>& tracks, const AerialMap& map,
                                   const std::string& where);

// Mean distance from each point to the polyline (map metres).
double meanDistanceToPolyline(const std::vector<cv::Point2d>& pts,
                              const std::vector<cv::Point2d>& polyline);
double distanceToPolyline(const cv::Point2d& p, const std::vector<cv::Point2d>& polyline);

}  // namespace fl::aerial
