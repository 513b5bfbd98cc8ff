#include "engine/lattice/window_evidence.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <mutex>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/core/error.h"
#include "engine/core/image_convert.h"
#include "engine/lattice/model.h"

#ifndef FACADELAB_MODELS_DIR
#define FACADELAB_MODELS_DIR ""
#endif

namespace fl::lattice {

namespace {
// The input normalisation of scripts/train_windows.py: (BGR - 127.5) / 64.
constexpr double kMean = 127.5;
constexpr double kScale = 1.0 / 64.0;
// The U-Net pools 3 times (4 levels) and the padded input must survive that exactly; its
// training crops were 176 px, a multiple of 16: pad to a multiple of 16 as well.
constexpr int kMultiple = 16;
constexpr const char* kModelName = "windows.onnx";
constexpr double kExtentUnit = 16.0;  // EXTENT_UNIT of train_windows.py
// Inputs above this many pixels (the fine pass) run as tiles of about kTileCore px with
// kTileMargin px of context (a multiple of 16; the net's windows at the fine scale are
// 20-70 px). 600 x 600 keeps every first pass at work_side 512 one forward pass as before.
constexpr double kTileMaxPixels = 600.0 * 600.0;
constexpr int kTileCore = 512;
constexpr int kTileMargin = 48;

double boxIoU(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double inter = (a & b).area();
  const double uni = a.area() + b.area() - inter;
  return uni > 0 ? inter / uni : 0.0;
}

cv::Rect2d boundingBox(const Token& t) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : t.quad) {
    x0 = std::min(x0, p.x); y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x); y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}
}  // namespace

void WindowEvidenceOptions::Check() const {
  require(work_side >= 32 && work_side <= 4096, "work_side", "must be in [32, 4096] px");
  require(threshold > 0 && threshold < 1, "threshold", "must be in (0, 1)");
  require(shrink > 0.1 && shrink <= 1, "shrink", "must be in (0.1, 1]");
  for (double t : extra_thresholds) require(t > 0 && t < 1, "extra_thresholds", "must be in (0, 1)");
  require(min_area >= 1, "min_area", "must be >= 1 px");
  require(max_tokens >= 1, "max_tokens", "must be >= 1");
  require(unary_weight >= 0, "unary_weight", "must be >= 0");
  require(gamma >= 0, "gamma", "must be >= 0");
  require(beta > 0, "beta", "must be > 0");
  require(unary_clamp > 0 && unary_clamp < 0.5, "unary_clamp", "must be in (0, 0.5)");
  require(fine_scale >= 1 && fine_scale <= 4, "fine_scale", "must be in [1, 4]");
  require(work_side * fine_scale <= 4096, "fine_scale", "work_side x fine_scale must be at most 4096 px");
  require(fine_max_window >= 0, "fine_max_window", "must be >= 0 px");
  require(fine_min_tokens >= 0, "fine_min_tokens", "must be >= 0");
}

double WindowHeatmap::meanIn(const cv::Rect2d& box) const {
  if (heat.empty() || integral.empty()) return 0.0;
  const int x0 = std::clamp(static_cast<int>(std::floor(box.x * scale)), 0, heat.cols);
  const int y0 = std::clamp(static_cast<int>(std::floor(box.y * scale)), 0, heat.rows);
  int x1 = std::clamp(static_cast<int>(std::ceil((box.x + box.width) * scale)), 0, heat.cols);
  int y1 = std::clamp(static_cast<int>(std::ceil((box.y + box.height) * scale)), 0, heat.rows);
  if (x1 <= x0 || y1 <= y0) {
    // Thinner than a heat pixel: the pixel under its centre, if inside.
    if (x0 >= heat.cols || y0 >= heat.rows) return 0.0;
    x1 = x0 + 1;
    y1 = y0 + 1;
  }
  const double s = integral.at<double>(y1, x1) - integral.at<double>(y0, x1) - integral.at<double>(y1, x0) +
                   integral.at<double>(y0, x0);
  return s / (static_cast<double>(x1 - x0) * (y1 - y0));
}

