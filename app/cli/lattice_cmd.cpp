// facadelab-cli lattice IMAGE --out DIR: thesis ch. 5 — tokenize (rectangles, dots or MSER),
// build the lattice MRF, MCMC grouping, lattices ranked by edge alignment. Writes overlay.png
// and lattice.json (engine/lattice toJson) through a StagedDirectory: on error nothing is left behind.
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <malloc.h>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/peak_memory.h"
#include "app/cli/command_groups.h"
#include "app/cli/learned_models.h"
#include "app/cli/eval_datasets.h"
#include "app/cli/eval_lattice.h"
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
  std::vector<int> like;  // x,y,w,h of one window: --tokenizer ncc --patch it, with the learned evidence
  bool rectified = false;
  std::string evidence = "auto";  // learned | none | auto (learned when the model is found)
  std::string model;              // window model path ("" = windowModelSearchPath)
  bool tokenizer_given = false;
  lattice::LatticeOptions options;
};

}  // namespace

// The window model for --evidence (window_evidence.h): null for "none", and, with a clear
// message on stderr, when the model cannot be found or read: the thesis's §5.3 path then runs.
std::shared_ptr<const lattice::WindowModel> resolveWindowModel(const std::string& evidence, const std::string& model,
                                                                std::string* note) {
  if (evidence == "none") return nullptr;
  std::filesystem::path path = model;
  if (path.empty()) {
    const auto found = lattice::findWindowModel();
    if (!found) {
      std::string where;
      for (const auto& p : lattice::windowModelSearchPath()) where += "\n  " + p.string();
      *note = "no window model found (looked for" + where +
              ")\nusing the thesis's evidence (--evidence none); give one with --model FILE.onnx";
      return nullptr;
    }
    path = *found;
  }
  try {
    return lattice::WindowModel::load(path);
  } catch (const InputError& e) {
    *note = e.where() + ": " + e.message() + "\nusing the thesis's evidence (--evidence none)";
    return nullptr;
  }
}

// The fold split of scripts/train_windows.py: <model dir>/windows_folds.csv (image,fold).
std::map<std::string, int> readFolds(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  if (!in) throw InputError(csv.string(), "cannot read the fold split (written by scripts/train_windows.py or train_wall.py)");
  std::map<std::string, int> folds;
  std::string line;
  std::getline(in, line);  // header
  int row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    const auto comma = line.find(',');
    try {
      if (comma == std::string::npos) throw std::invalid_argument(line);
      folds[line.substr(0, comma)] = std::stoi(line.substr(comma + 1));
    } catch (const std::exception&) {
      throw InputError(csv.string() + ":" + std::to_string(row), "expected image,fold; got '" + line + "'");
    }
  }
  return folds;
}

