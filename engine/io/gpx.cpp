#include "engine/io/gpx.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <tinyxml2.h>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"

namespace fs = std::filesystem;

namespace fl::io {

namespace {

std::string trim(const char* s) {
  std::string t = s ? s : "";
  const auto b = t.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = t.find_last_not_of(" \t\r\n");
  return t.substr(b, e - b + 1);
}

// Local name of an element ("gpx:trkpt" -> "trkpt"): some writers use a namespace prefix.
std::string localName(const tinyxml2::XMLElement* e) {
  const char* n = e->Name();
  const char* colon = std::strrchr(n, ':');
  return colon ? colon + 1 : n;
}

const tinyxml2::XMLElement* firstChild(const tinyxml2::XMLElement* e, const char* name) {
  for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement())
    if (localName(c) == name) return c;
  return nullptr;
}

template <class F>
void forChildren(const tinyxml2::XMLElement* e, const char* name, F&& f) {
  for (auto* c = e->FirstChildElement(); c; c = c->NextSiblingElement())
    if (localName(c) == name) f(c);
}

std::optional<double> parseNumber(const std::string& s) {
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const char* b = s.data();
  if (*b == '+') ++b;  // from_chars rejects a leading '+', XML Schema decimals allow it
  const auto [ptr, ec] = std::from_chars(b, s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const unsigned yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

void civilFromDays(std::int64_t z, std::int64_t& y, unsigned& m, unsigned& d) {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const unsigned doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  y = static_cast<std::int64_t>(yoe) + era * 400;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  d = doy - (153 * mp + 2) / 5 + 1;
  m = mp < 10 ? mp + 3 : mp - 9;
  y += m <= 2;
}

bool digits(const std::string& s, std::size_t pos, std::size_t n, int& out) {
  if (pos + n > s.size()) return false;
  out = 0;
  for (std::size_t i = pos; i < pos + n; ++i) {
    if (s[i] < '0' || s[i] > '9') return false;
    out = out * 10 + (s[i] - '0');
  }
  return true;
}

}  // namespace

// ISO 8601 / XML Schema dateTime: YYYY-MM-DDThh:mm:ss[.fff][Z|±hh:mm|±hhmm]. No zone means
// UTC (GPX 1.1 says times are UTC).
std::optional<double> parseIsoTime(const std::string& s) {
  int y, mo, d, h, mi, sec;
  if (!digits(s, 0, 4, y) || s.size() < 19 || s[4] != '-' || !digits(s, 5, 2, mo) ||
      s[7] != '-' || !digits(s, 8, 2, d) || (s[10] != 'T' && s[10] != 't' && s[10] != ' ') ||
      !digits(s, 11, 2, h) || s[13] != ':' || !digits(s, 14, 2, mi) || s[16] != ':' ||
      !digits(s, 17, 2, sec))
    return std::nullopt;
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 24 || mi > 59 || sec > 60) return std::nullopt;
  std::size_t pos = 19;
  double frac = 0.0;
  if (pos < s.size() && (s[pos] == '.' || s[pos] == ',')) {
    double scale = 0.1;
    ++pos;
    const std::size_t start = pos;
    while (pos < s.size() && s[pos] >= '0' && s[pos] <= '9') {
      frac += (s[pos] - '0') * scale;
      scale *= 0.1;
      ++pos;
    }
    if (pos == start) return std::nullopt;
  }
  int offsetMin = 0;
  if (pos < s.size()) {
    if (s[pos] == 'Z' || s[pos] == 'z') {
      ++pos;
    } else if (s[pos] == '+' || s[pos] == '-') {
      const int sign = s[pos] == '-' ? -1 : 1;
      int oh = 0, om = 0;
      if (!digits(s, pos + 1, 2, oh)) return std::nullopt;
      pos += 3;
      if (pos < s.size() && s[pos] == ':') ++pos;
      if (pos < s.size()) {
        if (!digits(s, pos, 2, om)) return std::nullopt;
        pos += 2;
      }
      if (oh > 23 || om > 59) return std::nullopt;
      offsetMin = sign * (oh * 60 + om);
    } else {
      return std::nullopt;
    }
  }
  if (pos != s.size()) return std::nullopt;
  const std::int64_t days = daysFromCivil(y, static_cast<unsigned>(mo), static_cast<unsigned>(d));
  const double t = static_cast<double>(days) * 86400.0 + h * 3600.0 + mi * 60.0 + sec -
                   offsetMin * 60.0 + frac;
  // The zone offset can carry the UTC time out of years 0000-9999, which formatIsoTime would
  // write as "-001-..." or "10000-...": refuse it, so what we write we can read (tests/fuzz).
  static const double kFirst = static_cast<double>(daysFromCivil(0, 1, 1)) * 86400.0;
  static const double kEnd = static_cast<double>(daysFromCivil(10000, 1, 1)) * 86400.0;
  if (t < kFirst || t >= kEnd - 0.0005) return std::nullopt;  // 0.5 ms: written rounded
  return t;
}

std::string formatIsoTime(double epochSeconds) {
  // Milliseconds, rounded once, so 59.9996 s carries into the next minute correctly.
  const auto ms = static_cast<std::int64_t>(std::llround(epochSeconds * 1000.0));
  std::int64_t secs = ms >= 0 ? ms / 1000 : -((-ms + 999) / 1000);
  const int milli = static_cast<int>(ms - secs * 1000);
  std::int64_t days = secs >= 0 ? secs / 86400 : -((-secs + 86399) / 86400);
  const std::int64_t rem = secs - days * 86400;
  std::int64_t y;
  unsigned m, d;
  civilFromDays(days, y, m, d);
  char buf[64];
  const int hh = static_cast<int>(rem / 3600), mm = static_cast<int>(rem / 60 % 60),
            ss = static_cast<int>(rem % 60);
  if (milli != 0) {
    std::snprintf(buf, sizeof buf, "%04lld-%02u-%02uT%02d:%02d:%02d.%03dZ",
                  static_cast<long long>(y), m, d, hh, mm, ss, milli);
  } else {
    std::snprintf(buf, sizeof buf, "%04lld-%02u-%02uT%02d:%02d:%02dZ",
                  static_cast<long long>(y), m, d, hh, mm, ss);
  }
  return buf;
}

std::size_t GpsTrack::pointCount() const {
  std::size_t n = 0;
  for (const auto& s : segments) n += s.size();
  return n;
}

namespace {

class GpxReader {
 public:
  explicit GpxReader(std::string where) : where_(std::move(where)) {}

