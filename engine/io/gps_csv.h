#pragma once
// GPS tracks as CSV: one fix per line, `lat,lon[,time]` (WGS84 degrees; time as Unix seconds or
// ISO 8601). A first line that is not numeric is a header; its columns are then found by name
// (lat/latitude, lon/lng/long/longitude, time/timestamp/t/date_time), so exports with extra
// columns (speed, hdop, ...) load too. Separators: ',', ';' or tab. Garbage gives an error
// naming the file, line and column: "track.csv: line 7: latitude \"abc\" is not a number".
#include <filesystem>
#include <string>
#include <vector>

#include "engine/io/gpx.h"

namespace fl::io {

std::vector<GpsTrack> readGpsCsv(const std::filesystem::path& path);
std::vector<GpsTrack> parseGpsCsv(const std::string& text, const std::string& where);
// GPX or CSV by extension (.csv/.txt = CSV, anything else GPX).
std::vector<GpsTrack> readGpsTrack(const std::filesystem::path& path);

}  // namespace fl::io