namespace {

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
  if (!args.like.empty()) {
    // "Find windows like this one" (§5.4 + the learned evidence, LatticeOptions::like_*).
    if (!args.patch.empty()) throw OptionError("--like", "give either --like or --patch, not both");
    if (args.tokenizer_given && args.tokenizer != "ncc")
      throw OptionError("--like", "finds windows like the given one with the ncc tokenizer; drop --tokenizer " +
                                      args.tokenizer);
    args.tokenizer = "ncc";
    args.tokenizer_given = true;
    args.patch = args.like;
  }
  args.options.tokenizer = lattice::tokenizerFromString(args.tokenizer);
  std::string evidenceNote;
  const auto modelT0 = std::chrono::steady_clock::now();
  args.options.window_model = resolveWindowModel(args.evidence, args.model, &evidenceNote);
  const double modelMs =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - modelT0).count();
  if (!evidenceNote.empty()) std::fprintf(stderr, "warning: %s\n", evidenceNote.c_str());
  // The learned evidence brings its own tokens unless a tokenizer was asked for (then it is
  // the unary term only); the learned tokenizer without a model falls back to rectangles.
  if (args.options.window_model && !args.tokenizer_given) args.options.tokenizer = lattice::TokenizerKind::Learned;
  if (!args.options.window_model && args.options.tokenizer == lattice::TokenizerKind::Learned)
    args.options.tokenizer = lattice::TokenizerKind::Rectangles;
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
        const geometry::Rectification rect =
            corners ? geometry::rectificationFromCorners(image.size(), *corners)
                    : geometry::estimateRectification(image, geometry::RectifyOptions{}, job.context().sub(0.0, 0.1));
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        result = lattice::discoverLatticeRectified(image, rect, args.options, constraints, job.context().sub(0.1, 1.0));
        result.timings_ms.rectify += ms;
      }
    } catch (const InputError& e) {
      // Name the file the user gave: "photo.png: the image is 8x8 pixels; ..."; a constraint the
      // solver refuses ("pinned", "nodes[2]") is prefixed with the constraints file.
      if (e.where() == "image") throw InputError(args.image, e.message());
      if (!args.constraints.empty() && e.where().rfind(args.constraints, 0) != 0)
        throw InputError(args.constraints + ": " + e.where(), e.message());
      throw;
    }
    job.finish();
  }
  nlohmann::json j = lattice::toJson(result);
  // "windows": the windows of every accepted lattice, ranked (best lattice first), each with
  // its lattice index (§5.5: a facade holds several lattices); "detections" is kept as before.
  j["windows"] = nlohmann::json::array();
  for (std::size_t i = 0; i < result.detections.size(); ++i) {
    const lattice::Window& w = result.detections[i];
    j["windows"].push_back({{"quad", j["detections"][i]["quad"]},
                            {"node", w.node >= 0 ? nlohmann::json(w.node) : nlohmann::json(nullptr)},
                            {"inferred", w.inferred},
                            {"row", w.row},
                            {"col", w.col},
                            {"lattice", w.lattice},
                            {"score", w.node >= 0 ? result.graph.tokens[static_cast<std::size_t>(w.node)].score : 0.0}});
  }
  j["evidence"] = {{"kind", args.options.window_model ? "learned" : "none"},
                   {"tokenizer", lattice::toString(args.options.tokenizer)},
                   {"model", args.options.window_model ? nlohmann::json(args.options.window_model->path().string())
                                                       : nlohmann::json(nullptr)},
                   {"model_load_ms", args.options.window_model ? modelMs : 0.0}};
  if (!evidenceNote.empty()) j["evidence"]["message"] = evidenceNote;
  if (result.detections.empty() && result.message.empty()) result.message = "no window found";
  if (result.detections.empty()) j["message"] = result.message;
  StagedDirectory out(args.out);
  io::writeImage(out.tempPath() / "overlay.png", lattice::drawOverlay(image, result));
  atomicWriteFile(out.tempPath() / "lattice.json", j.dump(1));
  if (result.rectification)
    io::writeImage(out.tempPath() / "rectified.png", geometry::warpRectified(image, *result.rectification));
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
  report["windows"] = result.detections.size();
  report["best_lattice_windows"] = result.windows.size();
  report["evidence"] = j["evidence"];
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
                "lattice (%s evidence): %d tokens, %zu edges, %zu lattices, %zu windows (best lattice %zu) -> %s "
                "(tokens %.0f ms, graph %.0f ms, MCMC %.0f ms, acceptance %.1f%%)",
                args.options.window_model ? "learned" : "thesis", result.tokens, result.edges.size(),
                result.lattices.size(), result.detections.size(), result.windows.size(),
                args.out.c_str(), result.timings_ms.tokens, result.timings_ms.graph,
                result.timings_ms.mcmc, 100.0 * result.mcmc.acceptanceRate());
  std::string text = buf;
  if (!result.message.empty()) text += "\n" + result.message;
  // Never refuse: an image without windows still gets its lattice.json (0 windows), exit 0.
  if (result.detections.empty()) std::fprintf(stderr, "warning: %s: %s\n", args.image.c_str(), result.message.c_str());
  emitReport(globals, report, text);
}

