#pragma once
// Image and image-sequence loading with validation, and atomic image writing.
// Every error names the file (and frame) at fault.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fl::io {

struct ImageLoadOptions {
  // Refuse images whose header claims more pixels than this, before decoding (bombs).
  std::int64_t max_pixels = 200'000'000;
  void Check() const;
};

// Loads one image; gray/colour/alpha and 8/16-bit are normalised to 8-bit BGR (CV_8UC3).
// Throws fl::InputError("<path>", "...") on unreadable/corrupt/unsupported files.
cv::Mat loadImage(const std::filesystem::path& path, const ImageLoadOptions& options = {});
// Same checks as loadImage, but keeps the stored depth and channels (16-bit, float TIFF, alpha):
// for ground-truth maps and masks that must not be normalised.
cv::Mat loadImageRaw(const std::filesystem::path& path, const ImageLoadOptions& options = {});

// Where a sequence comes from: a folder (image files sorted naturally: frame_2 < frame_10),
// an explicit list of files, or a video file read through OpenCV.
struct SequenceSource {
  enum class Kind { Folder, Files, Video } kind = Kind::Folder;
  std::filesystem::path folder;              // Kind::Folder
  std::vector<std::filesystem::path> files;  // Kind::Files
  std::filesystem::path video;               // Kind::Video
  int video_stride = 1;                      // keep every n-th video frame
  int max_frames = 0;                        // 0 = no limit

  static SequenceSource fromPath(const std::filesystem::path& p);  // folder, video or image
};

struct ImageSequence {
  std::vector<cv::Mat> frames;  // CV_8UC3, all the same size
  std::vector<std::string> names;  // file name (or "video.mp4#12") per frame
  cv::Size size() const { return frames.empty() ? cv::Size() : frames.front().size(); }
};

// Lists the image files of a folder in natural order (no decoding). Throws if the folder is
// missing or holds no image file.
std::vector<std::filesystem::path> listImageFiles(const std::filesystem::path& folder);

// Loads and validates a sequence: >= 2 frames, readable, same size (the error names the first
// frame that differs: "frame 7 (frame_007.png) is 640x480 but frame 0 is 320x240").
ImageSequence loadSequence(const SequenceSource& source, const ImageLoadOptions& options = {});

// Natural ("human") ordering of file names: digits compare by value.
bool naturalLess(const std::string& a, const std::string& b);

// Writes PNG (8/16-bit, 1/3/4 channels) or TIFF (also 32F) atomically, by extension.
void writeImage(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace fl::io
