#pragma once
// Subcommand groups more than one command module adds to (`bench mosaic`, `bench lattice`,
// `bench all`, `eval lattice`, …): got or created by whichever module registers first, so
// cli_main.cpp's table of modules may list them in any order.
#include <CLI/CLI.hpp>

namespace fl::cli {

// The group `name` of `app` (one subcommand of it is required), created with `description` by
// the first module that asks.
inline CLI::App* commandGroup(CLI::App& app, const char* name, const char* description) {
  try {
    return app.get_subcommand(name);
  } catch (const CLI::OptionNotFound&) {
    CLI::App* group = app.add_subcommand(name, description);
    group->require_subcommand(1);
    return group;
  }
}

inline CLI::App* benchCommand(CLI::App& app) {
  return commandGroup(app, "bench", "Benchmarks (tables of stage timings)");
}

inline CLI::App* evalCommand(CLI::App& app) {
  return commandGroup(app, "eval", "Evaluations against annotated datasets");
}

}  // namespace fl::cli
