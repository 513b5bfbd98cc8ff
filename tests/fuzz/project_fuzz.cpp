// Fuzz target: the project file (*.facadelab). Feeds the bytes to Project::load (through a file,
// the path the editor and CLI take) and, when they are JSON, to Project::fromJson.
// Invariants: load() accepts exactly what parses as JSON and fromJson() accepts; an accepted
// project survives toJson -> fromJson and save -> load unchanged.
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/io/json_depth.h"
#include "engine/io/project.h"
#include "tests/fuzz/fuzz_common.h"

using nlohmann::json;

namespace {

void checkSame(const fl::io::Project& a, const fl::io::Project& b) {
  FUZZ_CHECK(a.name == b.name);
  FUZZ_CHECK(a.sequence_folder == b.sequence_folder);
  FUZZ_CHECK(a.sequence_files == b.sequence_files);
  FUZZ_CHECK(a.facade_image == b.facade_image);
  FUZZ_CHECK(a.aerial_image == b.aerial_image);
  FUZZ_CHECK(a.footprints == b.footprints);
  FUZZ_CHECK(a.gps_track == b.gps_track);
  FUZZ_CHECK(a.options == b.options);
  FUZZ_CHECK(a.corrections == b.corrections);
  FUZZ_CHECK(a.extra == b.extra);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path file = fl::fuzz::scratch().path() / "fuzz.facadelab";
  const std::string text(fl::fuzz::bytes(data, size));

  bool fromJsonOk = false;
  fl::io::Project fromJson;
  bool shallow = true;  // fromJson takes a json: the nesting limit is the caller's (load's) job
  try {
    fl::io::checkJsonDepth(text, "fuzz");
  } catch (const fl::Error&) {
    shallow = false;
  }
  const json j = shallow ? json::parse(text, nullptr, /*allow_exceptions=*/false) : json();
  if (shallow && !j.is_discarded()) {
    try {
      fromJson = fl::io::Project::fromJson(j, file);
      fromJsonOk = true;
    } catch (const fl::Error&) {
    }
  }

  fl::fuzz::writeFile(file, text);
  bool loadOk = false;
  fl::io::Project loaded;
  try {
    loaded = fl::io::Project::load(file);
    loadOk = true;
  } catch (const fl::Error&) {
  }
  FUZZ_CHECK(loadOk == fromJsonOk);
  if (!loadOk) return 0;
  checkSame(loaded, fromJson);

  // Round trips: what we write, we read back the same.
  const json written = loaded.toJson(file);
  const fl::io::Project again = fl::io::Project::fromJson(written, file);
  checkSame(again, loaded);
  FUZZ_CHECK(again.toJson(file) == written);
  loaded.save(file);
  checkSame(fl::io::Project::load(file), loaded);
  return 0;
}
