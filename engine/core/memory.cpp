#include "engine/core/memory.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace fl {

std::int64_t physicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES);
  const long page = sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return 0;
  return static_cast<std::int64_t>(pages) * static_cast<std::int64_t>(page);
}

std::int64_t defaultMemoryBudget() {
  constexpr std::int64_t kGiB = std::int64_t(1) << 30;
  const std::int64_t ram = physicalMemoryBytes();
  if (ram <= 0) return 4 * kGiB;
  return std::max<std::int64_t>(kGiB, ram / 2);
}

std::int64_t resolveMemoryBudget(std::int64_t budget) {
  return budget > 0 ? budget : defaultMemoryBudget();
}

std::string formatBytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  double v = bytes;
  while (std::abs(v) >= 1024.0 && u < 4) {
    v /= 1024.0;
    ++u;
  }
  char buf[48];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", v, units[u]);
  return buf;
}

void checkBudget(double bytes, std::int64_t budget, const std::string& where, const std::string& what) {
  if (std::isfinite(bytes) && bytes >= 0.0 && bytes <= static_cast<double>(budget)) return;
  throw BudgetError(where, what + " needs " + (std::isfinite(bytes) && bytes >= 0.0 ? formatBytes(bytes) : "an unbounded amount of memory") +
                               ", over the memory budget of " + formatBytes(static_cast<double>(budget)) +
                               " (fewer or smaller frames, or a larger memory budget)");
}

namespace {
std::int64_t statusField(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string k = std::string(key) + ":";
  while (std::getline(in, line)) {
    if (line.compare(0, k.size(), k) != 0) continue;
    std::istringstream s(line.substr(k.size()));
    std::int64_t kb = 0;
    s >> kb;
    return kb * 1024;
  }
  return 0;
}
}  // namespace

std::int64_t peakResidentBytes() { return statusField("VmHWM"); }
std::int64_t residentBytes() { return statusField("VmRSS"); }

bool resetPeakResident() {
  std::ofstream out("/proc/self/clear_refs");
  if (!out) return false;
  out << "5";
  out.flush();
  return static_cast<bool>(out);
}

}  // namespace fl
