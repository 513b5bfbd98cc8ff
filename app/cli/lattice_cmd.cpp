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
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/command_groups.h"
#include "app/cli/learned_models.h"
#include "app/cli/eval_datasets.h"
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
        const geom::Rectification rect =
            corners ? geom::rectificationFromCorners(image.size(), *corners)
                    : geom::estimateRectification(image, geom::RectifyOptions{}, job.context().sub(0.0, 0.1));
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

// facadelab-cli eval lattice --dataset DIR: window precision / recall / F1 at IoU >= 0.5 of
// the lattices' windows against annotated windows. Dataset layouts understood:
//  - CMP facade base: objects_px.csv (image,width,height,label_id,label_name,x_min,y_min,x_max,
//    y_max) + base/<image>.jpg; window rectangles; rectified images (tau_theta = 0.1).
//  - Paris Art Deco: images/<name>.png + labels/<name>.png (grey class ids, 3 = window);
//    rectified; the windows are the connected components of class 3 (their bounding boxes).
//  - LabelMeFacade: images/<name>.jpg + labels/<name>.png (colour classes, window = RGB
//    0:0:128); perspective photos; the windows are the connected components of that colour
//    (visible window pixels only: weak ground truth).
// Besides P/R/F1 it measures where windows are lost: token recall (truth windows with a
// rectangle hypothesis at IoU >= min_iou) and node recall (... with a node of some lattice).
struct EvalArgs {
  std::string dataset;
  int limit = 0;
  double min_iou = 0.5;
  bool perspective = false;
  double tau_theta = 0.0;       // 0 = by dataset (0.1 rectified, 0.3 perspective)
  int work_side = 800;          // tokens on the image downscaled to this larger side (0 = off)
  std::string detections = "all";  // all lattices' windows, or the best lattice's
  std::string rectify = "none";
  std::string out;              // overlays (truth red, detections green) when set
  int max_rectangles = 700;
  std::vector<double> extra_scales;  // multi-scale rectangle hypotheses (RectangleTokenizerOptions)
  double nms_iou = 1.0;              // RectangleTokenizerOptions::nms_iou
  double surround = 0.0;             // RectangleTokenizerOptions::surround_contrast
  double coverage = lattice::RectangleTokenizerOptions{}.coverage_threshold;  // ... ::coverage_threshold
  double coverage_power = lattice::RectangleTokenizerOptions{}.coverage_power;
  double coverage_alignment = lattice::RectangleTokenizerOptions{}.coverage_alignment;
  double gamma = lattice::ModelOptions{}.gamma;                  // ModelOptions::gamma (5.2)
  double beta = lattice::ModelOptions{}.beta;                    // ModelOptions::beta (δ)
  double missing_delta = lattice::ModelOptions{}.missing_delta;  // ModelOptions::missing_delta
  double ext_max_gap = -1.0;         // RectangleTokenizerOptions::ext_max_gap
  double ext_side_support = lattice::RectangleTokenizerOptions{}.ext_side_support;  // ditto
  std::uint64_t seed = 1;
  bool diagnose = false;  // per image: where the truth's neighbour pairs are lost (diagnosePairs)
  std::string evidence = "none";  // learned | none (eval keeps the thesis's path unless asked)
  std::string model;              // window model ("" = windowModelSearchPath)
  int folds = 0;                  // > 0: k-fold by image with <model dir>/windows_fold<k>.onnx
  std::string tokenizer = "learned";  // with --evidence learned: learned, or rectangles + unary
  double unary_weight = lattice::WindowEvidenceOptions{}.unary_weight;
  double threshold = lattice::WindowEvidenceOptions{}.threshold;
  std::vector<double> extra_thresholds = lattice::WindowEvidenceOptions{}.extra_thresholds;
  int solve_side = lattice::LatticeOptions{}.learned_solve_side;
  int residual_rounds = lattice::LatticeOptions{}.residual_rounds;
  bool extent = false;  // the regressed boxes of a 3-channel (extent) model (WindowEvidenceOptions::use_extent)
  std::string extent_mode = "both";
  double attach_min_heat = lattice::LatticeOptions{}.attach_min_heat;
};

