#pragma once
// Subcommand groups more than one command module adds to (`bench mosaic`, `bench lattice`,
// `bench all`, …): got or created by whichever module registers first, so cli_main.cpp's table
// of modules may list them in any order. (`eval` is evalCommand in cli_common.h.)
#include <CLI/CLI.hpp>

namespace fl::cli {

inline CLI::App* benchCommand(CLI::App& app) {
  try {
    return app.get_subcommand("bench");
  } catch (const CLI::OptionNotFound&) {
    CLI::App* bench = app.add_subcommand("bench", "Benchmarks (tables of stage timings)");
    bench->require_subcommand(1);
    return bench;
  }
}

}  // namespace fl::cli
