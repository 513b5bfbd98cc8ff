// facadelab-cli facade IMAGE --out DIR: the single-image main job of thesis chapter 6, from a
// (rectified) facade photo to its semantics in one go:
//   lattice discovery (ch. 5) -> wall segmentation and extent (§6.3) -> lattice completion
//   (§6.1, inside the extent, not on plain wall) -> split-grammar parse of the window interiors
//   (§6.2) -> foreground scrubbing on lattice-aligned tiles (§6.4).
// The stages are engine/pipeline/facade_job (shared with the single-step commands and the
// editor). Every file is written into a StagedDirectory and renamed into place at the end: an
// error leaves nothing behind (and an existing DIR untouched). A stage that cannot run (no
// lattice) is skipped, not an error: report.json lists it under "skipped" with its reason, and
// holds the numbers of every stage with its wall-clock and CPU time.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "app/cli/cli_common.h"
#include "app/cli/command_groups.h"
#include "app/cli/learned_models.h"
#include "app/cli/semantics_output.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/grammar/parser.h"
#include "engine/io/image_io.h"
#include "engine/lattice/lattice.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"
#include "engine/synth/facade_scene.h"

namespace fl::cli {

std::shared_ptr<const semantics::WallEvidence> loadWallModel(const std::string& path, bool thesis) {
  if (thesis) return nullptr;
  const std::filesystem::path p = path.empty() ? semantics::defaultWallModelPath() : std::filesystem::path(path);
  if (p.empty()) return nullptr;
  // Loaded once per process (bench facade runs the job repeatedly).
  static std::map<std::string, std::shared_ptr<const semantics::WallEvidence>> cache;
  auto& m = cache[p.string()];
  if (!m) m = std::make_shared<const semantics::WallEvidence>(semantics::WallEvidence::load(p));
  return m;
}

namespace {

struct FacadeArgs {
  std::string image, out;
  std::string method = "ppca";
  std::string mode = "adaptive";
  bool no_parse = false;
  std::string wall_model;  // empty: the shipped model if there is one
  bool thesis_wall = false;
  std::string evidence = "auto";  // window evidence of the lattice stage: auto | learned | none
  std::string window_model;       // empty: windowModelSearchPath()
  pipeline::FacadeJobOptions job;
};

// Usage errors (exit 2) before any work.
void prepare(FacadeArgs& a) {
  a.job.scrub_options.method = semantics::scrubMethodFromString(a.method);
  a.job.completion.mode = semantics::completionModeFromString(a.mode);
  a.job.parse = !a.no_parse;
  a.job.learned_wall = !a.thesis_wall;
  if (a.evidence != "auto" && a.evidence != "learned" && a.evidence != "none")
    throw OptionError("--evidence", "auto, learned or none, not '" + a.evidence + "'");
  a.job.Check();
}

// The learned wall prior: --wall-model, else the model shipped in resources/models/ (none: the
// thesis's wall model alone, said in report.json).
std::shared_ptr<const semantics::WallEvidence> wallModel(const FacadeArgs& a) {
  return loadWallModel(a.wall_model, a.thesis_wall);
}

// The learned window evidence of the lattice stage, as `lattice --evidence` resolves it (auto:
// the shipped model when found, else the thesis's §5.3 tokens with a warning); once per process.
std::shared_ptr<const lattice::WindowModel> windowModel(const FacadeArgs& a) {
  static std::map<std::string, std::shared_ptr<const lattice::WindowModel>> cache;
  const std::string key = a.evidence + "|" + a.window_model;
  if (const auto it = cache.find(key); it != cache.end()) return it->second;
  std::string note;
  auto m = resolveWindowModel(a.evidence, a.window_model, &note);
  if (!m && a.evidence == "learned") throw InputError("--evidence", note);
  if (!note.empty()) std::fprintf(stderr, "warning: %s\n", note.c_str());
  return cache[key] = m;
}

// Every stage on `image` (the ch. 6 job; engine errors name "image" / "lattice").
pipeline::FacadeJobResult computeFacade(const cv::Mat& image, const FacadeArgs& a, const JobContext& ctx) {
  const std::map<std::string, std::string> names{{"image", a.image}, {"lattice", a.image + " (its discovered lattice)"}};
  pipeline::FacadeJobInput in;
  in.image = image;
  in.wall_evidence = wallModel(a);
  pipeline::FacadeJobOptions o = a.job;
  o.lattice.window_model = windowModel(a);
  if (o.lattice.window_model) o.lattice.tokenizer = lattice::TokenizerKind::Learned;
  return namingInputs(names, [&] { return pipeline::runFacadeJob(in, o, ctx); });
}

nlohmann::json wallTime(double ms, double cpu) { return {{"wall_ms", ms}, {"cpu_ms", cpu}}; }

void runFacade(FacadeArgs& a, const Globals& globals) {
  prepare(a);
  const cv::Mat image = io::loadImage(a.image);
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  CliJob job(globals, "facade");
  const pipeline::FacadeJobResult f = computeFacade(image, a, job.context());
  const JobContext& ctx = job.context();
  const semantics::SemanticsFrame& frame = f.frame;

  // Everything staged, then renamed into place. Every file is written whatever was skipped.
  ctx.setProgress(0.98, "writing");
  nlohmann::json report{{"command", "facade"},
                        {"image", std::filesystem::absolute(a.image).string()},
                        {"image_size", {image.cols, image.rows}},
                        {"seed", a.job.seed},
                        {"frame", frame.rectified() ? "rectified" : "image"},
                        {"wall_prior", f.have_wall && f.wall.used_prior ? "learned" : "none"},
                        {"window_evidence", windowModel(a) ? windowModel(a)->path().string() : "none (thesis §5.3)"},
                        {"stages", f.stagesJson()},
                        {"skipped", f.skippedJson()},
                        {"warnings", f.warnings}};
  StagedDirectory out(a.out);
  const auto& dir = out.tempPath();
  // lattice.json: the discovered lattice (or a fresh one) with the completed windows.
  lattice::LatticeResult emptyLattice;
  emptyLattice.image_size = image.size();
  const lattice::LatticeResult& lat = f.lattice ? *f.lattice : emptyLattice;
  nlohmann::json latticeJson = f.lattice ? lattice::toJson(*f.lattice) : nlohmann::json();
  const std::optional<cv::Rect2d> extentRect =
      f.have_wall ? std::optional<cv::Rect2d>(cv::Rect2d(f.extent)) : std::nullopt;
  if (f.completed) {
    latticeJson = completedLatticeJson(latticeJson, image.size(), f.all_windows, f.completion, a.mode, extentRect);
  } else {
    if (latticeJson.is_null())
      latticeJson = {{"image", {{"width", image.cols}, {"height", image.rows}}}, {"rectification", nullptr},
                     {"windows", nlohmann::json::array()}};
    latticeJson["completion"] = nullptr;
  }
  if (frame.rectified()) latticeJson["rectification"] = lattice::rectificationJson(*frame.rect);
  atomicWriteFile(dir / "lattice.json", latticeJson.dump(1));
  io::writeImage(dir / "lattice_overlay.png", lattice::drawOverlay(image, lat));
  {
    // In the frame: the completion's boxes (discovered blue, inferred red) and the extent.
    semantics::CompletionResult shown = f.completion;
    if (!f.completed) {
      shown = {};
      for (const auto& b : f.frame.boxes) shown.windows.push_back({b, 0, 0, false, 0});
    }
    const std::optional<cv::Rect2d> ext =
        f.have_wall ? std::optional<cv::Rect2d>(cv::Rect2d(f.wall.extent)) : std::nullopt;
    io::writeImage(dir / "completion_overlay.png", semantics::drawCompletion(frame.image, shown, ext));
  }
  semantics::WallResult wall = f.wall;
  if (!f.have_wall) {
    wall.mask = cv::Mat::zeros(frame.image.size(), CV_8U);
    wall.extent = cv::Rect();
  }
  io::writeImage(dir / "wall_mask.png", f.have_wall ? f.wall_mask : cv::Mat(cv::Mat::zeros(image.size(), CV_8U)));
  nlohmann::json extent = extentJson(wall, frame.image.size());
  extent["image"] = rectJson(f.extent);
  extent["rectified"] = frame.rectified() ? rectJson(f.wall.extent) : nlohmann::json(nullptr);
  extent["segmented"] = f.have_wall;
  atomicWriteFile(dir / "extent.json", extent.dump(1));
  atomicWriteFile(dir / "gmm.json", (f.have_wall ? semantics::gmmJson(f.wall) : nlohmann::json::object()).dump(1));
  io::writeImage(dir / "wall_overlay.png", wallOverlay(frame.image, wall));
  nlohmann::json files{{"lattice", "lattice.json"},       {"lattice_overlay", "lattice_overlay.png"},
                       {"completion_overlay", "completion_overlay.png"},
                       {"wall_mask", "wall_mask.png"},     {"extent", "extent.json"},
                       {"gmm", "gmm.json"},                {"wall_overlay", "wall_overlay.png"},
                       {"clean", "clean.png"},             {"outliers", "outliers.png"},
                       {"scrub", "scrub.json"},            {"report", "report.json"}};
  nlohmann::json grammarJson;
  if (!a.no_parse) {
    if (f.parsed) {
      grammarJson = grammar::toJson(f.parse, f.parse_quads);
      grammarJson["seed"] = a.job.seed;
      io::writeImage(dir / "parse_overlay.png", grammar::drawParseOverlay(frame.image, f.parse, f.parse_quads));
    } else {
      const auto* st = f.stage("parse");
      grammarJson = {{"skipped", st ? st->skipped : std::string("not run")}};
      io::writeImage(dir / "parse_overlay.png", frame.image);
    }
    atomicWriteFile(dir / "grammar.json", grammarJson.dump(1));
    files["grammar"] = "grammar.json";
    files["parse_overlay"] = "parse_overlay.png";
  }
  io::writeImage(dir / "clean.png", f.scrub.clean);
  io::writeImage(dir / "outliers.png", f.scrub.outliers);
  nlohmann::json scrubJson = f.scrubbed ? scrubReportJson(f.scrub, a.job.scrub_options) : nlohmann::json::object();
  scrubJson["scrubbed"] = f.scrubbed;
  scrubJson["tiling"] = !f.scrubbed ? "none" : f.scrub_wall_tiles ? "plain wall" : "lattice";
  atomicWriteFile(dir / "scrub.json", scrubJson.dump(1));
  report["files"] = files;
  report["total"] = wallTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(),
                             1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  atomicWriteFile(dir / "report.json", report.dump(1));
  out.commit();
  job.finish();

  report["out"] = std::filesystem::absolute(a.out).string();
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "facade: %zu windows discovered + %d inferred (%dx%d grid), wall %.0f%% in extent [%d %d %d %d], "
                "%s, scrub %s: %.1f%% outliers, %d tiles replaced -> %s (%.0f ms)",
                f.windows.size(), f.completion.inferred, f.completion.grid.rows, f.completion.grid.cols,
                100 * extent["wall_fraction"].get<double>(), f.extent.x, f.extent.y, f.extent.width, f.extent.height,
                a.no_parse ? "no parse" : f.parsed ? ("parse p_w " + std::to_string(a.job.parse_options.partitions)).c_str()
                                                   : "parse skipped",
                f.scrubbed ? a.method.c_str() : "skipped", 100 * f.scrub.outlier_fraction, f.scrub.replaced_tiles,
                a.out.c_str(), report["total"]["wall_ms"].get<double>());
  std::string text = buf;
  if (f.parsed)
    for (const auto& d : grammarJson["derivation"]) text += "\n  " + d.get<std::string>();
  // A photo is never refused: what could not run is a warning (exit 0; the job logged it on
  // stderr), listed in report.json.
  for (const auto& w : f.warnings) text += "\n  warning: " + w;
  emitReport(globals, report, text);
}

// facadelab-cli bench facade: the stages of `facade` timed on a synthetic 800x600 facade with
// 4x5 = 20 windows and 2 occluders (the workload the semantics targets were set on), or on a
// photo (--image: the "<= 3 s per 1024-px photo" target is a real photo's); median over
// --repeat runs, wall and process-CPU time (CPU is the robust number on a shared machine).
void runBenchFacade(int repeat, std::uint64_t seed, const std::string& photo, const Globals& globals) {
  cv::Mat image;
  std::string input;
  if (photo.empty()) {
    synth::FacadeSceneOptions so;
    so.seed = seed;
    so.occluders = 2;
    image = synth::generateFacadeScene(so).image;
    input = "800x600, 20 windows, 2 occluders";
  } else {
    image = io::loadImage(photo);
    input = photo + " (" + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ")";
  }
  FacadeArgs a;
  a.image = photo.empty() ? "synth facade" : photo;
  a.job.seed = seed;
  a.job.rectified = true;
  prepare(a);
  const std::vector<std::string> names{"lattice", "segment", "complete", "parse", "scrub"};
  const std::map<std::string, std::string> targets{
      {"lattice", "-"}, {"segment", "<= 500"}, {"complete", "<= 10"}, {"parse", "<= 500"}, {"scrub", "<= 1000"},
      {"total", "<= 3000"}};
  std::map<std::string, std::vector<double>> wall, cpu;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    const pipeline::FacadeJobResult f = computeFacade(image, a, JobContext());
    for (const auto& n : names) {
      const auto* st = f.stage(n);
      wall[n].push_back(st ? st->wall_ms : 0.0);
      cpu[n].push_back(st ? st->cpu_ms : 0.0);
    }
    wall["total"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu["total"].push_back(1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  nlohmann::json report{{"command", "bench facade"}, {"input", input},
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
      "outliers.png, overlays and report.json (numbers and times of every stage) into DIR, atomically. A "
      "photo without a lattice is not refused: the stages that need one are skipped (report.json \"skipped\"), "
      "the wall is still segmented and scrubbed, every file written, exit 0 with a warning");
  cmd->add_option("IMAGE", a->image, "Input image (a facade, ideally rectified)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Output directory (created if missing, written atomically)")->required();
  cmd->add_option("--seed", a->job.seed, "Seed of every stochastic stage (MCMC, EM, de-novo samples)")->capture_default_str();
  cmd->add_flag("--rectified", a->job.rectified, "The image is rectified: lattice tau_theta = 0.1 instead of 0.3");
  cmd->add_flag("--rectify", a->job.rectify,
                "Rectify the photo first (vanishing points, §5.3.1); ch. 6 then works on the rectified image");
  cmd->add_option("--partitions", a->job.parse_options.partitions, "p_w: leaf regions per window for the parse")
      ->capture_default_str();
  cmd->add_option("--parse-iterations", a->job.parse_options.iterations, "Split-grammar MCMC iterations")->capture_default_str();
  cmd->add_flag("--no-parse", a->no_parse, "Skip the split-grammar parse");
  cmd->add_option("--mode", a->mode, "Completion: adaptive (per floor, §6.1) or regular")->capture_default_str();
  cmd->add_option("--method", a->method, "Scrub: ppca | pca | rpca | exemplar")->capture_default_str();
  cmd->add_option("--wall-model", a->wall_model,
                  "Learned wall prior: a wall net (.onnx, scripts/train_wall.py) or a forest (train-wall); "
                  "default: resources/models/wall.onnx if present")
      ->check(CLI::ExistingFile);
  cmd->add_option("--evidence", a->evidence,
                  "Window evidence of the lattice stage: auto (the learned window model when found), learned, "
                  "or none (thesis §5.3 tokens)")
      ->capture_default_str();
  cmd->add_option("--window-model", a->window_model, "Window model (.onnx); default: the shipped windows.onnx")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--thesis-wall", a->thesis_wall, "No learned wall prior: §6.3's band-trained wall model alone");
  cmd->add_option("--wall-confidence", a->job.wall.prior_min_confidence,
                  "Use the learned wall prior on this photo only when its confidence (mean |2p-1|) is at least "
                  "this; below, §6.3 alone (0 = always)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--bases", a->job.scrub_options.bases, "Scrub subspace bases (PCA/PPCA/RPCA)")->capture_default_str();
  cmd->callback([a, &globals] { runFacade(*a, globals); });

  CLI::App* bench = benchCommand(app);
  {
    auto repeat = std::make_shared<int>(3);
    auto seed = std::make_shared<std::uint64_t>(3);
    auto photo = std::make_shared<std::string>();
    auto* b = bench->add_subcommand(
        "facade", "Time the stages of `facade` (lattice, segment, complete, parse, scrub) on a synthetic "
                  "800x600 facade with 20 windows and 2 occluders, or on a (rectified) photo");
    b->add_option("--repeat", *repeat, "Repeats (median reported)")->check(CLI::Range(1, 50))->capture_default_str();
    b->add_option("--seed", *seed, "Facade and pipeline seed")->capture_default_str();
    b->add_option("--image", *photo, "Time `facade --rectified` on this photo instead of the synthetic facade")
        ->check(CLI::ExistingFile);
    b->callback([repeat, seed, photo, &globals] { runBenchFacade(*repeat, *seed, *photo, globals); });
  }
}

}  // namespace fl::cli
