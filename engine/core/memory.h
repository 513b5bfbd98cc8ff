#pragma once
// Memory budget of a job: every buffer whose size comes from the data (a warp ROI from a
// homography, the mosaic canvas, per-frame caches) is checked against it *before* it is
// allocated, so a wrong homography or a long sequence of phone photos ends in an error a user
// can act on, not in the kernel's OOM killer taking the editor (and its unsaved edits) along.
#include <cstdint>
#include <string>

#include "engine/core/error.h"

namespace fl {

// A buffer would exceed the memory budget (an input problem: too many / too large frames, or
// a registration that blew a footprint up). `where` names the frame or stage.
class BudgetError : public InputError {
 public:
  using InputError::InputError;
};

// Physical memory of the machine (sysconf), 0 if unknown.
std::int64_t physicalMemoryBytes();

// Default budget of one job: half of the physical memory (the editor, the OS and a second job
// keep the rest), at least 1 GiB; 4 GiB when the size of the memory is unknown.
std::int64_t defaultMemoryBudget();

// `budget` if > 0, else defaultMemoryBudget().
std::int64_t resolveMemoryBudget(std::int64_t budget);

// "1.5 GiB", "640 MiB", "12 KiB".
std::string formatBytes(double bytes);

// Throws BudgetError(where, "<what> needs <bytes> ... over the memory budget of <budget>")
// when bytes > budget (bytes < 0, an overflowed estimate, is treated as too large).
void checkBudget(double bytes, std::int64_t budget, const std::string& where, const std::string& what);

// Peak resident set size of this process so far (VmHWM of /proc/self/status), 0 if unknown.
std::int64_t peakResidentBytes();
// Current resident set size (VmRSS), 0 if unknown.
std::int64_t residentBytes();
// Resets the peak to the current resident size (Linux >= 4.0: "5" to /proc/self/clear_refs);
// false when the kernel does not allow it (the peak then stays the process's whole-life peak).
bool resetPeakResident();

}  // namespace fl
