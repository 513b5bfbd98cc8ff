#include "engine/aerial/road_likelihood.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <mutex>
#include <string>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"

#ifndef FACADELAB_MODELS_DIR
#define FACADELAB_MODELS_DIR ""
#endif

namespace fl::aerial {

namespace {
constexpr const char* kModelName = "roads.onnx";
// The net pools 3 times: the padded input must be a multiple of 8.
constexpr int kMultiple = 8;

// Loaded nets by path: eval trace scores dozens of tracks on one tile. cv::dnn::Net is not
// safe to run from two threads at once, hence the lock around forward() as well.
std::mutex& netMutex() {
  static std::mutex m;
  return m;
}
cv::dnn::Net& netFor(const std::filesystem::path& model) {
  static std::map<std::string, cv::dnn::Net> nets;
  const std::string key = model.string();
  auto it = nets.find(key);
  if (it != nets.end()) return it->second;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(model, ec))
    throw InputError(key, "no such road model file (ONNX)");
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNetFromONNX(key);
  } catch (const cv::Exception& e) {
    throw InputError(key, std::string("OpenCV cannot read the road model: ") + e.what());
  }
  if (net.empty()) throw InputError(key, "OpenCV read an empty network from the road model");
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return nets.emplace(key, std::move(net)).first->second;
}
}  // namespace

std::filesystem::path defaultRoadModel() {
  std::vector<std::filesystem::path> candidates;
  if (const char* env = std::getenv("FACADELAB_ROAD_MODEL"); env && *env) candidates.emplace_back(env);
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec && !exe.empty()) {
    candidates.push_back(exe.parent_path() / kModelName);
    candidates.push_back(exe.parent_path().parent_path() / "share" / "facadelab" / "models" / kModelName);
  }
  if (std::string(FACADELAB_MODELS_DIR).size() > 0)
    candidates.push_back(std::filesystem::path(FACADELAB_MODELS_DIR) / kModelName);
  for (const auto& p : candidates)
    if (std::filesystem::is_regular_file(p, ec)) return p;
  return {};
}

cv::Mat roadNetInput(const cv::Mat& image) {
  if (image.empty()) throw InputError("road likelihood", "the map image is empty");
  cv::Mat gray;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4) cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else gray = image;
  cv::Mat f;
  gray.convertTo(f, CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(f, mean, sd);
  f = (f - mean[0]) / std::max(sd[0], 1.0);
  return f;
}

cv::Mat roadProbability(const cv::Mat& image, const std::filesystem::path& model,
                        long long max_pixels) {
  if (image.empty()) throw InputError("road likelihood", "the map image is empty");
  if (static_cast<long long>(image.rows) * image.cols > max_pixels)
    throw InputError("road likelihood", "the map is " + std::to_string(image.cols) + " x " +
                std::to_string(image.rows) + " px at the working resolution, above the budget of " +
                std::to_string(max_pixels) + " px");
  const cv::Mat f = roadNetInput(image);
  const int W = (f.cols + kMultiple - 1) / kMultiple * kMultiple;
  const int H = (f.rows + kMultiple - 1) / kMultiple * kMultiple;
  cv::Mat padded;
  cv::copyMakeBorder(f, padded, 0, H - f.rows, 0, W - f.cols, cv::BORDER_REFLECT_101);
  const cv::Mat blob = cv::dnn::blobFromImage(padded);
  cv::Mat out;
  {
    std::lock_guard lock(netMutex());
    cv::dnn::Net& net = netFor(model);
    net.setInput(blob);
    out = net.forward().clone();
  }
  if (out.dims != 4 || out.size[2] != H || out.size[3] != W)
    throw InputError(model.string(), "the road model's output is not one probability per pixel");
  const cv::Mat p(H, W, CV_32F, out.ptr<float>(0, 0));
  return p(cv::Rect(0, 0, f.cols, f.rows)).clone();
}

cv::Mat centrelineProbability(cv::Size size, const std::vector<std::vector<cv::Point2d>>& linesPx,
                              double sigmaPx) {
  // Distance to the lines: rasterise them (sub-pixel through 4 bits of shift), then the
  // Euclidean distance transform of the complement.
  cv::Mat lines(size, CV_8U, cv::Scalar(255));
  constexpr int kShift = 4;
  const double s = 1 << kShift;
  for (const auto& l : linesPx)
    for (std::size_t i = 1; i < l.size(); ++i)
      cv::line(lines, cv::Point(cvRound(l[i - 1].x * s), cvRound(l[i - 1].y * s)),
               cv::Point(cvRound(l[i].x * s), cvRound(l[i].y * s)), cv::Scalar(0), 1, cv::LINE_8,
               kShift);
  cv::Mat d;
  cv::distanceTransform(lines, d, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat out;
  cv::multiply(d, d, out, -1.0 / (2.0 * sigmaPx * sigmaPx));
  cv::exp(out, out);
  return out;
}

float sampleBilinear(const cv::Mat& r, double x, double y, float outside) {
  if (!(x >= 0 && y >= 0 && x <= r.cols - 1 && y <= r.rows - 1)) return outside;
  const int x0 = std::min(static_cast<int>(x), r.cols - 2 < 0 ? 0 : r.cols - 2);
  const int y0 = std::min(static_cast<int>(y), r.rows - 2 < 0 ? 0 : r.rows - 2);
  const int x1 = std::min(x0 + 1, r.cols - 1), y1 = std::min(y0 + 1, r.rows - 1);
  const float u = static_cast<float>(x - x0), v = static_cast<float>(y - y0);
  const float* a = r.ptr<float>(y0);
  const float* b = r.ptr<float>(y1);
  return (1 - v) * ((1 - u) * a[x0] + u * a[x1]) + v * ((1 - u) * b[x0] + u * b[x1]);
}

}  // namespace fl::aerial
