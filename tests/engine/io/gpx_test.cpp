#include "engine/io/gpx.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "engine/core/error.h"
#include "tests/engine/test_util.h"

namespace fs = std::filesystem;
using fl::InputError;
using fl::test::errorOf;
using fl::test::TempDir;
using fl::test::writeText;

TEST(Gpx, IsoTimesParseWithZonesAndFormatBack) {
  EXPECT_EQ(fl::io::parseIsoTime("1970-01-01T00:00:00Z"), 0.0);
  EXPECT_EQ(fl::io::parseIsoTime("2024-05-01T10:00:00Z"), 1714557600.0);
  EXPECT_EQ(fl::io::parseIsoTime("2024-05-01T12:00:00+02:00"), 1714557600.0);
  EXPECT_EQ(fl::io::parseIsoTime("2024-05-01T05:30:00-0430"), 1714557600.0);
  EXPECT_EQ(fl::io::parseIsoTime("2024-05-01T10:00:00"), 1714557600.0);  // GPX: UTC
  EXPECT_DOUBLE_EQ(*fl::io::parseIsoTime("2024-05-01T10:00:00.25Z"), 1714557600.25);
  EXPECT_EQ(fl::io::parseIsoTime("2000-02-29T00:00:00Z"), 951782400.0);
  EXPECT_FALSE(fl::io::parseIsoTime("yesterday"));
  EXPECT_FALSE(fl::io::parseIsoTime("2024-13-01T00:00:00Z"));
  EXPECT_FALSE(fl::io::parseIsoTime("2024-05-01T10:00:00Zjunk"));
  EXPECT_EQ(fl::io::formatIsoTime(1714557600.0), "2024-05-01T10:00:00Z");
  EXPECT_EQ(fl::io::formatIsoTime(1714557600.25), "2024-05-01T10:00:00.250Z");
  EXPECT_EQ(fl::io::formatIsoTime(951782399.9996), "2000-02-29T00:00:00Z");  // rounds up
  EXPECT_EQ(fl::io::formatIsoTime(-1.5), "1969-12-31T23:59:58.500Z");
}

TEST(Gpx, ReadsTracksSegmentsElevationTimeAndRoutes) {
  const char* text = R"(<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
  <wpt lat="1" lon="2"><name>cafe</name></wpt>
  <trk><name>walk</name>
    <trkseg>
      <trkpt lat="40.7128" lon="-74.0060"><ele>10.5</ele><time>2024-05-01T10:00:00Z</time></trkpt>
      <trkpt lat="40.7129" lon="-74.0061"><time>2024-05-01T12:00:01.5+02:00</time></trkpt>
    </trkseg>
    <trkseg></trkseg>
    <trkseg><trkpt lat=" +40.7130 " lon="-74.0062"/></trkseg>
  </trk>
  <rte><name>plan</name><rtept lat="0.5" lon="0.25"/><rtept lat="0.6" lon="0.35"/></rte>
</gpx>)";
  const auto tracks = fl::io::parseGpx(text, "walk.gpx");
  ASSERT_EQ(tracks.size(), 2u);
  EXPECT_EQ(tracks[0].name, "walk");
  ASSERT_EQ(tracks[0].segments.size(), 2u);  // the empty segment is dropped
  EXPECT_EQ(tracks[0].pointCount(), 3u);
  const auto& p0 = tracks[0].segments[0][0];
  EXPECT_DOUBLE_EQ(p0.lat, 40.7128);
  EXPECT_DOUBLE_EQ(p0.lon, -74.0060);
  ASSERT_TRUE(p0.ele);
  EXPECT_DOUBLE_EQ(*p0.ele, 10.5);
  EXPECT_EQ(p0.time_s, 1714557600.0);
  EXPECT_EQ(tracks[0].segments[0][1].time_s, 1714557601.5);
  EXPECT_FALSE(tracks[0].segments[0][1].ele);
  EXPECT_FALSE(tracks[0].segments[1][0].time_s);
  EXPECT_DOUBLE_EQ(tracks[0].segments[1][0].lat, 40.7130);
  EXPECT_EQ(tracks[1].name, "plan");
  EXPECT_EQ(tracks[1].pointCount(), 2u);
}