// --diagnose: the truth windows' neighbour pairs (the nearest annotated window to the right
// with overlapping rows, the nearest above with overlapping columns) followed through the
// grouping: both windows tokenized (a token at IoU >= min_iou), a token pair among the
// candidate edges (eq. 5.4, max_candidates per node), and linked in the MAP state; with the
// best such pair's log B and its XC share. Tells the tokens, the candidates and the posterior
// apart as the cause of a low node recall.
struct PairDiagnosis {
  int pairs = 0, tokenized = 0, candidate = 0, linked = 0;
  double sumLogB = 0, sumLogXc = 0, sumLogCol = 0, sumLogCr = 0, sumLogDh = 0;
  PairDiagnosis& operator+=(const PairDiagnosis& o) {
    pairs += o.pairs; tokenized += o.tokenized; candidate += o.candidate; linked += o.linked;
    sumLogB += o.sumLogB; sumLogXc += o.sumLogXc;
    sumLogCol += o.sumLogCol; sumLogCr += o.sumLogCr; sumLogDh += o.sumLogDh;
    return *this;
  }
};

// A quad matches an annotated box: IoU >= minIou (which needs the centre inside, for boxes
// nearly; tested first as the cheap reject).
bool onTruth(const std::array<cv::Point2d, 4>& q, const cv::Rect2d& r, double minIou) {
  if (!r.contains(0.25 * (q[0] + q[1] + q[2] + q[3]))) return false;
  const std::vector<cv::Point2d> rq{r.tl(), {r.x, r.y + r.height}, r.br(), {r.x + r.width, r.y}};
  return lattice::polygonIoU({q.begin(), q.end()}, rq) >= minIou;
}

PairDiagnosis diagnosePairs(const lattice::LatticeResult& r, const std::vector<cv::Rect2d>& truth, double minIou) {
  const auto& g = r.graph;
  std::vector<std::vector<int>> match(truth.size());
  for (std::size_t t = 0; t < truth.size(); ++t)
    for (int i = 0; i < g.size(); ++i)
      if (onTruth(g.tokens[static_cast<std::size_t>(i)].quad, truth[t], minIou)) match[t].push_back(i);
  const lattice::LatticeState& s = r.mcmc.best;
  PairDiagnosis d;
  for (std::size_t a = 0; a < truth.size(); ++a)
    for (int dir = 0; dir < 2; ++dir) {
      const cv::Rect2d& A = truth[a];
      int best = -1;
      double bestGap = 1e300;
      for (std::size_t b = 0; b < truth.size(); ++b) {
        if (b == a) continue;
        const cv::Rect2d& B = truth[b];
        double gap, overlap, extent;
        if (dir == 0) {
          gap = B.x - A.x;
          overlap = std::min(A.y + A.height, B.y + B.height) - std::max(A.y, B.y);
          extent = std::min(A.height, B.height);
        } else {
          gap = A.y - B.y;
          overlap = std::min(A.x + A.width, B.x + B.width) - std::max(A.x, B.x);
          extent = std::min(A.width, B.width);
        }
        if (gap <= 0.5 * (dir == 0 ? A.width : A.height) || overlap < 0.5 * extent) continue;
        if (gap < bestGap) { bestGap = gap; best = static_cast<int>(b); }
      }
      if (best < 0) continue;
      ++d.pairs;
      const auto& ma = match[a];
      const auto& mb = match[static_cast<std::size_t>(best)];
      if (ma.empty() || mb.empty()) continue;
      ++d.tokenized;
      const auto D = static_cast<lattice::Dir>(dir);
      double bestLogB = -1e300, xcOfBest = 0, colOfBest = 0, crOfBest = 0, dhOfBest = 0;
      bool cand = false, link = false;
      for (int i : ma)
        for (int j : mb) {
          link = link || (s.size() == g.size() && s.link(i, D) == j);
          if (const lattice::Candidate* c = g.findCandidate(i, j, D)) {
            cand = true;
            if (c->logB > bestLogB) {
              bestLogB = c->logB;
              const double noXc = lattice::pairTerm(g.tokens[static_cast<std::size_t>(i)], g.tokens[static_cast<std::size_t>(j)], D,
                                                    g.kind, g.options, nullptr, nullptr);
              xcOfBest = c->logB - std::log(std::max(noXc, 1e-300));
              // Each factor's share: B without XC over B without XC and without that factor.
              auto without = [&](auto&& edit) {
                lattice::ModelOptions o = g.options;
                o.min_pair_term = 0;
                edit(o);
                const double v = lattice::pairTerm(g.tokens[static_cast<std::size_t>(i)], g.tokens[static_cast<std::size_t>(j)],
                                                   D, g.kind, o, nullptr, nullptr);
                return std::log(std::max(noXc, 1e-300)) - std::log(std::max(v, 1e-300));
              };
              colOfBest = without([](lattice::ModelOptions& o) { o.sigma_col = 1e12; });
              crOfBest = without([](lattice::ModelOptions& o) { o.sigma_cr = 1e12; });
              dhOfBest = without([](lattice::ModelOptions& o) { o.beta = 1e-12; });
            }
          }
        }
      if (cand) {
        ++d.candidate;
        d.sumLogB += bestLogB;
        d.sumLogXc += xcOfBest;
        d.sumLogCol += colOfBest;
        d.sumLogCr += crOfBest;
        d.sumLogDh += dhOfBest;
      }
      if (link) ++d.linked;
    }
  return d;
}

