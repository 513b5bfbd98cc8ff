#include "engine/io/image_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <fstream>
#include <optional>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/videoio/registry.hpp>

#include "engine/core/atomic_file.h"
#include "engine/core/error.h"

namespace fs = std::filesystem;

namespace fl::io {

namespace {

// Frames smaller than this cannot be registered (feature detectors need a neighbourhood).
constexpr int kMinFrameSide = 16;

std::string lowerExtension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool isImageExtension(const std::string& ext) {
  static const std::set<std::string> kExt = {".png", ".jpg",  ".jpeg", ".tif",
                                             ".tiff", ".bmp", ".webp"};
  return kExt.count(ext) > 0;
}

bool isVideoExtension(const std::string& ext) {
  static const std::set<std::string> kExt = {".mp4", ".avi", ".mov", ".mkv", ".webm"};
  return kExt.count(ext) > 0;
}

std::string sizeText(const cv::Size& s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

std::string sizeText(std::int64_t w, std::int64_t h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

std::vector<unsigned char> readBytes(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), "file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path.string(), "is a folder, not an image");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open file for reading");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path.string(), "read error");
  if (bytes.empty()) throw InputError(path.string(), "file is empty, not an image");
  return bytes;
}

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) |
         std::uint32_t(p[3]);
}
std::uint32_t le32(const unsigned char* p) {
  return (std::uint32_t(p[3]) << 24) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[1]) << 8) |
         std::uint32_t(p[0]);
}
std::uint16_t be16(const unsigned char* p) { return std::uint16_t((p[0] << 8) | p[1]); }
std::uint16_t le16(const unsigned char* p) { return std::uint16_t((p[1] << 8) | p[0]); }

enum class Format { Png, Jpeg, Bmp, Tiff, Webp, Unknown };

Format sniff(const std::vector<unsigned char>& b) {
  static const unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() >= 8 && std::memcmp(b.data(), kPng, 8) == 0) return Format::Png;
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return Format::Jpeg;
  if (b.size() >= 2 && b[0] == 'B' && b[1] == 'M') return Format::Bmp;
  if (b.size() >= 4 && ((b[0] == 'I' && b[1] == 'I' && b[2] == 42 && b[3] == 0) ||
                        (b[0] == 'M' && b[1] == 'M' && b[2] == 0 && b[3] == 42)))
    return Format::Tiff;
  if (b.size() >= 12 && std::memcmp(b.data(), "RIFF", 4) == 0 &&
      std::memcmp(b.data() + 8, "WEBP", 4) == 0)
    return Format::Webp;
  return Format::Unknown;
}

struct Header {
  std::int64_t width = 0;
  std::int64_t height = 0;
  // TIFF: the pixels of one strip or tile, the buffer OpenCV's decoder allocates whatever the
  // image size (RowsPerStrip is not clipped to the height there); 0 = not a TIFF.
  std::int64_t block_pixels = 0;
};

[[noreturn]] void corrupt(const fs::path& path, const char* format) {
  throw InputError(path.string(), std::string("not a readable image (truncated or corrupt ") +
                                      format + "?)");
}

// Walks every PNG chunk: the IHDR gives the claimed size; a missing IEND or a chunk running
// past the end of the file means the file is truncated (libpng would only warn and OpenCV
// would hand back a partially decoded image).
Header pngHeader(const fs::path& path, const std::vector<unsigned char>& b) {
  if (b.size() < 8 + 8 + 13) corrupt(path, "PNG");
  if (std::memcmp(b.data() + 12, "IHDR", 4) != 0) corrupt(path, "PNG");
  Header h{be32(b.data() + 16), be32(b.data() + 20)};
  std::size_t pos = 8;
  bool sawEnd = false;
  while (pos + 12 <= b.size()) {
    const std::uint64_t len = be32(b.data() + pos);
    const bool isEnd = std::memcmp(b.data() + pos + 4, "IEND", 4) == 0;
    if (pos + 12 + len > b.size()) break;
    pos += 12 + static_cast<std::size_t>(len);
    if (isEnd) {
      sawEnd = true;
      break;
    }
  }
  if (!sawEnd) corrupt(path, "PNG");
  return h;
}

