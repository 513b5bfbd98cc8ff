#pragma once
// Decoded texture files of the Model workspace, shared by every facade that uses them: one
// cv::Mat per file, keyed by its canonical path and checked against the file's modification
// time and size. The 3D scene makes one GL texture per image buffer (render::ModelScene::textureFor),
// so one file on many facades is one decode and one GL texture; a file that changed on disk
// (re-cleaned) is decoded again and every facade using it gets the new pixels.
//
// GUI-thread only: the decoding itself runs in a job (decodeTextureFiles); the cache is filled
// with its results on the GUI thread.
#include <map>
#include <string>
#include <vector>

#include <QDateTime>
#include <QString>

#include <opencv2/core/mat.hpp>

namespace fl {
class JobContext;
}

namespace fl::ui {

// What identifies a file's contents cheaply: where it really is, when it changed, how big.
struct FileStamp {
  QString canonical;  // empty: the file does not exist
  qint64 mtime_ms = 0;
  qint64 size = -1;
  QString path;  // as given (for messages)
  bool valid() const { return !canonical.isEmpty(); }
  bool operator==(const FileStamp& o) const {
    return canonical == o.canonical && mtime_ms == o.mtime_ms && size == o.size;
  }
};
FileStamp stampOf(const QString& path);

class TextureFileCache {
 public:
  // The decoded image of `path` if it is cached for the file's current stamp; else empty.
  cv::Mat find(const QString& path) const;
  // Why the file's current version could not be decoded (empty: no known failure).
  QString failure(const QString& path) const;
  void insert(const FileStamp& stamp, cv::Mat image);
  void insertFailure(const FileStamp& stamp, const QString& message);
  // Loads `path` now (cache hit, or decode on this thread and cache). Throws fl::Error.
  cv::Mat load(const QString& path);
  // Forgets files no facade uses (by canonical path).
  void retainOnly(const std::vector<QString>& canonicalPaths);
  int size() const { return static_cast<int>(images_.size()); }

 private:
  struct Entry {
    FileStamp stamp;
    cv::Mat image;
    QString error;
  };
  std::map<QString, Entry> images_;  // by canonical path
};

// The job's work: decodes each file (8-bit BGR, io::loadImage's checks), progress per file,
// cancellable between files. A file that fails is reported in `errors`, the others still load.
struct DecodedTextures {
  std::vector<std::pair<FileStamp, cv::Mat>> images;
  std::vector<std::pair<FileStamp, QString>> errors;
};
DecodedTextures decodeTextureFiles(const std::vector<FileStamp>& files, const fl::JobContext& ctx);

}  // namespace fl::ui