// facadelab-cli bricks IMAGE --out DIR [--mask WALL.png] (§5.2): bricks.json + overlay.png.
void runBricks(const std::string& imagePath, const std::string& outDir, const std::string& maskPath,
               const Globals& globals) {
  const cv::Mat image = io::loadImage(imagePath);
  cv::Mat mask;
  if (!maskPath.empty()) {
    mask = io::loadImage(maskPath);
    if (mask.channels() == 3) cv::cvtColor(mask, mask, cv::COLOR_BGR2GRAY);
    if (mask.size() != image.size())
      throw InputError(maskPath, "the wall mask is " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) +
                                     " pixels, the image " + std::to_string(image.cols) + "x" +
                                     std::to_string(image.rows));
  }
  lattice::BrickResult r;
  {
    CliJob job(globals, "bricks");
    r = namingInputs({{"image", imagePath}, {"wall mask", maskPath}}, [&] {
      return lattice::estimateBricks(image, mask, lattice::BrickOptions{}, job.context());
    });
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
  if (!maskPath.empty()) report["mask"] = std::filesystem::absolute(maskPath).string();
  report["files"] = {{"bricks", "bricks.json"}, {"overlay", "overlay.png"}};
  char buf[512];
  std::snprintf(buf, sizeof buf, "bricks: h %.2f px, brick width %.2f px (w %.2f), %zu rows%s -> %s", r.h, 2 * r.w, r.w,
                r.rows.size(), r.masked ? (", on " + std::to_string(r.wall_pixels) + " wall px").c_str() : "",
                outDir.c_str());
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
  std::string text = "size        tokens  stage          min ms   median ms\n";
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
      const std::clock_t c0 = std::clock();  // CPU time of all threads (the machine may be loaded)
      const lattice::LatticeResult res = lattice::discoverLattice(img, o);
      ms["total-cpu"].push_back(1000.0 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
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
      ms["re-solve-full"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
      // The editor's re-solve with the graph cached (LatticeSolver, built once per discovery):
      // a forbidden edge, then an edited quad and an added node on top.
      const lattice::LatticeSolver solver(res.graph, res.tokens, img, o);
      const auto t2 = std::chrono::steady_clock::now();
      const std::clock_t c2 = std::clock();
      solver.solve(c);
      ms["re-solve-cpu"].push_back(1000.0 * static_cast<double>(std::clock() - c2) / CLOCKS_PER_SEC);
      ms["re-solve"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t2).count());
      if (!res.windows.empty()) {
        const int w = res.windows.front().node;
        std::array<cv::Point2d, 4> q = res.graph.tokens[static_cast<std::size_t>(w)].quad;
        for (auto& p : q) p += cv::Point2d(2, 1);
        c.edited_quads.emplace_back(w, q);
        std::array<cv::Point2d, 4> a = res.windows.back().quad;
        for (auto& p : a) p += cv::Point2d(0, 0.5 * (a[1].y - a[0].y));
        c.added_nodes.push_back(a);
      }
      const auto t3 = std::chrono::steady_clock::now();
      const std::clock_t c3 = std::clock();
      const lattice::LatticeResult q = solver.solve(c);
      ms["re-solve-quad-cpu"].push_back(1000.0 * static_cast<double>(std::clock() - c3) / CLOCKS_PER_SEC);
      ms["re-solve-quad"].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t3).count());
      ms["re-solve-quad-graph"].push_back(q.timings_ms.graph);
    }
    nlohmann::json run = {{"width", img.cols}, {"height", img.rows}, {"tokens", tokens}};
    for (const char* stage : {"tokens", "graph", "mcmc", "total", "total-cpu", "re-solve-full", "re-solve", "re-solve-cpu",
                              "re-solve-quad", "re-solve-quad-graph", "re-solve-quad-cpu"}) {
      auto v = ms[stage];
      std::sort(v.begin(), v.end());
      const double mn = v.front(), med = v[v.size() / 2];
      run["ms"][stage] = {{"min", mn}, {"median", med}};
      char line[160];
      std::snprintf(line, sizeof line, "%4dx%-6d %6d  %-13s %8.1f  %10.1f\n", img.cols, img.rows, tokens, stage, mn, med);
      text += line;
    }
    report["runs"].push_back(run);
  }
  emitReport(globals, report, text);
}


