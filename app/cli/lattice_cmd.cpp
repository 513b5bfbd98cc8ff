// facadelab-cli lattice IMAGE --out DIR: thesis ch. 5 — tokenize (rectangles, dots or MSER),
// build the lattice MRF, MCMC grouping, lattices ranked by edge alignment. Writes overlay.png
// and lattice.json (issue 4 schema) through a StagedDirectory: on error nothing is left behind.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "engine/lattice/lattice.h"

namespace fl::cli {

namespace {

struct LatticeArgs {
  std::string image;
  std::string out;
  std::string tokenizer = "rectangles";
  std::string constraints;
  std::string rectify = "none";
  bool rectified = false;
  lattice::LatticeOptions options;
};

void runLattice(LatticeArgs& args, const Globals& globals) {
  args.options.tokenizer = lattice::tokenizerFromString(args.tokenizer);
  if (args.rectify != "none")
    throw OptionError("--rectify", "automatic rectification is not implemented yet; use --rectify none");
  if (args.rectified) args.options.rectangles.tau_theta = 0.1;  // §5.3.1: rectified images
  args.options.Check();  // bad option values are usage errors (exit 2) before any work
  lattice::LatticeConstraints constraints;
  if (!args.constraints.empty()) constraints = lattice::LatticeConstraints::load(args.constraints);
  const cv::Mat image = io::loadImage(args.image);

  lattice::LatticeResult result;
  {
    CliJob job(globals, "lattice");
    try {
      result = lattice::discoverLattice(image, args.options, constraints, job.context());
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
  report["rectification"] = nullptr;
  report["mcmc"] = {{"iterations", result.mcmc.iterations},
                    {"accepted", result.mcmc.accepted},
                    {"acceptance_rate", result.mcmc.acceptanceRate()},
                    {"best_log_posterior", result.mcmc.best_log_posterior}};
  report["timings_ms"] = j["timings_ms"];
  if (!result.message.empty()) report["message"] = result.message;
  report["files"] = {{"overlay", "overlay.png"}, {"lattice", "lattice.json"}};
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

}  // namespace

void registerLatticeCommands(CLI::App& app, const Globals& globals) {
  auto args = std::make_shared<LatticeArgs>();
  auto* cmd = app.add_subcommand(
      "lattice",
      "Discover window lattices (thesis ch. 5): tokens -> MRF -> MCMC grouping. Writes "
      "overlay.png and lattice.json (nodes, edges, lattices best first, windows of the best "
      "lattice, MCMC trace, timings)");
  cmd->add_option("IMAGE", args->image, "Input image")->required()->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Output directory (created if missing, written atomically)")
      ->required();
  cmd->add_option("--tokenizer", args->tokenizer, "rectangles (windows), dots (synthetic NRTs) or mser")
      ->capture_default_str()
      ->check(CLI::IsMember({"rectangles", "dots", "mser"}));
  cmd->add_option("--rectify", args->rectify, "Rectification: none (auto is not implemented yet)")
      ->capture_default_str()
      ->check(CLI::IsMember({"none", "auto"}));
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
