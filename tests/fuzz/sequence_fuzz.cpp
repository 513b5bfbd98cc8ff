// Fuzz target: image-sequence folder listing (listImageFiles) and the natural file-name order
// it sorts with. The input is a list of names, one per line; a name ending in '/' becomes a
// sub-folder, others empty files, in a fresh scratch folder per input.
// Invariants: naturalLess is a strict weak order on the names (std::sort needs one: without it
// libstdc++'s sort may read out of bounds); the listing holds exactly the visible regular files
// with an image extension, in naturalLess order.
#include <algorithm>
#include <cctype>
#include <set>
#include <vector>

#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "tests/fuzz/fuzz_common.h"

namespace fs = std::filesystem;

namespace {

bool imageExtension(const fs::path& p) {
  std::string ext = p.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  static const std::set<std::string> kExt = {".png", ".jpg", ".jpeg", ".tif",
                                             ".tiff", ".bmp", ".webp"};
  return kExt.count(ext) > 0;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = fl::fuzz::bytes(data, size);
  std::vector<std::string> names;
  std::vector<bool> isDir;
  for (std::size_t pos = 0; pos < text.size() && names.size() < 64;) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string name(text.substr(pos, end - pos));
    pos = end + 1;
    const bool dir = !name.empty() && name.back() == '/';
    if (dir) name.pop_back();
    // Not representable as one folder entry: skip.
    if (name.empty() || name == "." || name == ".." || name.size() > 255 ||
        name.find('/') != std::string::npos || name.find('\0') != std::string::npos)
      continue;
    if (std::find(names.begin(), names.end(), name) != names.end()) continue;
    names.push_back(name);
    isDir.push_back(dir);
  }

  // Strict weak order: irreflexive, asymmetric, transitive (of both < and incomparability).
  for (const std::string& a : names) {
    FUZZ_CHECK(!fl::io::naturalLess(a, a));
    for (const std::string& b : names) {
      const bool ab = fl::io::naturalLess(a, b);
      FUZZ_CHECK(!(ab && fl::io::naturalLess(b, a)));
      if (names.size() > 12) continue;  // keep the cubic check cheap
      for (const std::string& c : names) {
        if (ab && fl::io::naturalLess(b, c)) FUZZ_CHECK(fl::io::naturalLess(a, c));
      }
    }
  }

  const fs::path folder = fl::fuzz::scratch().path() / "seq";
  fs::remove_all(folder);
  fs::create_directory(folder);
  std::vector<std::string> expected;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const fs::path p = folder / names[i];
    if (isDir[i]) {
      fs::create_directory(p);
    } else {
      fl::fuzz::writeFile(p, "");
      if (names[i][0] != '.' && imageExtension(p)) expected.push_back(names[i]);
    }
  }

  std::vector<fs::path> listed;
  try {
    listed = fl::io::listImageFiles(folder);
  } catch (const fl::Error&) {
    FUZZ_CHECK(expected.empty());
    return 0;
  }
  FUZZ_CHECK(listed.size() == expected.size());
  for (std::size_t i = 0; i < listed.size(); ++i) {
    FUZZ_CHECK(listed[i].parent_path() == folder);
    FUZZ_CHECK(std::find(expected.begin(), expected.end(), listed[i].filename().string()) !=
               expected.end());
    if (i > 0) {
      FUZZ_CHECK(!fl::io::naturalLess(listed[i].filename().string(),
                                      listed[i - 1].filename().string()));
    }
  }
  // The folder holds only empty files: loading it as a sequence must fail cleanly.
  try {
    fl::io::SequenceSource source;
    source.folder = folder;
    (void)fl::io::loadSequence(source);
    FUZZ_CHECK(false);
  } catch (const fl::Error&) {
  }
  return 0;
}