// Scans JPEG markers up to the first SOFn (frame header, which holds the size). Also requires
// an EOI marker after it, since libjpeg pads truncated files with gray and only warns.
Header jpegHeader(const fs::path& path, const std::vector<unsigned char>& b) {
  std::size_t pos = 2;
  std::optional<Header> h;
  while (pos + 4 <= b.size()) {
    if (b[pos] != 0xFF) corrupt(path, "JPEG");
    const unsigned char marker = b[pos + 1];
    if (marker == 0xFF) {  // fill byte
      ++pos;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length field
      pos += 2;
      continue;
    }
    const std::size_t len = be16(b.data() + pos + 2);
    if (len < 2 || pos + 2 + len > b.size()) corrupt(path, "JPEG");
    const bool sof = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                     marker != 0xCC;
    if (sof) {
      if (len < 7) corrupt(path, "JPEG");
      h = Header{be16(b.data() + pos + 7), be16(b.data() + pos + 5)};
      break;
    }
    pos += 2 + len;
  }
  if (!h) corrupt(path, "JPEG");
  // EOI may be followed by padding or metadata some cameras append; look near the end.
  const std::size_t from = b.size() > 4096 ? b.size() - 4096 : pos;
  bool eoi = false;
  for (std::size_t i = std::max(from, pos); i + 1 < b.size(); ++i) {
    if (b[i] == 0xFF && b[i + 1] == 0xD9) {
      eoi = true;
      break;
    }
  }
  if (!eoi) corrupt(path, "JPEG");
  return *h;
}

Header bmpHeader(const fs::path& path, const std::vector<unsigned char>& b) {
  if (b.size() < 26) corrupt(path, "BMP");
  const std::uint32_t dibSize = le32(b.data() + 14);
  if (dibSize == 12) return Header{le16(b.data() + 18), le16(b.data() + 20)};
  const auto w = static_cast<std::int32_t>(le32(b.data() + 18));
  const auto hgt = static_cast<std::int32_t>(le32(b.data() + 22));
  return Header{std::abs(std::int64_t(w)), std::abs(std::int64_t(hgt))};
}

// Reads ImageWidth (256) and ImageLength (257) from the first IFD. A tag given twice counts
// with its largest value: libtiff decodes with the first one, so taking the last let a
// 200-byte file claiming 1x1 after 20000x20000 past the pixel limit (tests/fuzz regression).
// Only entries with one value are sizes: libtiff refuses a size tag with another count when it
// is the first and ignores it as a duplicate otherwise, while its 4 value bytes (an offset)
// read as a size made the limit check use a size the decoder never sees. The value is read as
// its type says (BYTE, SHORT, LONG); an unknown type as the 4 bytes (too big, never too small).
Header tiffHeader(const fs::path& path, const std::vector<unsigned char>& b) {
  if (b.size() < 8) corrupt(path, "TIFF");
  const bool little = b[0] == 'I';
  auto u16 = [&](std::size_t o) { return little ? le16(b.data() + o) : be16(b.data() + o); };
  auto u32 = [&](std::size_t o) { return little ? le32(b.data() + o) : be32(b.data() + o); };
  const std::size_t ifd = u32(4);
  if (ifd + 2 > b.size()) corrupt(path, "TIFF");
  const std::size_t n = u16(ifd);
  Header h;
  std::int64_t rowsPerStrip = 0, tileWidth = 0, tileLength = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t e = ifd + 2 + 12 * i;
    if (e + 12 > b.size()) corrupt(path, "TIFF");
    const std::uint16_t tag = u16(e);
    const std::uint16_t type = u16(e + 2);
    if ((tag != 256 && tag != 257 && tag != 278 && tag != 322 && tag != 323) || u32(e + 4) != 1) continue;
    const std::int64_t value = type == 1 || type == 6   ? std::int64_t{b[e + 8]}
                               : type == 3 || type == 8 ? std::int64_t{u16(e + 8)}
                                                        : std::int64_t{u32(e + 8)};
    if (tag == 256) h.width = std::max(h.width, value);
    if (tag == 257) h.height = std::max(h.height, value);
    if (tag == 278) rowsPerStrip = std::max(rowsPerStrip, value);
    if (tag == 322) tileWidth = std::max(tileWidth, value);
    if (tag == 323) tileLength = std::max(tileLength, value);
  }
  // As the decoder takes them: tiles when both tile sizes are given, else strips of the image's
  // width (RowsPerStrip 0 or 2^32 - 1 = one strip of the whole height).
  if (tileWidth > 0 && tileLength > 0) {
    h.block_pixels = tileWidth > 0 && tileLength > std::numeric_limits<std::int64_t>::max() / tileWidth
                         ? std::numeric_limits<std::int64_t>::max()
                         : tileWidth * tileLength;
  } else {
    const std::int64_t rows = rowsPerStrip <= 0 || rowsPerStrip == 0xFFFFFFFFLL ? h.height : rowsPerStrip;
    h.block_pixels = h.width > 0 && rows > std::numeric_limits<std::int64_t>::max() / h.width
                         ? std::numeric_limits<std::int64_t>::max()
                         : h.width * rows;
  }
  return h;
}

