// Fuzz target: aerial-map georeferencing files (engine/aerial): world files (.pgw/.wld/...,
// parseWorldFile) when the first byte is even, the synthetic-map origin geo.json
// (readGeoJsonOrigin, through a file) when it is odd.
// Invariants: an accepted world transform is finite and non-singular, and toText() parses back
// to the same six numbers; an accepted origin is finite.
#include <cmath>

#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text(fl::fuzz::bytes(data + 1, size - 1));
  if (data[0] % 2 == 0) {
    fl::aerial::WorldTransform t;
    try {
      t = fl::aerial::parseWorldFile(text, "fuzz.pgw");
    } catch (const fl::Error&) {
      return 0;
    }
    for (double v : {t.a, t.d, t.b, t.e, t.c, t.f}) FUZZ_CHECK(std::isfinite(v));
    FUZZ_CHECK(t.metresPerPixel() > 0.0);
    const fl::aerial::WorldTransform back = fl::aerial::parseWorldFile(t.toText(), "written.pgw");
    FUZZ_CHECK(back.a == t.a && back.d == t.d && back.b == t.b && back.e == t.e &&
               back.c == t.c && back.f == t.f);
    return 0;
  }
  const std::filesystem::path file = fl::fuzz::scratch().path() / "geo.json";
  fl::fuzz::writeFile(file, text);
  try {
    const fl::aerial::LocalProjection p = fl::aerial::readGeoJsonOrigin(file);
    FUZZ_CHECK(std::isfinite(p.lat0) && std::isfinite(p.lon0));
    FUZZ_CHECK(std::isfinite(p.x0) && std::isfinite(p.y0));
  } catch (const fl::Error&) {
  }
  return 0;
}
