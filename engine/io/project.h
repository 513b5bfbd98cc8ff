#pragma once
// The project file `*.facadelab`: JSON with a versioned schema. It holds the inputs, the
// options and every manual correction made in the editor. Paths are stored relative to the
// project file and resolved to absolute paths in memory. Fields this version does not know
// are preserved on save. Saves are atomic and keep the previous file as `name.facadelab~`.
//
// Schema 1 (every member optional except "facadelab"):
//   {
//     "facadelab": {"schema": 1},               // marker + version; newer schemas are refused
//     "name": "Main street",
//     "sequence": {"folder": "frames", "files": ["a.png", "b.png"]},
//     "facade": {"image": "facade.png"},
//     "aerial": {"image": "aerial.tif", "footprints": "fp.geojson", "gps": "track.gpx"},
//     "options": {"mosaic": {...}, ...},        // option structs by name
//     "corrections": {"sequence": {...}, ...},  // manual edits by workspace
//     "model": {"show_median": false,           // 3D model workspace: texture assignments
//               "textures": [{"building": "A", "building_index": 0, "facade": 2,
//                             "source": "file", "clean": "tex/a2.png", "median": "m.png",
//                             "corners": [[x, y], [x, y], [x, y], [x, y]]}]}
//   }
// Paths are written relative to the project file's folder with '/' separators (absolute when
// on another root). Unknown members are kept in `extra` in the file's own shape: unknown
// top-level members as is, unknown members of "facadelab"/"sequence"/"facade"/"aerial" under
// extra[that name] (and of "model"); save() writes them back unchanged.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fl::io {

inline constexpr int kProjectSchemaVersion = 1;

// A facade's texture in the 3D model (thesis §1.1): which image files texture it and
// the facade's 4 corners on the texture (top-left, top-right, bottom-right, bottom-left; empty =
// the whole image). `source` "sequence" = the Sequence workspace's result (no files).
struct ProjectModelTexture {
  std::string building;     // footprint id
  int building_index = 0;   // position in the footprints (used when the id is not unique)
  int facade = 0;           // footprint edge
  std::string source = "file";
  std::filesystem::path clean, median;  // absolute in memory; either may be empty
  std::vector<std::array<double, 2>> corners;
};

struct Project {
  std::string name;
  // Sequence workspace inputs (absolute in memory).
  std::filesystem::path sequence_folder;
  std::vector<std::filesystem::path> sequence_files;
  // Facade workspace input image, aerial workspace inputs.
  std::filesystem::path facade_image;
  std::filesystem::path aerial_image;
  std::filesystem::path footprints;
  std::filesystem::path gps_track;
  // Option structs by name ("mosaic", "lattice", ...) as JSON objects.
  nlohmann::json options = nlohmann::json::object();
  // Manual corrections by workspace ("sequence", "facade", "aerial"): mask strokes, pinned
  // lattice edges, fixed splits... Each module defines its own sub-schema.
  nlohmann::json corrections = nlohmann::json::object();
  // 3D model workspace: facade texture assignments and the median/clean toggle.
  std::vector<ProjectModelTexture> model_textures;
  bool model_show_median = false;
  // Everything in the file that this version does not interpret (kept verbatim on save).
  nlohmann::json extra = nlohmann::json::object();

  // Loads `path`. Throws fl::InputError naming the file (and the field) when it is not JSON,
  // not a facadelab project, or of a newer schema version. Never modifies the file.
  // Relative paths inside are resolved against `pathsRelativeTo`'s folder when it is given (an
  // autosave kept in the app-data folder stores its paths relative to the project it belongs to),
  // else against `path`'s.
  static Project load(const std::filesystem::path& path, const std::filesystem::path& pathsRelativeTo = {});
  // Serialises with paths relative to `path`'s folder.
  nlohmann::json toJson(const std::filesystem::path& projectFile) const;
  static Project fromJson(const nlohmann::json& j, const std::filesystem::path& projectFile);
  // Atomic save (temp + fsync + rename, previous version kept as `path~`).
  void save(const std::filesystem::path& path) const;
};

}  // namespace fl::io
