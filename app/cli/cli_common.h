#pragma once
// Shared plumbing of facadelab-cli subcommands: global flags, a JobContext that draws a
// progress bar on a terminal (plain progress lines otherwise), JSON reports, exit codes.
#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "engine/core/job.h"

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

}  // namespace fl::cli
