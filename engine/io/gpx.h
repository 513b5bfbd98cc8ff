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

std::vector<GpsTrack> readGpx(const std::filesystem::path& path);
std::vector<GpsTrack> parseGpx(const std::string& text, const std::string& where);
// Writes GPX 1.1 atomically.
void writeGpx(const std::filesystem::path& path, const std::vector<GpsTrack>& tracks);
std::string toGpx(const std::vector<GpsTrack>& tracks);

}  // namespace fl::io
