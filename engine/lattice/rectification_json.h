#pragma once
// Reading back lattice.json's "rectification" object (written by rectificationJson, lattice.h):
// the editor's documents and the single-stage CLI commands (segment, complete, scrub) take a
// lattice found on a rectified view and run chapter 6 in that frame (§5.3.1, §6).
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/geometry/rectify.h"

namespace fl::lattice {

// {"H": [9 numbers, image -> rectified, row-major], "size": [w, h], "method", "metric",
// "focal_px", "segments"} -> Rectification. Throws InputError naming `where` (+ ".H", ".size")
// for a missing/non-finite H, a degenerate H or a size outside 1..20000 px. Vanishing points and
// inlier counts are not read back (they describe how it was found, not what it does).
geometry::Rectification rectificationFromJson(const nlohmann::json& j, const std::string& where);

// The "rectification" member of a lattice.json document: nullopt when it is absent or null.
std::optional<geometry::Rectification> latticeRectification(const nlohmann::json& lattice, const std::string& where);

}  // namespace fl::lattice
