// Fuzz target: GeoTIFF aerial maps through GDAL (readAerialMapInfo, the editor's cheap
// metadata read when a map is opened, and loadAerialMap with a small pixel budget, which reads
// decimated through GDAL). The bytes are written as map.tif; no world file or geo.json beside
// it, so the georeference must come from the GeoTIFF tags.
// Invariants: an accepted map has a positive size and a finite non-singular world transform;
// the image loadAerialMap decodes is CV_8UC3, no larger than the file and than the budget.
#include <cmath>

#include "engine/aerial/map.h"
#include "engine/core/error.h"
#include "tests/fuzz/fuzz_common.h"

namespace aer = fl::aerial;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path file = fl::fuzz::scratch().path() / "map.tif";
  fl::fuzz::writeFile(file, fl::fuzz::bytes(data, size));
  aer::AerialMap info;
  try {
    info = aer::readAerialMapInfo(file);
  } catch (const fl::Error&) {
    return 0;
  }
  FUZZ_CHECK(info.image.empty());
  FUZZ_CHECK(info.size.width > 0 && info.size.height > 0);
  const aer::WorldTransform& t = info.transform;
  for (double v : {t.a, t.d, t.b, t.e, t.c, t.f}) FUZZ_CHECK(std::isfinite(v));
  FUZZ_CHECK(t.metresPerPixel() > 0.0);

  aer::MapLoadOptions small;
  small.max_pixels = 1 << 16;  // a 256 x 256 budget: the fuzzer's claimed sizes are decimated
  aer::AerialMap map;
  try {
    map = aer::loadAerialMap(file, small);
  } catch (const fl::Error&) {
    return 0;  // the pixels may be corrupt although the header is fine
  }
  FUZZ_CHECK(map.image.type() == CV_8UC3);
  FUZZ_CHECK(map.size == map.image.size());
  FUZZ_CHECK(map.decimation >= 1);
  FUZZ_CHECK(map.size.width <= info.size.width && map.size.height <= info.size.height);
  FUZZ_CHECK(static_cast<std::int64_t>(map.image.total()) <= small.max_pixels);
  return 0;
}
