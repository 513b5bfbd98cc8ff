// Fuzz target: lattice constraints files (LatticeConstraints::load, the path of
// `facadelab-cli lattice --constraints` and, through fromJson, of the editor's facade
// document). Invariants: load() accepts exactly what is shallow, valid JSON and fromJson()
// accepts; an accepted set survives toJson -> fromJson unchanged.
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/io/json_depth.h"
#include "engine/lattice/lattice.h"
#include "tests/fuzz/fuzz_common.h"

using fl::lattice::LatticeConstraints;

namespace {

void checkSame(const LatticeConstraints& a, const LatticeConstraints& b) {
  FUZZ_CHECK(a.pinned == b.pinned);
  FUZZ_CHECK(a.forbidden == b.forbidden);
  FUZZ_CHECK(a.initial_edges == b.initial_edges);
  FUZZ_CHECK(a.added_nodes == b.added_nodes);
  FUZZ_CHECK(a.edited_quads == b.edited_quads);
  FUZZ_CHECK(a.deleted_nodes == b.deleted_nodes);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path file = fl::fuzz::scratch().path() / "constraints.json";
  const std::string text(fl::fuzz::bytes(data, size));
  fl::fuzz::writeFile(file, text);

  bool direct = false;
  LatticeConstraints fromJson;
  try {
    fl::io::checkJsonDepth(text, "fuzz");
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (!j.is_discarded()) {
      fromJson = LatticeConstraints::fromJson(j, "fuzz");
      direct = true;
    }
  } catch (const fl::Error&) {
  }

  LatticeConstraints loaded;
  try {
    loaded = LatticeConstraints::load(file);
  } catch (const fl::Error&) {
    FUZZ_CHECK(!direct);
    return 0;
  }
  FUZZ_CHECK(direct);
  checkSame(loaded, fromJson);
  checkSame(loaded, LatticeConstraints::fromJson(loaded.toJson(), "written"));
  FUZZ_CHECK(loaded.empty() == LatticeConstraints::fromJson(loaded.toJson(), "w").empty());
  return 0;
}
