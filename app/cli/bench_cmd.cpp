// facadelab-cli bench mosaic: times the mosaic job's stages on a synthetic sequence generated
// in memory (engine/synth), and reports its accuracy against the ground truth. A table on
// stdout (or --json); never a timed assertion in a test (STYLE.md).
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "app/cli/bench_measures.h"
#include "app/cli/cli_common.h"
#include "app/cli/command_groups.h"
#include "engine/core/error.h"
#include "engine/mosaic/feature_types.h"
#include "engine/pipeline/mosaic_job.h"
#include "engine/synth/sequence.h"

namespace fl::cli {

namespace {

struct BenchArgs {
  int frames = 18;
  int width = 360;
  int height = 240;
  int repeat = 3;
  std::uint64_t seed = 1;
  bool issue_configs = false;  // both target sizes: the sample (18x360x240) and HD video (30x1280x720)
  std::string features = "orb";
  bool no_refine = false;
};

// Stage of the job's progress text -> bench row.
std::string rowOf(const std::string& stage) {
  if (stage == "matching" || stage == "refining") return "registration";
  if (stage == "bundle adjustment") return "bundle adjust";
  if (stage == "warping") return "warping";
  if (stage == "median" || stage == "mask") return "median";
  return "";
}

struct Run {
  std::map<std::string, double> ms;      // wall time per row
  std::map<std::string, double> cpu_ms;  // process CPU time per row (all threads)
  double total_ms = 0.0, total_cpu_ms = 0.0;
};

Run timedRun(const std::vector<cv::Mat>& frames, const std::vector<std::string>& names,
             const pipeline::MosaicJobOptions& options, pipeline::MosaicJobResult& result) {
  Run run;
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto mark = t0;
  const double c0 = cpuMs();
  double cmark = c0;
  std::string current;
  JobSinks sinks;
  sinks.progress = [&](double, const std::string& stage) {
    const std::string row = rowOf(stage);
    if (row == current) return;
    const auto now = Clock::now();
    const double cnow = cpuMs();
    if (!current.empty()) {
      run.ms[current] += std::chrono::duration<double, std::milli>(now - mark).count();
      run.cpu_ms[current] += cnow - cmark;
    }
    current = row;
    mark = now;
    cmark = cnow;
  };
  result = pipeline::runMosaicJob(frames, names, options, JobContext(sinks, {}));
  const auto end = Clock::now();
  const double cend = cpuMs();
  if (!current.empty()) {
    run.ms[current] += std::chrono::duration<double, std::milli>(end - mark).count();
    run.cpu_ms[current] += cend - cmark;
  }
  run.total_ms = std::chrono::duration<double, std::milli>(end - t0).count();
  run.total_cpu_ms = cend - c0;
  return run;
}

nlohmann::json benchConfig(const BenchArgs& a, int frames, int width, int height,
                           const Globals& globals, std::string& text) {
  synth::SequenceOptions so;
  so.frames = frames;
  so.width = width;
  so.height = height;
  so.seed = a.seed;
  so.Check();
  const synth::SyntheticSequence seq = synth::generateSequence(so);
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  for (const auto& f : seq.frames) {
    images.push_back(f.image);
    names.push_back(f.name);
  }
  pipeline::MosaicJobOptions options;
  options.features = a.features;
  options.refine = !a.no_refine;
  options.keep_warped = false;
  options.Check();

  const std::vector<std::string> rows = {"registration", "bundle adjust", "warping", "median",
                                         "total"};
  std::map<std::string, std::vector<double>> samples, cpu;
  pipeline::MosaicJobResult result;
  for (int r = 0; r < a.repeat; ++r) {
    if (!globals.quiet)
      std::fprintf(stderr, "bench mosaic %dx%dx%d: run %d/%d\n", frames, width, height, r + 1,
                   a.repeat);
    const Run run = timedRun(images, names, options, result);
    for (const auto& row : rows) {
      samples[row].push_back(row == "total" ? run.total_ms
                                            : (run.ms.count(row) ? run.ms.at(row) : 0.0));
      cpu[row].push_back(row == "total" ? run.total_cpu_ms
                                        : (run.cpu_ms.count(row) ? run.cpu_ms.at(row) : 0.0));
    }
  }

  // Accuracy against the ground truth (same for every repeat: the job is deterministic).
  double worst = 0.0, sum = 0.0;
  const cv::Size fs = seq.frames[0].image.size();
  for (std::size_t t = 0; t < seq.frames.size(); ++t) {
    const auto ours = geometry::translation(-result.offset.x, -result.offset.y) * result.frames[t].to_mosaic;
    const auto truth = geometry::translation(-seq.offset.x, -seq.offset.y) * seq.frames[t].to_mosaic;
    const double d = geometry::cornerDistance(ours, truth, fs);
    worst = std::max(worst, d);
    sum += d;
  }

  nlohmann::json j;
  j["frames"] = frames;
  j["frame_size"] = {width, height};
  j["mosaic_size"] = {result.mosaic_size.width, result.mosaic_size.height};
  j["repeat"] = a.repeat;
  j["threads"] = cv::getNumThreads();
  j["corner_error_mean_px"] = sum / static_cast<double>(seq.frames.size());
  j["corner_error_worst_px"] = worst;
  j["rms_chained_px"] = result.rms_chained_px;
  j["rms_refined_px"] = result.rms_refined_px;
  j["bundle_adjusted"] = result.bundle_adjusted;
  j["track_rms_refined_px"] = result.track_rms_refined_px;
  j["track_rms_bundle_adjusted_px"] = result.track_rms_bundle_adjusted_px;
  char line[200];
  std::snprintf(line, sizeof line, "\nmosaic: %d frames %dx%d -> mosaic %dx%d, %d repeats, %d threads\n",
                frames, width, height, result.mosaic_size.width, result.mosaic_size.height,
                a.repeat, cv::getNumThreads());
  text += line;
  std::snprintf(line, sizeof line, "%-14s %10s %10s %14s\n", "stage", "min ms", "median ms",
                "cpu median ms");
  text += line;
  for (const auto& row : rows) {
    const auto& v = samples[row];
    const double mn = *std::min_element(v.begin(), v.end());
    const double md = medianOf(v);
    const double cm = medianOf(cpu[row]);
    j["stages"][row] = {{"min_ms", mn}, {"median_ms", md}, {"cpu_median_ms", cm}};
    std::snprintf(line, sizeof line, "%-14s %10.1f %10.1f %14.1f\n", row.c_str(), mn, md, cm);
    text += line;
  }
  std::snprintf(line, sizeof line,
                "registration vs truth: corner error mean %.2f px, worst %.2f px; pair RMS %.3f px "
                "(chained %.3f px)\n",
                sum / static_cast<double>(seq.frames.size()), worst, result.rms_refined_px,
                result.rms_chained_px);
  text += line;
  std::snprintf(line, sizeof line, "bundle adjustment: %s, track RMS %.3f -> %.3f px, %d tracks\n",
                result.bundle_adjusted ? "applied" : "not applied", result.track_rms_refined_px,
                result.track_rms_bundle_adjusted_px, result.ba_tracks);
  text += line;
  return j;
}

void runBenchMosaic(const BenchArgs& a, const Globals& globals) {
  require(a.repeat >= 1 && a.repeat <= 100, "repeat", "must be in [1, 100]");
  nlohmann::json report;
  report["command"] = "bench mosaic";
  std::string text;
  if (a.issue_configs) {
    report["configs"].push_back(benchConfig(a, 18, 360, 240, globals, text));
    report["configs"].push_back(benchConfig(a, 30, 1280, 720, globals, text));
  } else {
    report["configs"].push_back(benchConfig(a, a.frames, a.width, a.height, globals, text));
  }
  emitReport(globals, report, text);
}

}  // namespace

void registerBenchCleanCommands(CLI::App* bench, const Globals& globals);  // bench_clean_cmd.cpp

void registerBenchCommand(CLI::App& app, const Globals& globals) {
  CLI::App* bench = benchCommand(app);
  auto args = std::make_shared<BenchArgs>();
  CLI::App* mosaic = bench->add_subcommand(
      "mosaic",
      "Time the mosaic job (registration / warping / median) on a synthetic sequence generated "
      "in memory, and report its registration error against the ground truth");
  mosaic->add_option("--frames", args->frames, "Frames")->check(CLI::Range(2, 255))->capture_default_str();
  mosaic->add_option("--width", args->width, "Frame width")->check(CLI::Range(64, 4096))->capture_default_str();
  mosaic->add_option("--height", args->height, "Frame height")->check(CLI::Range(48, 4096))->capture_default_str();
  mosaic->add_option("--repeat", args->repeat, "Repeats (min and median are reported)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  mosaic->add_option("--seed", args->seed, "Seed of the synthetic sequence")->capture_default_str();
  mosaic->add_option("--features", args->features, "orb or akaze")
      ->check(CLI::IsMember(fl::mosaic::featureTypeNames()))
      ->capture_default_str();
  mosaic->add_flag("--no-refine", args->no_refine, "Skip the refinement pass");
  mosaic->add_flag("--issue-configs", args->issue_configs,
                   "Run both target sizes: 18x360x240 (the sample) and 30x1280x720 (HD video)");
  mosaic->callback([args, &globals] { runBenchMosaic(*args, globals); });
  registerBenchCleanCommands(bench, globals);  // bench clean, bench stage2
}

}  // namespace fl::cli
