// facadelab-cli facade IMAGE --out DIR: the single-image main job of thesis chapter 6, from a
// (rectified) facade photo to its semantics in one go:
//   lattice discovery (ch. 5) -> wall segmentation and extent (§6.3) -> lattice completion
//   (§6.1, inside the extent, not on plain wall) -> split-grammar parse of the window interiors
//   (§6.2) -> foreground scrubbing on lattice-aligned tiles (§6.4).
// Every file is written into a StagedDirectory and renamed into place at the end: a failure in
// any stage leaves nothing behind (and an existing DIR untouched). report.json holds the numbers
// of every stage with its wall-clock and CPU time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "app/cli/cli_common.h"
#include "app/cli/semantics_output.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/grammar/parser.h"
#include "engine/io/image_io.h"
#include "engine/lattice/lattice.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"
#include "engine/synth/facade_scene.h"

namespace fl::cli {

namespace {

struct FacadeArgs {
  std::string image, out;
  std::string method = "ppca";
  std::string mode = "adaptive";
  std::uint64_t seed = 1;
  bool rectified = false;
  bool no_parse = false;
  lattice::LatticeOptions lattice;
  semantics::WallOptions wall;
  semantics::CompletionOptions completion;
  grammar::ParseOptions parse;
  semantics::ScrubOptions scrub;
};

// Wall-clock and process-CPU milliseconds of one stage (the machine may be shared: both).
class StageClock {
 public:
  StageClock() : wall_(std::chrono::steady_clock::now()), cpu_(std::clock()) {}
  nlohmann::json json() const {
    const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_).count();
    const double cpu = 1000.0 * static_cast<double>(std::clock() - cpu_) / CLOCKS_PER_SEC;
    return {{"wall_ms", wall}, {"cpu_ms", cpu}};
  }