Header webpHeader(const fs::path& path, const std::vector<unsigned char>& b) {
  if (b.size() < 30) corrupt(path, "WebP");
  const unsigned char* c = b.data() + 12;
  if (std::memcmp(c, "VP8X", 4) == 0) {
    const std::int64_t w = 1 + (c[12] | (c[13] << 8) | (c[14] << 16));
    const std::int64_t h = 1 + (c[15] | (c[16] << 8) | (c[17] << 16));
    return Header{w, h};
  }
  if (std::memcmp(c, "VP8L", 4) == 0) {
    const std::uint32_t bits = le32(c + 9);
    return Header{1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)};
  }
  if (std::memcmp(c, "VP8 ", 4) == 0) {
    return Header{le16(c + 14) & 0x3FFF, le16(c + 16) & 0x3FFF};
  }
  corrupt(path, "WebP");
}

cv::Mat decodeChecked(const fs::path& path, const ImageLoadOptions& options) {
  options.Check();
  const std::vector<unsigned char> bytes = readBytes(path);
  const Format format = sniff(bytes);
  Header h;
  switch (format) {
    case Format::Png: h = pngHeader(path, bytes); break;
    case Format::Jpeg: h = jpegHeader(path, bytes); break;
    case Format::Bmp: h = bmpHeader(path, bytes); break;
    case Format::Tiff: h = tiffHeader(path, bytes); break;
    case Format::Webp: h = webpHeader(path, bytes); break;
    case Format::Unknown: {
      std::string hint = lowerExtension(path);
      if (!hint.empty()) hint = " (the file is named " + hint + " but its content is not)";
      throw InputError(path.string(), "not a readable image: unknown or unsupported format" +
                                          hint);
    }
  }
  if (h.width <= 0 || h.height <= 0) {
    throw InputError(path.string(), "not a readable image: header gives size " +
                                        sizeText(h.width, h.height));
  }
  // Divide rather than multiply: two 32-bit header fields can overflow a 64-bit product.
  if (h.width > options.max_pixels / h.height) {
    const double claimed = static_cast<double>(h.width) * static_cast<double>(h.height);
    char count[32];
    std::snprintf(count, sizeof count, "%.0f", claimed);
    throw InputError(path.string(), "image claims " + sizeText(h.width, h.height) + " = " +
                                        count +
                                        " pixels, more than the limit of " +
                                        std::to_string(options.max_pixels) +
                                        " (max_pixels); refusing to decode");
  }
  if (h.block_pixels > options.max_pixels) {
    throw InputError(path.string(), "TIFF strips or tiles of " + std::to_string(h.block_pixels) +
                                        " pixels each, more than the limit of " +
                                        std::to_string(options.max_pixels) +
                                        " (max_pixels); refusing to decode");
  }
  cv::Mat img;
  // JPEG is 8-bit gray/colour anyway; decoding it as colour lets OpenCV apply the EXIF
  // orientation, so phone photos come out upright (IMREAD_UNCHANGED ignores it).
  const int flags = format == Format::Jpeg ? cv::IMREAD_COLOR
                                           : (cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH);
  try {
    img = cv::imdecode(bytes, flags);
  } catch (const cv::Exception& e) {
    throw InputError(path.string(), std::string("not a readable image: ") + e.what());
  }
  if (img.empty()) {
    static const char* kNames[] = {"PNG", "JPEG", "BMP", "TIFF", "WebP", "image"};
    corrupt(path, kNames[static_cast<int>(format)]);
  }
  const bool asClaimed = img.cols == h.width && img.rows == h.height;
  // JPEG's EXIF and TIFF's own Orientation tag may turn the image a quarter: the same pixels.
  const bool rotated = (format == Format::Jpeg || format == Format::Tiff) && img.cols == h.height &&
                       img.rows == h.width;
  // A TIFF's header size is an upper bound (the largest of duplicated size tags, where libtiff
  // decodes with the first): the limit was checked on it, so a smaller decode is the image.
  const bool withinTiffBound = format == Format::Tiff && ((img.cols <= h.width && img.rows <= h.height) ||
                                                         (img.cols <= h.height && img.rows <= h.width));
  if (!asClaimed && !rotated && !withinTiffBound) {
    throw InputError(path.string(), "not a readable image: header says " +
                                        sizeText(h.width, h.height) + " but decoded " +
                                        sizeText(img.size()));
  }
  return img;
}

