#include "engine/io/gps_csv.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>

#include "engine/core/error.h"

namespace fl::io {

namespace {

std::string trim(std::string s) {
  const auto notSpace = [](unsigned char c) { return !std::isspace(c) && c != '"'; };
  s.erase(s.begin(), std::find_if(s.begin(), s.end(), notSpace));
  s.erase(std::find_if(s.rbegin(), s.rend(), notSpace).base(), s.end());
  return s;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == sep) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(trim(cur));
  return out;
}

std::optional<double> number(const std::string& s) {
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  if (r.ec != std::errc() || r.ptr != e) return std::nullopt;
  return v;
}

char detectSeparator(const std::string& line) {
  for (char c : {',', ';', '\t'})
    if (line.find(c) != std::string::npos) return c;
  return ',';
}

}  // namespace

std::vector<GpsTrack> parseGpsCsv(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  std::string line;
  int lineNo = 0;
  char sep = 0;
  int latCol = 0, lonCol = 1, timeCol = 2;
  bool headerSeen = false;
  GpsTrack track;
  track.name = std::filesystem::path(where).stem().string();
  track.segments.emplace_back();
  auto& pts = track.segments.back();
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (lineNo == 1 && line.size() >= 3 && line.compare(0, 3, "\xEF\xBB\xBF") == 0)
      line.erase(0, 3);  // UTF-8 BOM
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (!sep) sep = detectSeparator(t);
    const std::vector<std::string> f = split(t, sep);
    const std::string at = where + ": line " + std::to_string(lineNo);
    if (!headerSeen && pts.empty()) {
      headerSeen = true;
      if (!number(f[0]) || (f.size() > 1 && !number(f[1]))) {
        // A header: find the columns by name.
        latCol = lonCol = timeCol = -1;
        for (int i = 0; i < static_cast<int>(f.size()); ++i) {
          const std::string n = lower(f[static_cast<std::size_t>(i)]);
          if (latCol < 0 && (n == "lat" || n == "latitude" || n == "y_lat")) latCol = i;
          else if (lonCol < 0 && (n == "lon" || n == "lng" || n == "long" || n == "longitude"))
            lonCol = i;
          else if (timeCol < 0 && (n == "time" || n == "timestamp" || n == "t" ||
                                   n == "date_time" || n == "datetime" || n == "utc"))
            timeCol = i;
        }
        if (latCol < 0 || lonCol < 0)
          throw InputError(at, "header \"" + t +
                                   "\" has no latitude/longitude columns (expected lat, lon "
                                   "[, time])");
        continue;
      }
    }
    const auto field = [&](int col) -> const std::string* {
      return col >= 0 && col < static_cast<int>(f.size()) ? &f[static_cast<std::size_t>(col)]
                                                           : nullptr;
    };
    const std::string* la = field(latCol);
    const std::string* lo = field(lonCol);
    if (!la || !lo)
      throw InputError(at, "expected at least " + std::to_string(std::max(latCol, lonCol) + 1) +
                               " columns (lat, lon [, time]), got " + std::to_string(f.size()));
    const auto lat = number(*la);
    const auto lon = number(*lo);
    if (!lat || !std::isfinite(*lat))
      throw InputError(at, "latitude \"" + *la + "\" is not a number");
    if (!lon || !std::isfinite(*lon))
      throw InputError(at, "longitude \"" + *lo + "\" is not a number");
    if (*lat < -90 || *lat > 90)
      throw InputError(at, "latitude " + *la + " is out of range [-90, 90]");
    if (*lon < -180 || *lon > 180)
      throw InputError(at, "longitude " + *lo + " is out of range [-180, 180]");
    GpsPoint p;
    p.lat = *lat;
    p.lon = *lon;
    if (const std::string* ts = field(timeCol); ts && !ts->empty()) {
      if (const auto v = number(*ts)) {
        if (!std::isfinite(*v)) throw InputError(at, "time \"" + *ts + "\" is not finite");
        p.time_s = *v;
      } else if (const auto iso = parseIsoTime(*ts)) {
        p.time_s = *iso;
      } else {
        throw InputError(at, "time \"" + *ts + "\" is neither seconds nor ISO 8601");
      }
    }
    pts.push_back(p);
  }
  if (pts.empty()) throw InputError(where, "no GPS fixes (expected lines of lat, lon [, time])");
  return {track};
}

std::vector<GpsTrack> readGpsCsv(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parseGpsCsv(ss.str(), path.string());
}

std::vector<GpsTrack> readGpsTrack(const std::filesystem::path& path) {
  std::string ext = lower(path.extension().string());
  if (ext == ".csv" || ext == ".txt") return readGpsCsv(path);
  return readGpx(path);
}

}  // namespace fl::io
