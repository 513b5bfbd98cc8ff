// facadelab-cli parse / segment (thesis ch. 6): window-interior split-grammar parsing (§6.2)
// and wall segmentation with the facade extent (§6.3), from an image and its window lattice.
// Windows come from lattice.json ("windows": [{"quad": [[x,y] TL, BL, BR, TR], ...}]) or, with
// --windows-from-truth, from a synth truth.json ("windows": [{"corners": [...]}]).
// Outputs go through a StagedDirectory: on error nothing is left behind.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "app/cli/cli_common.h"
#include "engine/core/atomic_file.h"
#include "engine/core/error.h"
#include "engine/grammar/parser.h"
#include "engine/io/image_io.h"

namespace fl::cli {

namespace {

std::vector<std::array<cv::Point2d, 4>> loadWindows(const std::string& path, bool fromTruth, const cv::Mat& image) {
  return readWindowQuads(path, fromTruth, image.size()).quads;  // < 2 windows: the engine says so
}

struct ParseArgs {
  std::string image, lattice, out, constraints;
  bool from_truth = false;
  grammar::ParseOptions options;
};

void runParse(ParseArgs& a, const Globals& globals) {
  a.options.Check();
  const cv::Mat image = io::loadImage(a.image);
  const auto quads = loadWindows(a.lattice, a.from_truth, image);
  grammar::ParseConstraints constraints;
  if (!a.constraints.empty()) constraints = grammar::ParseConstraints::fromJson(readJsonFile(a.constraints), a.constraints);
  grammar::ParseResult result;
  {
    CliJob job(globals, "parse");
    result = namingInputs({{"image", a.image}, {"lattice", a.lattice}, {"constraints", a.constraints}},
                          [&] { return grammar::parseWindows(image, quads, a.options, constraints, job.context()); });
    job.finish();
  }
  nlohmann::json j = grammar::toJson(result, quads);
  j["seed"] = a.options.seed;
  StagedDirectory out(a.out);
  atomicWriteFile(out.tempPath() / "grammar.json", j.dump(1));
  io::writeImage(out.tempPath() / "parse_overlay.png", grammar::drawParseOverlay(image, result, quads));
  out.commit();

  nlohmann::json report{{"command", "parse"},
                        {"image", std::filesystem::absolute(a.image).string()},
                        {"out", std::filesystem::absolute(a.out).string()},
                        {"windows", quads.size()},
                        {"partitions", a.options.partitions},
                        {"seed", a.options.seed},
                        {"rules", j["rules"]},
                        {"accepted", result.accepted},
                        {"iterations", result.iterations},
                        {"files", {{"grammar", "grammar.json"}, {"overlay", "parse_overlay.png"}}}};
  std::string text = "parse: " + std::to_string(quads.size()) + " windows, " + std::to_string(a.options.partitions) +
                     " partitions -> " + a.out;
  for (const auto& d : j["derivation"]) text += "\n  " + d.get<std::string>();
  emitReport(globals, report, text);
}

}  // namespace

void registerSemanticsCommands(CLI::App& app, const Globals& globals) {
  auto pa = std::make_shared<ParseArgs>();
  auto* parse = app.add_subcommand(
      "parse",
      "Parse window interiors with a split grammar (thesis §6.2): data-driven MCMC over all windows "
      "of the lattice. Writes grammar.json (rules with spreads, derivation, tree, per-window regions) "
      "and parse_overlay.png");
  parse->add_option("IMAGE", pa->image, "Input image (rectified or with window quads)")->required()->check(CLI::ExistingFile);
  parse->add_option("--lattice", pa->lattice, "lattice.json (its \"windows\"), or truth.json with --windows-from-truth")
      ->required()
      ->check(CLI::ExistingFile);
  parse->add_flag("--windows-from-truth", pa->from_truth, "Read window corners from a synth truth.json");
  parse->add_option("--partitions", pa->options.partitions, "p_w: number of leaf regions per window")->required();
  parse->add_option("--iterations", pa->options.iterations, "MCMC iterations")->capture_default_str();
  parse->add_option("--burn-in", pa->options.burn_in, "MCMC burn-in (not used for spreads)")->capture_default_str();
  parse->add_option("--seed", pa->options.seed, "Random seed: the same seed gives the same parse")->capture_default_str();
  parse->add_option("--constraints", pa->constraints,
                    "JSON: {\"fixed\": [{\"region\",\"op\",\"ratio\",\"thickness\"}], \"leaves\": [path...]}")
      ->check(CLI::ExistingFile);
  parse->add_option("--out", pa->out, "Output directory (created if missing, written atomically)")->required();
  parse->callback([pa, &globals] { runParse(*pa, globals); });
}

}  // namespace fl::cli
