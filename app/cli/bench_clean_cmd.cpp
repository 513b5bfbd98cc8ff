// facadelab-cli bench clean / bench stage2 (ch. 4 speed targets): the clean job on a synthetic sequence
// generated in memory (engine/synth), timed per stage (wall and process CPU), with the peak
// resident memory; and the Stage 2 exemplar searches compared on the same Stage 1 result
// (a re-run from Stage 2 of one cached run): search time and PSNR against the truth facade.
// Tables on stdout (or --json); never a timed assertion in a test (STYLE.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/bench_measures.h"
#include "app/cli/cli_common.h"
#include "app/cli/peak_memory.h"
#include "engine/core/error.h"
#include "engine/core/image_metrics.h"
#include "engine/inpaint/timeline_inpaint.h"
#include "engine/pipeline/clean_job.h"
#include "engine/synth/sequence.h"

namespace fl::cli {

namespace {

struct BenchCleanArgs {
  int frames = 18;
  int width = 360;
  int height = 240;
  int occluders = 6;  // the inpaint tests' main sequence: majority-occluded regions
  int repeat = 3;
  std::uint64_t seed = 3;
  bool likelihood_maps = false;
  bool correlation = false;  // bench stage2: also the DFT correlation search
  std::string threshold = "mean";  // bench clean: MAD threshold (MosaicJobOptions::threshold)
  int mad_tolerance_px = pipeline::MosaicJobOptions{}.mad_tolerance_px;
  bool plane_align = pipeline::MosaicJobOptions{}.plane_align;
  double omega_noise_k = pipeline::MosaicJobOptions{}.omega_noise_k;
  double omega_shift_px = pipeline::MosaicJobOptions{}.omega_shift_px;
};

// Stage of the clean job's progress text -> bench row (the targets are per row).
std::string rowOf(const std::string& stage) {
  if (stage == "matching" || stage == "refining") return "registration";
  if (stage == "bundle adjustment") return "bundle adjust";
  if (stage == "warping") return "warping";
  if (stage == "median" || stage == "mask") return "median/MAD";
  if (stage == "motion") return "motion";
  if (stage == "labelling" || stage == "learning") return "learning";
  if (stage == "building likelihood") return "likelihood maps";
  if (stage == "stage 1") return "stage 1";
  if (stage == "stage 2" || stage == "blending") return "stage 2";
  return "";  // "done", "reusing the cache": the current row goes on
}

const std::vector<std::string> kRows = {"registration", "bundle adjust", "warping",
                                        "median/MAD",   "motion",        "learning",
                                        "likelihood maps", "stage 1",    "stage 2"};

struct Timed {
  std::map<std::string, double> ms, cpu_ms;
  double total_ms = 0.0, total_cpu_ms = 0.0;
};

pipeline::CleanJobResult timedClean(const std::vector<cv::Mat>& frames,
                                    const std::vector<std::string>& names,
                                    const pipeline::CleanJobOptions& options, Timed& t,
                                    const pipeline::CleanRerun& rerun = {}) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const double c0 = cpuMs();
  auto mark = t0;
  double cmark = c0;
  std::string current;
  auto close = [&](Clock::time_point now, double cnow) {
    if (!current.empty()) {
      t.ms[current] += std::chrono::duration<double, std::milli>(now - mark).count();
      t.cpu_ms[current] += cnow - cmark;
    }
    mark = now;
    cmark = cnow;
  };
  JobSinks sinks;
  sinks.progress = [&](double, const std::string& stage) {
    const std::string row = rowOf(stage);
    if (row.empty() || row == current) return;
    close(Clock::now(), cpuMs());
    current = row;
  };
  pipeline::CleanJobResult r = pipeline::runCleanJob(frames, names, options, JobContext(sinks, {}), rerun);
  const auto end = Clock::now();
  const double cend = cpuMs();
  close(end, cend);
  t.total_ms = std::chrono::duration<double, std::milli>(end - t0).count();
  t.total_cpu_ms = cend - c0;
  return r;
}

struct Sequence {
  synth::SyntheticSequence seq;
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
};

Sequence makeSequence(const BenchCleanArgs& a) {
  synth::SequenceOptions so;
  so.frames = a.frames;
  so.width = a.width;
  so.height = a.height;
  so.occluders = a.occluders;
  so.seed = a.seed;
  so.Check();
  Sequence s;
  s.seq = synth::generateSequence(so);
  for (const auto& f : s.seq.frames) {
    s.images.push_back(f.image);
    s.names.push_back(f.name);
  }
  return s;
}

// `image` (result mosaic coordinates) moved into the truth's mosaic coordinates.
cv::Mat toTruth(const Sequence& s, const pipeline::CleanJobResult& r, const cv::Mat& image) {
  const cv::Point2d shift = s.seq.offset - r.mosaic.offset;  // truth = result + shift
  const cv::Matx23d T(1, 0, shift.x, 0, 1, shift.y);
  cv::Mat a;
  cv::warpAffine(image, a, T, s.seq.mosaic_size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  return a;
}

// PSNR (dB) of `image` (result mosaic coordinates) against the truth facade over `mask`.
double psnrAgainstTruth(const Sequence& s, const pipeline::CleanJobResult& r, const cv::Mat& image,
                        const cv::Mat& mask) {
  return maskedPsnr(toTruth(s, r, image), s.seq.facade, toTruth(s, r, mask));
}

void runBenchClean(const BenchCleanArgs& a, const Globals& globals) {
  const Sequence s = makeSequence(a);
  pipeline::CleanJobOptions opt;
  opt.seed = a.seed;
  opt.likelihood_maps = a.likelihood_maps;
  opt.mosaic.threshold = a.threshold;
  opt.mosaic.mad_tolerance_px = a.mad_tolerance_px;
  opt.mosaic.plane_align = a.plane_align;
  opt.mosaic.omega_noise_k = a.omega_noise_k;
  opt.mosaic.omega_shift_px = a.omega_shift_px;
  opt.Check();
  std::map<std::string, std::vector<double>> wall, cpu;
  std::vector<double> total, total_cpu;
  pipeline::CleanJobResult r;
  for (int i = 0; i < a.repeat; ++i) {
    if (!globals.quiet)
      std::fprintf(stderr, "bench clean %dx%dx%d: run %d/%d\n", a.frames, a.width, a.height, i + 1, a.repeat);
    Timed t;
    r = timedClean(s.images, s.names, opt, t);
    for (const auto& row : kRows) {
      wall[row].push_back(t.ms[row]);
      cpu[row].push_back(t.cpu_ms[row]);
    }
    total.push_back(t.total_ms);
    total_cpu.push_back(t.total_cpu_ms);
  }
  nlohmann::json j;
  j["command"] = "bench clean";
  j["frames"] = a.frames;
  j["frame_size"] = {a.width, a.height};
  j["mosaic_size"] = {r.mosaic.mosaic_size.width, r.mosaic.mosaic_size.height};
  j["repeat"] = a.repeat;
  j["likelihood_maps"] = a.likelihood_maps;
  std::string text;
  char line[256];
  std::snprintf(line, sizeof line, "\nclean: %d frames %dx%d -> mosaic %dx%d, %d repeats%s\n", a.frames,
                a.width, a.height, r.mosaic.mosaic_size.width, r.mosaic.mosaic_size.height, a.repeat,
                a.likelihood_maps ? ", with the likelihood maps" : "");
  text += line;
  std::snprintf(line, sizeof line, "%-16s %10s %10s %14s\n", "stage", "min ms", "median ms", "CPU median ms");
  text += line;
  auto row = [&](const std::string& name, const std::vector<double>& w, const std::vector<double>& c) {
    const double mn = *std::min_element(w.begin(), w.end()), md = medianOf(w), cm = medianOf(c);
    j["stages"][name] = {{"min_ms", mn}, {"median_ms", md}, {"cpu_median_ms", cm}};
    std::snprintf(line, sizeof line, "%-16s %10.1f %10.1f %14.1f\n", name.c_str(), mn, md, cm);
    text += line;
  };
  for (const auto& name : kRows) row(name, wall[name], cpu[name]);
  row("total", total, total_cpu);
  // The grouping: registration + BA, Stage 1, Stage 2, whole clean.
  const double reg = medianOf(wall["registration"]) + medianOf(wall["bundle adjust"]);
  const double regc = medianOf(cpu["registration"]) + medianOf(cpu["bundle adjust"]);
  j["peak_rss_mib"] = peakMemoryMiB();
  j["targets"] = {{"registration_ba_ms", reg}, {"registration_ba_cpu_ms", regc}};
  std::snprintf(line, sizeof line,
                "registration+BA %.0f ms (CPU %.0f), stage 1 %.0f ms, stage 2 %.0f ms, total %.0f ms "
                "(CPU %.0f), peak RSS %.0f MiB\n",
                reg, regc, medianOf(wall["stage 1"]), medianOf(wall["stage 2"]), medianOf(total),
                medianOf(total_cpu), peakMemoryMiB());
  text += line;
  std::snprintf(line, sizeof line, "|omega| %d, stage 1 %d px, stage 2 %d px, unfilled %d px\n", r.omega_pixels,
                r.stage1_pixels, r.stage2_pixels, r.unfilled_pixels);
  text += line;
  j["omega_pixels"] = r.omega_pixels;
  j["stage1_pixels"] = r.stage1_pixels;
  j["stage2_pixels"] = r.stage2_pixels;
  // Quality of the last run against the truth: Ω's share of the imaged facade, its recall of the
  // pixels whose median is polluted (most frames that imaged them saw an occluder), and the
  // clean texture's PSNR over the whole imaged facade and inside Ω.
  const cv::Mat covered = s.seq.coverage > 0;
  cv::Mat seen2;
  s.seq.occlusion_count.convertTo(seen2, CV_16U, 2.0);
  cv::Mat cov16;
  s.seq.coverage.convertTo(cov16, CV_16U);
  const cv::Mat polluted = covered & (seen2 < cov16);
  const cv::Mat omega = toTruth(s, r, r.omega) & covered;
  const double share = 100.0 * cv::countNonZero(omega) / std::max(1, cv::countNonZero(covered));
  const double recall = 100.0 * cv::countNonZero(omega & polluted) / std::max(1, cv::countNonZero(polluted));
  const double psnrAll = maskedPsnr(toTruth(s, r, r.clean), s.seq.facade, covered);
  const double psnrOmega = psnrAgainstTruth(s, r, r.clean, r.omega);
  j["quality"] = {{"threshold", opt.mosaic.threshold}, {"omega_share_percent", share},
                  {"majority_polluted_recall_percent", recall}, {"psnr_db", psnrAll}, {"psnr_omega_db", psnrOmega}};
  std::snprintf(line, sizeof line,
                "quality (MAD threshold %s): Ω %.1f %% of the imaged facade, recall of majority-occluded pixels "
                "%.1f %%; clean PSNR %.2f dB overall, %.2f dB in Ω\n",
                opt.mosaic.threshold.c_str(), share, recall, psnrAll, psnrOmega);
  text += line;
  emitReport(globals, j, text);
}

// One cached clean run, then Stage 2 alone (re-run from Stage 2) with each search: the same
// Stage 1 mosaic, holes, candidate images and bands for every method.
void runBenchStage2(const BenchCleanArgs& a, const Globals& globals) {
  const Sequence s = makeSequence(a);
  pipeline::CleanJobOptions opt;
  opt.seed = a.seed;
  opt.likelihood_maps = false;
  opt.keep_cache = true;
  opt.Check();
  if (!globals.quiet) std::fprintf(stderr, "bench stage2: the clean run to re-run from\n");
  const pipeline::CleanJobResult base = pipeline::runCleanJob(s.images, s.names, opt, JobContext());
  pipeline::CleanRerun rerun{pipeline::CleanStage::Stage2, base.cache};
  std::vector<std::string> methods = {"coarse-to-fine", "exhaustive"};
  if (a.correlation) methods.push_back("correlation");
  nlohmann::json j;
  j["command"] = "bench stage2";
  j["frames"] = a.frames;
  j["frame_size"] = {a.width, a.height};
  j["repeat"] = a.repeat;
  std::string text;
  char line[256];
  std::snprintf(line, sizeof line,
                "\nstage 2 search: %d frames %dx%d, |omega| %d, stage 2 holes %d px, %d repeats\n", a.frames,
                a.width, a.height, base.omega_pixels, base.omega_pixels - base.stage1_pixels, a.repeat);
  text += line;
  std::snprintf(line, sizeof line, "%-15s %11s %11s %15s %11s %11s %10s\n", "search", "search ms", "search CPU",
                "stage 2 CPU ms", "PSNR st.2", "PSNR Ω", "filled px");
  text += line;
  std::map<std::string, double> search_ms, search_cpu, psnr2;
  for (const auto& m : methods) {
    opt.stage2_search = m;
    std::vector<double> sw, sc, st;
    pipeline::CleanJobResult r;
    for (int i = 0; i < a.repeat; ++i) {
      if (!globals.quiet) std::fprintf(stderr, "bench stage2 %s: run %d/%d\n", m.c_str(), i + 1, a.repeat);
      Timed t;
      r = timedClean(s.images, s.names, opt, t, rerun);
      sw.push_back(r.stage2_search_ms);
      sc.push_back(r.stage2_search_cpu_ms);
      st.push_back(t.total_cpu_ms);
    }
    const cv::Mat st2 = r.source_frame == inpaint::kSourceSpatial;
    const double p2 = psnrAgainstTruth(s, r, r.clean, st2), po = psnrAgainstTruth(s, r, r.clean, r.omega);
    search_ms[m] = medianOf(sw);
    search_cpu[m] = medianOf(sc);
    psnr2[m] = p2;
    j["searches"][m] = {{"search_median_ms", search_ms[m]}, {"search_cpu_median_ms", search_cpu[m]},
                        {"stage2_cpu_median_ms", medianOf(st)}, {"psnr_stage2_db", p2},
                        {"psnr_omega_db", po}, {"stage2_pixels", r.stage2_pixels}};
    std::snprintf(line, sizeof line, "%-15s %11.1f %11.1f %15.1f %11.2f %11.2f %10d\n", m.c_str(), search_ms[m],
                  search_cpu[m], medianOf(st), p2, po, r.stage2_pixels);
    text += line;
  }
  const double ratio = search_ms["exhaustive"] / std::max(1e-6, search_ms["coarse-to-fine"]);
  const double ratio_cpu = search_cpu["exhaustive"] / std::max(1e-6, search_cpu["coarse-to-fine"]);
  const double dpsnr = psnr2["coarse-to-fine"] - psnr2["exhaustive"];
  j["speedup"] = ratio;
  j["speedup_cpu"] = ratio_cpu;
  j["psnr_difference_db"] = dpsnr;
  std::snprintf(line, sizeof line,
                "coarse-to-fine vs exhaustive: %.1fx faster (CPU %.1fx; target >= 20x), PSNR %+.2f dB "
                "(target within 0.5 dB)\n",
                ratio, ratio_cpu, dpsnr);
  text += line;
  emitReport(globals, j, text);
}

}  // namespace

// Called by registerBenchCommand (bench_cmd.cpp) on its `bench` group.
void registerBenchCleanCommands(CLI::App* bench, const Globals& globals) {
  auto args = std::make_shared<BenchCleanArgs>();
  auto common = [&args](CLI::App* c) {
    c->add_option("--frames", args->frames, "Frames")->check(CLI::Range(3, 255))->capture_default_str();
    c->add_option("--width", args->width, "Frame width")->check(CLI::Range(200, 4096))->capture_default_str();
    c->add_option("--height", args->height, "Frame height")->check(CLI::Range(140, 4096))->capture_default_str();
    c->add_option("--occluders", args->occluders, "Occluders of the synthetic sequence")
        ->check(CLI::Range(0, 32))
        ->capture_default_str();
    c->add_option("--seed", args->seed, "Seed of the sequence and of the job")->capture_default_str();
    c->add_option("--repeat", args->repeat, "Repeats (min and median are reported)")
        ->check(CLI::Range(1, 100))
        ->capture_default_str();
  };
  CLI::App* clean = bench->add_subcommand(
      "clean",
      "Time the clean job per stage (wall and CPU) and its peak memory on a synthetic sequence "
      "generated in memory (targets: 18x360x240 <= 5 s; 30x1280x720 <= 60 s, <= 3 GiB)");
  common(clean);
  clean->add_flag("--likelihood-maps", args->likelihood_maps, "Also compute the B / p_app / p_motion maps");
  clean->add_option("--threshold", args->threshold,
                    "MAD threshold for Ω: mean (§4.1.2) or x84 (X-84 rule)")
      ->check(CLI::IsMember({"mean", "x84"}))
      ->capture_default_str();
  clean->add_option("--mad-tolerance", args->mad_tolerance_px,
                    "MAD tolerant to this much misregistration / parallax (px; 0: the MAD of §4.1.2)")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  clean->add_option("--plane-align", args->plane_align,
                    "Dense alignment of the frames on the dominant plane before the median")
      ->capture_default_str();
  clean->add_option("--omega-noise", args->omega_noise_k,
                    "Absolute part of the Ω threshold: K x the MAD of flat timelines (0: the mean rule alone)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  clean->add_option("--omega-shift", args->omega_shift_px, "Misregistration (px) the absolute Ω threshold tolerates")
      ->check(CLI::Range(0.0, 20.0))
      ->capture_default_str();
  clean->callback([args, &globals] { runBenchClean(*args, globals); });
  CLI::App* stage2 = bench->add_subcommand(
      "stage2",
      "Stage 2 exemplar search: coarse-to-fine vs the plain exhaustive SSD over the same candidate "
      "centres (bands of the warped frames and the Stage 1 mosaic), on one cached Stage 1 result; "
      "search time and PSNR against the truth facade");
  common(stage2);
  stage2->add_flag("--correlation", args->correlation, "Also the DFT correlation search");
  stage2->callback([args, &globals] { runBenchStage2(*args, globals); });
}

}  // namespace fl::cli