cv::Mat toBgr8(const cv::Mat& in, const std::string& where) {
  cv::Mat m = in;
  switch (m.depth()) {
    case CV_8U: break;
    case CV_16U: m.convertTo(m, CV_8U, 1.0 / 257.0); break;
    // Float images are taken to be in [0, 1] (what writeImage/TIFF floats hold here).
    case CV_32F:
    case CV_64F: m.convertTo(m, CV_8U, 255.0); break;
    default:
      throw InputError(where, "unsupported pixel depth (only 8/16-bit integer or float)");
  }
  cv::Mat out;
  switch (m.channels()) {
    case 1: cv::cvtColor(m, out, cv::COLOR_GRAY2BGR); break;
    case 2: {  // gray + alpha: the alpha is dropped
      cv::Mat gray;
      cv::extractChannel(m, gray, 0);
      cv::cvtColor(gray, out, cv::COLOR_GRAY2BGR);
      break;
    }
    case 3: out = m; break;
    case 4: cv::cvtColor(m, out, cv::COLOR_BGRA2BGR); break;
    default:
      throw InputError(where, "unsupported channel count " + std::to_string(m.channels()));
  }
  return out;
}

// Splits a name into digit and non-digit runs.
std::vector<std::string> chunks(const std::string& s) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < s.size();) {
    const bool digit = std::isdigit(static_cast<unsigned char>(s[i])) != 0;
    std::size_t j = i;
    while (j < s.size() && (std::isdigit(static_cast<unsigned char>(s[j])) != 0) == digit) ++j;
    out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

// <0, 0, >0 comparing two digit runs by value (arbitrary length, no overflow).
int compareNumbers(const std::string& a, const std::string& b) {
  const std::size_t za = std::min(a.find_first_not_of('0'), a.size());
  const std::size_t zb = std::min(b.find_first_not_of('0'), b.size());
  const std::string_view va(a.data() + za, a.size() - za);
  const std::string_view vb(b.data() + zb, b.size() - zb);
  if (va.size() != vb.size()) return va.size() < vb.size() ? -1 : 1;
  const int c = va.compare(vb);
  return c;
}

int compareTextCaseless(const std::string& a, const std::string& b) {
  const std::size_t n = std::min(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const int ca = std::tolower(static_cast<unsigned char>(a[i]));
    const int cb = std::tolower(static_cast<unsigned char>(b[i]));
    if (ca != cb) return ca < cb ? -1 : 1;
  }
  if (a.size() != b.size()) return a.size() < b.size() ? -1 : 1;
  return 0;
}

void checkFrames(const ImageSequence& seq, const std::vector<std::string>& wheres,
                 const std::string& sourceName) {
  if (seq.frames.size() < 2) {
    throw InputError(sourceName,
                     "needs at least 2 frames, found " + std::to_string(seq.frames.size()));
  }
  const cv::Size first = seq.frames.front().size();
  for (std::size_t i = 0; i < seq.frames.size(); ++i) {
    const cv::Size s = seq.frames[i].size();
    if (s.width < kMinFrameSide || s.height < kMinFrameSide) {
      throw InputError(wheres[i], "frame " + std::to_string(i) + " (" + seq.names[i] + ") is " +
                                      sizeText(s) + "; frames must be at least " +
                                      std::to_string(kMinFrameSide) + "x" +
                                      std::to_string(kMinFrameSide));
    }
    if (s != first) {
      throw InputError(wheres[i], "frame " + std::to_string(i) + " (" + seq.names[i] + ") is " +
                                      sizeText(s) + " but frame 0 (" + seq.names[0] + ") is " +
                                      sizeText(first));
    }
  }
}

ImageSequence loadFiles(const std::vector<fs::path>& files, const ImageLoadOptions& options,
                        int maxFrames, const std::string& sourceName) {
  ImageSequence seq;
  std::vector<std::string> wheres;
  for (const fs::path& f : files) {
    if (maxFrames > 0 && static_cast<int>(seq.frames.size()) >= maxFrames) break;
    seq.frames.push_back(loadImage(f, options));
    seq.names.push_back(f.filename().string());
    wheres.push_back(f.string());
  }
  checkFrames(seq, wheres, sourceName);
  return seq;
}

ImageSequence loadVideo(const SequenceSource& source, const ImageLoadOptions& options) {
  const std::string where = source.video.string();
  std::error_code ec;
  if (!fs::exists(source.video, ec)) throw InputError(where, "video file does not exist");
  if (source.video_stride < 1) throw InputError(where, "video_stride must be >= 1");
  cv::VideoCapture cap;
  try {
    // FFmpeg when built in: it reads every common container, and letting OpenCV fall through
    // to GStreamer on a bad file only adds pipeline errors on stderr.
    const bool ffmpeg = cv::videoio_registry::hasBackend(cv::CAP_FFMPEG);
    cap.open(source.video.string(), ffmpeg ? cv::CAP_FFMPEG : cv::CAP_ANY);
  } catch (const cv::Exception& e) {
    throw InputError(where, std::string("cannot open video: ") + e.what());
  }
  if (!cap.isOpened()) throw InputError(where, "cannot open video (unsupported codec or corrupt file?)");
  ImageSequence seq;
  std::vector<std::string> wheres;
  const std::string base = source.video.filename().string();
  cv::Mat frame;
  for (int index = 0;; ++index) {
    if (source.max_frames > 0 && static_cast<int>(seq.frames.size()) >= source.max_frames) break;
    if (!cap.read(frame) || frame.empty()) break;
    if (index % source.video_stride != 0) continue;
    if (static_cast<std::int64_t>(frame.total()) > options.max_pixels) {
      throw InputError(where, "video frames of " + sizeText(frame.size()) +
                                  " exceed max_pixels");
    }
    const std::string name = base + "#" + std::to_string(index);
    // clone(): the capture reuses its buffer, and toBgr8 returns 8UC3 input as is.
    seq.frames.push_back(toBgr8(frame, where + "#" + std::to_string(index)).clone());
    seq.names.push_back(name);
    wheres.push_back(where + "#" + std::to_string(index));
  }
  checkFrames(seq, wheres, where);
  return seq;
}

}  // namespace

