#pragma once
// Registration of an aerial map to GPS (ours, beside §3.2). The tracer assumes the map's
// georeference is right: a road seen at pixel p lies at world position T(p). Orthophotos and
// their vector labels are registered to a few metres at best (on the SpaceNet Vegas tiles the
// learned road evidence sits ~1.8 m west of the labelled centrelines), and a tracer that pulls
// every track onto the image's road inherits that offset in full — on tracks whose GPS is
// already within 1–2 m it is what makes the trace worse than the GPS. GPS error, unlike the
// map's, averages out over many tracks (each track's bias is an independent draw of a
// zero-mean process, `eval gps`), so the offset that moves the image's roads under the mean
// of the tracks is estimable from GPS alone: the way imagery offsets are aligned to averaged
// GPS traces in map editing. Only the cross-track part of each residual is used (along a
// road the trace's position comes from the GPS itself), every track weighs as one
// observation (its fixes share one bias), and a zero-mean prior shrinks an offset that few
// tracks support.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/road_tracer.h"

namespace fl::aerial {

struct MapRegistrationOptions {
  double prior_sigma_m = 3.0;  // spread of a map's registration error per axis (orthophoto CE90 ~5 m)
  double track_sigma_m = 4.5;  // per-track GPS bias, per axis (eval gps: robust sigma 4.54 m)
  // Cross-track residuals beyond this (metres) are not the map's offset: a GPS outlier, a
  // trace on the parallel road. They do not enter the estimate.
  double max_residual_m = 8.0;
  int min_fixes = 4;  // a track with fewer usable fixes is left out
  void Check() const;
};

struct MapOffset {
  cv::Point2d offset;    // world metres to add to the map's georeference (x east, y north)
  cv::Point2d sd;        // posterior standard deviation per axis
  int tracks = 0;        // tracks that entered the estimate
  int fixes = 0;
};

// The offset that moves the map (the image and every raster on its grid) onto the GPS: from
// traces made on the map shifted by `current` (0 for a first pass), their fixes and headings.
// Traces that fell back to the GPS carry no information and are skipped. With no usable track
// the result is `current` with the prior's spread.
MapOffset estimateMapOffset(const std::vector<const TraceResult*>& traces, const cv::Point2d& current,
                            const MapRegistrationOptions& options);

// The map with its georeference moved by `offset` world metres (pixels shared): a road at
// pixel p now lies at T(p) + offset. Rasters on the map's grid (P(road)) move with it.
AerialMap shiftedMap(const AerialMap& map, const cv::Point2d& offset);

// Many tracks of one map traced on the map registered to all of their GPS — what `trace` with
// several tracks and `eval trace` both do. One track per entry: its fixes and tracer options;
// `result`/`ok` are filled in.
struct RegisteredTrack {
  std::vector<TrackFix> fixes;
  TracerOptions options;
  TraceResult result;
  bool ok = false;  // false: the (shifted) map does not hold the track (InputError of traceRoad)
  std::string error;
};

// The options the registration's own traces use: the given ones without the per-track
// fallbacks. The tracks that fall back are those whose GPS already lies on the map's roads;
// leaving them out would bias the mean GPS error of the rest away from the map's offset.
TracerOptions registrationTracerOptions(TracerOptions options);

// Rounds of registration on tracks whose `result` is a first trace on `map` (made with
// registrationTracerOptions when rounds > 0, else with their options): per round the offset
// from every trace (estimateMapOffset, starting at the previous round's), then every track
// traced again on shiftedMap(map, offset) — with its own options in the last round. `prob`:
// P(road) on the map's working grid for learned evidence (may be empty). Returns the offset
// (zero with the prior's spread for rounds = 0).
MapOffset registerAndRetrace(const AerialMap& map, std::vector<RegisteredTrack>& tracks, int rounds,
                             const MapRegistrationOptions& options, const JobContext& ctx,
                             const cv::Mat& prob = cv::Mat());

// All of it: the first traces, then registerAndRetrace.
MapOffset traceRegistered(const AerialMap& map, std::vector<RegisteredTrack>& tracks, int rounds,
                          const MapRegistrationOptions& options, const JobContext& ctx,
                          const cv::Mat& prob = cv::Mat());

}  // namespace fl::aerial