  [[noreturn]] void fail(const tinyxml2::XMLElement* e, const std::string& what) const {
    throw InputError(where_, "line " + std::to_string(e ? e->GetLineNum() : 0) + ": " + what);
  }

  GpsPoint point(const tinyxml2::XMLElement* e) const {
    GpsPoint p;
    const std::string tag = "<" + localName(e) + ">";
    for (const char* attr : {"lat", "lon"}) {
      const char* raw = e->Attribute(attr);
      if (!raw) fail(e, tag + " has no " + attr + " attribute");
      const auto v = parseNumber(trim(raw));
      if (!v) fail(e, tag + " " + attr + "=\"" + raw + "\" is not a number");
      const double limit = std::strcmp(attr, "lat") == 0 ? 90.0 : 180.0;
      if (std::abs(*v) > limit)
        fail(e, tag + " " + attr + "=\"" + raw + "\" is out of range [-" +
                    std::to_string(static_cast<int>(limit)) + ", " +
                    std::to_string(static_cast<int>(limit)) + "]");
      (std::strcmp(attr, "lat") == 0 ? p.lat : p.lon) = *v;
    }
    if (const auto* ele = firstChild(e, "ele")) {
      const auto v = parseNumber(trim(ele->GetText()));
      if (!v) fail(ele, "<ele> \"" + trim(ele->GetText()) + "\" is not a number");
      p.ele = *v;
    }
    if (const auto* time = firstChild(e, "time")) {
      const std::string text = trim(time->GetText());
      const auto t = parseIsoTime(text);
      if (!t) fail(time, "<time> \"" + text + "\" is not an ISO 8601 date-time");
      p.time_s = *t;
    }
    return p;
  }

