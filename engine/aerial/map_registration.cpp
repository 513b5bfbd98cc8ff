#include "engine/aerial/map_registration.h"

#include <cmath>

#include "engine/core/error.h"
#include "engine/core/job.h"

namespace fl::aerial {

void MapRegistrationOptions::Check() const {
  require(prior_sigma_m > 0 && prior_sigma_m <= 1000, "prior_sigma", "must be in (0, 1000] m");
  require(track_sigma_m > 0 && track_sigma_m <= 1000, "track_sigma", "must be in (0, 1000] m");
  require(max_residual_m > 0, "max_residual", "must be > 0 m");
  require(min_fixes >= 1, "min_fixes", "must be >= 1");
}

MapOffset estimateMapOffset(const std::vector<const TraceResult*>& traces, const cv::Point2d& current,
                            const MapRegistrationOptions& o) {
  o.Check();
  constexpr double kPi = 3.14159265358979323846;
  // Normal equations of the Gaussian posterior of the offset δ: per fix the cross-track
  // residual z = n·(gps − trace) + n·current observes n·δ; each track's fixes are averaged
  // (they share one GPS bias, so a track is one observation of spread track_sigma).
  const double wt = 1.0 / (o.track_sigma_m * o.track_sigma_m);
  const double wp = 1.0 / (o.prior_sigma_m * o.prior_sigma_m);
  double a11 = wp, a12 = 0, a22 = wp, b1 = 0, b2 = 0;
  MapOffset out;
  for (const TraceResult* r : traces) {
    if (!r || r->track_fallback) continue;
    double t11 = 0, t12 = 0, t22 = 0, c1 = 0, c2 = 0;
    int m = 0;
    for (const TracedPoint& p : r->points) {
      if (!p.has_fix || p.fallback) continue;
      const double th = p.heading_deg * kPi / 180.0;
      const cv::Point2d n(std::cos(th), -std::sin(th));  // right of the heading (x east, y north)
      const double y = n.dot(p.gps - p.position);
      if (!std::isfinite(y) || std::abs(y) > o.max_residual_m) continue;
      const double z = y + n.dot(current);
      t11 += n.x * n.x, t12 += n.x * n.y, t22 += n.y * n.y;
      c1 += n.x * z, c2 += n.y * z;
      ++m;
    }
    if (m < o.min_fixes) continue;
    a11 += wt * t11 / m, a12 += wt * t12 / m, a22 += wt * t22 / m;
    b1 += wt * c1 / m, b2 += wt * c2 / m;
    ++out.tracks;
    out.fixes += m;
  }
  const double det = a11 * a22 - a12 * a12;  // > 0: the prior keeps the matrix definite
  out.offset = {(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det};
  out.sd = {std::sqrt(a22 / det), std::sqrt(a11 / det)};
  if (out.tracks == 0) out.offset = current;
  return out;
}

AerialMap shiftedMap(const AerialMap& map, const cv::Point2d& offset) {
  AerialMap out = map;
  out.transform.c += offset.x;
  out.transform.f += offset.y;
  return out;
}

TracerOptions registrationTracerOptions(TracerOptions o) {
  o.track_min_gain = -100.0;
  o.track_max_correction_m = 0.0;
  o.track_max_ambiguity = 0.0;
  return o;
}

namespace {
// `final`: the trace the caller keeps — its warnings (fallbacks, fixes off the map) reach the
// caller's sinks; the registration's own traces are silent (they would repeat every round).
void traceOne(const AerialMap& map, RegisteredTrack& t, const TracerOptions& o, const JobContext& ctx,
              const cv::Mat& prob, bool final) {
  ctx.throwIfCancelled();
  try {
    t.result = traceRoad(map, t.fixes, o, final ? ctx : JobContext(JobSinks{}, ctx.stopToken()), {},
                         nullptr, prob);
    t.ok = true;
    t.error.clear();
  } catch (const InputError& e) {
    t.ok = false;
    t.error = e.what();
  }
}
}  // namespace

MapOffset registerAndRetrace(const AerialMap& map, std::vector<RegisteredTrack>& tracks, int rounds,
                             const MapRegistrationOptions& options, const JobContext& ctx,
                             const cv::Mat& prob) {
  options.Check();
  require(rounds >= 0 && rounds <= 20, "rounds", "registration rounds must be in [0, 20]");
  MapOffset offset;
  offset.sd = {options.prior_sigma_m, options.prior_sigma_m};
  for (int round = 0; round < rounds; ++round) {
    std::vector<const TraceResult*> rs;
    for (const auto& t : tracks)
      if (t.ok) rs.push_back(&t.result);
    offset = estimateMapOffset(rs, offset.offset, options);
    const AerialMap shifted = shiftedMap(map, offset.offset);
    const bool last = round + 1 == rounds;
    for (std::size_t k = 0; k < tracks.size(); ++k) {
      RegisteredTrack& t = tracks[k];
      if (!t.ok) continue;  // a track the map never held stays out
      const double n = static_cast<double>(tracks.size());
      traceOne(shifted, t, last ? t.options : registrationTracerOptions(t.options),
               ctx.sub((round + k / n) / rounds, (round + (k + 1) / n) / rounds), prob, last);
    }
  }
  return offset;
}

MapOffset traceRegistered(const AerialMap& map, std::vector<RegisteredTrack>& tracks, int rounds,
                          const MapRegistrationOptions& options, const JobContext& ctx,
                          const cv::Mat& prob) {
  options.Check();
  const JobContext first = ctx.sub(0.0, 1.0 / (rounds + 1.0));
  const double n = static_cast<double>(tracks.size());
  for (std::size_t k = 0; k < tracks.size(); ++k) {
    RegisteredTrack& t = tracks[k];
    traceOne(map, t, rounds > 0 ? registrationTracerOptions(t.options) : t.options,
             first.sub(k / n, (k + 1) / n), prob, rounds == 0);
  }
  return registerAndRetrace(map, tracks, rounds, options, ctx.sub(1.0 / (rounds + 1.0), 1.0), prob);
}

}  // namespace fl::aerial
