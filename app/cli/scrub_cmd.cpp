// facadelab-cli complete / segment / scrub (thesis §6.1, §6.3, §6.4): lattice completion, wall
// segmentation with the facade extent, and foreground scrubbing, each from a (rectified) image
// and its window lattice. Windows come from lattice.json ("windows": [{"quad": [[x,y] TL, BL,
// BR, TR], ...}]) or, with --windows-from-truth, from a synth truth.json ("corners").
// A lattice.json "rectification" (a lattice found on a rectified view, §5.3.1) is honoured: the
// stages run in the rectified frame as `facade` does; masks, extents and windows are written in
// image pixels, the scrubbed texture (clean.png) and the completion overlay in the rectified frame.
// Each runs its stage(s) of the ch. 6 job (engine/pipeline/facade_job, as `facade` and the
// editor do), strictly: a stage that cannot run is the command's error.
// Outputs go through a StagedDirectory: on error nothing is left behind.
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/imgproc.hpp>

#include "app/cli/cli_common.h"
#include "app/cli/learned_models.h"
#include "app/cli/semantics_output.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/lattice/rectification_json.h"
#include "engine/pipeline/facade_job.h"
#include "engine/semantics/completion.h"
#include "engine/semantics/scrub.h"
#include "engine/semantics/wall.h"

