#pragma once
// A layer of a document: an image placed in the document's (scene) coordinates by a transform
// (a homography for sequence frames over the mosaic), drawn in z order with an opacity.
#include <QImage>
#include <QString>
#include <QTransform>

namespace fl::ui {

struct Layer {
  QString key;   // stable id: "median", "mad", "mask", "coverage", "frame", "image"
  QString name;  // shown in the Layers panel
  QImage image;
  QTransform transform;  // image pixel -> scene coordinates
  int z = 0;             // drawing order, bigger on top
  bool visible = true;
  double opacity = 1.0;
};

}  // namespace fl::ui