void ImageLoadOptions::Check() const {
  require(max_pixels > 0, "max_pixels", "must be positive");
}

cv::Mat loadImageRaw(const fs::path& path, const ImageLoadOptions& options) {
  return decodeChecked(path, options);
}

cv::Mat loadImage(const fs::path& path, const ImageLoadOptions& options) {
  return toBgr8(decodeChecked(path, options), path.string());
}

SequenceSource SequenceSource::fromPath(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) throw InputError(p.string(), "does not exist");
  SequenceSource s;
  if (fs::is_directory(p, ec)) {
    s.kind = Kind::Folder;
    s.folder = p;
    return s;
  }
  const std::string ext = lowerExtension(p);
  if (isVideoExtension(ext)) {
    s.kind = Kind::Video;
    s.video = p;
    return s;
  }
  if (isImageExtension(ext)) {
    throw InputError(p.string(), "a single image is not a sequence: give the folder of frames "
                                 "or a video file");
  }
  throw InputError(p.string(), "not a folder of frames or a video file (" +
                                   std::string("mp4/avi/mov/mkv/webm)"));
}

std::vector<fs::path> listImageFiles(const fs::path& folder) {
  std::error_code ec;
  if (!fs::exists(folder, ec)) throw InputError(folder.string(), "folder does not exist");
  if (!fs::is_directory(folder, ec)) throw InputError(folder.string(), "is not a folder");
  std::vector<fs::path> files;
  fs::directory_iterator it(folder, ec);
  if (ec) throw InputError(folder.string(), "cannot list folder: " + ec.message());
  for (const fs::directory_entry& e : it) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.') continue;  // hidden files, editor temp files
    if (!e.is_regular_file(ec)) continue;
    if (!isImageExtension(lowerExtension(e.path()))) continue;
    files.push_back(e.path());
  }
  if (files.empty()) {
    throw InputError(folder.string(),
                     "folder holds no image file (png, jpg, jpeg, tif, tiff, bmp, webp)");
  }
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return naturalLess(a.filename().string(), b.filename().string());
  });
  return files;
}