namespace fl::cli {

namespace {

struct LatticeInput {
  nlohmann::json json;                // the file as read
  std::vector<cv::Rect2d> windows;    // boxes of the window quads
  std::vector<std::array<cv::Point2d, 4>> quads;
  std::optional<geometry::Rectification> rectification;  // lattice.json "rectification" (null: none)
};

LatticeInput loadLattice(const std::string& path, bool fromTruth, const cv::Mat& image) {
  WindowQuads wq = readWindowQuads(path, fromTruth, image.size(), 2);
  LatticeInput li{std::move(wq.json), {}, std::move(wq.quads), std::nullopt};
  for (const auto& q : li.quads) li.windows.push_back(semantics::boundingBox(q));
  if (!fromTruth) li.rectification = lattice::latticeRectification(li.json, path);
  return li;
}

// Engine errors name "image" / "lattice": report the files instead.
template <class F>
auto naming(const std::string& image, const std::string& lattice, F&& f) {
  return namingInputs({{"image", image}, {"lattice", lattice}}, std::forward<F>(f));
}

// One or two stages of the ch. 6 job on the given windows; strict: a stage that cannot run is
// the command's error (it is the command's one stage).
pipeline::FacadeJobResult runStages(const cv::Mat& image, const LatticeInput& li, pipeline::FacadeJobOptions o,
                                    const std::string& imagePath, const std::string& latticePath,
                                    const JobContext& ctx,
                                    std::shared_ptr<const semantics::WallEvidence> wallModel = nullptr) {
  o.discover = false;
  o.parse = false;
  o.strict = true;
  o.learned_wall = wallModel != nullptr;
  pipeline::FacadeJobInput in;
  in.image = image;
  in.windows = li.quads;
  in.rectification = li.rectification;
  in.wall_evidence = std::move(wallModel);
  return naming(imagePath, latticePath, [&] { return pipeline::runFacadeJob(in, o, ctx); });
}

struct CommonArgs {
  std::string image, lattice, out;
  bool from_truth = false;
};

// What segment, complete and scrub share: the image and its windows loaded, then the command's
// stage(s) of the ch. 6 job run under a progress line. `wallModel` (the learned wall prior of
// segment / complete) is loaded in the job, after the inputs.
struct StageRun {
  cv::Mat image;
  LatticeInput lattice;
  pipeline::FacadeJobResult result;
};

StageRun runOnWindows(const CommonArgs& a, const char* command, const pipeline::FacadeJobOptions& o,
                      const Globals& globals,
                      const std::function<std::shared_ptr<const semantics::WallEvidence>()>& wallModel = {}) {
  StageRun run;
  run.image = io::loadImage(a.image);
  run.lattice = loadLattice(a.lattice, a.from_truth, run.image);
  CliJob job(globals, command);
  run.result = runStages(run.image, run.lattice, o, a.image, a.lattice, job.context(),
                         wallModel ? wallModel() : nullptr);
  job.finish();
  return run;
}

void addCommon(CLI::App* cmd, CommonArgs& a) {
  cmd->add_option("IMAGE", a.image, "Input image (rectified facade)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--lattice", a.lattice, "lattice.json (its \"windows\"), or truth.json with --windows-from-truth")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_flag("--windows-from-truth", a.from_truth, "Read window corners from a synth truth.json");
  cmd->add_option("--out", a.out, "Output directory (created if missing, written atomically)")->required();
}

// ---- segment ---------------------------------------------------------------------------------

// The learned wall prior of segment / complete: --wall-model, else the shipped wall.onnx;
// --thesis-wall: §6.3's band-trained model alone.
struct WallPriorArgs {
  std::string wall_model;
  bool thesis_wall = false;
  std::shared_ptr<const semantics::WallEvidence> load() const { return loadWallModel(wall_model, thesis_wall); }
};

void addWallPrior(CLI::App* cmd, WallPriorArgs& a) {
  cmd->add_option("--wall-model", a.wall_model,
                  "Learned wall prior (wall.onnx of scripts/train_wall.py, or a train-wall forest); default: the "
                  "shipped resources/models/wall.onnx if present")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--thesis-wall", a.thesis_wall, "No learned wall prior: §6.3's band-trained wall model alone");
}

struct SegmentArgs : CommonArgs, WallPriorArgs {
  semantics::WallOptions options;
};

void runSegment(SegmentArgs& a, const Globals& globals) {
  a.options.Check();
  pipeline::FacadeJobOptions o;
  o.complete = o.scrub = false;
  o.wall = a.options;
  o.seed = a.options.seed;
  const StageRun run = runOnWindows(a, "segment", o, globals, [&a] { return a.load(); });
  const cv::Mat& image = run.image;
  const LatticeInput& li = run.lattice;
  const pipeline::FacadeJobResult& f = run.result;
  semantics::WallResult r = f.wall;
  // The files are in image pixels whatever the frame (the same when not rectified).
  r.mask = f.wall_mask;
  const cv::Rect frameExtent = f.wall.extent;
  r.extent = f.extent;
  const bool rectified = f.frame.rectified();
  const bool prior = r.used_prior;
  nlohmann::json extent = extentJson(r, image.size());
  if (rectified) extent["rectified"] = rectJson(frameExtent);
  const double wallFraction = extent["wall_fraction"].get<double>();
  StagedDirectory out(a.out);
  io::writeImage(out.tempPath() / "wall_mask.png", r.mask);
  atomicWriteFile(out.tempPath() / "extent.json", extent.dump(1));
  atomicWriteFile(out.tempPath() / "gmm.json", semantics::gmmJson(r).dump(1));
  io::writeImage(out.tempPath() / "wall_overlay.png", wallOverlay(image, r));
  out.commit();
  nlohmann::json report{{"command", "segment"},
                        {"image", std::filesystem::absolute(a.image).string()},
                        {"frame", rectified ? "rectified" : "image"},
                        {"wall_prior", prior ? "learned" : "none"},
                        {"out", std::filesystem::absolute(a.out).string()},
                        {"windows", li.windows.size()},
                        {"components", r.gmm.size()},
                        {"wall_component", r.wall_component},
                        {"wall_fraction", wallFraction},
                        {"extent", rectJson(r.extent)},
                        {"files", {{"mask", "wall_mask.png"}, {"extent", "extent.json"}, {"gmm", "gmm.json"},
                                   {"overlay", "wall_overlay.png"}}}};
  emitReport(globals, report,
             "segment: " + std::to_string(r.gmm.size()) + " colour components, wall " +
                 std::to_string(static_cast<int>(100 * wallFraction + 0.5)) + "% of the image, extent [" +
                 std::to_string(r.extent.x) + " " + std::to_string(r.extent.y) + " " + std::to_string(r.extent.width) +
                 " " + std::to_string(r.extent.height) + "] -> " + a.out);
}

// ---- complete --------------------------------------------------------------------------------

struct CompleteArgs : CommonArgs, WallPriorArgs {
  std::string mode = "adaptive";
  bool no_wall = false;
  semantics::CompletionOptions options;
  semantics::WallOptions wall;
};

void runComplete(CompleteArgs& a, const Globals& globals) {
  a.options.mode = semantics::completionModeFromString(a.mode);
  a.options.Check();
  pipeline::FacadeJobOptions o;
  o.segment = !a.no_wall;
  o.scrub = false;
  o.completion = a.options;
  o.wall = a.wall;
  o.seed = a.wall.seed;
  const StageRun run = runOnWindows(a, "complete", o, globals, [&a] {
    return a.no_wall ? nullptr : a.load();
  });
  const cv::Mat& image = run.image;
  const LatticeInput& li = run.lattice;
  const pipeline::FacadeJobResult& f = run.result;
  const semantics::CompletionResult& r = f.completion;
  const std::optional<cv::Rect2d> extent =
      f.have_wall ? std::optional<cv::Rect2d>(cv::Rect2d(f.extent)) : std::nullopt;
  // lattice.json: the input with "windows" replaced by the completed, row-major list.
  const nlohmann::json j =
      completedLatticeJson(a.from_truth ? nlohmann::json() : li.json, image.size(), f.all_windows, r, a.mode, extent);
  StagedDirectory out(a.out);
  atomicWriteFile(out.tempPath() / "lattice.json", j.dump(1));
  // The completion lives in the frame (rectified when the lattice was): drawn there.
  const std::optional<cv::Rect2d> frameExtent =
      f.have_wall ? std::optional<cv::Rect2d>(cv::Rect2d(f.wall.extent)) : std::nullopt;
  io::writeImage(out.tempPath() / "completion_overlay.png", semantics::drawCompletion(f.frame.image, r, frameExtent));
  out.commit();
  nlohmann::json report{{"command", "complete"},
                        {"image", std::filesystem::absolute(a.image).string()},
                        {"out", std::filesystem::absolute(a.out).string()},
                        {"windows", r.windows.size()},
                        {"discovered", li.windows.size()},
                        {"frame", f.frame.rectified() ? "rectified" : "image"},
                        {"inferred", r.inferred},
                        {"completion", j["completion"]},
                        {"files", {{"lattice", "lattice.json"}, {"overlay", "completion_overlay.png"}}}};
  emitReport(globals, report,
             "complete: " + std::to_string(li.windows.size()) + " discovered + " + std::to_string(r.inferred) +
                 " inferred windows (" + std::to_string(r.grid.rows) + "x" + std::to_string(r.grid.cols) + " grid) -> " +
                 a.out);
}

// ---- scrub -----------------------------------------------------------------------------------

struct ScrubArgs : CommonArgs {
  std::string method = "ppca";
  semantics::ScrubOptions options;
};

void runScrub(ScrubArgs& a, const Globals& globals) {
  a.options.method = semantics::scrubMethodFromString(a.method);
  a.options.Check();
  pipeline::FacadeJobOptions o;
  o.segment = o.complete = false;
  o.scrub_options = a.options;
  o.seed = a.options.seed;
  const StageRun run = runOnWindows(a, "scrub", o, globals);
  const semantics::ScrubResult& r = run.result.scrub;
  const bool rectified = run.result.frame.rectified();
  const nlohmann::json rep = scrubReportJson(r, a.options);
  StagedDirectory out(a.out);
  io::writeImage(out.tempPath() / "outliers.png", r.outliers);
  io::writeImage(out.tempPath() / "clean.png", r.clean);
  atomicWriteFile(out.tempPath() / "report.json", rep.dump(1));
  out.commit();
  nlohmann::json report = rep;
  report.erase("tile_rects");
  report["command"] = "scrub";
  report["frame"] = rectified ? "rectified" : "image";
  report["image"] = std::filesystem::absolute(a.image).string();
  report["out"] = std::filesystem::absolute(a.out).string();
  report["files"] = {{"clean", "clean.png"}, {"outliers", "outliers.png"}, {"report", "report.json"}};
  emitReport(globals, report,
             "scrub (" + a.method + "): " + std::to_string(r.grid.rects.size()) + " tiles, " +
                 std::to_string(static_cast<int>(100 * r.outlier_fraction + 0.5)) + "% outliers, " +
                 std::to_string(r.replaced_tiles) + " tiles replaced -> " + a.out);
}

}  // namespace

void registerSceneSemanticsCommands(CLI::App& app, const Globals& globals) {
  auto sa = std::make_shared<SegmentArgs>();
  auto* seg = app.add_subcommand(
      "segment",
      "Wall segmentation and facade extent (thesis §6.3): wall colour from a band around the windows, "
      "a BIC-chosen colour GMM of the image, the maximum-likelihood wall cluster, a cleaned mask. Writes "
      "wall_mask.png, extent.json, gmm.json, wall_overlay.png");
  addCommon(seg, *sa);
  addWallPrior(seg, *sa);
  seg->add_option("--max-components", sa->options.max_components, "Largest GMM tried (BIC picks the number)")
      ->capture_default_str();
  seg->add_option("--seed", sa->options.seed, "EM initialisation seed")->capture_default_str();
  seg->add_flag("!--no-ground-floor", sa->options.ground_floor,
                "Do not add a ground-floor band of another material to the wall");
  seg->callback([sa, &globals] { runSegment(*sa, globals); });

  auto ca = std::make_shared<CompleteArgs>();
  auto* comp = app.add_subcommand(
      "complete",
      "Lattice completion (thesis §6.1): the regular grid of the discovered windows (median sizes and "
      "t-vectors, most likely node as origin), missing windows inferred per floor inside the facade "
      "extent (wall segmentation). Writes lattice.json (inferred windows \"inferred\": true) and "
      "completion_overlay.png (discovered blue, inferred red)");
  addCommon(comp, *ca);
  addWallPrior(comp, *ca);
  comp->add_option("--mode", ca->mode, "adaptive (per floor, §6.1) or regular")->capture_default_str();
  comp->add_option("--extend", ca->options.extend, "Rows/columns beyond the discovered ones that may be inferred")
      ->capture_default_str();
  comp->add_flag("--no-wall", ca->no_wall, "No wall segmentation: the extent is the image, no wall test");
  comp->add_option("--seed", ca->wall.seed, "Wall segmentation EM seed")->capture_default_str();
  comp->callback([ca, &globals] { runComplete(*ca, globals); });

  auto xa = std::make_shared<ScrubArgs>();
  auto* scrub = app.add_subcommand(
      "scrub",
      "Foreground removal (thesis §6.4): lattice-aligned tiles, MAD outliers across tiles, filled by PPCA "
      "(EM over missing data; default), PCA, robust PCA or within-tile exemplar inpainting. Writes "
      "clean.png, outliers.png, report.json");
  addCommon(scrub, *xa);
  scrub->add_option("--method", xa->method, "ppca | pca | rpca | exemplar")->capture_default_str();
  scrub->add_option("--bases", xa->options.bases, "Subspace bases (PCA/PPCA/RPCA)")->capture_default_str();
  scrub->add_option("--mad-scale", xa->options.mad_scale, "Outlier threshold in MADs")->capture_default_str();
  scrub->add_option("--replace-fraction", xa->options.replace_fraction,
                    "Tiles with at least this outlier share are replaced / sampled whole")
      ->capture_default_str();
  scrub->add_option("--margin-tiles", xa->options.margin_tiles, "Tiles beyond the lattice's cells")
      ->capture_default_str();
  scrub->add_option("--seed", xa->options.seed, "Seed of de-novo samples / tile choices")->capture_default_str();
  scrub->callback([xa, &globals] { runScrub(*xa, globals); });
}

}  // namespace fl::cli
