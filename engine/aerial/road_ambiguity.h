#pragma once
// The ambiguity test between parallel roads (ours, beside §3.2; learned evidence only): the
// posterior odds, from the track's GPS bias prior, that the traced road is a parallel neighbour
// of the true one — what TracerOptions::track_max_ambiguity falls a track back on and
// ambiguity_warn warns about. Separate from the filter itself (road_tracer.cpp): it only reads
// the finished trace and the road probability raster.
#include <opencv2/core.hpp>

#include "engine/aerial/map.h"
#include "engine/aerial/road_tracer.h"

namespace fl::aerial {

// The traced path of `r` (its fixes) moved sideways, each fix along its own normal (so a
// turning track moves as a parallel curve; along the road P cannot tell positions apart), in
// steps of one working pixel up to ±o.ambiguity_radius_m; its mean P (`prob`, the learned
// P(centreline) on `map`'s grid) per offset; every other peak at least
// o.ambiguity_min_separation_m away with at least o.ambiguity_evidence_ratio × the trace's own
// P is a parallel road, and its odds against the traced road come from the zero-mean GPS bias
// prior (o.ambiguity_bias_sigma_m) alone. Sets r.ambiguity, r.alternative_offset_m and
// r.alternative_evidence for the best alternative (left as they are when there is none, or
// when the trace has fewer than 4 fixes).
void ambiguityTest(const AerialMap& map, const cv::Mat& prob, const TracerOptions& o, TraceResult& r);

}  // namespace fl::aerial
