#pragma once
// Export of a textured building model: Wavefront OBJ + MTL + PNG textures, and glTF 2.0 binary
// (.glb, textures embedded). Both are written in a y-up frame (x east, y up, z south), the
// convention of glTF and of most OBJ viewers; the model's z-up metres map as (x, z, -y).
// Every file is written atomically (temp + rename); the OBJ is written last, so a reader never
// sees an OBJ naming a missing MTL or texture.
#include <filesystem>
#include <string>
#include <vector>

#include "engine/io/geojson.h"
#include "engine/model/building.h"

namespace fl::model {

// The files an export wrote (absolute paths), the model file first.
struct ExportResult {
  std::vector<std::filesystem::path> files;
};

// out = ".../name.obj": writes name.obj, name.mtl and name_<texture name>.png beside it.
ExportResult writeObj(const BuildingModel& model, const std::filesystem::path& out);
// out = ".../name.glb": one file, PNG textures embedded.
ExportResult writeGlb(const BuildingModel& model, const std::filesystem::path& out);
// By extension (.obj or .glb; anything else is an InputError).
ExportResult writeModel(const BuildingModel& model, const std::filesystem::path& out);

// The footprint of feature `id` (first polygon) extruded to `height` if finite, else to the
// feature's height property. Errors name the file and the id ("no building 'B7' in f.geojson;
// ids: B1, B2, ...").
BuildingModel buildingFromFootprints(const io::FeatureCollection& fc, const std::string& id,
                                     double height, const std::string& where);

// Neutral materials (linear RGB) for untextured facades, roofs and floors.
inline constexpr double kNeutralWall[3] = {0.78, 0.76, 0.72};
inline constexpr double kRoof[3] = {0.42, 0.42, 0.45};

}  // namespace fl::model
