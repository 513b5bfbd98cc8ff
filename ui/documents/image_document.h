#pragma once
// Image documents: an input image shown as the base layer. FacadeDocument (facade_document.h)
// adds the lattice and grammar; AerialDocument is still the plain image.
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

class AerialDocument : public ImageDocument {
  Q_OBJECT

 public:
  explicit AerialDocument(QObject* parent = nullptr)
      : ImageDocument(QStringLiteral("aerial"), parent) {}
  void writeTo(fl::io::Project& project) const override;
  void readFrom(const fl::io::Project& project) override;
};

}  // namespace fl::ui
