// Fuzz target: GPS tracks as CSV (parseGpsCsv; readGpsCsv/readGpsTrack are a file read in front
// of it). Invariants: an accepted file gives one track with at least one fix, every fix inside
// the WGS84 ranges with a finite time when it has one; the same fixes written back as
// `lat,lon,time` CSV (shortest round-trip numbers) parse to the same values.
#include <charconv>
#include <cmath>

#include "engine/core/error.h"
#include "engine/io/gps_csv.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

std::string num(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return {buf, r.ptr};
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(fl::fuzz::bytes(data, size));
  std::vector<fl::io::GpsTrack> tracks;
  try {
    tracks = fl::io::parseGpsCsv(text, "fuzz.csv");
  } catch (const fl::Error&) {
    return 0;
  }
  FUZZ_CHECK(tracks.size() == 1);
  FUZZ_CHECK(tracks[0].segments.size() == 1 && !tracks[0].segments[0].empty());
  std::string back = "lat,lon,time\n";
  for (const fl::io::GpsPoint& p : tracks[0].segments[0]) {
    FUZZ_CHECK(p.lat >= -90.0 && p.lat <= 90.0);
    FUZZ_CHECK(p.lon >= -180.0 && p.lon <= 180.0);
    FUZZ_CHECK(!p.time_s || std::isfinite(*p.time_s));
    back += num(p.lat) + "," + num(p.lon) + "," + (p.time_s ? num(*p.time_s) : "") + "\n";
  }
  const std::vector<fl::io::GpsTrack> again = fl::io::parseGpsCsv(back, "written.csv");
  const auto& a = tracks[0].segments[0];
  const auto& b = again.at(0).segments.at(0);
  FUZZ_CHECK(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    FUZZ_CHECK(a[i].lat == b[i].lat && a[i].lon == b[i].lon);
    FUZZ_CHECK(a[i].time_s == b[i].time_s);
  }
  return 0;
}