 private:
  std::chrono::steady_clock::time_point wall_;
  std::clock_t cpu_;
};

struct FacadeOutputs {
  lattice::LatticeResult lat;
  semantics::WallResult wall;
  semantics::CompletionResult comp;
  grammar::ParseResult parse;
  semantics::ScrubResult scrub;
  nlohmann::json extent, latticeJson, grammarJson, scrubJson, stages;
  std::vector<std::array<cv::Point2d, 4>> allQuads;  // every window of the completed lattice
};

// Usage errors (exit 2) before any work.
void prepare(FacadeArgs& a) {
  a.scrub.method = semantics::scrubMethodFromString(a.method);
  a.completion.mode = semantics::completionModeFromString(a.mode);
  a.lattice.mcmc.seed = a.wall.seed = a.parse.seed = a.scrub.seed = a.seed;
  if (a.rectified) a.lattice.rectangles.tau_theta = 0.1;  // §5.3.1: rectified images
  a.lattice.Check();
  a.wall.Check();
  a.completion.Check();
  if (!a.no_parse) a.parse.Check();
  a.scrub.Check();
}

// Every stage on `image`: the results and the "stages" numbers (wall / CPU time per stage).
FacadeOutputs computeFacade(const cv::Mat& image, const FacadeArgs& a, const JobContext& ctx) {
  const std::map<std::string, std::string> names{{"image", a.image}, {"lattice", a.image + " (its discovered lattice)"}};
  FacadeOutputs f;
  nlohmann::json& stages = f.stages;

  // 1. Lattice discovery (ch. 5).
  StageClock clock;
  f.lat =
      namingInputs(names, [&] { return lattice::discoverLattice(image, a.lattice, {}, ctx.sub(0.0, 0.45)); });
  if (f.lat.windows.size() < 2)
    throw InputError(a.image, "lattice discovery found " + std::to_string(f.lat.windows.size()) +
                                  " window(s); a facade needs at least 2 (an all-wall image?" +
                                  (f.lat.message.empty() ? std::string() : " " + f.lat.message) +
                                  "). Try --rectified, or run `lattice` and the single-step commands");
  std::vector<std::array<cv::Point2d, 4>> quads;
  std::vector<cv::Rect2d> boxes;
  for (const auto& w : f.lat.windows) {
    quads.push_back(w.quad);
    boxes.push_back(semantics::boundingBox(w.quad));
  }
  stages["lattice"] = clock.json();
  stages["lattice"]["tokens"] = f.lat.tokens;
  stages["lattice"]["windows"] = f.lat.windows.size();
  stages["lattice"]["lattices"] = f.lat.lattices.size();

  // 2. Wall segmentation and extent (§6.3), trained around the discovered windows.
  clock = StageClock();
  ctx.setProgress(0.45, "wall segmentation");
  f.wall =
      namingInputs(names, [&] { return semantics::segmentWall(image, boxes, a.wall, ctx.sub(0.45, 0.6)); });
  f.extent = extentJson(f.wall, image.size());
  stages["segment"] = clock.json();
  stages["segment"]["components"] = f.wall.gmm.size();
  stages["segment"]["wall_component"] = f.wall.wall_component;
  stages["segment"]["wall_fraction"] = f.extent["wall_fraction"];
  stages["segment"]["extent"] = f.extent["image"];

  // 3. Completion (§6.1) inside the extent, not on plain wall.
  clock = StageClock();
  ctx.setProgress(0.6, "completion");
  const std::optional<cv::Rect2d> extentRect = cv::Rect2d(f.wall.extent);
  f.comp = namingInputs(
      names, [&] { return semantics::completeLattice(boxes, image.size(), a.completion, extentRect, f.wall.mask); });
  f.latticeJson =
      completedLatticeJson(lattice::toJson(f.lat), image.size(), quads, f.comp, a.mode, extentRect);
  std::vector<cv::Rect2d> allBoxes;
  for (const auto& w : f.comp.windows) {
    f.allQuads.push_back(w.source >= 0 ? quads[static_cast<std::size_t>(w.source)] : semantics::quadOf(w.rect));
    allBoxes.push_back(w.rect);
  }
  stages["complete"] = clock.json();
  stages["complete"]["discovered"] = f.lat.windows.size();
  stages["complete"]["inferred"] = f.comp.inferred;
  stages["complete"]["rows"] = f.comp.grid.rows;
  stages["complete"]["cols"] = f.comp.grid.cols;
  stages["complete"]["rejected_outside_extent"] = f.comp.rejected_extent;
  stages["complete"]["rejected_plain_wall"] = f.comp.rejected_wall;

  // 4. Split-grammar parse (§6.2). The gradient statistics come from the discovered windows only
  // (an inferred window is, by construction, covered by something); the parse tree is then
  // applied to every window of the completed lattice.
  if (!a.no_parse) {
    clock = StageClock();
    ctx.setProgress(0.6, "split-grammar parse");
    f.parse = namingInputs(names, [&] { return grammar::parseWindows(image, quads, a.parse, {}, ctx.sub(0.6, 0.8)); });
    f.grammarJson = grammar::toJson(f.parse, f.allQuads);
    f.grammarJson["seed"] = a.parse.seed;
    stages["parse"] = clock.json();
    stages["parse"]["partitions"] = a.parse.partitions;
    stages["parse"]["rules"] = f.grammarJson["rules"];
    stages["parse"]["accepted"] = f.parse.accepted;
    stages["parse"]["iterations"] = f.parse.iterations;
  }

  // 5. Foreground scrubbing (§6.4) on tiles aligned with the completed lattice.
  clock = StageClock();
  ctx.setProgress(0.8, "scrub (" + a.method + ")");
  f.scrub =
      namingInputs(names, [&] { return semantics::scrubFacade(image, allBoxes, a.scrub, ctx.sub(0.8, 0.98)); });
  f.scrubJson = scrubReportJson(f.scrub, a.scrub);
  stages["scrub"] = clock.json();
  for (const char* k : {"method", "bases", "tiles", "full_tiles", "fractional_tiles", "replaced_tiles",
                        "outlier_fraction", "ppca_noise_variance"})
    stages["scrub"][k] = f.scrubJson[k];

  return f;
}

void runFacade(FacadeArgs& a, const Globals& globals) {
  prepare(a);
  const cv::Mat image = io::loadImage(a.image);
  const StageClock total;
  CliJob job(globals, "facade");
  const FacadeOutputs f = computeFacade(image, a, job.context());
  const nlohmann::json& stages = f.stages;
  const JobContext& ctx = job.context();
  const auto& lat = f.lat;
  const auto& wall = f.wall;
  const auto& comp = f.comp;
  const auto& scrub = f.scrub;
  const std::optional<cv::Rect2d> extentRect = cv::Rect2d(wall.extent);

  // Everything staged, then renamed into place.
  ctx.setProgress(0.98, "writing");
  nlohmann::json report{{"command", "facade"},
                        {"image", std::filesystem::absolute(a.image).string()},
                        {"image_size", {image.cols, image.rows}},
                        {"seed", a.seed},
                        {"stages", stages}};
  StagedDirectory out(a.out);
  const auto& dir = out.tempPath();
  atomicWriteFile(dir / "lattice.json", f.latticeJson.dump(1));
  io::writeImage(dir / "lattice_overlay.png", lattice::drawOverlay(image, lat));
  io::writeImage(dir / "completion_overlay.png", semantics::drawCompletion(image, comp, extentRect));
  io::writeImage(dir / "wall_mask.png", wall.mask);
  atomicWriteFile(dir / "extent.json", f.extent.dump(1));
  atomicWriteFile(dir / "gmm.json", semantics::gmmJson(wall).dump(1));
  io::writeImage(dir / "wall_overlay.png", wallOverlay(image, wall));
  nlohmann::json files{{"lattice", "lattice.json"},       {"lattice_overlay", "lattice_overlay.png"},
                       {"completion_overlay", "completion_overlay.png"},
                       {"wall_mask", "wall_mask.png"},     {"extent", "extent.json"},
                       {"gmm", "gmm.json"},                {"wall_overlay", "wall_overlay.png"},
                       {"clean", "clean.png"},             {"outliers", "outliers.png"},
                       {"scrub", "scrub.json"},            {"report", "report.json"}};
  if (!a.no_parse) {
    atomicWriteFile(dir / "grammar.json", f.grammarJson.dump(1));
    io::writeImage(dir / "parse_overlay.png", grammar::drawParseOverlay(image, f.parse, f.allQuads));
    files["grammar"] = "grammar.json";
    files["parse_overlay"] = "parse_overlay.png";
  }
  io::writeImage(dir / "clean.png", scrub.clean);
  io::writeImage(dir / "outliers.png", scrub.outliers);
  atomicWriteFile(dir / "scrub.json", f.scrubJson.dump(1));
  report["files"] = files;
  report["total"] = total.json();
  atomicWriteFile(dir / "report.json", report.dump(1));
  out.commit();
  job.finish();

  report["out"] = std::filesystem::absolute(a.out).string();
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "facade: %zu windows discovered + %d inferred (%dx%d grid), wall %.0f%% in extent [%d %d %d %d], "
                "%s, scrub %s: %.1f%% outliers, %d tiles replaced -> %s (%.0f ms)",
                lat.windows.size(), comp.inferred, comp.grid.rows, comp.grid.cols,
                100 * f.extent["wall_fraction"].get<double>(), wall.extent.x, wall.extent.y, wall.extent.width,
                wall.extent.height,
                a.no_parse ? "no parse" : ("parse p_w " + std::to_string(a.parse.partitions)).c_str(),
                a.method.c_str(), 100 * scrub.outlier_fraction, scrub.replaced_tiles, a.out.c_str(),
                report["total"]["wall_ms"].get<double>());
  std::string text = buf;
  if (!a.no_parse)
    for (const auto& d : f.grammarJson["derivation"]) text += "\n  " + d.get<std::string>();
  emitReport(globals, report, text);
}

