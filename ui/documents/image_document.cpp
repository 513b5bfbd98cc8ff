#include "ui/documents/image_document.h"

#include "engine/io/project.h"

namespace fl::ui {

void ImageDocument::setImage(const std::filesystem::path& path, const QImage& image) {
  undoStack()->clear();
  path_ = path;
  clearLayers();
  if (!image.isNull()) {
    setLayer({QStringLiteral("image"), QString::fromStdString(path.filename().string()), image, {},
              0, true, 1.0});
  }
  Q_EMIT contentReset();
}

void ImageDocument::setPixels(const QImage& image) {
  setLayer({QStringLiteral("image"), QString::fromStdString(path_.filename().string()), image, {}, 0,
            true, 1.0});
}

void ImageDocument::clear() { setImage({}, {}); }

}  // namespace fl::ui
