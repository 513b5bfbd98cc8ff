// Fuzz target: image decoding through our loader (loadImageRaw / loadImage), which checks the
// PNG/JPEG/BMP/TIFF/WebP header before handing the bytes to OpenCV. The input is written to a
// tmpfs file (the loader's API takes paths).
//
// The pixel limit is 4 Mpx here, so a decoded image needs at most 64 MB (4 channels x 32-bit
// float). scripts/fuzz.sh runs this target with -malloc_limit_mb=256: an allocation beyond
// that means a header claimed few pixels but the decoder allocated many — a decompression bomb
// that got past the header check (the replay test sets ASan's max_allocation_size_mb alike).
// A "header says AxB but decoded CxD" refusal is a finding too: the limit was checked on the
// wrong size.
#include <opencv2/core.hpp>

#include "engine/core/error.h"
#include "engine/io/image_io.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path file = fl::fuzz::scratch().path() / "input.png";
  fl::fuzz::writeFile(file, fl::fuzz::bytes(data, size));
  fl::io::ImageLoadOptions options;
  options.max_pixels = std::int64_t{1} << 22;

  cv::Mat raw;
  try {
    raw = fl::io::loadImageRaw(file, options);
  } catch (const fl::Error& e) {
    // The decoder saw another size than our header parser: the pixel limit was checked on the
    // wrong numbers (how a bomb gets past it).
    FUZZ_CHECK(e.message().find(" but decoded ") == std::string::npos);
    return 0;
  }
  FUZZ_CHECK(!raw.empty());
  FUZZ_CHECK(static_cast<std::int64_t>(raw.total()) <= options.max_pixels);

  cv::Mat bgr;
  try {
    bgr = fl::io::loadImage(file, options);
  } catch (const fl::Error&) {
    return 0;  // e.g. a pixel depth loadImage cannot normalise
  }
  FUZZ_CHECK(bgr.type() == CV_8UC3);
  FUZZ_CHECK(bgr.size() == raw.size());
  return 0;
}