void runEvalLattice(const EvalArgs& a, const Globals& globals) {
  const std::filesystem::path dir(a.dataset);
  if (!std::filesystem::is_directory(dir))
    throw InputError(a.dataset, "the dataset folder does not exist");
  std::vector<AnnotatedImage> set;
  std::string layout;
  bool rectified = true;
  if (isCmpFacadeBase(dir)) {
    layout = "cmp";
    set = readCmpFacadeBase(dir);
  } else if (isLabelMapSet(dir)) {
    // Paris Art Deco labels are grey class ids (3 = window); LabelMeFacade's are colours.
    bool grey = false;
    for (const auto& e : std::filesystem::directory_iterator(dir / "labels")) {
      if (e.path().extension() != ".png") continue;
      const cv::Mat raw = io::loadImageRaw(e.path());
      grey = raw.channels() == 1;
      break;
    }
    layout = grey ? "paris_artdeco" : "labelmefacade";
    rectified = grey;
    set = listLabelMapSet(dir);
    const cv::Vec3b windowColour = grey ? cv::Vec3b(3, 3, 3) : cv::Vec3b(128, 0, 0);
    for (auto& s : set) {
      const cv::Mat lab = io::loadImage(s.labels);
      // Components below 0.01% of the image (a few stray pixels) are not windows.
      s.windows = colourComponents(lab, windowColour, 0, std::max(20.0, static_cast<double>(lab.total() / 10000)));
    }
  } else {
    throw InputError(a.dataset, "not a known dataset layout: expected objects_px.csv (CMP facade base) or "
                                "images/ + labels/ (Paris Art Deco, LabelMeFacade)");
  }
  if (a.limit > 0 && static_cast<int>(set.size()) > a.limit) set.resize(static_cast<std::size_t>(a.limit));
  if (a.perspective) rectified = false;
  if (a.detections != "all" && a.detections != "best")
    throw OptionError("--detections", "must be all or best");
  if (a.rectify != "none" && a.rectify != "auto") throw OptionError("--rectify", "must be none or auto");
  lattice::LatticeOptions o;
  o.mcmc.seed = a.seed;
  // §5.3.1: tau_theta = 0.1 on rectified images, 0.3 under perspective.
  o.rectangles.tau_theta = a.tau_theta > 0 ? a.tau_theta : (rectified ? 0.1 : 0.3);
  if (a.work_side > 0) o.max_image_side = std::max(o.min_image_side, a.work_side);
  o.rectangles.max_rectangles = a.max_rectangles;
  o.rectangles.extra_scales = a.extra_scales;
  o.rectangles.nms_iou = a.nms_iou;
  o.rectangles.surround_contrast = a.surround;
  o.rectangles.coverage_threshold = a.coverage;
  o.rectangles.coverage_power = a.coverage_power;
  o.rectangles.coverage_alignment = a.coverage_alignment;
  o.model.gamma = a.gamma;
  o.model.beta = a.beta;
  o.model.missing_delta = a.missing_delta;
  o.rectangles.ext_max_gap = a.ext_max_gap;
  o.rectangles.ext_side_support = a.ext_side_support;
  o.evidence.unary_weight = a.unary_weight;
  o.evidence.threshold = a.threshold;
  o.evidence.extra_thresholds = a.extra_thresholds;
  o.learned_solve_side = a.solve_side;
  o.residual_rounds = a.residual_rounds;
  o.attach_min_heat = a.attach_min_heat;
  o.evidence.use_extent = a.extent;
  o.evidence.extent_mode = a.extent_mode == "extent" ? lattice::WindowEvidenceOptions::ExtentMode::Extent
                                                     : lattice::WindowEvidenceOptions::ExtentMode::Both;
  // Learned evidence: one model, or with --folds K the model of each image's held-out fold
  // (scripts/train_windows.py wrote the split; an image is only scored by a model that never
  // saw it).
  std::vector<std::shared_ptr<const lattice::WindowModel>> models;
  std::map<std::string, int> foldOf;
  double loadMs = 0;
  if (a.evidence == "learned") {
    std::filesystem::path path = a.model;
    if (path.empty()) {
      const auto found = lattice::findWindowModel();
      if (!found) throw InputError("--model", "no window model found; give one with --model FILE.onnx");
      path = *found;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (a.folds > 0) {
      const std::filesystem::path mdir = std::filesystem::is_directory(path) ? path : path.parent_path();
      foldOf = readFolds(mdir / "windows_folds.csv");
      for (int k = 0; k < a.folds; ++k)
        models.push_back(lattice::WindowModel::load(mdir / ("windows_fold" + std::to_string(k) + ".onnx")));
    } else {
      models.push_back(lattice::WindowModel::load(path));
      if (layout == "cmp")
        std::fprintf(stderr, "warning: scoring CMP images with one model; use --folds K for numbers on images "
                             "the model was not trained on\n");
    }
    loadMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
             static_cast<double>(models.size());
    o.tokenizer = lattice::tokenizerFromString(a.tokenizer);
  }
  o.window_model = models.empty() ? nullptr : models.front();
  o.Check();
  if (!a.out.empty()) std::filesystem::create_directories(a.out);
  lattice::WindowScore total;
  double sumF1 = 0, sumTokR = 0, sumNodeR = 0, sumMs = 0;
  int images = 0, truthAll = 0, tokHit = 0, nodeHit = 0, rectifyFailed = 0;
  PairDiagnosis pairsAll;
  nlohmann::json report;
  report["command"] = "eval lattice";
  report["dataset"] = std::filesystem::absolute(dir).string();
  report["layout"] = layout;
  report["min_iou"] = a.min_iou;
  report["tau_theta"] = o.rectangles.tau_theta;
  report["work_side"] = a.work_side;
  report["detections"] = a.detections;
  report["rectify"] = a.rectify;
  report["evidence"] = a.evidence;
  report["folds"] = a.folds;
  if (!models.empty()) {
    report["model"] = models.front()->path().string();
    report["model_load_ms"] = loadMs;
    report["tokenizer"] = lattice::toString(o.tokenizer);
    report["unary_weight"] = o.evidence.unary_weight;
  }
  lattice::WindowScore detector;  // the learned tokens at the threshold alone, no lattice
  int detectorImages = 0;         // images it was measured on (not the rectified ones)
  report["images"] = nlohmann::json::array();
  std::string text = "image            truth  tokR  nodeR  found   tp      P      R     F1    ms\n";
  auto hits = [&](const std::vector<std::array<cv::Point2d, 4>>& quads, const std::vector<cv::Rect2d>& truth) {
    int h = 0;
    for (const auto& r : truth)
      for (const auto& q : quads)
        if (onTruth(q, r, a.min_iou)) {
          ++h;
          break;
        }
    return h;
  };
  for (const auto& item : set) {
    if (a.folds > 0) {
      const auto f = foldOf.find(item.name);
      if (f == foldOf.end() || f->second < 0 || f->second >= a.folds)
        throw InputError(item.name, "not in the fold split of --folds " + std::to_string(a.folds) +
                                        " (windows_folds.csv): the model may have been trained on it");
      o.window_model = models[static_cast<std::size_t>(f->second)];
    }
    const cv::Mat image = io::loadImage(item.image.string());
    const auto t0 = std::chrono::steady_clock::now();
    lattice::LatticeResult r;
    bool warped = false;
    if (a.rectify == "auto") {
      // An image without a usable rectification (the vanishing line crosses it, one family of
      // lines) is evaluated unrectified and counted.
      try {
        const geom::Rectification rect = geom::estimateRectification(image, geom::RectifyOptions{});
        r = lattice::discoverLatticeRectified(image, rect, o);
        warped = true;
      } catch (const InputError& e) {
        std::fprintf(stderr, "eval: %s: no rectification (%s): evaluated unrectified\n", item.name.c_str(),
                     e.message().c_str());
        ++rectifyFailed;
      }
    }
    if (!warped) r = lattice::discoverLattice(image, o);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::array<cv::Point2d, 4>> quads, tokens, nodes;
    for (const auto& w : a.detections == "all" ? r.detections : r.windows) quads.push_back(w.quad);
    for (int i = 0; i < r.tokens; ++i) tokens.push_back(r.graph.tokens[static_cast<std::size_t>(i)].quad);
    for (const auto& l : r.lattices)
      for (int v : l.nodes) nodes.push_back(r.graph.tokens[static_cast<std::size_t>(v)].quad);
    const lattice::WindowScore s = lattice::scoreWindows(quads, item.windows, a.min_iou);
    if (r.heatmap) {
      lattice::WindowEvidenceOptions eo = o.evidence;
      eo.extra_thresholds.clear();
      std::vector<std::array<cv::Point2d, 4>> dq;
      for (const auto& t : lattice::windowTokens(*r.heatmap, eo)) dq.push_back(t.quad);
      detector += lattice::scoreWindows(dq, item.windows, a.min_iou);
      ++detectorImages;
    }
    const int th = hits(tokens, item.windows), nh = hits(nodes, item.windows);
    const int nt = static_cast<int>(item.windows.size());
    total += s;
    sumF1 += s.f1();
    sumMs += ms;
    truthAll += nt;
    tokHit += th;
    nodeHit += nh;
    const double tokR = nt ? double(th) / nt : 0.0, nodeR = nt ? double(nh) / nt : 0.0;
    sumTokR += tokR;
    sumNodeR += nodeR;
    ++images;
    report["images"].push_back({{"image", item.name}, {"width", image.cols}, {"height", image.rows},
                                {"truth", s.truth}, {"token_recall", tokR}, {"node_recall", nodeR},
                                {"tokens", r.tokens}, {"lattices", r.lattices.size()}, {"found", s.predicted},
                                {"true_positives", s.true_positives}, {"precision", s.precision()},
                                {"recall", s.recall()}, {"f1", s.f1()}, {"ms", ms}});
    char buf[220];
    std::snprintf(buf, sizeof buf, "%-15s %6d  %4.2f   %4.2f %6d %4d  %5.2f  %5.2f  %5.2f  %5.0f\n", item.name.c_str(),
                  s.truth, tokR, nodeR, s.predicted, s.true_positives, s.precision(), s.recall(), s.f1(), ms);
    text += buf;
    if (a.diagnose) {
      const PairDiagnosis pd = diagnosePairs(r, item.windows, a.min_iou);
      pairsAll += pd;
      std::snprintf(buf, sizeof buf, "  pairs %d: tokenized %d, candidate %d, linked %d; mean log B %.2f (XC %.2f)\n",
                    pd.pairs, pd.tokenized, pd.candidate, pd.linked, pd.candidate ? pd.sumLogB / pd.candidate : 0.0,
                    pd.candidate ? pd.sumLogXc / pd.candidate : 0.0);
      text += buf;
    }
    if (!a.out.empty()) {
      cv::Mat ov = image.clone();
      for (const auto& t : item.windows) cv::rectangle(ov, t, cv::Scalar(0, 0, 255), 2);
      for (const auto& q : quads) {
        std::vector<cv::Point> p;
        for (const auto& c : q) p.emplace_back(cvRound(c.x), cvRound(c.y));
        cv::polylines(ov, p, true, cv::Scalar(0, 255, 0), 2);
      }
      io::writeImage(std::filesystem::path(a.out) / (item.name + ".png"), ov);
    }
  }
  if (images == 0) throw InputError(a.dataset, "no annotated images found");
  report["micro"] = {{"true_positives", total.true_positives}, {"found", total.predicted}, {"truth", total.truth},
                     {"precision", total.precision()}, {"recall", total.recall()}, {"f1", total.f1()},
                     {"token_recall", truthAll ? double(tokHit) / truthAll : 0.0},
                     {"node_recall", truthAll ? double(nodeHit) / truthAll : 0.0}};
  report["mean_image_f1"] = sumF1 / images;
  report["mean_ms"] = sumMs / images;
  report["rectification_failed"] = rectifyFailed;
  if (detector.truth > 0)
    report["detector"] = {{"images", detectorImages}, {"true_positives", detector.true_positives}, {"found", detector.predicted},
                          {"precision", detector.precision()}, {"recall", detector.recall()}, {"f1", detector.f1()}};
  char buf[300];
  std::snprintf(buf, sizeof buf,
                "all %d images (%s, tau %.2f, work side %d, %s lattices, rectify %s): P %.3f R %.3f F1 %.3f "
                "(micro), mean per-image F1 %.3f; token recall %.3f, node recall %.3f; %.0f ms/image\n",
                images, layout.c_str(), o.rectangles.tau_theta, a.work_side, a.detections.c_str(), a.rectify.c_str(),
                total.precision(), total.recall(), total.f1(), sumF1 / images,
                truthAll ? double(tokHit) / truthAll : 0.0, truthAll ? double(nodeHit) / truthAll : 0.0,
                sumMs / images);
  text += buf;
  if (!models.empty()) {
    std::snprintf(buf, sizeof buf,
                  "learned evidence (%s, %d fold%s, model load %.0f ms): detector alone (heat > %.2f, no lattice, "
                  "%d unrectified images) P %.3f R %.3f F1 %.3f\n",
                  lattice::toString(o.tokenizer).c_str(), std::max(1, a.folds), a.folds > 1 ? "s" : "", loadMs,
                  o.evidence.threshold, detectorImages, detector.precision(), detector.recall(), detector.f1());
    text += buf;
  }
  if (a.diagnose) {
    std::snprintf(buf, sizeof buf,
                  "truth neighbour pairs %d: both tokenized %d, a candidate edge %d, linked in the MAP %d; "
                  "mean log B of the candidates %.2f (of it XC %.2f, COL %.2f, CR %.2f, DH %.2f)\n",
                  pairsAll.pairs, pairsAll.tokenized, pairsAll.candidate, pairsAll.linked,
                  pairsAll.candidate ? pairsAll.sumLogB / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogXc / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogCol / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogCr / pairsAll.candidate : 0.0,
                  pairsAll.candidate ? pairsAll.sumLogDh / pairsAll.candidate : 0.0);
    text += buf;
    report["pairs"] = {{"pairs", pairsAll.pairs}, {"tokenized", pairsAll.tokenized},
                       {"candidate", pairsAll.candidate}, {"linked", pairsAll.linked}};
  }
  emitReport(globals, report, text);
}

}  // namespace