// facadelab-cli bench facade: the stages of `facade` timed on a synthetic 800x600 facade with
// 4x5 = 20 windows and 2 occluders (the issue-5 workload); median over --repeat runs, wall and
// process-CPU time (CPU is the robust number on a shared machine).
void runBenchFacade(int repeat, std::uint64_t seed, const Globals& globals) {
  synth::FacadeSceneOptions so;
  so.seed = seed;
  so.occluders = 2;
  const synth::FacadeScene scene = synth::generateFacadeScene(so);
  FacadeArgs a;
  a.image = "synth facade";
  a.seed = seed;
  a.rectified = true;
  prepare(a);
  const std::vector<std::string> names{"lattice", "segment", "complete", "parse", "scrub"};
  const std::map<std::string, std::string> targets{
      {"lattice", "-"}, {"segment", "<= 500"}, {"complete", "<= 10"}, {"parse", "<= 500"}, {"scrub", "<= 1000"},
      {"total", "<= 3000"}};
  std::map<std::string, std::vector<double>> wall, cpu;
  for (int r = 0; r < repeat; ++r) {
    const StageClock total;
    const FacadeOutputs f = computeFacade(scene.image, a, JobContext());
    for (const auto& n : names) {
      wall[n].push_back(f.stages[n]["wall_ms"].get<double>());
      cpu[n].push_back(f.stages[n]["cpu_ms"].get<double>());
    }
    const auto t = total.json();
    wall["total"].push_back(t["wall_ms"].get<double>());
    cpu["total"].push_back(t["cpu_ms"].get<double>());
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  nlohmann::json report{{"command", "bench facade"}, {"input", "800x600, 20 windows, 2 occluders"},
                        {"repeat", repeat}, {"seed", seed}, {"stages", nlohmann::json::object()}};
  std::string text = "stage      wall ms (median)   CPU ms   target ms (wall, idle 2 cores)\n";
  std::vector<std::string> rows = names;
  rows.push_back("total");
  for (const auto& n : rows) {
    const double w = median(wall[n]), c = median(cpu[n]);
    report["stages"][n] = {{"wall_ms", w}, {"cpu_ms", c}, {"target_ms", targets.at(n)}};
    char buf[160];
    std::snprintf(buf, sizeof buf, "%-10s %16.1f %8.1f   %s\n", n.c_str(), w, c, targets.at(n).c_str());
    text += buf;
  }
  emitReport(globals, report, text);
}

}  // namespace

