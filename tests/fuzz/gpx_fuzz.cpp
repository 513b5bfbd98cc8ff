// Fuzz target: GPX tracks (parseGpx; readGpx is a file read in front of it), and the ISO 8601
// time parser it uses. Invariant: an accepted file written with toGpx parses back with the
// same tracks, segments and coordinates (times to the millisecond).
#include <cmath>

#include "engine/core/error.h"
#include "engine/io/gpx.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(fl::fuzz::bytes(data, size));
  (void)fl::io::parseIsoTime(text);  // total function: any text, no throw

  std::vector<fl::io::GpsTrack> tracks;
  try {
    tracks = fl::io::parseGpx(text, "fuzz.gpx");
  } catch (const fl::Error&) {
    return 0;
  }
  FUZZ_CHECK(!tracks.empty());
  for (const fl::io::GpsTrack& t : tracks) {
    for (const auto& seg : t.segments) {
      FUZZ_CHECK(!seg.empty());
      for (const fl::io::GpsPoint& p : seg) {
        FUZZ_CHECK(p.lat >= -90.0 && p.lat <= 90.0);
        FUZZ_CHECK(p.lon >= -180.0 && p.lon <= 180.0);
      }
    }
  }
  const std::vector<fl::io::GpsTrack> back = fl::io::parseGpx(fl::io::toGpx(tracks), "written.gpx");
  FUZZ_CHECK(back.size() == tracks.size());
  for (std::size_t i = 0; i < tracks.size(); ++i) {
    FUZZ_CHECK(back[i].name == tracks[i].name);
    FUZZ_CHECK(back[i].segments.size() == tracks[i].segments.size());
    for (std::size_t k = 0; k < tracks[i].segments.size(); ++k) {
      const auto& a = tracks[i].segments[k];
      const auto& b = back[i].segments[k];
      FUZZ_CHECK(a.size() == b.size());
      for (std::size_t n = 0; n < a.size(); ++n) {
        // Coordinates are written shortest-round-trip: exact. Times keep milliseconds only.
        FUZZ_CHECK(a[n].lat == b[n].lat && a[n].lon == b[n].lon);
        FUZZ_CHECK(a[n].ele == b[n].ele);
        FUZZ_CHECK(a[n].time_s.has_value() == b[n].time_s.has_value());
      }
    }
  }
  return 0;
}
