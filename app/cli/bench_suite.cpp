// facadelab-cli bench all: the one benchmark suite of the program. Runs each heavy job (mosaic,
// clean, lattice, parse, plan, trace; bench_workloads.h) on synthetic inputs of fixed size N
// times and prints one table: workload, input size, median wall ms, median CPU ms, peak memory
// of the run, the capability issue's target and the thesis's figure. --scaling adds rows at
// 0.5x and 2x the size (frames for mosaic/clean, tokens for lattice, particles for trace).
// A table on stdout (or --json); never a timed assertion in a test (STYLE.md).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <malloc.h>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "app/cli/bench_workloads.h"
#include "app/cli/bench_measures.h"
#include "app/cli/cli_common.h"
#include "app/cli/peak_memory.h"
#include "app/cli/command_groups.h"
#include "engine/core/error.h"

namespace fl::cli {
namespace {

struct SuiteArgs {
  int repeat = 3;
  bool quick = false;
  bool scaling = false;
  std::uint64_t seed = 1;
  std::vector<std::string> only;
};

struct Row {
  std::string name, size, target, thesis, summary;
  double scale = 1.0, units = 0.0, wall_ms = 0.0, min_ms = 0.0, cpu_ms = 0.0, peak_mib = 0.0;
  double target_ms = 0.0;
};

std::vector<Row> runScale(const SuiteArgs& a, double scale, const Globals& globals) {
  bench::WorkloadOptions wo;
  wo.quick = a.quick;
  wo.seed = a.seed;
  wo.scale = scale;
  std::vector<Row> rows;
  for (const std::string& name : bench::workloadNames()) {
    if (!a.only.empty() && std::find(a.only.begin(), a.only.end(), name) == a.only.end()) continue;
    if (scale != 1.0 && (name == "parse" || name == "plan")) continue;  // no scaling row asked
    if (!globals.quiet) std::fprintf(stderr, "bench all: %s x%.1f: generating input\n", name.c_str(), scale);
    bench::Workload w = bench::makeWorkloads(wo, {name}).front();
    Row row{w.name, w.size, w.target, w.thesis, {}, scale, w.units, 0, 0, 0, 0, w.target_ms};
    std::vector<double> wall, cpu;
    double peak = 0.0;
    for (int r = 0; r < a.repeat; ++r) {
      if (!globals.quiet)
        std::fprintf(stderr, "bench all: %s (%s): run %d/%d\n", w.name.c_str(), w.size.c_str(),
                     r + 1, a.repeat);
      resetPeakMemory();
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = cpuMs();
      row.summary = w.run(JobContext());
      cpu.push_back(cpuMs() - c0);
      wall.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      peak = std::max(peak, peakMemoryMiB());
    }
    row.wall_ms = medianOf(wall);
    row.min_ms = *std::min_element(wall.begin(), wall.end());
    row.cpu_ms = medianOf(cpu);
    row.peak_mib = peak;
    rows.push_back(row);
  }
  return rows;
}

void runSuite(const SuiteArgs& a, const Globals& globals) {
  require(a.repeat >= 1 && a.repeat <= 100, "repeat", "must be in [1, 100]");
  for (const auto& n : a.only) {
    const auto& all = bench::workloadNames();
    if (std::find(all.begin(), all.end(), n) == all.end())
      throw OptionError("only", "--only: unknown workload \"" + n +
                                    "\" (mosaic, clean, lattice, parse, plan, trace, trace_learned)");
  }
  std::vector<Row> rows = runScale(a, 1.0, globals);
  if (a.scaling) {
    for (double s : {0.5, 2.0}) {
      std::vector<Row> more = runScale(a, s, globals);
      rows.insert(rows.end(), more.begin(), more.end());
    }
  }

  nlohmann::json report;
  report["command"] = "bench all";
  report["repeat"] = a.repeat;
  report["quick"] = a.quick;
  report["threads"] = cv::getNumThreads();
  report["hardware_threads"] = std::thread::hardware_concurrency();
  std::string text;
  char line[512];
  std::snprintf(line, sizeof line, "\nbench all: median of %d runs, %d OpenCV threads%s\n",
                a.repeat, cv::getNumThreads(), a.quick ? " (--quick sizes)" : "");
  text += line;
  std::snprintf(line, sizeof line, "%-8s %-30s %10s %10s %9s  %-5s %-42s %s\n", "job", "input",
                "wall ms", "cpu ms", "peak MiB", "met", "target", "thesis");
  text += line;
  for (const Row& r : rows) {
    const char* met = r.target_ms > 0 ? (r.wall_ms <= r.target_ms ? "yes" : "NO") : "-";
    std::snprintf(line, sizeof line, "%-8s %-30s %10.1f %10.1f %9.1f  %-5s %-42s %s\n",
                  r.name.c_str(), r.size.c_str(), r.wall_ms, r.cpu_ms, r.peak_mib, met,
                  r.scale == 1.0 ? r.target.c_str() : "(scaling row)", r.thesis.c_str());
    text += line;
    nlohmann::json j;
    j["job"] = r.name;
    j["input"] = r.size;
    j["scale"] = r.scale;
    j["units"] = r.units;
    j["wall_median_ms"] = r.wall_ms;
    j["wall_min_ms"] = r.min_ms;
    j["cpu_median_ms"] = r.cpu_ms;
    j["peak_mib"] = r.peak_mib;
    j["target"] = r.target;
    if (r.target_ms > 0) j["target_ms"] = r.target_ms;
    j["thesis"] = r.thesis;
    j["result"] = r.summary;
    report["rows"].push_back(j);
  }
  text += "\nresults (last run):\n";
  for (const Row& r : rows) {
    std::snprintf(line, sizeof line, "  %-8s x%.1f  %s\n", r.name.c_str(), r.scale, r.summary.c_str());
    text += line;
  }
  emitReport(globals, report, text);
}

}  // namespace

void registerBenchSuite(CLI::App& app, const Globals& globals) {
  CLI::App* bench = benchCommand(app);
  auto args = std::make_shared<SuiteArgs>();
  CLI::App* all = bench->add_subcommand(
      "all",
      "Run every heavy job (mosaic, clean, lattice, parse, plan, trace) on synthetic inputs of "
      "fixed size and print one table: median wall/CPU time, peak memory, target, thesis figure");
  all->add_option("--repeat", args->repeat, "Runs per workload (the median is reported)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  all->add_flag("--quick", args->quick, "Smaller inputs (a smoke run; targets not compared)");
  all->add_flag("--scaling", args->scaling,
                "Add rows at 0.5x and 2x: frames (mosaic, clean), tokens (lattice), particles (trace)");
  all->add_option("--seed", args->seed, "Seed of the synthetic inputs")->capture_default_str();
  all->add_option("--only", args->only, "Only these workloads (comma-separated)")->delimiter(',');
  all->callback([args, &globals] { runSuite(*args, globals); });
}

}  // namespace fl::cli
