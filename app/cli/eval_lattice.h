#pragma once
// `eval lattice` (eval_lattice_cmd.cpp), registered by lattice_cmd.cpp's registerLatticeCommands.
#include <CLI/CLI.hpp>

#include "app/cli/cli_common.h"

namespace fl::cli {

void registerEvalLattice(CLI::App& app, const Globals& globals);

}  // namespace fl::cli
