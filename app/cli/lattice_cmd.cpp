// facadelab-cli lattice IMAGE --out DIR: thesis ch. 5 — tokenize (rectangles, dots or MSER),
// build the lattice MRF, MCMC grouping, lattices ranked by edge alignment. Writes overlay.png
// and lattice.json (issue 4 schema) through a StagedDirectory: on error nothing is left behind.
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/geometry/rectify.h"
#include "engine/io/image_io.h"
#include "engine/lattice/bricks.h"
#include "engine/lattice/evaluate.h"
#include "engine/lattice/lattice.h"
#include "engine/synth/facade.h"
#include "engine/synth/render.h"

namespace fl::cli {

namespace {

struct LatticeArgs {
  std::string image;
  std::string out;
  std::string tokenizer = "rectangles";
  std::string constraints;
  std::string rectify = "none";
  std::vector<int> patch;
  bool rectified = false;
  lattice::LatticeOptions options;
};

// --rectify none | auto | x1,y1,x2,y2,x3,y3,x4,y4 (TL, BL, BR, TR of a facade rectangle).
std::optional<std::array<cv::Point2d, 4>> parseCorners(const std::string& text) {
  if (text == "none" || text == "auto") return std::nullopt;
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size() || !std::isfinite(v.back())) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw OptionError("--rectify", "'" + item + "' is not a number; use none, auto or "
                                     "x1,y1,...,x4,y4 (TL, BL, BR, TR corners in pixels)");
    }
  }
  if (v.size() != 8)
    throw OptionError("--rectify", "expected none, auto or 8 numbers x1,y1,...,x4,y4 (TL, BL, BR, TR), got " +
                                       std::to_string(v.size()) + " numbers");
  std::array<cv::Point2d, 4> c;
  for (std::size_t k = 0; k < 4; ++k) c[k] = {v[2 * k], v[2 * k + 1]};
  return c;
}

void runLattice(LatticeArgs& args, const Globals& globals) {
  args.options.tokenizer = lattice::tokenizerFromString(args.tokenizer);
  const auto corners = parseCorners(args.rectify);  // usage errors before any work
  if (!args.patch.empty()) {
    if (args.patch.size() != 4) throw OptionError("--patch", "expected x,y,w,h (4 integers)");
    args.options.ncc.patch = cv::Rect(args.patch[0], args.patch[1], args.patch[2], args.patch[3]);
  }
  if (args.options.tokenizer == lattice::TokenizerKind::Ncc && args.options.ncc.patch.area() <= 0)
    throw OptionError("--patch", "the ncc tokenizer needs --patch x,y,w,h (a texel of the image, pixels)");
  if (args.rectified) args.options.rectangles.tau_theta = 0.1;  // §5.3.1: rectified images
  args.options.Check();  // bad option values are usage errors (exit 2) before any work
  lattice::LatticeConstraints constraints;
  if (!args.constraints.empty()) constraints = lattice::LatticeConstraints::load(args.constraints);
  const cv::Mat image = io::loadImage(args.image);

  lattice::LatticeResult result;
  {
    CliJob job(globals, "lattice");
    try {
      if (args.rectify == "none") {
        result = lattice::discoverLattice(image, args.options, constraints, job.context());
      } else {
        const auto t0 = std::chrono::steady_clock::now();
        const geom::Rectification rect =
            corners ? geom::rectificationFromCorners(image.size(), *corners)
                    : geom::estimateRectification(image, geom::RectifyOptions{}, job.context().sub(0.0, 0.1));
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        result = lattice::discoverLatticeRectified(image, rect, args.options, constraints, job.context().sub(0.1, 1.0));
        result.timings_ms.rectify += ms;
      }
    } catch (const InputError& e) {
      // Name the file the user gave: "photo.png: the image is 8x8 pixels; ...".
      if (e.where() == "image") throw InputError(args.image, e.message());
      if (!args.constraints.empty() && e.where().rfind(args.constraints, 0) != 0)
        throw InputError(args.constraints + ": " + e.where(), e.message());
      throw;
    }
    job.finish();
  }
  const nlohmann::json j = lattice::toJson(result);
  StagedDirectory out(args.out);
  io::writeImage(out.tempPath() / "overlay.png", lattice::drawOverlay(image, result));
  atomicWriteFile(out.tempPath() / "lattice.json", j.dump(1));
  if (result.rectification)
    io::writeImage(out.tempPath() / "rectified.png", geom::warpRectified(image, *result.rectification));
  out.commit();

  nlohmann::json report;
  report["command"] = "lattice";
  report["image"] = std::filesystem::absolute(args.image).string();
  report["out"] = std::filesystem::absolute(args.out).string();
  report["tokenizer"] = args.tokenizer;
  report["seed"] = args.options.mcmc.seed;
  report["tokens"] = result.tokens;
  report["nodes"] = result.graph.size();
  report["edges"] = result.edges.size();
  report["lattices"] = result.lattices.size();
  report["windows"] = result.windows.size();
  report["rectification"] = j["rectification"];
  report["mcmc"] = {{"iterations", result.mcmc.iterations},
                    {"accepted", result.mcmc.accepted},
                    {"acceptance_rate", result.mcmc.acceptanceRate()},
                    {"best_log_posterior", result.mcmc.best_log_posterior}};
  report["timings_ms"] = j["timings_ms"];
  if (!result.message.empty()) report["message"] = result.message;
  report["files"] = {{"overlay", "overlay.png"}, {"lattice", "lattice.json"}};
  if (result.rectification) report["files"]["rectified"] = "rectified.png";
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "lattice: %d tokens, %zu edges, %zu lattices; best lattice %zu windows -> %s "
                "(tokens %.0f ms, graph %.0f ms, MCMC %.0f ms, acceptance %.1f%%)",
                result.tokens, result.edges.size(), result.lattices.size(), result.windows.size(),
                args.out.c_str(), result.timings_ms.tokens, result.timings_ms.graph,
                result.timings_ms.mcmc, 100.0 * result.mcmc.acceptanceRate());
  std::string text = buf;
  if (!result.message.empty()) text += "\n" + result.message;
  emitReport(globals, report, text);
}

