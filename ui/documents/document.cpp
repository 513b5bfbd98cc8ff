#include "ui/documents/document.h"

#include <algorithm>

namespace fl::ui {

Document::Document(QString workspace, QObject* parent)
    : QObject(parent), workspace_(std::move(workspace)), undoStack_(new QUndoStack(this)) {}

Document::~Document() = default;

const Layer* Document::layer(const QString& key) const {
  for (const Layer& l : layers_) {
    if (l.key == key) return &l;
  }
  return nullptr;
}

void Document::setLayer(Layer layer, bool keepViewState) {
  for (Layer& l : layers_) {
    if (l.key != layer.key) continue;
    if (keepViewState) {
      layer.visible = l.visible;
      layer.opacity = l.opacity;
    }
    const bool reorder = l.z != layer.z;
    l = std::move(layer);
    if (reorder) {
      std::stable_sort(layers_.begin(), layers_.end(),
                       [](const Layer& a, const Layer& b) { return a.z < b.z; });
      Q_EMIT layersChanged();
    } else {
      Q_EMIT layerChanged(l.key);
    }
    return;
  }
  const auto pos = std::upper_bound(layers_.begin(), layers_.end(), layer.z,
                                    [](int z, const Layer& l) { return z < l.z; });
  layers_.insert(pos, std::move(layer));
  Q_EMIT layersChanged();
}

void Document::removeLayer(const QString& key) {
  const auto it =
      std::find_if(layers_.begin(), layers_.end(), [&](const Layer& l) { return l.key == key; });
  if (it == layers_.end()) return;
  layers_.erase(it);
  Q_EMIT layersChanged();
}

void Document::setLayerVisible(const QString& key, bool visible) {
  for (Layer& l : layers_) {
    if (l.key == key && l.visible != visible) {
      l.visible = visible;
      Q_EMIT layerChanged(key);
    }
  }
}

void Document::setLayerOpacity(const QString& key, double opacity) {
  opacity = std::clamp(opacity, 0.0, 1.0);
  for (Layer& l : layers_) {
    if (l.key == key && l.opacity != opacity) {
      l.opacity = opacity;
      Q_EMIT layerChanged(key);
    }
  }
}

void Document::setLocked(bool locked) {
  if (locked_ == locked) return;
  locked_ = locked;
  Q_EMIT lockedChanged(locked);
}

void Document::clearLayers() {
  if (layers_.isEmpty()) return;
  layers_.clear();
  Q_EMIT layersChanged();
}

}  // namespace fl::ui