ImageSequence loadSequence(const SequenceSource& source, const ImageLoadOptions& options) {
  options.Check();
  if (source.max_frames < 0) throw InputError("max_frames", "must be >= 0");
  switch (source.kind) {
    case SequenceSource::Kind::Folder:
      return loadFiles(listImageFiles(source.folder), options, source.max_frames,
                       source.folder.string());
    case SequenceSource::Kind::Files:
      if (source.files.empty()) throw InputError("sequence", "no files given");
      return loadFiles(source.files, options, source.max_frames,
                       source.files.size() == 1 ? source.files.front().string() : "sequence");
    case SequenceSource::Kind::Video: return loadVideo(source, options);
  }
  throw InputError("sequence", "unknown source kind");
}

bool naturalLess(const std::string& a, const std::string& b) {
  const std::vector<std::string> ca = chunks(a);
  const std::vector<std::string> cb = chunks(b);
  const std::size_t n = std::min(ca.size(), cb.size());
  for (std::size_t i = 0; i < n; ++i) {
    const bool da = std::isdigit(static_cast<unsigned char>(ca[i][0])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(cb[i][0])) != 0;
    int c = 0;
    if (da && db) {
      c = compareNumbers(ca[i], cb[i]);
    } else if (da != db) {
      c = da ? -1 : 1;  // numbers before text, like most file managers
    } else {
      c = compareTextCaseless(ca[i], cb[i]);
    }
    if (c != 0) return c < 0;
  }
  if (ca.size() != cb.size()) return ca.size() < cb.size();
  // Equal under the natural rules ("a01" vs "a1", "A" vs "a"): fall back to bytes so the
  // order stays strict and deterministic.
  return a < b;
}

void writeImage(const fs::path& path, const cv::Mat& image) {
  const std::string where = path.string();
  if (image.empty()) throw InputError(where, "cannot write an empty image");
  const std::string ext = lowerExtension(path);
  const int depth = image.depth();
  const int ch = image.channels();
  std::vector<int> params;
  if (ext == ".png") {
    if (depth != CV_8U && depth != CV_16U)
      throw InputError(where, "PNG holds only 8- or 16-bit images; use .tif for float");
    if (ch != 1 && ch != 3 && ch != 4)
      throw InputError(where, "PNG needs 1, 3 or 4 channels, got " + std::to_string(ch));
    params = {cv::IMWRITE_PNG_COMPRESSION, 3};
  } else if (ext == ".tif" || ext == ".tiff") {
    if (depth != CV_8U && depth != CV_16U && depth != CV_32F)
      throw InputError(where, "TIFF is written for 8-bit, 16-bit or 32-bit float images only");
    if (ch != 1 && ch != 3 && ch != 4)
      throw InputError(where, "TIFF needs 1, 3 or 4 channels, got " + std::to_string(ch));
    // LZW: lossless for every depth (OpenCV's default for 3-channel float is lossy SGILOG).
    params = {cv::IMWRITE_TIFF_COMPRESSION, 5};
  } else if (ext == ".jpg" || ext == ".jpeg") {
    if (depth != CV_8U || (ch != 1 && ch != 3))
      throw InputError(where, "JPEG holds only 8-bit gray or BGR images");
    params = {cv::IMWRITE_JPEG_QUALITY, 95};
  } else {
    throw InputError(where, "unsupported image extension '" + ext + "' (use .png, .tif or .jpg)");
  }
  std::vector<unsigned char> buf;
  bool ok = false;
  try {
    ok = cv::imencode(ext, image, buf, params);
  } catch (const cv::Exception& e) {
    throw Error(where, std::string("cannot encode image: ") + e.what());
  }
  if (!ok || buf.empty()) throw Error(where, "cannot encode image");
  atomicWriteFile(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

}  // namespace fl::io