void registerLatticeCommands(CLI::App& app, const Globals& globals) {
  {
    CLI::App* eval = evalCommand(app);
    auto a = std::make_shared<EvalArgs>();
    auto* e = eval->add_subcommand(
        "lattice", "Window precision/recall/F1 (IoU >= 0.5) of lattice discovery against an annotated "
                   "facade dataset (CMP facade base, Paris Art Deco or LabelMeFacade layout), with "
                   "token and lattice-node recall");
    e->add_option("--dataset", a->dataset, "Dataset folder")->required();
    e->add_option("--limit", a->limit, "Evaluate only the first N images (0 = all)")->capture_default_str();
    e->add_option("--min-iou", a->min_iou, "IoU for a match")->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_flag("--perspective", a->perspective, "Images are not rectified: tau_theta 0.3 instead of 0.1");
    e->add_option("--tau-theta", a->tau_theta, "Interior-angle threshold (0 = 0.1 rectified, 0.3 perspective)")
        ->check(CLI::Range(0.0, 0.99))->capture_default_str();
    e->add_option("--work-side", a->work_side, "Tokenize at this larger image side, px (0 = full size)")
        ->check(CLI::Range(0, 8192))->capture_default_str();
    e->add_option("--detections", a->detections, "all: the windows of every lattice; best: the best lattice's")
        ->check(CLI::IsMember({"all", "best"}))->capture_default_str();
    e->add_option("--rectify", a->rectify, "none or auto (vanishing-point rectification first)")
        ->check(CLI::IsMember({"none", "auto"}))->capture_default_str();
    e->add_option("--out", a->out, "Write overlays here (truth red, detections green)");
    e->add_option("--extra-scales", a->extra_scales,
                  "Also make rectangle hypotheses on the image downscaled by these factors (e.g. 0.5)");
    e->add_option("--nms-iou", a->nms_iou, "Drop rectangle hypotheses overlapping a better one above this IoU (1 = off)")
        ->check(CLI::Range(0.05, 1.0))->capture_default_str();
    e->add_option("--surround", a->surround,
                  "Exponent of the boundary-vs-surround contrast in the rectangle ranking (0 = mean boundary gradient)")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--coverage", a->coverage,
                  "Edge-coverage threshold of the rectangle ranking, grey levels/px (0 = mean boundary gradient only)")
        ->check(CLI::Range(0.0, 254.0))->capture_default_str();
    e->add_option("--coverage-power", a->coverage_power, "Exponent of the edge coverage in the rectangle ranking")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--coverage-alignment", a->coverage_alignment, "Exponent of the edge coverage in Token::alignment")
        ->check(CLI::Range(0.0, 8.0))->capture_default_str();
    e->add_option("--gamma", a->gamma, "MRF degree term gamma (thesis eq. 5.2)")->capture_default_str();
    e->add_option("--beta", a->beta, "MRF beta of delta(t1, t2) (thesis 5.3.2; ours is per unit vector length)")
        ->capture_default_str();
    e->add_option("--missing-delta", a->missing_delta, "MRF delta of a missing neighbour vector (thesis 5.3.2)")
        ->capture_default_str();
    e->add_option("--ext-max-gap", a->ext_max_gap,
                  "Extended-side hypotheses only for segments within this many lengths of each other (< 0 = all)")
        ->capture_default_str();
    e->add_option("--ext-side-support", a->ext_side_support,
                  "Extended-side hypotheses only where perpendicular segments cover this fraction of a side (0 = all)")
        ->check(CLI::Range(0.0, 1.0))->capture_default_str();
    e->add_option("--max-rectangles", a->max_rectangles, "Rectangle hypotheses kept (best mean boundary gradient)")
        ->check(CLI::Range(1, 100000))->capture_default_str();
    e->add_option("--seed", a->seed, "MCMC seed")->capture_default_str();
    e->add_option("--evidence", a->evidence, "Window evidence: none (the thesis's §5.3) or learned (window model)")
        ->check(CLI::IsMember({"none", "learned"}))->capture_default_str();
    e->add_option("--model", a->model, "Window model (ONNX); with --folds, the folder of windows_fold<k>.onnx and "
                                       "windows_folds.csv (or any file in it)");
    e->add_option("--folds", a->folds, "k-fold by image: image i is scored by windows_fold<f(i)>.onnx, the model "
                                       "trained without its fold (windows_folds.csv); implies --evidence learned")
        ->check(CLI::Range(0, 100))->capture_default_str();
    e->add_option("--tokenizer", a->tokenizer, "With learned evidence: learned tokens, or rectangles (+ the unary)")
        ->check(CLI::IsMember({"learned", "rectangles"}))->capture_default_str();
    e->add_option("--unary-weight", a->unary_weight, "Weight of the learned per-node MRF unary (0 = off)")
        ->check(CLI::Range(0.0, 100.0))->capture_default_str();
    e->add_option("--heat-threshold", a->threshold, "Heat threshold of the learned window hypotheses")
        ->check(CLI::Range(0.01, 0.99))->capture_default_str();
    e->add_option("--extra-thresholds", a->extra_thresholds, "Further heat thresholds for hypotheses (split merges)")
        ->delimiter(',');
    e->add_option("--solve-side", a->solve_side, "Long side of the learned evidence's working image, px")
        ->check(CLI::Range(64, 4096))->capture_default_str();
    e->add_option("--residual-rounds", a->residual_rounds,
                  "Re-solve the tokens no lattice explains this many times for further lattices (learned)")
        ->check(CLI::Range(0, 8))->capture_default_str();
    e->add_option("--attach-min-heat", a->attach_min_heat,
                  "Unlinked tokens this hot on a lattice's row or column join it (learned; 1 = off)")
        ->check(CLI::Range(0.01, 1.0))->capture_default_str();
    e->add_flag("--extent", a->extent, "Use a model's extent channels (regressed boxes) instead of grown heat components");
    e->add_option("--extent-mode", a->extent_mode, "With an extent model: the regressed box only, or both boxes")
        ->check(CLI::IsMember({"extent", "both"}))->capture_default_str();
    e->add_flag("--diagnose", a->diagnose,
                "Follow the truth's neighbour pairs through tokens, candidate edges and the MAP state");
    e->callback([a, &globals] {
      if (a->folds > 0) a->evidence = "learned";
      runEvalLattice(*a, globals);
    });
  }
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