double WindowHeatmap::windowness(const Token& t, double shrink) const {
  const cv::Rect2d b = boundingBox(t);
  const double w = b.width * shrink, h = b.height * shrink;
  return meanIn({b.x + 0.5 * (b.width - w), b.y + 0.5 * (b.height - h), w, h});
}

WindowHeatmap WindowHeatmap::rescaled(double factor) const {
  WindowHeatmap m = *this;  // the extent is in heat px: unchanged
  m.scale = scale / factor;
  return m;
}

struct WindowModel::Impl {
  std::mutex mutex;
  cv::dnn::Net net;
};

WindowModel::~WindowModel() = default;

std::shared_ptr<WindowModel> WindowModel::load(const std::filesystem::path& onnx) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(onnx, ec))
    throw InputError(onnx.string(), "the window model does not exist (train one with scripts/train_windows.py, "
                                    "or use --evidence none)");
  const auto t0 = std::chrono::steady_clock::now();
  std::shared_ptr<WindowModel> m(new WindowModel());
  m->impl_ = std::make_unique<Impl>();
  try {
    m->impl_->net = cv::dnn::readNetFromONNX(onnx.string());
  } catch (const cv::Exception& e) {
    throw InputError(onnx.string(), std::string("OpenCV cannot read the window model: ") + e.what());
  }
  if (m->impl_->net.empty()) throw InputError(onnx.string(), "OpenCV read an empty network from the window model");
  m->impl_->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  m->impl_->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  m->path_ = onnx;
  m->load_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

WindowHeatmap WindowModel::pass(const cv::Mat& bgr, int side, const JobContext& ctx) const {
  // The resize of scripts/windows_prep.cpp: long side `side`, rounded sizes.
  const double s = static_cast<double>(side) / std::max(bgr.cols, bgr.rows);
  const cv::Size size(std::max(1, static_cast<int>(bgr.cols * s + 0.5)), std::max(1, static_cast<int>(bgr.rows * s + 0.5)));
  cv::Mat small;
  cv::resize(bgr, small, size, 0, 0, s < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  if (static_cast<double>(small.rows) * small.cols > kTileMaxPixels) {
    // Larger than a tile (the fine pass): the net runs on tiles of about kTileCore px, each
    // with kTileMargin px of context on its inner sides, and each tile's core is kept. Tile
    // origins stay on the pooling grid (multiples of 16), so away from the image's border a
    // tile computes what the whole image would; OpenCV's forward pass on one large input is
    // slower per pixel than on tiles (CMP 1024 x 704: 1.4 s against 0.9 s on one core) and
    // its buffers grow with the input, a tile's do not.
    WindowHeatmap m;
    m.heat = cv::Mat(small.size(), CV_32F, cv::Scalar(0));
    cv::Mat extent;
    const int nx = (small.cols + kTileCore - 1) / kTileCore, ny = (small.rows + kTileCore - 1) / kTileCore;
    const auto edge = [](int len, int n, int i) {
      return std::min(len, ((len * i / n + kMultiple - 1) / kMultiple) * kMultiple);
    };
    for (int ty = 0; ty < ny; ++ty)
      for (int tx = 0; tx < nx; ++tx) {
        const cv::Rect core(edge(small.cols, nx, tx), edge(small.rows, ny, ty),
                            edge(small.cols, nx, tx + 1) - edge(small.cols, nx, tx),
                            edge(small.rows, ny, ty + 1) - edge(small.rows, ny, ty));
        if (core.area() <= 0) continue;
        const cv::Rect tile = cv::Rect(core.x - kTileMargin, core.y - kTileMargin, core.width + 2 * kTileMargin,
                                       core.height + 2 * kTileMargin) &
                              cv::Rect(0, 0, small.cols, small.rows);
        const WindowHeatmap t = forward(small(tile).clone(), ctx);
        const cv::Rect in(core.x - tile.x, core.y - tile.y, core.width, core.height);
        t.heat(in).copyTo(m.heat(core));
        if (!t.extent.empty()) {
          if (extent.empty()) extent = cv::Mat(small.size(), CV_32FC2, cv::Scalar(1, 1));
          t.extent(in).copyTo(extent(core));
        }
      }
    m.extent = extent;
    m.scale = static_cast<double>(small.cols) / bgr.cols;
    return m;
  }
  WindowHeatmap m = forward(small, ctx);
  m.scale = static_cast<double>(small.cols) / bgr.cols;
  return m;
}

WindowHeatmap WindowModel::forward(const cv::Mat& small, const JobContext& ctx) const {
  const int padR = (kMultiple - small.rows % kMultiple) % kMultiple + std::max(0, 2 * kMultiple - small.rows);
  const int padC = (kMultiple - small.cols % kMultiple) % kMultiple + std::max(0, 2 * kMultiple - small.cols);
  cv::Mat padded;
  cv::copyMakeBorder(small, padded, 0, padR, 0, padC, cv::BORDER_REPLICATE);
  const cv::Mat blob = cv::dnn::blobFromImage(padded, kScale, cv::Size(), cv::Scalar(kMean, kMean, kMean), false, false);
  ctx.throwIfCancelled();
  cv::Mat out;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->net.setInput(blob);
    out = impl_->net.forward();
  }
  if (out.dims != 4 || (out.size[1] != 1 && out.size[1] != 3) || out.size[2] != padded.rows ||
      out.size[3] != padded.cols)
    throw InputError(path_.string(), "the window model's output is not a 1- or 3-channel map of its input's size");
  WindowHeatmap m;
  const cv::Rect roi(0, 0, small.cols, small.rows);
  m.heat = cv::Mat(padded.rows, padded.cols, CV_32F, out.ptr<float>(0, 0))(roi).clone();
  if (out.size[1] == 3) {
    // Channels 1, 2: log(box width / 16), log(box height / 16) at the work scale (train_windows.py).
    cv::Mat lw = cv::Mat(padded.rows, padded.cols, CV_32F, out.ptr<float>(0, 1))(roi).clone();
    cv::Mat lh = cv::Mat(padded.rows, padded.cols, CV_32F, out.ptr<float>(0, 2))(roi).clone();
    for (cv::Mat* c : {&lw, &lh}) {
      cv::min(*c, 6.0, *c);  // at most 16 e^6 px: a garbage value cannot overflow
      cv::exp(*c, *c);
      *c *= kExtentUnit;
    }
    cv::merge(std::vector<cv::Mat>{lw, lh}, m.extent);
  }
  return m;
}