// facadelab-cli bench lattice --dataset DIR: the whole `lattice` command (decode, discovery with
// the learned evidence, lattice.json and overlay encoded in memory) on real photos scaled to
// --side px on their long side (the 1024-px photo), and the window model's load time.
// Wall and CPU time and peak memory per photo; a table, never a timed test.
void runBenchLatticePhotos(const std::string& dataset, int limit, int side, const std::string& model,
                           const Globals& globals) {
  const std::filesystem::path dir(dataset);
  std::vector<std::filesystem::path> photos;
  if (isCmpFacadeBase(dir)) {
    for (const auto& a : readCmpFacadeBase(dir)) photos.push_back(a.image);
  } else if (isLabelMapSet(dir)) {
    for (const auto& a : listLabelMapSet(dir)) photos.push_back(a.image);
  } else {
    throw InputError(dataset, "neither a CMP facade base folder (objects_px.csv) nor images/ + labels/");
  }
  if (limit > 0 && static_cast<int>(photos.size()) > limit) photos.resize(static_cast<std::size_t>(limit));
  if (photos.empty()) throw InputError(dataset, "no photos");
  auto cpuMs = [] { return 1000.0 * static_cast<double>(std::clock()) / CLOCKS_PER_SEC; };
  std::string note;
  const auto l0 = std::chrono::steady_clock::now();
  const std::shared_ptr<const lattice::WindowModel> net = resolveWindowModel("learned", model, &note);
  const double loadMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - l0).count();
  if (!net) throw InputError("--model", note);
  nlohmann::json report;
  report["command"] = "bench lattice --dataset";
  report["dataset"] = dataset;
  report["side"] = side;
  report["model_load_ms"] = loadMs;
  report["photos"] = nlohmann::json::array();
  std::map<std::string, std::vector<double>> ms;
  std::vector<double> peaks;
  std::string text;
  char line[256];
  std::snprintf(line, sizeof line, "window model loaded in %.0f ms\n%-22s %9s %7s %9s %9s %9s %9s %9s %9s %8s %8s\n",
                loadMs, "photo", "size", "windows", "wall ms", "cpu ms", "evidence", "tokens", "graph", "mcmc",
                "peak MiB", "");
  text += line;
  for (const auto& path : photos) {
    resetPeakMemory();
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = cpuMs();
    cv::Mat img = io::loadImage(path);
    const double f = static_cast<double>(side) / std::max(img.cols, img.rows);
    cv::resize(img, img, cv::Size(), f, f, f < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
    lattice::LatticeOptions o;
    o.tokenizer = lattice::TokenizerKind::Learned;
    o.window_model = net;
    const lattice::LatticeResult r = lattice::discoverLattice(img, o);
    const std::string json = lattice::toJson(r).dump(2);
    std::vector<uchar> png;
    cv::imencode(".png", lattice::drawOverlay(img, r), png);
    const double wall = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double cpu = cpuMs() - c0;
    const double peak = peakMemoryMiB();
    ms["wall"].push_back(wall);
    ms["cpu"].push_back(cpu);
    ms["evidence"].push_back(r.timings_ms.evidence);
    ms["tokens"].push_back(r.timings_ms.tokens);
    ms["graph"].push_back(r.timings_ms.graph);
    ms["mcmc"].push_back(r.timings_ms.mcmc);
    peaks.push_back(peak);
    report["photos"].push_back({{"image", path.filename().string()}, {"width", img.cols}, {"height", img.rows},
                                {"windows", r.detections.size()}, {"wall_ms", wall}, {"cpu_ms", cpu},
                                {"evidence_ms", r.timings_ms.evidence}, {"tokens_ms", r.timings_ms.tokens},
                                {"graph_ms", r.timings_ms.graph}, {"mcmc_ms", r.timings_ms.mcmc},
                                {"peak_mib", peak}, {"json_bytes", json.size()}});
    const std::string size = std::to_string(img.cols) + "x" + std::to_string(img.rows);
    std::snprintf(line, sizeof line, "%-22s %9s %7zu %9.0f %9.0f %9.0f %9.0f %9.0f %9.0f %8.0f\n",
                  path.filename().string().c_str(), size.c_str(), r.detections.size(), wall, cpu,
                  r.timings_ms.evidence, r.timings_ms.tokens, r.timings_ms.graph, r.timings_ms.mcmc, peak);
    text += line;
  }
  auto stats = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    double sum = 0;
    for (double x : v) sum += x;
    return std::array<double, 3>{v[v.size() / 2], sum / static_cast<double>(v.size()), v.back()};
  };
  std::snprintf(line, sizeof line, "\n%zu photos at %d px, %d OpenCV threads: %-9s %9s %9s %9s\n", photos.size(), side,
                cv::getNumThreads(), "", "median", "mean", "max");
  text += line;
  for (const char* k : {"wall", "cpu", "evidence", "tokens", "graph", "mcmc"}) {
    const auto st = stats(ms[k]);
    report["summary"][k] = {{"median_ms", st[0]}, {"mean_ms", st[1]}, {"max_ms", st[2]}};
    std::snprintf(line, sizeof line, "  %-10s ms %9.0f %9.0f %9.0f\n", k, st[0], st[1], st[2]);
    text += line;
  }
  const auto pk = stats(peaks);
  report["summary"]["peak_mib"] = {{"median", pk[0]}, {"mean", pk[1]}, {"max", pk[2]}};
  std::snprintf(line, sizeof line, "  %-10s MiB %8.0f %9.0f %9.0f\n  model load %.0f ms\n", "peak", pk[0], pk[1], pk[2],
                loadMs);
  text += line;
  emitReport(globals, report, text);
}

}  // namespace

