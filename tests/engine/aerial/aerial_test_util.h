#pragma once
// Helpers shared by the aerial engine tests (one aerial_test executable): a synthetic scene as
// the AerialMap the tracer reads, and a CRS written into a GDAL dataset.
#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_srs_api.h>

#include "engine/aerial/map.h"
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