// facadelab-cli bricks IMAGE --out DIR (§5.2): bricks.json + overlay.png.
void runBricks(const std::string& imagePath, const std::string& outDir, const Globals& globals) {
  const cv::Mat image = io::loadImage(imagePath);
  lattice::BrickResult r;
  {
    CliJob job(globals, "bricks");
    try {
      r = lattice::estimateBricks(image, lattice::BrickOptions{}, job.context());
    } catch (const InputError& e) {
      if (e.where() == "image") throw InputError(imagePath, e.message());
      throw;
    }
    job.finish();
  }
  const nlohmann::json j = lattice::toJson(r);
  StagedDirectory out(outDir);
  atomicWriteFile(out.tempPath() / "bricks.json", j.dump(1));
  io::writeImage(out.tempPath() / "overlay.png", lattice::drawBrickOverlay(image, r));
  out.commit();
  nlohmann::json report = j;
  report.erase("rows");
  report["command"] = "bricks";
  report["image"] = std::filesystem::absolute(imagePath).string();
  report["out"] = std::filesystem::absolute(outDir).string();
  report["rows"] = r.rows.size();
  report["files"] = {{"bricks", "bricks.json"}, {"overlay", "overlay.png"}};
  char buf[256];
  std::snprintf(buf, sizeof buf, "bricks: h %.2f px, brick width %.2f px (w %.2f), %zu rows -> %s", r.h, 2 * r.w, r.w,
                r.rows.size(), outDir.c_str());
  emitReport(globals, report, buf);
}

