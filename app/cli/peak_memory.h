#pragma once
// Peak resident memory for the benchmark tables (`bench all`, `bench clean`, `bench lattice`),
// measured per workload on the engine's VmHWM readers. Benchmarks print it; no test asserts on it.
#include <malloc.h>

#include "engine/core/memory.h"

namespace fl::cli {

// Starts a new peak: the free heap is handed back to the system first (malloc_trim), so that
// memory an earlier workload freed but glibc kept does not count as this one's.
inline void resetPeakMemory() {
  malloc_trim(0);
  resetPeakResident();
}

// The peak resident memory since resetPeakMemory(), MiB; -1 when unavailable.
inline double peakMemoryMiB() {
  const auto bytes = peakResidentBytes();
  return bytes > 0 ? static_cast<double>(bytes) / (1024.0 * 1024.0) : -1.0;
}

}  // namespace fl::cli
