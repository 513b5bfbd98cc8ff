#pragma once
// Shared plumbing of facadelab-cli subcommands: global flags, a JobContext that draws a
// progress bar on a terminal (plain progress lines otherwise), JSON reports, exit codes.
#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <opencv2/core/types.hpp>

#include "app/cli/command_groups.h"  // evalCommand, for the eval modules
#include "engine/core/error.h"
#include "engine/core/job.h"
#include "engine/io/image_io.h"
#include "engine/mosaic/registration.h"

namespace fl::cli {

// Exit codes: 0 success, 1 bad input (error: ... on stderr), 2 bad usage.
inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 1;
inline constexpr int kExitUsage = 2;

struct Globals {
  bool json = false;   // --json: print a machine-readable report on stdout
  bool quiet = false;  // --quiet: no progress output
};

// A JobContext whose progress goes to stderr: a redrawn bar on a TTY, otherwise one line per
// stage change / 10% step. Ctrl-C requests a stop (the job ends cleanly, outputs untouched).
class CliJob {
 public:
  CliJob(const Globals& globals, std::string title);
  ~CliJob();
  const JobContext& context() const { return ctx_; }
  void finish();  // ends the progress line

 private:
  struct State;
  State* state_;
  JobContext ctx_;
};

// Prints `report` to stdout as JSON if --json, else the human summary `text` (if non-empty).
void emitReport(const Globals& globals, const nlohmann::json& report, const std::string& text);

// Registration functions, one per command family (each in its own file).
void registerSynthCommands(CLI::App& app, const Globals& globals);
void registerMosaicCommand(CLI::App& app, const Globals& globals);  // mosaic_cmd.cpp
void registerBenchCommand(CLI::App& app, const Globals& globals);   // bench_cmd.cpp
void registerBenchSuite(CLI::App& app, const Globals& globals);     // bench_suite.cpp: bench all
void registerAerialCommands(CLI::App& app, const Globals& globals); // aerial_cmd.cpp: plan, trace
void registerLatticeCommands(CLI::App& app, const Globals& globals); // lattice_cmd.cpp
void registerCleanCommand(CLI::App& app, const Globals& globals);    // clean_cmd.cpp
void registerSemanticsCommands(CLI::App& app, const Globals& globals); // semantics_cmd.cpp: parse
void registerModelCommands(CLI::App& app, const Globals& globals);   // model_cmd.cpp: export-model
void registerBenchModelCommand(CLI::App& app, const Globals& globals);  // bench_model_cmd.cpp
void registerSceneSemanticsCommands(CLI::App& app, const Globals& globals); // scrub_cmd.cpp: complete, segment, scrub
void registerFacadeCommand(CLI::App& app, const Globals& globals);  // facade_cmd.cpp: facade (ch. 6 in one go)
void registerSemanticsEval(CLI::App& app, const Globals& globals);  // eval_semantics_cmd.cpp: eval segment, eval complete (+ eval_scrub_cmd.cpp: eval scrub, train-wall)
void registerAerialEval(CLI::App& app, const Globals& globals);  // eval_aerial_cmd.cpp: eval gps, eval trace
void registerSequenceEval(CLI::App& app, const Globals& globals);   // eval_sequence_cmd.cpp: eval sequence


// ---- shared input plumbing (one copy for scrub_cmd / semantics_cmd, which each had their own) --

// The FRAMES of `mosaic` / `clean`: one folder (natural order) or video, or a list of images.
io::ImageSequence loadFrameArguments(const std::vector<std::string>& frames);

// The FRAMES positional and --out (an output directory), both required, of `mosaic` / `clean`.
void addFramesAndOutOptions(CLI::App* cmd, std::vector<std::string>& frames, std::string& out);

// Frames a job left out: [{"index": input index, "file": name, "reason": why}, ...].
nlohmann::json droppedFramesJson(const std::vector<mosaic::DroppedFrame>& dropped);

// --memory-budget GiB (0: half the machine's RAM) on a mosaic / clean command, into `bytes`.
void addMemoryBudgetOption(CLI::App* cmd, double& gib);
std::int64_t memoryBudgetBytes(double gib);

// The parsed JSON of `path`; InputError(path, "cannot be read" / "is not valid JSON: ...").
nlohmann::json readJsonFile(const std::string& path);

// Window quads of a lattice.json ("windows": [{"quad": [[x,y] TL, BL, BR, TR], ...}], optional
// "image": {"width", "height"}) or, with `from_truth`, of a synth truth.json ("corners",
// "image_size"). Refuses a file made for another image size, malformed corners (naming
// "path: windows[i].quad") and fewer than `min_windows` windows.
struct WindowQuads {
  nlohmann::json json;                              // the file as read
  std::vector<std::array<cv::Point2d, 4>> quads;    // in file order
};
WindowQuads readWindowQuads(const std::string& path, bool from_truth, cv::Size image_size,
                            std::size_t min_windows = 0);

// Runs f(); an engine InputError whose where() is a key of `names` ("image", "lattice", ...) is
// re-thrown naming the file instead, so the user reads "photo.png: ..." not "image: ...".
template <class F>
auto namingInputs(const std::map<std::string, std::string>& names, F&& f) {
  try {
    return f();
  } catch (const InputError& e) {
    const auto it = names.find(e.where());
    if (it != names.end() && !it->second.empty()) throw InputError(it->second, e.message());
    throw;
  }
}

}  // namespace fl::cli
