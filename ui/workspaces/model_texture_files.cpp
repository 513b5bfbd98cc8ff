#include "ui/workspaces/model_texture_files.h"

#include <algorithm>

#include <QFileInfo>

#include "engine/core/error.h"
#include "engine/core/job.h"
#include "engine/io/image_io.h"

namespace fl::ui {

FileStamp stampOf(const QString& path) {
  FileStamp s;
  s.path = path;
  const QFileInfo fi(path);
  if (!fi.isFile()) return s;
  s.canonical = fi.canonicalFilePath();
  s.mtime_ms = fi.lastModified().toMSecsSinceEpoch();
  s.size = fi.size();
  return s;
}

cv::Mat TextureFileCache::find(const QString& path) const {
  const FileStamp s = stampOf(path);
  if (!s.valid()) return {};
  const auto it = images_.find(s.canonical);
  if (it == images_.end() || !(it->second.stamp == s)) return {};
  return it->second.image;
}

QString TextureFileCache::failure(const QString& path) const {
  const FileStamp s = stampOf(path);
  const auto it = s.valid() ? images_.find(s.canonical) : images_.end();
  if (it == images_.end() || !(it->second.stamp == s)) return {};
  return it->second.error;
}

void TextureFileCache::insert(const FileStamp& stamp, cv::Mat image) {
  if (stamp.valid()) images_[stamp.canonical] = {stamp, std::move(image), {}};
}

void TextureFileCache::insertFailure(const FileStamp& stamp, const QString& message) {
  if (stamp.valid()) images_[stamp.canonical] = {stamp, {}, message};
}

cv::Mat TextureFileCache::load(const QString& path) {
  if (cv::Mat hit = find(path); !hit.empty()) return hit;
  const FileStamp s = stampOf(path);
  cv::Mat img = io::loadImage(path.toStdString());
  insert(s, img);
  return img;
}

void TextureFileCache::retainOnly(const std::vector<QString>& canonicalPaths) {
  for (auto it = images_.begin(); it != images_.end();)
    it = std::find(canonicalPaths.begin(), canonicalPaths.end(), it->first) != canonicalPaths.end()
             ? std::next(it)
             : images_.erase(it);
}

DecodedTextures decodeTextureFiles(const std::vector<FileStamp>& files, const fl::JobContext& ctx) {
  DecodedTextures out;
  const auto n = static_cast<double>(std::max<std::size_t>(1, files.size()));
  for (std::size_t i = 0; i < files.size(); ++i) {
    ctx.throwIfCancelled();
    const FileStamp& f = files[i];
    ctx.setProgress(static_cast<double>(i) / n, "decoding " + QFileInfo(f.path).fileName().toStdString() + " (" +
                                                    std::to_string(i + 1) + " of " + std::to_string(files.size()) + ")");
    try {
      out.images.emplace_back(f, io::loadImage(f.path.toStdString()));
    } catch (const fl::Error& e) {
      out.errors.emplace_back(f, QString::fromStdString(e.what()));
    }
  }
  ctx.throwIfCancelled();
  ctx.setProgress(1.0, "uploading");
  return out;
}

}  // namespace fl::ui
