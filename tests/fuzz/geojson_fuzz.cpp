// Fuzz target: GeoJSON footprints and road lines (parseGeoJson; readGeoJson is a file read in
// front of it). Both validation modes are run. Invariants: allow_invalid accepts a superset;
// an accepted collection written with toGeoJson parses back with the same features.
#include <cmath>

#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/io/geojson.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

bool samePoint(const cv::Point2d& a, const cv::Point2d& b) {
  // Written with nlohmann's shortest round-trip formatting: exact.
  return a.x == b.x && a.y == b.y;
}

void checkSame(const fl::io::FeatureCollection& a, const fl::io::FeatureCollection& b) {
  FUZZ_CHECK(a.crs == b.crs);
  FUZZ_CHECK(a.features.size() == b.features.size());
  for (std::size_t i = 0; i < a.features.size(); ++i) {
    const fl::io::Feature& fa = a.features[i];
    const fl::io::Feature& fb = b.features[i];
    FUZZ_CHECK(fa.id == fb.id);
    FUZZ_CHECK(fa.polygons.size() == fb.polygons.size());
    for (std::size_t k = 0; k < fa.polygons.size(); ++k) {
      FUZZ_CHECK(fa.polygons[k].points.size() == fb.polygons[k].points.size());
      for (std::size_t v = 0; v < fa.polygons[k].points.size(); ++v)
        FUZZ_CHECK(samePoint(fa.polygons[k].points[v], fb.polygons[k].points[v]));
    }
    FUZZ_CHECK(fa.lines.size() == fb.lines.size());
    for (std::size_t k = 0; k < fa.lines.size(); ++k) {
      FUZZ_CHECK(fa.lines[k].size() == fb.lines[k].size());
      for (std::size_t v = 0; v < fa.lines[k].size(); ++v)
        FUZZ_CHECK(samePoint(fa.lines[k][v], fb.lines[k][v]));
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(fl::fuzz::bytes(data, size));
  bool strictOk = false;
  fl::io::FeatureCollection strict;
  try {
    strict = fl::io::parseGeoJson(text, "fuzz.geojson");
    strictOk = true;
  } catch (const fl::Error&) {
  }
  fl::io::FeatureCollection lax;
  try {
    lax = fl::io::parseGeoJson(text, "fuzz.geojson", {.allow_invalid = true});
  } catch (const fl::Error&) {
    FUZZ_CHECK(!strictOk);  // allow_invalid only ever accepts more
    return 0;
  }
  if (strictOk) checkSame(strict, lax);

  // Round trip of what was accepted (invalid polygons included).
  const std::string written = fl::io::toGeoJson(lax).dump();
  const fl::io::FeatureCollection back =
      fl::io::parseGeoJson(written, "written.geojson", {.allow_invalid = true});
  checkSame(lax, back);
  return 0;
}
