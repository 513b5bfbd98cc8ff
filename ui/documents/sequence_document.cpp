#include "ui/documents/sequence_document.h"

#include <algorithm>
#include <cstring>

#include <QBuffer>
#include <QByteArray>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "engine/io/image_io.h"
#include "engine/io/project.h"
#include "ui/views/image_convert.h"

namespace fl::ui {
namespace {

// Layer z order: mosaic products at the bottom, the frame above, the mask on top.
constexpr int kZMedian = 0, kZStage1 = 2, kZClean = 4, kZMad = 10, kZMotion = 11, kZApp = 12,
              kZBuilding = 13, kZSource = 15, kZCoverage = 20, kZFrame = 30, kZMask = 40, kZOmega = 45;
// Ω as the brush edits it: cyan, distinct from the MAD mask's red.
constexpr QRgb kOmegaRgba = qRgba(0, 200, 255, 150);

QTransform toQTransform(const fl::geometry::Homography& h) {
  // QTransform(m11, m12, m13, m21, ...) maps row vectors: x' = m11 x + m21 y + m31.
  return QTransform(h(0, 0), h(1, 0), h(2, 0), h(0, 1), h(1, 1), h(2, 1), h(0, 2), h(1, 2),
                    h(2, 2));
}

// The options a project saves, by key: one list serves the writer and the reader (`visit(key,
// field)` for each field of `o`, const or not).
template <class O, class Visit>
void visitMosaicOptions(O& o, Visit&& visit) {
  visit("features", o.features);
  visit("max_features", o.max_features);
  visit("ransac_reproj_px", o.ransac_reproj_px);
  visit("reference", o.reference);
  visit("max_mosaic_pixels", o.max_mosaic_pixels);
}

template <class O, class Visit>
void visitCleanOptions(O& o, Visit&& visit) {
  visit("appearance", o.appearance);
  visit("patch", o.patch);
  visit("stage2_patch", o.stage2_patch);
  visit("tau_motion", o.tau_motion);
  visit("T_motion", o.T_motion);
  visit("pca_components", o.pca_components);
  visit("knn_k", o.knn_k);
  visit("knn_threshold", o.knn_threshold);
  visit("svm_gamma", o.svm_gamma);
  visit("stage2_search", o.stage2_search);
  visit("blend", o.blend);
  visit("seed", o.seed);
}

nlohmann::json optionsToJson(const fl::pipeline::MosaicJobOptions& o) {
  nlohmann::json j = nlohmann::json::object();
  visitMosaicOptions(o, [&j](const char* key, const auto& v) { j[key] = v; });
  return j;
}

fl::pipeline::MosaicJobOptions optionsFromJson(const nlohmann::json& j) {
  fl::pipeline::MosaicJobOptions o;
  if (!j.is_object()) return o;
  visitMosaicOptions(o, [&j](const char* key, auto& v) { v = j.value(key, v); });
  return o;
}

}  // namespace

nlohmann::json cleanOptionsToJson(const fl::pipeline::CleanJobOptions& o) {
  nlohmann::json j = nlohmann::json::object();
  visitCleanOptions(o, [&j](const char* key, const auto& v) { j[key] = v; });
  return j;
}

fl::pipeline::CleanJobOptions cleanOptionsFromJson(const nlohmann::json& j) {
  fl::pipeline::CleanJobOptions o;
  if (!j.is_object()) return o;
  // A hand-edited value of the wrong type falls back to the default rather than failing the
  // whole project.
  visitCleanOptions(o, [&j](const char* key, auto& v) {
    try {
      v = j.value(key, v);
    } catch (const nlohmann::json::exception&) {
    }
  });
  return o;
}

std::string encodeMaskPng(const cv::Mat& mask) {
  if (mask.empty()) return {};
  CV_Assert(mask.type() == CV_8U);
  QImage img(mask.cols, mask.rows, QImage::Format_Grayscale8);
  for (int y = 0; y < mask.rows; ++y) std::memcpy(img.scanLine(y), mask.ptr(y), size_t(mask.cols));
  QByteArray bytes;
  QBuffer buf(&bytes);
  buf.open(QIODevice::WriteOnly);
  img.save(&buf, "PNG");
  return bytes.toBase64().toStdString();
}

cv::Mat decodeMaskPng(const std::string& base64) {
  const QByteArray bytes = QByteArray::fromBase64(QByteArray::fromStdString(base64));
  QImage img;
  if (!img.loadFromData(bytes, "PNG")) return {};
  img = img.convertToFormat(QImage::Format_Grayscale8);
  cv::Mat m(img.height(), img.width(), CV_8U);
  for (int y = 0; y < m.rows; ++y) {
    const uchar* src = img.constScanLine(y);
    uchar* dst = m.ptr(y);
    for (int x = 0; x < m.cols; ++x) dst[x] = src[x] > 127 ? 255 : 0;
  }
  return m;
}

SequenceDocument::SequenceDocument(QObject* parent) : Document(QStringLiteral("sequence"), parent) {}

void SequenceDocument::setSource(const std::filesystem::path& folder,
                                 const std::vector<std::filesystem::path>& files,
                                 const QStringList& excluded) {
  undoStack()->clear();
  folder_ = folder;
  sourceProblem_.clear();
  frames_.clear();
  images_.clear();
  mosaic_.reset();
  clean_.reset();
  cleanCache_.reset();
  maskEdit_.release();
  maskEditThreshold_ = 0.0;
  unreadMaskEdit_.reset();
  omegaOverlay_ = {};
  current_ = -1;
  clearLayers();
  for (const auto& f : files) {
    SequenceFrame frame;
    frame.name = QString::fromStdString(f.filename().string());
    frame.path = f;
    frame.included = !excluded.contains(frame.name);
    frames_.push_back(std::move(frame));
  }
  Q_EMIT framesReset();
  Q_EMIT mosaicChanged();
  Q_EMIT cleanChanged();
  Q_EMIT maskEditChanged();
  Q_EMIT contentReset();
}

void SequenceDocument::setLoadedFrames(std::vector<cv::Mat> images, const QList<QImage>& thumbnails) {
  images_ = std::move(images);
  for (int i = 0; i < frames_.size() && i < thumbnails.size(); ++i) frames_[i].thumbnail = thumbnails[i];
  Q_EMIT framesLoaded();
  if (!images_.empty()) showFrame(current_ >= 0 ? current_ : 0);
}

int SequenceDocument::includedCount() const {
  int n = 0;
  for (const auto& f : frames_) n += f.included ? 1 : 0;
  return n;
}

QStringList SequenceDocument::excludedNames() const {
  QStringList out;
  for (const auto& f : frames_) {
    if (!f.included) out << f.name;
  }
  return out;
}

void SequenceDocument::setFrameIncluded(int index, bool included) {
  if (index < 0 || index >= frames_.size() || frames_[index].included == included) return;
  frames_[index].included = included;
  Q_EMIT frameIncludedChanged(index);
}

void SequenceDocument::showFrame(int index) {
  if (index < 0 || index >= frameCount()) return;
  current_ = index;
  updateFrameLayer();
  Q_EMIT currentFrameChanged(index);
}

void SequenceDocument::updateFrameLayer() {
  if (current_ < 0 || current_ >= static_cast<int>(images_.size())) return;
  Layer l;
  l.key = QStringLiteral("frame");
  l.name = tr("Frame %1 (%2)").arg(current_ + 1).arg(frames_[current_].name);
  l.image = toQImage(images_[static_cast<size_t>(current_)]);
  l.z = kZFrame;
  // Over a mosaic, the frame is drawn where it landed (its frame -> mosaic homography).
  if (mosaic_) {
    const int k = static_cast<int>(mosaic_->frameNames.indexOf(frames_[current_].name));
    if (k >= 0 && k < static_cast<int>(mosaic_->result.frames.size())) {
      l.transform = toQTransform(mosaic_->result.frames[static_cast<size_t>(k)].to_mosaic);
    }
  }
  const bool hadLayer = layer(l.key) != nullptr;
  setLayer(std::move(l));
  // With a mosaic, the frame starts hidden so that the median is what one sees.
  if (!hadLayer && mosaic_) setLayerVisible(QStringLiteral("frame"), false);
}

void SequenceDocument::setMosaicOptions(const fl::pipeline::MosaicJobOptions& options) {
  options_ = options;
  Q_EMIT mosaicOptionsChanged();
}

void SequenceDocument::setMosaic(std::shared_ptr<const MosaicData> mosaic) {
  mosaic_ = std::move(mosaic);
  if (!mosaic_) {
    for (const char* key : {"median", "mad", "mask", "coverage"}) removeLayer(QString::fromLatin1(key));
  } else {
    const bool first = layer(QStringLiteral("median")) == nullptr;
    setLayer({QStringLiteral("median"), tr("Median"), mosaic_->median, {}, kZMedian, true, 1.0});
    setLayer({QStringLiteral("mad"), tr("MAD"), mosaic_->mad, {}, kZMad, false, 1.0});
    setLayer({QStringLiteral("coverage"), tr("Coverage"), mosaic_->coverage, {}, kZCoverage, false, 1.0});
    setLayer({QStringLiteral("mask"), tr("Mask (MAD > mean)"), mosaic_->mask, {}, kZMask, false, 0.6});
    if (first) setLayerVisible(QStringLiteral("frame"), false);
  }
  updateFrameLayer();
  updateOmegaLayer();
  Q_EMIT mosaicChanged();
}

void SequenceDocument::setCleanOptions(const fl::pipeline::CleanJobOptions& options) {
  cleanOptions_ = options;
  cleanOptions_.mask_edit.release();  // the edit lives in maskEdit_
  Q_EMIT cleanOptionsChanged();
}

void SequenceDocument::setClean(std::shared_ptr<const CleanData> clean) {
  const bool newResult = clean && clean != clean_;
  clean_ = std::move(clean);
  if (!clean_) {
    for (const char* key : {"stage1", "clean", "source", "likelihood", "papp", "pmotion"})
      removeLayer(QString::fromLatin1(key));
  } else {
    const bool first = layer(QStringLiteral("clean")) == nullptr;
    setLayer({QStringLiteral("stage1"), tr("Stage 1 (timeline)"), clean_->stage1, {}, kZStage1, false, 1.0});
    // §4.2 building likelihood of the view Stage 1 picks at each pixel (Fig. 4.11 colours).
    auto keepVisible = [this](const char* key) {
      const Layer* l = layer(QString::fromLatin1(key));
      return l && l->visible;
    };
    const struct {
      const char* key;
      QString name;
      const QImage* image;
      int z;
    } likelihood[] = {{"likelihood", tr("Building likelihood B = p_motion · p_app"), &clean_->likelihood, kZBuilding},
                      {"papp", tr("Appearance likelihood p_app"), &clean_->likelihoodApp, kZApp},
                      {"pmotion", tr("Motion likelihood p_motion"), &clean_->likelihoodMotion, kZMotion}};
    for (const auto& l : likelihood) {
      if (l.image->isNull()) {
        removeLayer(QString::fromLatin1(l.key));
        continue;
      }
      setLayer({QString::fromLatin1(l.key), l.name, *l.image, {}, l.z, keepVisible(l.key), 0.8});
    }
    setLayer({QStringLiteral("clean"), tr("Clean"), clean_->clean, {}, kZClean, true, 1.0});
    setLayer({QStringLiteral("source"), tr("Source frame"), clean_->source, {}, kZSource, false, 1.0});
    if (first) {
      // What one wants to see first is the result.
      setLayerVisible(QStringLiteral("clean"), true);
      setLayerVisible(QStringLiteral("mask"), false);
    }
  }
  updateOmegaLayer();
  // A result that just landed is what the user ran Clean for: Ω (the MAD mask, or the edited Ω
  // that stayed drawn after a threshold drag) no longer covers it; the layer list brings it back.
  if (newResult) {
    setLayerVisible(QStringLiteral("omega"), false);
    setLayerVisible(QStringLiteral("mask"), false);
  }
  Q_EMIT cleanChanged();
}

cv::Mat SequenceDocument::effectiveOmega() const {
  if (!maskEdit_.empty()) return maskEdit_;
  if (clean_ && !clean_->result.omega.empty()) return clean_->result.omega;
  if (mosaic_ && !mosaic_->result.mask.empty()) return mosaic_->result.mask;
  return {};
}

void SequenceDocument::setMaskEdit(cv::Mat mask, double threshold) {
  maskEdit_ = std::move(mask);
  maskEditThreshold_ = maskEdit_.empty() ? 0.0 : std::max(0.0, threshold);
  if (!maskEdit_.empty()) unreadMaskEdit_.reset();
  updateOmegaLayer();
  Q_EMIT maskEditChanged();
}

void SequenceDocument::setMaskEditRect(const cv::Rect& rect, const cv::Mat& patch) {
  if (maskEdit_.empty()) return;
  const cv::Rect r = rect & cv::Rect(0, 0, maskEdit_.cols, maskEdit_.rows);
  if (r != rect || patch.size() != rect.size()) return;
  patch.copyTo(maskEdit_(r));
  updateOmegaLayer(r);
  Q_EMIT maskEditChanged();
}

cv::Mat& SequenceDocument::maskEditForPainting() {
  if (maskEdit_.empty()) {
    const cv::Mat base = effectiveOmega();
    if (!base.empty()) maskEdit_ = base.clone();
  }
  return maskEdit_;
}

void SequenceDocument::maskEditPainted(const cv::Rect& rect) {
  updateOmegaLayer(rect);
  Q_EMIT maskEditChanged();
}

void SequenceDocument::updateOmegaLayer(const cv::Rect& dirty) {
  // Before an edit or a clean, Ω is the MAD mask, already the "mask" layer: no duplicate.
  const cv::Mat omega = (mosaic_ || clean_) && (!maskEdit_.empty() || clean_) ? effectiveOmega() : cv::Mat();
  if (omega.empty()) {
    omegaOverlay_ = {};
    if (layer(QStringLiteral("omega"))) removeLayer(QStringLiteral("omega"));
    return;
  }
  const QSize size(omega.cols, omega.rows);
  cv::Rect r = dirty & cv::Rect(0, 0, omega.cols, omega.rows);
  if (omegaOverlay_.size() != size || dirty.empty()) {
    omegaOverlay_ = QImage(size, QImage::Format_ARGB32_Premultiplied);
    r = cv::Rect(0, 0, omega.cols, omega.rows);
  }
  // Only the painted rectangle is converted while a stroke runs (the layer shares the pixels
  // until this write detaches them: one copy, no OpenCV call on the GUI thread).
  const QRgb on = qPremultiply(kOmegaRgba);
  for (int y = r.y; y < r.y + r.height; ++y) {
    auto* dst = reinterpret_cast<QRgb*>(omegaOverlay_.scanLine(y));
    const uchar* src = omega.ptr(y);
    for (int x = r.x; x < r.x + r.width; ++x) dst[x] = src[x] ? on : 0u;
  }
  const bool first = layer(QStringLiteral("omega")) == nullptr;
  setLayer({QStringLiteral("omega"), maskEdit_.empty() ? tr("Ω (target region)") : tr("Ω (edited)"),
            omegaOverlay_, {}, kZOmega, !maskEdit_.empty(), 1.0});
  // An edit being painted is shown; the Ω a clean brought starts hidden.
  if (first) setLayerVisible(QStringLiteral("omega"), !maskEdit_.empty());
}

void SequenceDocument::writeTo(fl::io::Project& project) const {
  project.sequence_folder = folder_;
  project.sequence_files.clear();
  for (const auto& f : frames_) project.sequence_files.push_back(f.path);
  nlohmann::json& c = project.corrections["sequence"];
  if (!c.is_object()) c = nlohmann::json::object();
  nlohmann::json excluded = nlohmann::json::array();
  for (const QString& n : excludedNames()) excluded.push_back(n.toStdString());
  c["excluded_frames"] = excluded;
  project.options["mosaic"] = optionsToJson(options_);
  // Members this version does not know survive (merged, not replaced).
  nlohmann::json& co = project.options["clean"];
  if (!co.is_object()) co = nlohmann::json::object();
  const nlohmann::json clean = cleanOptionsToJson(cleanOptions_);
  for (auto it = clean.begin(); it != clean.end(); ++it) co[it.key()] = it.value();
  if (maskEdit_.empty() && unreadMaskEdit_) {
    c["mask_edit"] = *unreadMaskEdit_;
  } else if (maskEdit_.empty()) {
    c.erase("mask_edit");
  } else {
    c["mask_edit"] = {{"width", maskEdit_.cols},
                      {"height", maskEdit_.rows},
                      {"encoding", "png-base64"},
                      {"data", encodeMaskPng(maskEdit_)}};
    if (maskEditThreshold_ > 0.0) c["mask_edit"]["threshold"] = maskEditThreshold_;
  }
}

void SequenceDocument::readFrom(const fl::io::Project& project) {
  options_ = optionsFromJson(project.options.value("mosaic", nlohmann::json::object()));
  Q_EMIT mosaicOptionsChanged();
  QStringList excluded;
  const auto c = project.corrections.find("sequence");
  if (c != project.corrections.end() && c->is_object() && c->contains("excluded_frames")) {
    for (const auto& n : (*c)["excluded_frames"]) {
      if (n.is_string()) excluded << QString::fromStdString(n.get<std::string>());
    }
  }
  // A project may name only the folder (e.g. hand-written or from the CLI): its frames are the
  // folder's images in natural order. A missing folder does not stop the project from opening;
  // the problem is reported and the user can relink the input.
  std::vector<std::filesystem::path> files = project.sequence_files;
  QString problem;
  if (files.empty() && !project.sequence_folder.empty()) {
    try {
      files = fl::io::listImageFiles(project.sequence_folder);
    } catch (const std::exception& e) {
      problem = QString::fromStdString(e.what());
    }
  }
  setSource(project.sequence_folder, files, excluded);
  sourceProblem_ = problem;
  cleanOptions_ = cleanOptionsFromJson(project.options.value("clean", nlohmann::json::object()));
  Q_EMIT cleanOptionsChanged();
  if (c != project.corrections.end() && c->is_object() && c->contains("mask_edit")) {
    const nlohmann::json& m = (*c)["mask_edit"];
    cv::Mat mask;
    if (m.is_object() && m.value("encoding", std::string()) == "png-base64" && m.contains("data") &&
        m["data"].is_string()) {
      mask = decodeMaskPng(m["data"].get<std::string>());
    }
    if (mask.empty()) {
      unreadMaskEdit_ = std::make_shared<nlohmann::json>(m);  // saved back as it was
      sourceProblem_ += (sourceProblem_.isEmpty() ? QString() : QStringLiteral("\n")) +
                        tr("the project's mask edit could not be read; Clean uses the MAD mask");
    } else {
      const nlohmann::json t = m.value("threshold", nlohmann::json());
      setMaskEdit(std::move(mask), t.is_number() ? t.get<double>() : 0.0);
    }
  }
}

void SequenceDocument::clear() {
  options_ = {};
  cleanOptions_ = {};
  Q_EMIT mosaicOptionsChanged();
  Q_EMIT cleanOptionsChanged();
  setSource({}, {});
}

}  // namespace fl::ui