  std::vector<GpsTrack> read(const std::string& text) {
    tinyxml2::XMLDocument doc;
    if (doc.Parse(text.data(), text.size()) != tinyxml2::XML_SUCCESS) {
      throw InputError(where_, "line " + std::to_string(doc.ErrorLineNum()) +
                                   ": not valid XML (" + trim(doc.ErrorStr()) + ")");
    }
    const tinyxml2::XMLElement* root = doc.RootElement();
    if (!root) throw InputError(where_, "not GPX: the file has no XML element");
    if (localName(root) != "gpx")
      fail(root, "not GPX: the root element is <" + std::string(root->Name()) + ">, not <gpx>");
    std::vector<GpsTrack> tracks;
    forChildren(root, "trk", [&](const tinyxml2::XMLElement* trk) {
      GpsTrack t;
      if (const auto* n = firstChild(trk, "name")) t.name = trim(n->GetText());
      forChildren(trk, "trkseg", [&](const tinyxml2::XMLElement* seg) {
        std::vector<GpsPoint> pts;
        forChildren(seg, "trkpt", [&](const tinyxml2::XMLElement* pt) { pts.push_back(point(pt)); });
        if (!pts.empty()) t.segments.push_back(std::move(pts));
      });
      tracks.push_back(std::move(t));
    });
    // A route is a planned path: read as a one-segment track so a planner's output loads too.
    forChildren(root, "rte", [&](const tinyxml2::XMLElement* rte) {
      GpsTrack t;
      if (const auto* n = firstChild(rte, "name")) t.name = trim(n->GetText());
      std::vector<GpsPoint> pts;
      forChildren(rte, "rtept", [&](const tinyxml2::XMLElement* pt) { pts.push_back(point(pt)); });
      if (!pts.empty()) t.segments.push_back(std::move(pts));
      tracks.push_back(std::move(t));
    });
    std::size_t total = 0;
    for (const auto& t : tracks) total += t.pointCount();
    if (total == 0) {
      // Waypoints are points of interest, not a path the camera took.
      fail(root, firstChild(root, "wpt")
                     ? "holds only waypoints (<wpt>); a track (<trk><trkseg><trkpt>) is needed"
                     : "holds no track points (<trk><trkseg><trkpt>)");
    }
    return tracks;
  }

 private:
  std::string where_;
};

std::string numberText(double v) {
  char buf[64];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip
  return ec == std::errc() ? std::string(buf, ptr) : std::to_string(v);
}

}  // namespace

std::vector<GpsTrack> parseGpx(const std::string& text, const std::string& where) {
  return GpxReader(where).read(text);
}

std::vector<GpsTrack> readGpx(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), "file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path.string(), "is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open file for reading");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (text.empty()) throw InputError(path.string(), "file is empty, not GPX");
  return parseGpx(text, path.string());
}

std::string toGpx(const std::vector<GpsTrack>& tracks) {
  tinyxml2::XMLDocument doc;
  doc.InsertEndChild(doc.NewDeclaration("xml version=\"1.0\" encoding=\"UTF-8\""));
  tinyxml2::XMLElement* gpx = doc.NewElement("gpx");
  gpx->SetAttribute("version", "1.1");
  gpx->SetAttribute("creator", "facadelab");
  gpx->SetAttribute("xmlns", "http://www.topografix.com/GPX/1/1");
  doc.InsertEndChild(gpx);
  for (const GpsTrack& t : tracks) {
    tinyxml2::XMLElement* trk = gpx->InsertNewChildElement("trk");
    if (!t.name.empty()) trk->InsertNewChildElement("name")->SetText(t.name.c_str());
    for (const auto& seg : t.segments) {
      tinyxml2::XMLElement* s = trk->InsertNewChildElement("trkseg");
      for (const GpsPoint& p : seg) {
        tinyxml2::XMLElement* e = s->InsertNewChildElement("trkpt");
        e->SetAttribute("lat", numberText(p.lat).c_str());
        e->SetAttribute("lon", numberText(p.lon).c_str());
        // GPX 1.1 schema order: ele before time.
        if (p.ele) e->InsertNewChildElement("ele")->SetText(numberText(*p.ele).c_str());
        if (p.time_s) e->InsertNewChildElement("time")->SetText(formatIsoTime(*p.time_s).c_str());
      }
    }
  }
  tinyxml2::XMLPrinter printer;
  doc.Print(&printer);
  return std::string(printer.CStr(), static_cast<std::size_t>(printer.CStrSize() - 1));
}

void writeGpx(const fs::path& path, const std::vector<GpsTrack>& tracks) {
  atomicWriteFile(path, toGpx(tracks));
}

}  // namespace fl::io
