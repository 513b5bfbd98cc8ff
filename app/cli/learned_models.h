#pragma once
// The learned models' files as the CLI finds them (defined in lattice_cmd.cpp): the window
// model of --evidence, and the k-fold split the training scripts write beside their models
// (scripts/train_windows.py: windows_folds.csv, scripts/train_wall.py: wall_folds.csv).
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "engine/lattice/window_evidence.h"
#include "engine/semantics/wall_evidence.h"

namespace fl::cli {

// The window model for --evidence learned|auto|none: null for "none" and, with the reason in
// *note, when the model cannot be found or read (the thesis's §5.3 path then runs).
std::shared_ptr<const lattice::WindowModel> resolveWindowModel(const std::string& evidence, const std::string& model,
                                                                std::string* note);

// The learned wall prior (defined in facade_cmd.cpp): `path`, else the shipped model
// (defaultWallModelPath); null with `thesis` or when there is none. Loaded once per process.
std::shared_ptr<const semantics::WallEvidence> loadWallModel(const std::string& path, bool thesis);

// image -> fold of a CSV "image,fold" (header line first). InputError naming the file / row.
std::map<std::string, int> readFolds(const std::filesystem::path& csv);

}  // namespace fl::cli
