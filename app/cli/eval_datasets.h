// Readers for the public annotated facade datasets used by the `eval` subcommands
// (`eval lattice`, `eval segment`, `eval complete`). The data stays outside the repository
// (../shared/data/); these readers only know the layouts:
//   - CMP facade base: objects_px.csv (one object box per line) + base/NAME.jpg and base/NAME.png;
//   - label-map sets (LabelMeFacade, Paris Art Deco): images/NAME.{jpg,png} + labels/NAME.png.
#pragma once

#include <filesystem>
#include <string>
#include <vector>
#include <opencv2/core.hpp>

namespace fl::cli {

struct AnnotatedImage {
  std::string name;
  std::filesystem::path image;
  std::filesystem::path labels;     // the label map (CMP's base/NAME.png, labels/NAME.png); may not exist for CMP
  std::vector<cv::Rect2d> windows;  // CMP: the annotated window boxes; label maps: filled by the caller
};

// True when `dir` has the CMP facade base layout (objects_px.csv).
bool isCmpFacadeBase(const std::filesystem::path& dir);
// True when `dir` has images/ and labels/ folders.
bool isLabelMapSet(const std::filesystem::path& dir);

// CMP facade base: every image named in objects_px.csv, in the order of first mention, with its
// "window" boxes (x0,y0,x1,y1 in pixels). The image is base/NAME.jpg (or NAME.jpg beside the CSV);
// an image that is missing is reported on stderr and skipped. A malformed CSV line is an
// InputError naming the file and line.
std::vector<AnnotatedImage> readCmpFacadeBase(const std::filesystem::path& dir);

// Label-map sets: every images/NAME.{jpg,jpeg,png} that has labels/NAME.png, sorted by path;
// an image without a label map is reported on stderr and skipped. `windows` is left empty.
std::vector<AnnotatedImage> listLabelMapSet(const std::filesystem::path& dir);

// Bounding boxes of the 8-connected components of the pixels of `labels` within `tolerance` of
// `colour` (per channel), keeping components of at least `minArea` pixels.
std::vector<cv::Rect2d> colourComponents(const cv::Mat& labels, const cv::Vec3b& colour, int tolerance, double minArea);

}  // namespace fl::cli