void registerFacadeCommand(CLI::App& app, const Globals& globals) {
  auto a = std::make_shared<FacadeArgs>();
  auto* cmd = app.add_subcommand(
      "facade",
      "Facade semantics from one (rectified) image (thesis ch. 6): lattice discovery -> wall segmentation "
      "and extent -> lattice completion -> split-grammar parse of the windows -> foreground scrub. Writes "
      "lattice.json (with inferred windows), grammar.json, wall_mask.png, extent.json, gmm.json, clean.png, "
      "outliers.png, overlays and report.json (numbers and times of every stage) into DIR, atomically");
  cmd->add_option("IMAGE", a->image, "Input image (a facade, ideally rectified)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output directory (created if missing, written atomically)")->required();
  cmd->add_option("--seed", a->seed, "Seed of every stochastic stage (MCMC, EM, de-novo samples)")->capture_default_str();
  cmd->add_flag("--rectified", a->rectified, "The image is rectified: lattice tau_theta = 0.1 instead of 0.3");
  cmd->add_option("--partitions", a->parse.partitions, "p_w: leaf regions per window for the parse")
      ->capture_default_str();
  cmd->add_option("--parse-iterations", a->parse.iterations, "Split-grammar MCMC iterations")->capture_default_str();
  cmd->add_flag("--no-parse", a->no_parse, "Skip the split-grammar parse");
  cmd->add_option("--mode", a->mode, "Completion: adaptive (per floor, §6.1) or regular")->capture_default_str();
  cmd->add_option("--method", a->method, "Scrub: ppca | pca | rpca | exemplar")->capture_default_str();
  cmd->add_option("--bases", a->scrub.bases, "Scrub subspace bases (PCA/PPCA/RPCA)")->capture_default_str();
  cmd->callback([a, &globals] { runFacade(*a, globals); });

  CLI::App* bench = nullptr;
  try {
    bench = app.get_subcommand("bench");
  } catch (const CLI::OptionNotFound&) {
  }
  if (bench) {
    auto repeat = std::make_shared<int>(3);
    auto seed = std::make_shared<std::uint64_t>(3);
    auto* b = bench->add_subcommand(
        "facade", "Time the stages of `facade` (lattice, segment, complete, parse, scrub) on a synthetic "
                  "800x600 facade with 20 windows and 2 occluders");
    b->add_option("--repeat", *repeat, "Repeats (median reported)")->check(CLI::Range(1, 50))->capture_default_str();
    b->add_option("--seed", *seed, "Facade and pipeline seed")->capture_default_str();
    b->callback([repeat, seed, &globals] { runBenchFacade(*repeat, *seed, globals); });
  }
}

}  // namespace fl::cli
