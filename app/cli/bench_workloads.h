#pragma once
// The heavy jobs of facadelab on synthetic inputs of fixed size (bench all): mosaic, clean,
// lattice, parse, plan, trace. Inputs are generated in memory by engine/synth when the
// workloads are made; each workload's `run` then calls the same engine entry point the CLI
// command and the editor call, with the caller's JobContext (progress, cancel). Used by
// `facadelab-cli bench all` (bench_suite.cpp) and by the editor's responsiveness probe
// (tests/ui/harden_test.cpp), which runs them through the JobRunner.
#include <functional>
#include <string>
#include <vector>

#include "engine/core/job.h"

namespace fl::cli::bench {

struct Workload {
  std::string name;    // "mosaic", "clean", "lattice", "parse", "plan", "trace", "trace_learned"
  std::string size;    // human size of the input ("18 frames 360x240")
  double units = 0.0;  // scaling unit count (frames x pixels, tokens, particles...)
  std::string target;  // the capability issue's target for this size (text)
  double target_ms = 0.0;  // the same as a wall time, 0 when the target is not a time
  std::string thesis;      // the thesis's figure for the workload, where it gives one
  // Runs the job once on the prepared inputs; returns a one-line summary of the result (so a
  // broken job is visible in the table). Throws what the engine throws (fl::Cancelled on stop).
  std::function<std::string(const JobContext&)> run;
};

// Sizes: `quick` uses smaller inputs (CI smoke runs); the default is the issues' sizes.
struct WorkloadOptions {
  bool quick = false;
  // Scaling rows: multiplies the frames (mosaic, clean), the window columns and image width
  // (lattice, parse: more tokens), the particles (trace). 1 = the issues' sizes.
  double scale = 1.0;
  std::uint64_t seed = 1;
};

// All six workloads (inputs generated now, which takes a few seconds at full size), or only
// those named in `only` (empty = all). Throws fl::OptionError for an unknown name.
std::vector<Workload> makeWorkloads(const WorkloadOptions& options,
                                    const std::vector<std::string>& only = {});

// The names, in table order.
const std::vector<std::string>& workloadNames();

}  // namespace fl::cli::bench
