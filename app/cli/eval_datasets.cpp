#include "app/cli/eval_datasets.h"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <opencv2/imgproc.hpp>
#include "engine/core/error.h"

namespace fl::cli {

namespace fs = std::filesystem;

bool isCmpFacadeBase(const fs::path& dir) { return fs::exists(dir / "objects_px.csv"); }

bool isLabelMapSet(const fs::path& dir) { return fs::is_directory(dir / "images") && fs::is_directory(dir / "labels"); }

std::vector<AnnotatedImage> readCmpFacadeBase(const fs::path& dir) {
  const fs::path csv = dir / "objects_px.csv";
  std::ifstream in(csv);
  if (!in) throw InputError(csv.string(), "cannot open");
  std::string line;
  std::getline(in, line);  // header
  std::vector<AnnotatedImage> all;
  std::map<std::string, std::size_t> index;
  int lineNo = 1;
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string item;
    while (std::getline(ss, item, ',')) f.push_back(item);
    if (f.size() != 9) throw InputError(csv.string() + ":" + std::to_string(lineNo), "expected 9 comma-separated fields");
    auto it = index.find(f[0]);
    if (it == index.end()) {
      it = index.emplace(f[0], all.size()).first;
      all.push_back({f[0], {}, {}, {}});
    }
    if (f[4] != "window") continue;
    try {
      const double x0 = std::stod(f[5]), y0 = std::stod(f[6]), x1 = std::stod(f[7]), y1 = std::stod(f[8]);
      if (x1 > x0 && y1 > y0) all[it->second].windows.emplace_back(x0, y0, x1 - x0, y1 - y0);
    } catch (const std::exception&) {
      throw InputError(csv.string() + ":" + std::to_string(lineNo), "the box is not numeric");
    }
  }
  std::vector<AnnotatedImage> out;
  out.reserve(all.size());
  for (auto& s : all) {
    fs::path img = dir / "base" / (s.name + ".jpg");
    if (!fs::exists(img)) img = dir / (s.name + ".jpg");
    if (!fs::exists(img)) {
      std::fprintf(stderr, "eval: %s: no image, skipped\n", s.name.c_str());
      continue;
    }
    s.image = img;
    s.labels = fs::path(img).replace_extension(".png");
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<AnnotatedImage> listLabelMapSet(const fs::path& dir) {
  std::vector<fs::path> images;
  for (const auto& e : fs::directory_iterator(dir / "images")) {
    const std::string ext = e.path().extension().string();
    if (e.is_regular_file() && (ext == ".jpg" || ext == ".jpeg" || ext == ".png")) images.push_back(e.path());
  }
  std::sort(images.begin(), images.end());
  std::vector<AnnotatedImage> out;
  for (const auto& p : images) {
    fs::path labels = dir / "labels" / (p.stem().string() + ".png");
    if (!fs::exists(labels)) {
      std::fprintf(stderr, "eval: %s: no label map, skipped\n", p.filename().string().c_str());
      continue;
    }
    out.push_back({p.stem().string(), p, std::move(labels), {}});
  }
  return out;
}

std::vector<cv::Rect2d> colourComponents(const cv::Mat& labels, const cv::Vec3b& colour, int tolerance, double minArea) {
  cv::Mat mask;
  if (labels.channels() == 1) {
    cv::inRange(labels, cv::Scalar(colour[0] - tolerance), cv::Scalar(colour[0] + tolerance), mask);
  } else {
    cv::inRange(labels, cv::Scalar(colour[0] - tolerance, colour[1] - tolerance, colour[2] - tolerance),
                cv::Scalar(colour[0] + tolerance, colour[1] + tolerance, colour[2] + tolerance), mask);
  }
  cv::Mat cc, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, cc, stats, centroids, 8, CV_32S);
  std::vector<cv::Rect2d> out;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < minArea) continue;
    out.emplace_back(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                     stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
  }
  return out;
}

}  // namespace fl::cli
