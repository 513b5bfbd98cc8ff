#include "engine/semantics/wall_evidence.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include <opencv2/imgproc.hpp>
#include <opencv2/ml.hpp>

#include "engine/core/error.h"
#include "engine/core/rng.h"
#include "engine/lattice/window_evidence.h"

namespace fl::semantics {

// One of the two kinds: a forest on hand features, or the U-Net of scripts/train_wall.py. The
// net is the window evidence's architecture and input convention (scripts/train_windows.py), so
// the window model's ONNX loader and forward pass run it unchanged.
struct WallEvidence::Impl {
  cv::Ptr<cv::ml::RTrees> forest;
  std::shared_ptr<lattice::WindowModel> net;
};

namespace {

constexpr int kFeatures = 21;
constexpr long kMaxSamples = 2000000;  // training budget (samples x kFeatures floats)

cv::Mat blur(const cv::Mat& m, double sigma) {
  cv::Mat out;
  cv::GaussianBlur(m, out, {0, 0}, sigma, sigma, cv::BORDER_REFLECT);
  return out;
}

// Local standard deviation of a float image at scale sigma.
cv::Mat localStd(const cv::Mat& m, double sigma) {
  const cv::Mat mu = blur(m, sigma), mu2 = blur(m.mul(m), sigma);
  cv::Mat var = mu2 - mu.mul(mu);
  cv::max(var, 0.0, var);
  cv::sqrt(var, var);
  return var;
}

}  // namespace

void WallEvidenceOptions::Check() const {
  require(long_side >= 32 && long_side <= 1024, "long_side", "must be in [32, 1024]");
  require(samples_per_image >= 10 && samples_per_image <= 100000, "samples_per_image", "must be in [10, 1e5]");
  require(trees >= 1 && trees <= 500, "trees", "must be in [1, 500]");
  require(max_depth >= 1 && max_depth <= 25, "max_depth", "must be in [1, 25]");
  require(min_samples >= 1 && min_samples <= 10000, "min_samples", "must be in [1, 1e4]");
}

cv::Mat wallEvidenceScale(const cv::Mat& image, int long_side) {
  cv::Mat img3;
  if (image.channels() == 1) cv::cvtColor(image, img3, cv::COLOR_GRAY2BGR);
  else img3 = image;
  const double s = static_cast<double>(long_side) / std::max(image.cols, image.rows);
  const cv::Size size(std::max(8, static_cast<int>(std::lround(image.cols * s))),
                      std::max(8, static_cast<int>(std::lround(image.rows * s))));
  cv::Mat out;
  cv::resize(img3, out, size, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

// Per pixel: Lab at two scales (the pixel, its surroundings), the photo's mean Lab subtracted
// (exposure, white balance), texture (local spread of L at two scales, oriented gradient
// energy: a facade is horizontal and vertical edges, foliage is every direction, sky none),
// the row's and column's gradient energy (storeys and piers), and the position (sky above,
// street below, neighbours at the sides of a facade photo).
cv::Mat wallFeatures(const cv::Mat& small) {
  CV_Assert(small.type() == CV_8UC3 && !small.empty());
  cv::Mat f32, lab;
  small.convertTo(f32, CV_32FC3, 1.0 / 255);
  cv::cvtColor(f32, lab, cv::COLOR_BGR2Lab);  // L in [0, 100], a/b in about [-127, 127]
  std::vector<cv::Mat> ch;
  cv::split(lab, ch);
  const cv::Scalar mean = cv::mean(lab);
  cv::Mat gx, gy;
  cv::Sobel(ch[0], gx, CV_32F, 1, 0, 3);
  cv::Sobel(ch[0], gy, CV_32F, 0, 1, 3);
  gx = cv::abs(gx), gy = cv::abs(gy);
  const cv::Mat ex = blur(gx, 3), ey = blur(gy, 3), ex8 = blur(gx, 8), ey8 = blur(gy, 8);
  cv::Mat rowE, colE;
  cv::reduce(gx + gy, rowE, 1, cv::REDUCE_AVG, CV_32F);
  cv::reduce(gx + gy, colE, 0, cv::REDUCE_AVG, CV_32F);
  std::vector<cv::Mat> planes;
  for (int c = 0; c < 3; ++c) planes.push_back(blur(ch[static_cast<std::size_t>(c)], 1.0));
  for (int c = 0; c < 3; ++c) planes.push_back(blur(ch[static_cast<std::size_t>(c)], 4.0));
  for (int c = 0; c < 3; ++c) planes.push_back(planes[static_cast<std::size_t>(c)] - mean[c]);
  planes.push_back(localStd(ch[0], 2.0));
  planes.push_back(localStd(ch[0], 6.0));
  planes.push_back(ex);
  planes.push_back(ey);
  planes.push_back(ex8);
  planes.push_back(ey8);
  const int n = small.rows * small.cols;
  cv::Mat F(n, kFeatures, CV_32F);
  for (int y = 0; y < small.rows; ++y)
    for (int x = 0; x < small.cols; ++x) {
      float* r = F.ptr<float>(y * small.cols + x);
      int k = 0;
      for (const auto& p : planes) r[k++] = p.at<float>(y, x);
      r[k++] = rowE.at<float>(y);
      r[k++] = colE.at<float>(x);
      r[k++] = static_cast<float>((y + 0.5) / small.rows);
      r[k++] = static_cast<float>((x + 0.5) / small.cols);
      r[k++] = static_cast<float>(std::abs((x + 0.5) / small.cols - 0.5));
      r[k++] = static_cast<float>(small.cols) / static_cast<float>(small.rows);  // portrait or landscape
    }
  return F;
}

WallEvidence::WallEvidence() = default;

bool WallEvidence::empty() const {
  return !impl_ || (!impl_->net && (!impl_->forest || !impl_->forest->isTrained()));
}

bool WallEvidence::isNet() const { return impl_ && impl_->net; }

WallEvidence WallEvidence::train(const std::vector<WallTrainingImage>& images, const WallEvidenceOptions& o,
                                 const JobContext& ctx) {
  o.Check();
  if (images.empty()) throw InputError("training set", "has no images");
  if (static_cast<long>(images.size()) * o.samples_per_image > kMaxSamples)
    throw InputError("training set", std::to_string(images.size()) + " images x " +
                                         std::to_string(o.samples_per_image) +
                                         " samples exceed the budget of 2e6 samples; lower samples_per_image");
  Rng rng(o.seed);
  cv::Mat X, Y;
  for (std::size_t i = 0; i < images.size(); ++i) {
    ctx.throwIfCancelled();
    ctx.setProgress(0.5 * static_cast<double>(i) / images.size(), "wall features");
    const auto& t = images[i];
    const std::string where = "training image " + std::to_string(i);
    if (t.image.empty() || t.image.depth() != CV_8U) throw InputError(where, "is empty or not 8-bit");
    if (t.wall.size() != t.image.size() || t.wall.type() != CV_8U ||
        (!t.valid.empty() && (t.valid.size() != t.image.size() || t.valid.type() != CV_8U)))
      throw InputError(where, "its label masks are not 8-bit masks of the image's size");
    const cv::Mat small = wallEvidenceScale(t.image, o.long_side);
    cv::Mat wall, valid;
    cv::resize(t.wall, wall, small.size(), 0, 0, cv::INTER_NEAREST);
    if (t.valid.empty()) valid = cv::Mat(small.size(), CV_8U, cv::Scalar(255));
    else cv::resize(t.valid, valid, small.size(), 0, 0, cv::INTER_NEAREST);
    std::vector<int> idx;
    for (int k = 0; k < small.rows * small.cols; ++k)
      if (valid.at<std::uint8_t>(k / small.cols, k % small.cols)) idx.push_back(k);
    if (idx.empty()) throw InputError(where, "has no labelled pixels");
    const cv::Mat F = wallFeatures(small);
    for (int s = 0; s < o.samples_per_image; ++s) {
      const int k = idx[static_cast<std::size_t>(rng.uniformInt(0, static_cast<int>(idx.size()) - 1))];
      X.push_back(F.row(k));
      Y.push_back(wall.at<std::uint8_t>(k / small.cols, k % small.cols) ? 1.0f : 0.0f);
    }
  }
  ctx.setProgress(0.5, "training the forest");
  auto forest = cv::ml::RTrees::create();
  forest->setMaxDepth(o.max_depth);
  forest->setMinSampleCount(o.min_samples);
  forest->setRegressionAccuracy(0.0f);
  forest->setUseSurrogates(false);
  forest->setCVFolds(0);
  forest->setCalculateVarImportance(false);
  forest->setActiveVarCount(0);  // sqrt(features)
  forest->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER, o.trees, 0.0));
  cv::theRNG().state = o.seed * 2654435761ULL + 1;  // the forest's bootstrap draws from it
  forest->train(cv::ml::TrainData::create(X, cv::ml::ROW_SAMPLE, Y));
  WallEvidence e;
  auto impl = std::make_shared<Impl>();
  impl->forest = forest;
  e.impl_ = impl;
  e.options_ = o;
  e.samples_ = X.rows;
  ctx.setProgress(1.0, "trained");
  return e;
}

WallEvidence WallEvidence::load(const std::filesystem::path& path) {
  WallEvidence e;
  if (path.extension() == ".onnx") {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw InputError(path.string(), "the wall model does not exist (train one with scripts/train_wall.py)");
    auto impl = std::make_shared<Impl>();
    impl->net = lattice::WindowModel::load(path);  // InputError naming the file
    e.impl_ = impl;
    e.options_.long_side = kWallNetSide;
    return e;
  }
  try {
    cv::FileStorage fs(path.string(), cv::FileStorage::READ);
    if (!fs.isOpened()) throw InputError(path.string(), "cannot be opened as a wall model");
    const cv::FileNode meta = fs["facadelab_wall_evidence"];
    if (meta.empty()) throw InputError(path.string(), "is not a facadelab wall model (no facadelab_wall_evidence)");
    e.options_.long_side = static_cast<int>(meta["long_side"]);
    e.samples_ = static_cast<int>(meta["samples"]);
    if (static_cast<int>(meta["features"]) != kFeatures)
      throw InputError(path.string(), "was trained on other features (retrain it)");
    auto impl = std::make_shared<Impl>();
    impl->forest = cv::Algorithm::read<cv::ml::RTrees>(fs["forest"]);
    if (!impl->forest || !impl->forest->isTrained()) throw InputError(path.string(), "holds no trained forest");
    e.impl_ = impl;
    e.options_.Check();
  } catch (const cv::Exception& x) {
    throw InputError(path.string(), std::string("is not a readable wall model: ") + x.what());
  } catch (const OptionError& x) {
    throw InputError(path.string(), x.what());
  }
  return e;
}

void WallEvidence::save(const std::filesystem::path& path) const {
  if (empty()) throw InputError(path.string(), "no trained wall model to save");
  if (isNet()) throw InputError(path.string(), "a wall net is trained and saved by scripts/train_wall.py");
  cv::FileStorage fs(path.string(), cv::FileStorage::WRITE);
  if (!fs.isOpened()) throw InputError(path.string(), "cannot be written");
  fs << "facadelab_wall_evidence" << "{";
  fs << "long_side" << options_.long_side << "features" << kFeatures << "samples" << samples_;
  fs << "trees" << options_.trees << "max_depth" << options_.max_depth << "min_samples" << options_.min_samples;
  fs << "seed" << static_cast<double>(options_.seed);
  fs << "}";
  fs << "forest" << "{";
  impl_->forest->write(fs);
  fs << "}";
}

cv::Mat WallEvidence::predict(const cv::Mat& image) const {
  if (empty()) throw InputError("wall model", "is not trained");
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw InputError("image", "must be 8-bit grey or colour");
  if (impl_->net) {
    lattice::WindowEvidenceOptions wo;
    wo.work_side = kWallNetSide;  // the net's training scale (LONG_SIDE of scripts/train_wall.py)
    // The window evidence's second, finer pass is for windows smaller than the window net knows
    // (it is triggered by the window hypotheses of the heat map); a wall map has no windows to
    // count, and the wall net was trained at kWallNetSide only: one pass.
    wo.fine_scale = 1.0;
    cv::Mat heat = impl_->net->heatmap(image, wo).heat;
    if (mirror_) {
      cv::Mat mirrored, back;
      cv::flip(image, mirrored, 1);
      cv::flip(impl_->net->heatmap(mirrored, wo).heat, back, 1);
      heat = 0.5 * (heat + back);
    }
    cv::Mat full;
    cv::resize(heat, full, image.size(), 0, 0, cv::INTER_LINEAR);
    cv::min(cv::max(full, 0.0), 1.0, full);
    return full;
  }
  const cv::Mat small = wallEvidenceScale(image, options_.long_side);
  cv::Mat out;
  impl_->forest->predict(wallFeatures(small), out);
  cv::Mat p = out.reshape(1, small.rows).clone();
  cv::min(cv::max(p, 0.0), 1.0, p);
  cv::Mat full;
  cv::resize(p, full, image.size(), 0, 0, cv::INTER_LINEAR);
  return full;
}

std::filesystem::path defaultWallModelPath() {
  const char* env = std::getenv("FACADELAB_MODEL_DIR");
  const std::filesystem::path dir = env && *env ? std::filesystem::path(env) : std::filesystem::path(FACADELAB_MODEL_DIR_DEFAULT);
  std::error_code ec;
  for (const char* name : {"wall.onnx", "wall_rtrees.yml.gz"}) {
    const std::filesystem::path p = dir / name;
    if (std::filesystem::exists(p, ec)) return p;
  }
  return {};
}

}  // namespace fl::semantics