TEST(Gpx, WriteThenReadRoundTrips) {
  TempDir dir;
  std::vector<fl::io::GpsTrack> tracks(2);
  tracks[0].name = "drive <1> & more";  // needs XML escaping
  tracks[0].segments = {{{40.712812345678901, -74.006, 12.25, 1714557600.125},
                         {40.7129, -74.0061, std::nullopt, 1714557601.0}},
                        {{40.7135, -74.0065, -3.0, std::nullopt}}};
  tracks[1].segments = {{{-33.9, 151.2, std::nullopt, std::nullopt}}};
  const fs::path p = dir / "sub" / "track.gpx";
  fl::io::writeGpx(p, tracks);
  const auto back = fl::io::readGpx(p);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].name, tracks[0].name);
  ASSERT_EQ(back[0].segments.size(), 2u);
  for (std::size_t s = 0; s < 2; ++s) {
    ASSERT_EQ(back[0].segments[s].size(), tracks[0].segments[s].size());
    for (std::size_t i = 0; i < tracks[0].segments[s].size(); ++i) {
      const auto& a = tracks[0].segments[s][i];
      const auto& b = back[0].segments[s][i];
      EXPECT_EQ(a.lat, b.lat);  // shortest round-trip text: exact
      EXPECT_EQ(a.lon, b.lon);
      EXPECT_EQ(a.ele, b.ele);
      ASSERT_EQ(a.time_s.has_value(), b.time_s.has_value());
      if (a.time_s) {
        EXPECT_NEAR(*a.time_s, *b.time_s, 1e-6);
      }
    }
  }
  EXPECT_EQ(back[1].pointCount(), 1u);
  const std::string text = fl::test::readText(p);
  EXPECT_NE(text.find("<time>2024-05-01T10:00:00.125Z</time>"), std::string::npos) << text;
  EXPECT_NE(text.find("<time>2024-05-01T10:00:01Z</time>"), std::string::npos) << text;
  EXPECT_NE(text.find("version=\"1.1\""), std::string::npos);
}

TEST(Gpx, GarbageNamesFileAndLine) {
  // Each bad track and what its error says: the whole message (`whole`) or a part of it.
  struct Case {
    std::string text, says;
    bool whole = false;
  };
  const std::vector<Case> cases = {
      {"this is not xml at all < > &", "track.gpx: line 1: not valid XML"},
      {"<gpx>\n<trk>\n<trkseg>\n<trkpt lat=\"1\" lon=\"2\">\n</trkseg></trk></gpx>", "track.gpx: line "},
      {"<gpx>\n<trk>\n<trkseg>\n<trkpt lat=\"1\" lon=\"2\">\n</trkseg></trk></gpx>", "not valid XML"},
      {"<?xml version=\"1.0\"?>\n<kml><Placemark/></kml>",
       "track.gpx: line 2: not GPX: the root element is <kml>, not <gpx>", true},
      {"<gpx>\n<trk><trkseg>\n<trkpt lat=\"1\" lon=\"2\"/>\n<trkpt lat=\"95\" lon=\"2\"/>\n</trkseg></trk></gpx>",
       "track.gpx: line 4: <trkpt> lat=\"95\" is out of range [-90, 90]", true},
      {"<gpx>\n\n<trk><trkseg><trkpt lat=\"north\" lon=\"2\"/></trkseg></trk></gpx>",
       "track.gpx: line 3: <trkpt> lat=\"north\" is not a number", true},
      {"<gpx><trk><trkseg><trkpt lon=\"2\"/></trkseg></trk></gpx>", "has no lat attribute"},
      {"<gpx><trk><trkseg><trkpt lat=\"1\" lon=\"200\"/></trkseg></trk></gpx>",
       "lon=\"200\" is out of range [-180, 180]"},
      {"<gpx><trk><trkseg><trkpt lat=\"1\" lon=\"2\">\n<time>noon</time></trkpt></trkseg></trk></gpx>",
       "track.gpx: line 2: <time> \"noon\" is not an ISO 8601 date-time", true},
      {"<gpx><trk><trkseg><trkpt lat=\"1\" lon=\"2\"><ele>high</ele></trkpt></trkseg></trk></gpx>",
       "<ele> \"high\" is not a number"},
      {"<gpx><wpt lat=\"1\" lon=\"2\"/></gpx>", "holds only waypoints"},
      {"<gpx><trk><trkseg/></trk></gpx>", "holds no track points"},
  };
  for (const Case& c : cases) {
    const std::string msg = errorOf<InputError>([&] { fl::io::parseGpx(c.text, "track.gpx"); });
    if (c.whole)
      EXPECT_EQ(msg, c.says);
    else
      EXPECT_NE(msg.find(c.says), std::string::npos) << msg;
  }
}

TEST(Gpx, MissingAndEmptyFiles) {
  TempDir dir;
  EXPECT_NE(errorOf<InputError>([&] { fl::io::readGpx(dir / "gone.gpx"); }).find("gone.gpx"),
            std::string::npos);
  writeText(dir / "empty.gpx", "");
  const std::string msg = errorOf<InputError>([&] { fl::io::readGpx(dir / "empty.gpx"); });
  EXPECT_NE(msg.find((dir / "empty.gpx").string()), std::string::npos) << msg;
}
