#pragma once
// Helpers shared by the aerial engine tests (one aerial_test executable): a synthetic scene as
// the AerialMap the tracer reads, its GPS fixes and the traced/raw errors, and a CRS written
// into a GDAL dataset.
#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include <utility>
#include <vector>

#include "engine/aerial/map.h"
#include "engine/aerial/road_tracer.h"
#include "engine/synth/aerial.h"

namespace fl::aerial::test {

// The synthetic scene's image, world file, CRS and GPS projection, as loadAerialMap would give.
inline AerialMap mapOf(const synth::AerialScene& s) {
  AerialMap m;
  m.image = s.image;
  m.transform = {s.world[0], s.world[1], s.world[2], s.world[3], s.world[4], s.world[5]};
  m.crs = s.crs;
  m.projection = LocalProjection{s.lat0, s.lon0, s.origin.x, s.origin.y};
  return m;
}

// The GPS fixes the receiver delivered (none during the outage), as the tracer reads them.
inline std::vector<TrackFix> fixesOf(const synth::AerialScene& s) {
  std::vector<TrackFix> out;
  for (const auto& f : s.fixes)
    if (!f.in_outage) out.push_back({f.t, f.measured});
  return out;
}

// Mean distance of the corrected fixes (and of the raw GPS) to the true track.
inline std::pair<double, double> errors(const synth::AerialScene& s, const TraceResult& r) {
  std::vector<cv::Point2d> truth, raw, corrected;
  for (const auto& f : s.fixes) {
    truth.push_back(f.truth);
    if (!f.in_outage) raw.push_back(f.measured);
  }
  for (const auto& p : r.points)
    if (p.has_fix) corrected.push_back(p.position);
  return {meanDistanceToPolyline(corrected, truth), meanDistanceToPolyline(raw, truth)};
}

// Sets the dataset's projection from "EPSG:N" (or any OSR user input).
inline void setEpsg(GDALDatasetH ds, const char* epsg) {
  OGRSpatialReferenceH srs = OSRNewSpatialReference(nullptr);
  OSRSetFromUserInput(srs, epsg);
  char* wkt = nullptr;
  OSRExportToWkt(srs, &wkt);
  GDALSetProjection(ds, wkt);
  CPLFree(wkt);
  OSRDestroySpatialReference(srs);
}

}  // namespace fl::aerial::test