bool needsFinePass(const WindowHeatmap& m, const WindowEvidenceOptions& options, double* medianSide) {
  if (medianSide) *medianSide = 0;
  if (options.fine_scale <= 1.0) return false;
  WindowEvidenceOptions o = options;
  o.extra_thresholds.clear();
  o.use_extent = false;
  const std::vector<Token> toks = windowTokens(m, o);
  if (static_cast<int>(toks.size()) < options.fine_min_tokens) return true;
  std::vector<double> sides;
  sides.reserve(toks.size());
  for (const Token& t : toks) {
    const cv::Rect2d b = boundingBox(t);
    sides.push_back(std::min(b.width, b.height) * m.scale / m.work_factor);  // work px
  }
  std::nth_element(sides.begin(), sides.begin() + static_cast<std::ptrdiff_t>(sides.size() / 2), sides.end());
  const double med = sides[sides.size() / 2];
  if (medianSide) *medianSide = med;
  return med < options.fine_max_window;
}

WindowHeatmap WindowModel::heatmap(const cv::Mat& image, const WindowEvidenceOptions& options,
                                   const JobContext& ctx) const {
  options.Check();
  if (image.empty()) throw InputError("image", "the image is empty");
  cv::Mat bgr = toBgr(image);
  if (bgr.depth() != CV_8U) {
    double lo = 0, hi = 0;
    cv::minMaxLoc(bgr.reshape(1), &lo, &hi);
    bgr.convertTo(bgr, CV_8U, hi <= 1.0 ? 255.0 : 1.0);  // float images in [0, 1] or [0, 255]
  }
  WindowHeatmap m = pass(bgr, options.work_side, ctx);
  if (needsFinePass(m, options, nullptr)) {
    // The fine pass (WindowEvidenceOptions::fine_scale): the net on the image at fine_scale x
    // work_side (at most 4096 px, Check), fused at its resolution: per pixel the larger heat,
    // the extent of the map that gave it (in fine heat px).
    const int fineSide = static_cast<int>(std::lround(options.work_side * options.fine_scale));
    const WindowHeatmap f = pass(bgr, fineSide, ctx);
    const double factor = f.scale / m.scale;
    cv::Mat coarse;
    cv::resize(m.heat, coarse, f.heat.size(), 0, 0, cv::INTER_LINEAR);
    if (!m.extent.empty() && !f.extent.empty()) {
      cv::Mat ce;
      cv::resize(m.extent, ce, f.heat.size(), 0, 0, cv::INTER_LINEAR);
      ce *= factor;
      cv::Mat fe = f.extent.clone();
      ce.copyTo(fe, coarse > f.heat);
      m.extent = fe;
    } else {
      m.extent.release();
    }
    m.heat = cv::max(coarse, f.heat);
    m.scale = f.scale;
    m.work_factor = factor;
  }
  cv::integral(m.heat, m.integral, CV_64F);
  return m;
}

