#pragma once
// ImageDocument: one input image shown as the base layer. FacadeDocument (facade_document.h) and
// AerialDocument (aerial_document.h) extend it with their overlays, state and commands.
#include <filesystem>

#include <QImage>

#include "ui/documents/document.h"

namespace fl::ui {

class ImageDocument : public Document {
  Q_OBJECT

 public:
  using Document::Document;

  // A new input image (not undoable: clears the undo stack).
  void setImage(const std::filesystem::path& path, const QImage& image);
  // The pixels of the current input, once a load job has read them (not an edit).
  void setPixels(const QImage& image);
  const std::filesystem::path& imagePath() const { return path_; }
  bool hasImage() const { return layer(QStringLiteral("image")) != nullptr; }
  void clear() override;

 protected:
  std::filesystem::path path_;
};

}  // namespace fl::ui