// facadelab-cli bench lattice: stage timings of lattice discovery (tokens, graph = pair terms
// + E_score precomputation, MCMC) and of a re-solve, on synthetic facades resized to the given
// larger sides. Minimum and median of --repeat runs; a table, never a timed test.
void runBenchLattice(const std::vector<int>& sides, int repeat, std::uint64_t seed, const Globals& globals) {
  synth::FacadeOptions fo;
  fo.seed = seed;
  fo.rows = 5;
  fo.cols = 7;
  const cv::Mat texture = synth::toBgr8(synth::generateFacade(fo).image);
  nlohmann::json report;
  report["command"] = "bench lattice";
  report["runs"] = nlohmann::json::array();
  std::string text = "size        tokens  stage       min ms   median ms\n";
  for (int side : sides) {
    const double f = double(side) / std::max(texture.cols, texture.rows);
    cv::Mat img;
    cv::resize(texture, img, cv::Size(), f, f, f < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    std::map<std::string, std::vector<double>> ms;
    int tokens = 0;
    for (int r = 0; r < repeat; ++r) {
      lattice::LatticeOptions o;
      o.mcmc.seed = seed;
      const auto t0 = std::chrono::steady_clock::now();
      const lattice::LatticeResult res = lattice::discoverLattice(img, o);
      ms["total"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      ms["tokens"].push_back(res.timings_ms.tokens);
      ms["graph"].push_back(res.timings_ms.graph);
      ms["mcmc"].push_back(res.timings_ms.mcmc);
      tokens = res.tokens;
      // Re-solve after an edit: same tokens, one forbidden edge, warm start.
      lattice::LatticeConstraints c;
      c.initial_edges = res.edges;
      if (!res.edges.empty()) c.forbidden.push_back(res.edges.front());
      const auto t1 = std::chrono::steady_clock::now();
      lattice::solveLattice(std::vector<lattice::Token>(res.graph.tokens.begin(), res.graph.tokens.begin() + res.tokens),
                            lattice::TokenKind::Quad, img, o, c);
      ms["re-solve"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
    }
    nlohmann::json run = {{"width", img.cols}, {"height", img.rows}, {"tokens", tokens}};
    for (const char* stage : {"tokens", "graph", "mcmc", "total", "re-solve"}) {
      auto v = ms[stage];
      std::sort(v.begin(), v.end());
      const double mn = v.front(), med = v[v.size() / 2];
      run["ms"][stage] = {{"min", mn}, {"median", med}};
      char line[160];
      std::snprintf(line, sizeof line, "%4dx%-6d %6d  %-10s %8.1f  %10.1f\n", img.cols, img.rows, tokens, stage, mn, med);
      text += line;
    }
    report["runs"].push_back(run);
  }
  emitReport(globals, report, text);
}

// facadelab-cli eval lattice --dataset DIR: window precision / recall / F1 at IoU >= 0.5 of
// the best lattice's windows against annotated window rectangles. Understands the CMP facade
// base layout (objects_px.csv: image,width,height,label_id,label_name,x_min,y_min,x_max,y_max;
// images in base/<image>.jpg; the images are rectified, so tau_theta = 0.1).
struct EvalArgs {
  std::string dataset;
  int limit = 0;
  double min_iou = 0.5;
  bool perspective = false;
  std::uint64_t seed = 1;
};

void runEvalLattice(const EvalArgs& a, const Globals& globals) {
  const std::filesystem::path dir(a.dataset);
  const std::filesystem::path csv = dir / "objects_px.csv";
  if (!std::filesystem::is_directory(dir))
    throw InputError(a.dataset, "the dataset folder does not exist");
  if (!std::filesystem::exists(csv))
    throw InputError(a.dataset, "not a known dataset layout: expected objects_px.csv (the CMP facade base "
                                "layout: image,width,height,label_id,label_name,x_min,y_min,x_max,y_max)");
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  std::map<std::string, std::vector<cv::Rect2d>> windows;
  std::vector<std::string> order;
  int lineNo = 1;
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string item;
    while (std::getline(ss, item, ',')) f.push_back(item);
    if (f.size() != 9)
      throw InputError(csv.string() + ":" + std::to_string(lineNo), "expected 9 comma-separated fields");
    if (!windows.count(f[0])) order.push_back(f[0]);
    auto& w = windows[f[0]];
    if (f[4] != "window") continue;
    try {
      const double x0 = std::stod(f[5]), y0 = std::stod(f[6]), x1 = std::stod(f[7]), y1 = std::stod(f[8]);
      if (x1 > x0 && y1 > y0) w.emplace_back(x0, y0, x1 - x0, y1 - y0);
    } catch (const std::exception&) {
      throw InputError(csv.string() + ":" + std::to_string(lineNo), "the box is not numeric");
    }
  }
  if (a.limit > 0 && static_cast<int>(order.size()) > a.limit) order.resize(static_cast<std::size_t>(a.limit));
  lattice::LatticeOptions o;
  o.mcmc.seed = a.seed;
  if (!a.perspective) o.rectangles.tau_theta = 0.1;  // §5.3.1: rectified images
  lattice::WindowScore total;
  double sumF1 = 0;
  int images = 0;
  nlohmann::json report;
  report["command"] = "eval lattice";
  report["dataset"] = std::filesystem::absolute(dir).string();
  report["min_iou"] = a.min_iou;
  report["images"] = nlohmann::json::array();
  std::string text = "image          truth  found   tp      P      R     F1    ms\n";
  for (const auto& name : order) {
    std::filesystem::path img = dir / "base" / (name + ".jpg");
    if (!std::filesystem::exists(img)) img = dir / (name + ".jpg");
    if (!std::filesystem::exists(img)) {
      std::fprintf(stderr, "eval: %s: no image, skipped\n", name.c_str());
      continue;
    }
    const cv::Mat image = io::loadImage(img.string());
    const auto t0 = std::chrono::steady_clock::now();
    const lattice::LatticeResult r = lattice::discoverLattice(image, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::array<cv::Point2d, 4>> quads;
    for (const auto& w : r.windows) quads.push_back(w.quad);
    const lattice::WindowScore s = lattice::scoreWindows(quads, windows[name], a.min_iou);
    total += s;
    sumF1 += s.f1();
    ++images;
    report["images"].push_back({{"image", name}, {"truth", s.truth}, {"found", s.predicted},
                                {"true_positives", s.true_positives}, {"precision", s.precision()},
                                {"recall", s.recall()}, {"f1", s.f1()}, {"ms", ms}});
    char buf[200];
    std::snprintf(buf, sizeof buf, "%-13s %6d %6d %4d  %5.2f  %5.2f  %5.2f  %5.0f\n", name.c_str(), s.truth,
                  s.predicted, s.true_positives, s.precision(), s.recall(), s.f1(), ms);
    text += buf;
  }
  if (images == 0) throw InputError(a.dataset, "no images found for the annotations in objects_px.csv");
  report["micro"] = {{"true_positives", total.true_positives}, {"found", total.predicted}, {"truth", total.truth},
                     {"precision", total.precision()}, {"recall", total.recall()}, {"f1", total.f1()}};
  report["mean_image_f1"] = sumF1 / images;
  char buf[200];
  std::snprintf(buf, sizeof buf, "all %d images: P %.3f R %.3f F1 %.3f (micro), mean per-image F1 %.3f\n", images,
                total.precision(), total.recall(), total.f1(), sumF1 / images);
  text += buf;
  emitReport(globals, report, text);
}

}  // namespace

void registerLatticeCommands(CLI::App& app, const Globals& globals) {
  {
    CLI::App* eval = nullptr;
    try {
      eval = app.get_subcommand("eval");
    } catch (const CLI::OptionNotFound&) {
      eval = app.add_subcommand("eval", "Evaluations against annotated datasets");
      eval->require_subcommand(1);
    }
    auto a = std::make_shared<EvalArgs>();
    auto* e = eval->add_subcommand(
        "lattice", "Window precision/recall/F1 (IoU >= 0.5) of lattice discovery against an annotated "
                   "facade dataset (CMP facade base layout: objects_px.csv + base/*.jpg)");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--min-iou", a->min_iou, "IoU for a match")->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_flag("--perspective", a->perspective, "Images are not rectified: tau_theta 0.3 instead of 0.1");
    e->add_option("--seed", a->seed, "MCMC seed")->capture_default_str();
    e->callback([a, &globals] { runEvalLattice(*a, globals); });
  }
  // bench lattice: attached to the bench command when it is registered (cli_main.cpp registers
  // bench before lattice).
  CLI::App* bench = nullptr;
  try {
    bench = app.get_subcommand("bench");
  } catch (const CLI::OptionNotFound&) {
  }
  if (bench) {
    auto sides = std::make_shared<std::vector<int>>(std::vector<int>{800, 1024});
    auto repeat = std::make_shared<int>(3);
    auto seed = std::make_shared<std::uint64_t>(9);
    auto* b = bench->add_subcommand(
        "lattice", "Time lattice discovery (tokens, graph/E_score, MCMC, re-solve after an edit) on "
                   "synthetic 5x7-window facades resized to --sides");
    b->add_option("--sides", *sides, "Larger image sides, px")->delimiter(',')->capture_default_str();
    b->add_option("--repeat", *repeat, "Repeats (min and median reported)")->check(CLI::Range(1, 50))->capture_default_str();
    b->add_option("--seed", *seed, "Facade seed")->capture_default_str();
    b->callback([sides, repeat, seed, &globals] { runBenchLattice(*sides, *repeat, *seed, globals); });
  }
  {
    auto image = std::make_shared<std::string>();
    auto out = std::make_shared<std::string>();
    auto* b = app.add_subcommand(
        "bricks",
        "Brick spectra (thesis §5.2): brick height h and half-width w from the periodograms of "
        "the column/row edge-strength functions, origin, per-row shifts. Writes bricks.json and "
        "overlay.png");
    b->add_option("IMAGE", *image, "Input image (a brick wall, ideally rectified)")->required()->check(CLI::ExistingFile);
    b->add_option("--out", *out, "Output directory (created if missing, written atomically)")->required();
    b->callback([image, out, &globals] { runBricks(*image, *out, globals); });
  }
  auto args = std::make_shared<LatticeArgs>();
  auto* cmd = app.add_subcommand(
      "lattice",
      "Discover window lattices (thesis ch. 5): tokens -> MRF -> MCMC grouping. Writes "
      "overlay.png and lattice.json (nodes, edges, lattices best first, windows of the best "
      "lattice, MCMC trace, timings)");
  cmd->add_option("IMAGE", args->image, "Input image")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->add_option("--tokenizer", args->tokenizer,
                  "rectangles (windows), dots (synthetic NRTs), mser, or ncc (correlation peaks of --patch)")
      ->capture_default_str()
      ->check(CLI::IsMember({"rectangles", "dots", "mser", "ncc"}));
  cmd->add_option("--patch", args->patch, "x,y,w,h: the texel the ncc tokenizer correlates (image pixels)")
      ->delimiter(',')
      ->expected(4);
  cmd->add_option("--rectify", args->rectify,
                  "Rectification before discovery: none, auto (two vanishing points from line "
                  "segments) or x1,y1,x2,y2,x3,y3,x4,y4 (TL, BL, BR, TR of a facade rectangle). "
                  "Rectified: tau_theta = 0.1; lattice.json stays in image coordinates with the "
                  "homography in \"rectification\"; rectified.png is written")
      ->capture_default_str();
  cmd->add_flag("--rectified", args->rectified,
                "The image is already rectified: interior-angle test tau_theta = 0.1 instead of 0.3");
  cmd->add_option("--iterations", args->options.mcmc.iterations, "MCMC iterations")->capture_default_str();
  cmd->add_option("--burn-in", args->options.mcmc.burn_in, "MCMC burn-in iterations")->capture_default_str();
  cmd->add_option("--seed", args->options.mcmc.seed, "Random seed: the same seed gives the same lattice")
      ->capture_default_str();
  cmd->add_option("--max-rectangles", args->options.rectangles.max_rectangles,
                  "Rectangle hypotheses kept (best mean boundary gradient)")
      ->capture_default_str();
  cmd->add_option("--constraints", args->constraints,
                  "JSON edits: pinned/forbidden edges, added/deleted nodes, edited quads, "
                  "initial_edges (warm start); see engine/lattice/lattice.h")
      ->check(CLI::ExistingFile);
  cmd->callback([args, &globals] { runLattice(*args, globals); });
}

}  // namespace fl::cli