std::vector<Token> windowTokens(const WindowHeatmap& h, const WindowEvidenceOptions& options) {
  options.Check();
  std::vector<Token> all;
  if (h.heat.empty()) return all;
  const double minArea = options.min_area * h.work_factor * h.work_factor;  // work px -> heat px
  std::vector<double> thresholds{options.threshold};
  thresholds.insert(thresholds.end(), options.extra_thresholds.begin(), options.extra_thresholds.end());
  cv::Mat baseLabels;  // components at `threshold`
  for (std::size_t ti = 0; ti < thresholds.size(); ++ti) {
    const double t = thresholds[ti];
    cv::Mat mask = h.heat > t;
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 4, CV_32S);
    // At a higher threshold only the components that split a base component count (merged
    // neighbours); a base component that merely shrinks would add a smaller copy of itself.
    std::vector<int> parent(static_cast<std::size_t>(n), 0), children;
    if (ti == 0) {
      baseLabels = labels;
    } else {
      for (int r = 0; r < labels.rows; ++r) {
        const int* l = labels.ptr<int>(r);
        const int* b = baseLabels.ptr<int>(r);
        for (int c = 0; c < labels.cols; ++c)
          if (l[c] > 0) parent[static_cast<std::size_t>(l[c])] = b[c];
      }
      int maxBase = 0;
      for (int k = 1; k < n; ++k) maxBase = std::max(maxBase, parent[static_cast<std::size_t>(k)]);
      children.assign(static_cast<std::size_t>(maxBase + 1), 0);
      for (int k = 1; k < n; ++k)
        if (stats.at<int>(k, cv::CC_STAT_AREA) >= minArea) ++children[static_cast<std::size_t>(parent[static_cast<std::size_t>(k)])];
    }
    std::vector<double> sum(static_cast<std::size_t>(n), 0.0);
    // Heat-weighted centroid and predicted size per component (extent models).
    const bool ext = options.use_extent && !h.extent.empty();
    std::vector<cv::Vec4d> moments(ext ? static_cast<std::size_t>(n) : 0, cv::Vec4d(0, 0, 0, 0));
    for (int r = 0; r < labels.rows; ++r) {
      const int* l = labels.ptr<int>(r);
      const float* v = h.heat.ptr<float>(r);
      const cv::Vec2f* e = ext ? h.extent.ptr<cv::Vec2f>(r) : nullptr;
      for (int c = 0; c < labels.cols; ++c)
        if (l[c] > 0) {
          sum[static_cast<std::size_t>(l[c])] += v[c];
          if (ext) moments[static_cast<std::size_t>(l[c])] += cv::Vec4d(v[c] * (c + 0.5), v[c] * (r + 0.5), v[c] * e[c][0], v[c] * e[c][1]);
        }
    }
    for (int k = 1; k < n; ++k) {
      const int area = stats.at<int>(k, cv::CC_STAT_AREA);
      if (area < minArea) continue;
      if (ti > 0 && children[static_cast<std::size_t>(parent[static_cast<std::size_t>(k)])] < 2) continue;
      const double x = stats.at<int>(k, cv::CC_STAT_LEFT), y = stats.at<int>(k, cv::CC_STAT_TOP);
      const double w = stats.at<int>(k, cv::CC_STAT_WIDTH), hh = stats.at<int>(k, cv::CC_STAT_HEIGHT);
      // Grown back around its centre by 1/shrink, heat pixels -> coordinates; or the
      // regressed box around the heat-weighted centroid.
      double cx = (x + 0.5 * w) / h.scale, cy = (y + 0.5 * hh) / h.scale;
      double W = w / options.shrink / h.scale, H = hh / options.shrink / h.scale;
      const double mass = sum[static_cast<std::size_t>(k)];
      const auto push = [&](double x0, double y0, double bw, double bh) {
        Token tok = tokenFromRect({x0, y0, bw, bh}, mass / area);
        tok.alignment = tok.score;
        tok.coverage = 1.0;
        all.push_back(tok);
      };
      if (!ext || options.extent_mode != WindowEvidenceOptions::ExtentMode::Extent) push(cx - 0.5 * W, cy - 0.5 * H, W, H);
      if (ext && mass > 0) {
        const cv::Vec4d& m = moments[static_cast<std::size_t>(k)];
        cx = m[0] / mass / h.scale;
        cy = m[1] / mass / h.scale;
        W = m[2] / mass / h.scale;
        H = m[3] / mass / h.scale;
        push(cx - 0.5 * W, cy - 0.5 * H, W, H);
      }
    }
  }
  std::stable_sort(all.begin(), all.end(), [](const Token& a, const Token& b) { return a.score > b.score; });
  std::vector<Token> kept;
  std::vector<cv::Rect2d> boxes;
  for (const Token& t : all) {
    const cv::Rect2d b = boundingBox(t);
    bool dup = false;
    for (const auto& k : boxes)
      if (boxIoU(b, k) > 0.85) {
        dup = true;
        break;
      }
    if (dup) continue;
    kept.push_back(t);
    boxes.push_back(b);
    if (static_cast<int>(kept.size()) >= options.max_tokens) break;
  }
  return kept;
}