void registerLatticeCommands(CLI::App& app, const Globals& globals) {
  registerEvalLattice(app, globals);
  // bench lattice.
  CLI::App* bench = benchCommand(app);
  {
    auto sides = std::make_shared<std::vector<int>>(std::vector<int>{800, 1024});
    auto repeat = std::make_shared<int>(3);
    auto seed = std::make_shared<std::uint64_t>(9);
    auto* b = bench->add_subcommand(
        "lattice", "Time lattice discovery (tokens, graph/E_score, MCMC, re-solve after an edit) on "
                   "synthetic 5x7-window facades resized to --sides");
    b->add_option("--sides", *sides, "Larger image sides, px")->delimiter(',')->capture_default_str();
    b->add_option("--repeat", *repeat, "Repeats (min and median reported)")->check(CLI::Range(1, 50))->capture_default_str();
    b->add_option("--seed", *seed, "Facade seed")->capture_default_str();
    auto dataset = std::make_shared<std::string>();
    auto limit = std::make_shared<int>(0);
    auto side = std::make_shared<int>(1024);
    auto model = std::make_shared<std::string>();
    b->add_option("--dataset", *dataset,
                  "Real photos instead: a CMP facade base or images/+labels/ folder; the whole lattice command "
                  "(learned evidence) on each photo scaled to --side, with wall/CPU time and peak memory")
        ->check(CLI::ExistingDirectory);
    b->add_option("--limit", *limit, "--dataset: the first N photos (0 = all)")->check(CLI::Range(0, 100000));
    b->add_option("--side", *side, "--dataset: long side of the photos, px")->check(CLI::Range(64, 8192))->capture_default_str();
    b->add_option("--model", *model, "--dataset: window model (default: the installed windows.onnx)");
    b->callback([sides, repeat, seed, dataset, limit, side, model, &globals] {
      if (!dataset->empty())
        runBenchLatticePhotos(*dataset, *limit, *side, *model, globals);
      else
        runBenchLattice(*sides, *repeat, *seed, globals);
    });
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
    auto mask = std::make_shared<std::string>();
    b->add_option("--mask", *mask,
                  "Wall mask (PNG, white = wall, the image's size, e.g. segment's wall_mask.png): the spectra are "
                  "measured on the wall only, so windows, roof and ground floor do not take the period")
        ->check(CLI::ExistingFile);
    b->callback([image, out, mask, &globals] { runBricks(*image, *out, *mask, globals); });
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
  CLI::Option* tokOpt =
      cmd->add_option("--tokenizer", args->tokenizer,
                      "rectangles (windows, §5.3.1), dots (synthetic NRTs), mser, ncc (correlation peaks of --patch) "
                      "or learned (the window model's heatmap; the default with --evidence learned)")
          ->capture_default_str()
          ->check(CLI::IsMember({"rectangles", "dots", "mser", "ncc", "learned"}));
  cmd->add_option("--evidence", args->evidence,
                  "Window evidence: learned (a CNN's window heatmap gives the tokens and a per-node MRF unary), "
                  "none (the thesis's §5.3 rectangles), auto (learned when the model is found)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "learned", "none"}));
  cmd->add_option("--model", args->model,
                  "Window model (ONNX) for --evidence learned; default: $FACADELAB_WINDOW_MODEL, windows.onnx next "
                  "to the executable, share/facadelab/models, the source tree's resources/models");
  cmd->add_option("--patch", args->patch, "x,y,w,h: the texel the ncc tokenizer correlates (image pixels)")
      ->delimiter(',')
      ->expected(4);
  cmd->add_option("--like", args->like,
                  "x,y,w,h of one window (image pixels): find the windows like it — its NCC peaks (§5.4) and the "
                  "window model's hypotheses of its size, latticed with the learned unary (--tokenizer ncc --patch)")
      ->delimiter(',')
      ->expected(4);
  cmd->add_option("--bootstrap", args->options.bootstrap_rounds,
                  "Learned tokens: after the first lattice, NCC peaks of its best window join the tokens and it "
                  "is solved again, this many times (0 = off)")
      ->check(CLI::Range(0, 4))
      ->capture_default_str();
  cmd->add_option("--fine-scale", args->options.evidence.fine_scale,
                  "Learned evidence: on facades of small windows the net looks again at this times its scale "
                  "(1 = off)")
      ->check(CLI::Range(1.0, 4.0))
      ->capture_default_str();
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
  cmd->add_option("--edge-coverage", args->options.rectangles.coverage_threshold,
                  "Beyond §5.3.1: rank rectangles by mean boundary gradient x the share of their sides on an image "
                  "edge above this gradient (grey levels/px); 0 = off (the thesis's ranking)")
      ->capture_default_str();
  cmd->add_option("--constraints", args->constraints,
                  "JSON edits: pinned/forbidden edges, added/deleted nodes, edited quads, "
                  "initial_edges (warm start); see engine/lattice/lattice.h")
      ->check(CLI::ExistingFile);
  cmd->callback([args, tokOpt, &globals] {
    args->tokenizer_given = tokOpt->count() > 0;
    runLattice(*args, globals);
  });
}

}  // namespace fl::cli
