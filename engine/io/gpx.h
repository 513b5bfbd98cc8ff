#pragma once
// GPX 1.1 tracks (WGS84): read and write. Garbage in gives an error naming the file and line.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace fl::io {

struct GpsPoint {
  double lat = 0.0;   // degrees WGS84
  double lon = 0.0;   // degrees WGS84
  std::optional<double> ele;    // metres
  std::optional<double> time_s; // seconds since the Unix epoch (from <time>, ISO 8601)
};

struct GpsTrack {
  std::string name;
  std::vector<std::vector<GpsPoint>> segments;  // <trkseg>s; outages may split segments
  std::size_t pointCount() const;
};

// Reads <trk>s (each <trkseg> a segment; empty segments dropped) and <rte>s (one segment
// each). Waypoints are ignored; a file without any track or route point is an error.
// Errors: "track.gpx: line 12: <trkpt> lat=\"95\" is out of range [-90, 90]".
std::vector<GpsTrack> readGpx(const std::filesystem::path& path);
std::vector<GpsTrack> parseGpx(const std::string& text, const std::string& where);
// Writes GPX 1.1 atomically.
void writeGpx(const std::filesystem::path& path, const std::vector<GpsTrack>& tracks);
std::string toGpx(const std::vector<GpsTrack>& tracks);

// ISO 8601 date-time ("2024-05-01T10:00:00.250Z", "...+02:00"; no zone = UTC) to Unix
// seconds; nullopt if malformed.
std::optional<double> parseIsoTime(const std::string& text);
// Unix seconds to ISO 8601 UTC, with milliseconds only when the time has a fraction.
std::string formatIsoTime(double epochSeconds);

}  // namespace fl::io
