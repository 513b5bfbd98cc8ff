#pragma once
// Documents over one input image shown as the base layer (Facade; the Aerial document in
// aerial_document.h extends it); later issues add their overlays as further layers and commands.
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

class FacadeDocument : public ImageDocument {
  Q_OBJECT

 public:
  explicit FacadeDocument(QObject* parent = nullptr)
      : ImageDocument(QStringLiteral("facade"), parent) {}
  void writeTo(fl::io::Project& project) const override;
  // Sets the path only; the window loads the pixels through a job.
  void readFrom(const fl::io::Project& project) override;
};

}  // namespace fl::ui