void attachEvidence(LatticeGraph& g, const WindowHeatmap* h, const WindowEvidenceOptions& options) {
  if (!h || h->heat.empty() || options.unary_weight <= 0) {
    g.unary.clear();
    return;
  }
  g.unary.assign(static_cast<std::size_t>(g.size()), 0.0);
  const double c = options.unary_clamp;
  for (int i = 0; i < g.size(); ++i) {
    const double p = std::clamp(h->windowness(g.tokens[static_cast<std::size_t>(i)], options.shrink), c, 1.0 - c);
    g.unary[static_cast<std::size_t>(i)] = options.unary_weight * std::log(p / (1.0 - p));
  }
}

std::vector<std::filesystem::path> windowModelSearchPath() {
  std::vector<std::filesystem::path> out;
  if (const char* env = std::getenv("FACADELAB_WINDOW_MODEL"); env && *env) out.emplace_back(env);
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec && !exe.empty()) {
    const std::filesystem::path dir = exe.parent_path();
    out.push_back(dir / kModelName);
    out.push_back(dir.parent_path() / "share" / "facadelab" / "models" / kModelName);
  }
  if (std::string(FACADELAB_MODELS_DIR).size() > 0) out.push_back(std::filesystem::path(FACADELAB_MODELS_DIR) / kModelName);
  return out;
}

std::optional<std::filesystem::path> findWindowModel() {
  for (const auto& p : windowModelSearchPath()) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec)) return p;
  }
  return std::nullopt;
}

}  // namespace fl::lattice
